"""Formation study: mixed-traffic's published objectives (uniform vs platoon, N = 8..40), rotation
invariance, the exhaustive search against a brute force over every placement, the heuristic's bounds."""

import math
from itertools import combinations

import numpy as np
import pytest

from symplatoon.errors import ParameterError
from symplatoon.models import ovm
from symplatoon.ring.formation import (
    formation_study,
    platoon_cav_positions,
    uniform_cav_positions,
)
from symplatoon.ring.h2 import RingWeights, ring_h2
from symplatoon.ring.plant import RingRoad

MIXED = ovm(s_min=5, s_max=35)
S1, S2 = RingWeights(0.01, 0.05, 0.1), RingWeights(0.03, 0.15, 0.1)

#: soc-ucsd/mixed-traffic, cooperative_formation_multiple_AVs/_data/Objective Value Comparison/
#: 18-Sep-2019_Comparison_OVM_AVnumber_{k}_gammaType_{g}.mat (ObjectiveValue: uniform, platoon; their SDP
#: with X >= 1e-5 I solved by MOSEK). OVM alpha 0.6, beta 0.9, s* = 20 m. (k, weights) -> N -> (uniform, platoon).
PUBLISHED = {
    (2, "S1"): {8: (0.43475991029120575, 0.45117766936738213), 12: (0.6093613617937315, 0.6631996443859405),
                16: (0.8056091669579752, 0.9201142564057391), 20: (1.023664048695826, 1.223143687798666),
                24: (1.2636669922571042, 1.5751095395124293), 28: (1.5259496816753249, 1.98018268779442),
                32: (1.8110210201578476, 2.4437646121378216), 36: (2.1195366888355522, 2.9725069075246857),
                40: (2.452298999997113, 3.5742980788096808)},
    (2, "S2"): {8: (0.8906488358823146, 0.9547618676795652), 16: (1.9273397204512657, 2.3010654139498086),
                24: (3.247295239156111, 4.217414011464035), 40: (6.722375829019295, 10.110343497627822)},
    (4, "S1"): {8: (0.5823967583232199, 0.5934140825041223), 12: (0.7312047820414205, 0.7829242312809688),
                24: (1.2380197591103337, 1.6161380124199538), 40: (2.0663505247093044, 3.4750277426242198)},
    (4, "S2"): {8: (1.0056903949577616, 1.0570248873226187), 20: (2.280230140626836, 3.060470084962164),
                40: (5.151786980720823, 9.482662950170162)},
}


def mixed_ring(n, **kwargs):
    return RingRoad(n, hdv=kwargs.pop("hdv", MIXED), s_eq=20.0, **kwargs)


def objective(ring, positions, weights=S1):
    return ring_h2(ring.with_cav_positions(positions).plant, weights).objective


@pytest.mark.parametrize("k, gammas", [
    pytest.param(*key, id=f"k{key[0]}-{key[1]}", marks=[pytest.mark.slow] if len(PUBLISHED[key]) > 4 else [])
    for key in PUBLISHED])  # the 9 rings up to N = 40: about 4 s
def test_uniform_and_platoon_against_mixed_traffic(k, gammas):
    weights = S1 if gammas == "S1" else S2
    for n, (uniform, platoon) in PUBLISHED[k, gammas].items():
        ring = mixed_ring(n)
        # their placements (1-based 1, 1 + N/k, ... and 1..k) are rotations of ours
        ours = (objective(ring, uniform_cav_positions(n, k), weights), objective(ring, platoon_cav_positions(n, k), weights))
        for published, exact in zip((uniform, platoon), ours):
            # the published SDP optima lie above the exact optimum by their eps lift: measured 2e-7 .. 1.2e-6
            assert 0.0 < published / exact - 1.0 < 1.5e-6, (n, published, exact)


def test_published_n8_pair():
    study = formation_study(mixed_ring(8), 2)
    assert study.uniform.positions == (3, 7) and study.platoon.positions == (6, 7)
    assert round(study.uniform.objective, 6) == 0.434760
    assert abs(study.platoon.objective - 0.451178) < 1e-6  # 0.4511773: the published 0.451178 is the SDP's
    assert study.best == study.uniform and study.search == "exhaustive modulo rotation"
    assert [p.positions for p in study.placements] == [(3, 7), (4, 7), (5, 7), (6, 7)]  # farther apart is better


def test_every_second_cav_position_against_mixed_traffic():
    # soc-ucsd/mixed-traffic, _data/Optimal Formation/17-Sep-2019_OptimalPlacement_OVM_N_12_AV_2_gammaType_1.mat:
    # Obj_Value(1, j), the last grid point alpha = beta = 1.5, s* = 20: CAVs at (1-based) 1 and j
    published = [0.38976534, 0.39389353, 0.39596752, 0.39705891, 0.39759658, 0.39775924]  # j - 1 = 1..6
    ring = mixed_ring(12, hdv=ovm(alpha=1.5, beta=1.5, s_min=5, s_max=35))
    for distance, value in enumerate(published, start=1):
        for second in (distance, 12 - distance):  # the table is symmetric: j and 14 - j are rotations
            assert objective(ring, (0, second)) == pytest.approx(value, rel=2e-6)
    study = formation_study(ring, 2)
    assert study.best.positions == (10, 11) and study.placements[-1].positions == (5, 11)  # platoon best, uniform worst


def test_rotation_invariance():
    ring = mixed_ring(10)
    base = objective(ring, (1, 4, 5))
    for shift in range(1, 10):
        assert objective(ring, tuple(sorted((p + shift) % 10 for p in (1, 4, 5)))) == pytest.approx(base, rel=1e-10)


def test_exhaustive_best_is_the_brute_force_minimum():
    ring = mixed_ring(9)
    study = formation_study(ring, 3, S2)
    brute = min(objective(ring, positions, S2) for positions in _all_placements(9, 3))  # no rotation removed
    assert study.best.objective == pytest.approx(brute, rel=1e-10)
    assert study.best.objective <= min(study.uniform.objective, study.platoon.objective)
    assert len(study.placements) == 10  # C(8, 2) = 28 placements hold position 8; 10 classes modulo rotation


def _all_placements(n, k):
    return list(combinations(range(n), k))


def test_greedy_heuristic_is_bracketed_by_the_exhaustive_search():
    ring = mixed_ring(12)
    exhaustive = formation_study(ring, 4)
    greedy = formation_study(ring, 4, search="greedy")
    assert greedy.search == "greedy + moves" and exhaustive.search == "exhaustive modulo rotation"
    assert exhaustive.best.objective <= greedy.best.objective * (1 + 1e-12)
    assert greedy.best.objective <= min(greedy.uniform.objective, greedy.platoon.objective)
    assert len(greedy.placements) < len(exhaustive.placements) == math.comb(11, 3) - _symmetric_duplicates(12, 4)
    assert formation_study(ring, 4, exhaustive_limit=10).search == "greedy + moves"


def _symmetric_duplicates(n, k):
    """Placements holding n - 1 that are rotations of another one holding n - 1 (counted independently)."""
    seen, duplicates = set(), 0
    for rest in combinations(range(n - 1), k - 1):
        positions = (*rest, n - 1)
        key = min(tuple(sorted((p + s) % n for p in positions)) for s in range(n))
        duplicates += key in seen
        seen.add(key)
    return duplicates


@pytest.mark.slow  # five drivers of their own, each compiled: about 4 s
def test_heterogeneous_drivers_search_every_placement():
    ring = RingRoad(5, hdv=MIXED, s_eq=20.0, hdv_parameters={"s_max": [33.0, 34.0, 35.0, 36.0, 37.0]})
    study = formation_study(ring, 2)
    assert study.search == "exhaustive" and len(study.placements) == 10
    values = [p.objective for p in study.placements]
    assert values == sorted(values) and np.ptp(values) > 1e-3  # no rotation invariance any more
    assert study.best.objective == pytest.approx(min(objective(ring, p) for p in _all_placements(5, 2)), rel=1e-12)


@pytest.mark.parametrize("alpha, beta, s_star, published", [
    (0.1, 0.9, 6, -1), (0.1, 0.1, 12, 0), (0.3, 0.9, 6, 1), (0.9, 0.5, 16, 0), (1.3, 1.5, 20, 1),
])
def test_best_formation_type_against_mixed_traffic(alpha, beta, s_star, published):
    # soc-ucsd/mixed-traffic, _data/Optimal Formation/17-Sep-2019_OptimalPlacement_OVM_N_12_AV_2_gammaType_1.mat:
    # BestResult over alpha, beta, s* (0 uniform, 1 platoon, -1 neither). All 512 grid points agree (and all 512
    # of gammaType 2), measured once; these are five of them, one "neither" among them.
    ring = RingRoad(12, hdv=ovm(alpha=alpha, beta=beta, s_min=5, s_max=35), s_eq=float(s_star))
    a, b = formation_study(ring, 2).best.positions
    distance = min((b - a) % 12, (a - b) % 12)
    assert {6: 0, 1: 1}.get(distance, -1) == published


def test_table_lists_the_three_formations():
    lines = formation_study(mixed_ring(8), 2).table().splitlines()
    assert [line.split()[0] for line in lines[1:4]] == ["uniform", "platoon", "best"]


@pytest.mark.parametrize("kwargs, match", [
    (dict(n_cav=0), "n_cav must be >= 1"),
    (dict(n_cav=9), "n_cav must be <= 8"),
    (dict(n_cav=2, search="random"), "search must be one of"),
    (dict(n_cav=2, exhaustive_limit=0), "exhaustive_limit must be >= 1"),
])
def test_bad_arguments(kwargs, match):
    with pytest.raises(ParameterError, match=match):
        formation_study(mixed_ring(8), **kwargs)
    with pytest.raises(ParameterError, match="ring must be a RingRoad"):
        formation_study(mixed_ring(8).plant, 2)
