"""Structured ring designs: the communication pattern, sparsity invariance against its definition,
the designs against the unstructured optimum, the full range against the unstructured SDP."""

import numpy as np
import pytest

from symplatoon.errors import AnalysisError, ParameterError
from symplatoon.models import ovm
from symplatoon.ring.h2 import RingWeights, ring_h2
from symplatoon.ring.plant import RingRoad
from symplatoon.ring.structured import (
    communication_pattern,
    invariant_blocks,
    structured_ring_h2,
)

MIXED = ovm(s_min=5, s_max=35)


def mixed_plant(n, cavs):
    return RingRoad(n, cavs, hdv=MIXED, s_eq=20.0).plant


def test_pattern_is_the_ring_distance_both_ways():
    pattern = communication_pattern(mixed_plant(7, (0, 3)), 2)
    seen = [sorted(set(np.flatnonzero(row) // 2)) for row in pattern]
    assert seen == [[0, 1, 2, 5, 6], [1, 2, 3, 4, 5]]
    assert np.array_equal(pattern[:, 0::2], pattern[:, 1::2])  # gap and velocity together
    assert communication_pattern(mixed_plant(7, (0, 3)), 3).all()


def _largest_symmetric_invariant(S):
    """From the definition: the largest R with S R <= S (R_jk = 1 unless some row sees j and not k), symmetrized."""
    n = S.shape[1]
    R = np.array([[all(S[i, k] or not S[i, j] for i in range(S.shape[0])) for k in range(n)] for j in range(n)])
    return R & R.T


@pytest.mark.parametrize("seed", range(6))
def test_invariant_blocks_are_the_largest_invariant_pattern(seed):
    rng = np.random.default_rng(seed)
    S = rng.random((3, 9)) < 0.5
    S[:, rng.integers(9)] = S[:, rng.integers(9)]  # some equal columns
    R = _largest_symmetric_invariant(S)
    blocks = invariant_blocks(S)
    indicator = np.zeros((9, 9), dtype=bool)
    for block in blocks:
        indicator[np.ix_(block, block)] = True
    assert np.array_equal(indicator, R)
    assert sorted(i for block in blocks for i in block) == list(range(9))
    # the invariance itself: Z in S and X (positive definite) in R give Z X^-1 in S
    X = np.zeros((9, 9))
    for block in blocks:
        M = rng.standard_normal((len(block), len(block)))
        X[np.ix_(block, block)] = M @ M.T + np.eye(len(block))
    Z = np.where(S, rng.standard_normal(S.shape), 0.0)
    assert np.abs((Z @ np.linalg.inv(X))[~S]).max(initial=0.0) < 1e-12


def test_a_range_covering_the_ring_is_the_unstructured_design():
    plant = mixed_plant(8, (3, 7))
    lqr, sdp = ring_h2(plant), ring_h2(plant, method="sdp")
    for r in (4, 9):
        design = structured_ring_h2(plant, r)
        assert design.pattern.all() and design.blocks == (tuple(range(16)),)
        assert design.objective == pytest.approx(lqr.objective, rel=1e-9)
        # L d = 0 and V'LV <= 0 is L <= 0 written without its singular direction: the same optimum
        assert design.design.sdp_objective == pytest.approx(sdp.sdp_objective, rel=1e-7)


@pytest.mark.parametrize("n, cavs, r, weights", [
    (8, (3, 7), 0, RingWeights()),
    (8, (3, 7), 3, RingWeights()),
    (12, (0, 6), 1, RingWeights()),
    # mixed-traffic's structured_optimal_control.py: N = 20, one AV (their last vehicle), CR = 5
    (20, (19,), 5, RingWeights(0.03, 0.15, 1.0)),
])
def test_structured_designs(n, cavs, r, weights):
    plant = mixed_plant(n, cavs)
    optimum = ring_h2(plant, weights).objective
    structured = structured_ring_h2(plant, r, weights)
    design = structured.design
    assert np.all(structured.K[~structured.pattern] == 0.0)  # exactly, not to a tolerance
    assert design.certificate.holds and design.method == "structured"
    assert optimum < structured.objective <= design.sdp_objective
    # stable: the full closed loop's eigenvalues are the reduced ones and the conserved 0
    poles = np.linalg.eigvals(plant.closed_loop_matrix(structured.K))
    conserved = np.argmin(np.abs(poles))
    assert abs(poles[conserved]) < 1e-9
    others = np.delete(poles, conserved)
    assert others.real.max() == pytest.approx(design.closed_loop_spectral_abscissa, abs=1e-9)
    assert design.closed_loop_spectral_abscissa < 0


def test_a_range_without_a_block_diagonal_certificate_is_an_analysis_error():
    # both SCS and Clarabel find the program infeasible (the invariance is only sufficient); Clarabel says so at once
    with pytest.raises(AnalysisError, match="no block-diagonal Lyapunov certificate"):
        structured_ring_h2(mixed_plant(8, (6, 7)), 2, solver="clarabel")


def test_bad_ranges():
    plant = mixed_plant(6, (0,))
    with pytest.raises(ParameterError, match="communication_range must be >= 0; got -1"):
        structured_ring_h2(plant, -1)
    with pytest.raises(ParameterError, match="communication_range must be an integer"):
        communication_pattern(plant, 1.5)
    with pytest.raises(ParameterError, match="the ring has no CAV"):
        communication_pattern(mixed_plant(6, ()), 1)
