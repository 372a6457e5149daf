"""PBH controllability of the ring: the published one-CAV result, its condition a1 - a2 a3 + a3^2 != 0
both ways (identical and heterogeneous HDVs), symmetric placements, the HDV-only ring, and the Kalman
rank of the reduced ring as an independent check."""

import dataclasses

import numpy as np
import pytest
from scipy.optimize import brentq

from symplatoon.errors import ParameterError
from symplatoon.models import Linearization, ovm
from symplatoon.ring.controllability import ring_controllability
from symplatoon.ring.plant import RingRoad
from symplatoon.ring.spectrum import ring_spectrum

MODEL = ovm(s_min=5.0, s_max=35.0)  # mixed-traffic's OVM: alpha 0.6, beta 0.9, v_max 30


def kalman_rank(A, B):
    """Rank of [B, AB, A^2 B, ...] by an orthonormal Krylov basis (block Arnoldi, re-orthogonalized)."""
    n = A.shape[0]
    basis = np.zeros((n, 0))
    block = B
    for _ in range(n):
        for _ in range(2):
            block = block - basis @ (basis.T @ block)
        if block.size == 0:
            break
        u, s, _ = np.linalg.svd(block, full_matrices=False)
        keep = s > 1e-9 * max(1.0, np.linalg.norm(A, 2))
        if not keep.any():
            break
        new = u[:, keep]
        basis = np.column_stack([basis, new])
        block = A @ new
    return basis.shape[1]


def cancellation_gap(model):
    """The gap s* where the OVM's a1 - a2 a3 + a3^2 = alpha (V'(s*) - beta) vanishes (below the inflection)."""
    def excess(s):
        a1, a2, a3 = model.linearize(model.equilibrium_velocity(s)).alphas
        return a1 - a2 * a3 + a3**2
    return brentq(excess, 6.0, 15.0, xtol=1e-14)


def check_left_vectors(plant, result):
    for mode in result.modes:
        w = mode.left_vector
        assert np.linalg.norm(w) == pytest.approx(1.0)
        assert np.abs(w @ plant.A - mode.eigenvalue * w).max() < 1e-9
        assert np.abs(w @ plant.B).max(initial=0.0) < 1e-9


@pytest.mark.parametrize("n, cav", [(8, 7), (12, 3), (20, 19)])
@pytest.mark.parametrize("law", ["replace", "add"])
def test_one_cav_loses_only_the_conserved_mode(n, cav, law):
    """Zheng, Wang and Li (2020): one AV, not completely controllable but stabilizable."""
    plant = RingRoad(n, (cav,), hdv=MODEL, s_eq=20.0, cav_law=law).plant
    result = ring_controllability(plant)
    assert [m.kind for m in result.modes] == ["conserved"]
    assert result.controllable_except_conserved and result.stabilizable
    conserved = result.modes[0]
    assert conserved.eigenvalue == 0j
    assert abs(abs(conserved.left_vector @ plant.conserved_direction()) - np.sqrt(n)) < 1e-9
    assert result.rank_at_zero == 2 * n - 1 == np.linalg.matrix_rank(np.hstack([plant.A, plant.B]))
    check_left_vectors(plant, result)
    reduced = plant.reduced()  # the ring without its conserved mode is controllable
    assert kalman_rank(reduced.A, reduced.B) == 2 * n - 1


@pytest.mark.parametrize("positions", [(0, 4), (0, 2, 4, 6), (1, 2), (0, 3)])
@pytest.mark.parametrize("law", ["replace", "add"])
def test_several_cavs_symmetric_or_not_lose_nothing_more(positions, law):
    plant = RingRoad(8, positions, hdv=MODEL, s_eq=20.0, cav_law=law).plant
    result = ring_controllability(plant)
    assert [m.kind for m in result.modes] == ["conserved"] and result.rank_at_zero == 15
    assert kalman_rank(plant.reduced().A, plant.reduced().B) == 15


@pytest.mark.parametrize("law", ["replace", "add"])
def test_the_condition_both_ways_identical_drivers(law):
    s_star = cancellation_gap(MODEL)
    n, cav = 7, 2
    at = ring_controllability(RingRoad(n, (cav,), hdv=MODEL, s_eq=s_star, cav_law=law).plant)
    hdvs = [i for i in range(n) if i != cav]
    kinds = [(m.kind, m.vehicle) for m in at.modes]
    assert kinds == [("conserved", None)] + [("cancellation", i) for i in hdvs]
    alpha = MODEL.values["alpha"]
    for mode in at.modes[1:]:
        assert mode.eigenvalue == pytest.approx(-alpha, abs=1e-9)  # a3 - a2 = -alpha for the OVM
    assert at.stabilizable and at.rank_at_zero == 2 * n - 1
    plant = RingRoad(n, (cav,), hdv=MODEL, s_eq=s_star, cav_law=law).plant
    check_left_vectors(plant, at)
    assert kalman_rank(plant.reduced().A, plant.reduced().B) == 2 * n - 1 - len(hdvs)
    # half a metre away the condition holds (a1 - a2 a3 + a3^2 != 0): only the conserved mode is lost
    away = ring_controllability(RingRoad(n, (cav,), hdv=MODEL, s_eq=s_star + 0.5, cav_law=law).plant)
    assert [m.kind for m in away.modes] == ["conserved"]


@pytest.mark.slow  # twelve driver models to compile: about 6 s
def test_the_condition_per_hdv_heterogeneous_drivers():
    """Wang, Zheng et al. (2020): heterogeneous HDVs, one condition per HDV."""
    s_max = [33.0, 34.0, 35.0, 36.0, 37.0, 35.5]
    ring = RingRoad(6, (0,), hdv=MODEL, hdv_parameters={"s_max": s_max}, v_eq=14.0)
    lins = ring.linearizations
    # give HDV 3 the beta that makes V'(s*_3) = beta, i.e. a1 = a2 a3 - a3^2 (beta leaves s*_3 alone)
    beta = [MODEL.values["beta"]] * 6
    beta[3] = lins[3].alpha1 / MODEL.values["alpha"]
    tuned = RingRoad(6, (0,), hdv=MODEL, hdv_parameters={"s_max": s_max, "beta": beta}, v_eq=14.0)
    result = ring_controllability(tuned.plant)
    assert [(m.kind, m.vehicle) for m in result.modes] == [("conserved", None), ("cancellation", 3)]
    a1, a2, a3 = tuned.linearizations[3].alphas
    assert abs(a1 - a2 * a3 + a3**2) < 1e-12
    assert result.modes[1].eigenvalue == pytest.approx(a3 - a2, abs=1e-9)
    check_left_vectors(tuned.plant, result)
    assert [m.kind for m in ring_controllability(ring.plant).modes] == ["conserved"]


def test_an_unstable_uncontrollable_mode_is_not_stabilizable():
    """A (non-physical) HDV whose cancelled mode a3 - a2 is positive: a1 = a3 (a2 - a3) < 0."""
    plant = RingRoad(5, (0,), hdv=MODEL, s_eq=20.0).plant
    a2, a3 = 0.5, 0.8
    a1 = a3 * (a2 - a3)
    A = plant.A.copy()
    A[5, 4], A[5, 5], A[5, 3] = a1, -a2, a3  # vehicle 2's law
    lins = list(plant.linearizations)
    lins[2] = Linearization(alpha1=a1, alpha2=a2, alpha3=a3, s_eq=20.0, v_eq=lins[2].v_eq)
    odd = dataclasses.replace(plant, A=A, linearizations=tuple(lins))
    result = ring_controllability(odd)
    assert [(m.kind, m.vehicle) for m in result.modes] == [("conserved", None), ("cancellation", 2)]
    assert result.modes[1].eigenvalue == pytest.approx(a3 - a2) and not result.stabilizable


def test_hdv_only_ring_has_no_input():
    for n in (8, 12):  # stable and unstable HDV rings (unstable from N = 12 on)
        plant = RingRoad(n, hdv=MODEL, s_eq=20.0).plant
        result = ring_controllability(plant)
        assert result.rank_at_zero is None and len(result.modes) == 2 * n
        assert [m.kind for m in result.modes].count("conserved") == 1
        assert {m.kind for m in result.modes[1:]} == {"no input"}
        assert result.stabilizable == ring_spectrum(plant).asymptotically_stable == (n == 8)
        check_left_vectors(plant, result)
        assert result.to_dict()["controllability_rank"] is None


def test_an_input_that_reaches_nothing_leaves_unnamed_directions():
    plant = RingRoad(4, (1,), hdv=MODEL, s_eq=20.0, cav_law="add").plant
    dead = dataclasses.replace(plant, B=np.zeros_like(plant.B))  # a CAV whose input is cut
    result = ring_controllability(dead)
    kinds = [m.kind for m in result.modes]
    assert kinds[0] == "conserved" and set(kinds[1:]) == {"other"} and len(kinds) == 8
    assert result.rank_at_zero == np.linalg.matrix_rank(plant.A) == 7
    check_left_vectors(dead, result)


def test_json_and_bad_input():
    result = ring_controllability(RingRoad(6, (5,), hdv=MODEL, s_eq=20.0).plant)
    payload = result.to_dict()
    assert payload["controllability_rank"] == 11 and payload["stabilizable"] is True
    assert payload["uncontrollable_modes"][0]["kind"] == "conserved"
    with pytest.raises(ParameterError, match="plant must be a RingPlant; got RingRoad"):
        ring_controllability(RingRoad(6, (5,), hdv=MODEL, s_eq=20.0))
