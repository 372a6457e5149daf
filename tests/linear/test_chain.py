"""The O(n) chain responses against the independent routes: the Hessenberg sweep, the dense LU solve, 50 digits.

Every platoon shape of the package is a chain (:mod:`symplatoon.linear.chain`); each is checked
against :meth:`StateSpaceResponse.frequency_response(..., "hessenberg")` (delay-free) or the
batched dense solve (``"solve"``, delayed) on the criterion's grid, on both the uniform fast path
and the block-by-block sweep: to 1e-10 relative, or to 1e-13 of the response's peak where
``|G|`` is tiny. The sweep's error is absolute, about ``eps`` times the peak: for platoons with
HDVs on both sides of the CAV, ``|G|`` falls to 1e-13 (3C4+) or 1e-36 (15C15+) at 100 rad/s and
the sweep's relative error grows to 1e-6 and 3e16 there, while a 50-digit mpmath solve
confirms the chain to 1e-14 (:func:`test_where_the_routes_part_the_chain_agrees_with_50_digits`).
"""

from __future__ import annotations

import mpmath
import numpy as np
import pytest

from symplatoon.criterion.subsystems import delayed_subsystem_model
from symplatoon.errors import ParameterError
from symplatoon.linear.chain import ChainBatch, chain_form
from symplatoon.linear.frequency import FrequencyGrid
from symplatoon.linear.state_space import StateSpaceResponse
from symplatoon.models import idm, ovm
from symplatoon.setup import TrafficSetup
from symplatoon.traffic.delays import Delays
from symplatoon.traffic.topology import Platoon, Topology

OMEGA = FrequencyGrid().omega  # the criterion's 2000 frequencies, 1e-4 .. 100 rad/s
AGREEMENT = 1e-10

SHAPES = (list(Topology.msl(8).platoons) + list(Topology.mpf(8).platoons) + list(Topology.lcc(3, 4, "add").platoons)
          + list(Topology.lcc(2, 3, "replace").platoons))


def relative(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.max(np.abs(a - b) / np.abs(b)))


def agrees(chain: np.ndarray, sweep: np.ndarray) -> bool:
    """``|chain - sweep| <= 1e-10 |sweep| + 1e-13 max |sweep|`` at every frequency (the sweep's error is absolute)."""
    return bool(np.all(np.abs(chain - sweep) <= AGREEMENT * np.abs(sweep) + 1e-13 * np.abs(sweep).max()))


def generic(batch: ChainBatch) -> ChainBatch:
    """The same batch without its uniform fast path (the block-by-block sweep)."""
    batch.uniform = {"ahead": None, "behind": None}
    return batch


@pytest.fixture(scope="module")
def loops():
    setup = TrafficSetup()
    return {shape: setup.closed_loop(shape) for shape in SHAPES}


def test_every_platoon_is_a_chain_whose_full_row_is_the_cav_velocity(loops):
    for shape, loop in loops.items():
        form = loop.chain_form
        assert form is not None, shape
        assert form.row == 2 * shape.cav_index + 1, shape


def test_chain_matches_the_hessenberg_sweep_on_every_shape(loops):
    shapes = list(loops)
    batch = ChainBatch([loops[s].chain_form for s in shapes])
    assert batch.uniform["ahead"] is not None and batch.uniform["behind"] is not None  # identical HDVs
    fast = batch.frequency_response(OMEGA)
    sweep = generic(ChainBatch([loops[s].chain_form for s in shapes])).frequency_response(OMEGA)
    for shape, g_fast, g_sweep in zip(shapes, fast, sweep):
        reference = loops[shape].frequency_response(OMEGA, method="hessenberg")
        assert agrees(g_fast, reference), shape
        assert agrees(g_sweep, reference), shape
        assert relative(g_fast, g_sweep) < 1e-13, shape
        if shape.ahead == 0 or shape.behind == 0:  # one-sided: |G| stays above 1e-40, the sweep keeps 1e-10 relative
            assert relative(g_fast, reference) < AGREEMENT, shape


def test_batching_does_not_change_a_response(loops):
    shapes = list(loops)
    together = ChainBatch([loops[s].chain_form for s in shapes]).frequency_response(OMEGA)
    for shape, g in zip(shapes, together):
        alone = loops[shape].frequency_response(OMEGA, method="chain")
        assert relative(g, alone) < 1e-14, shape


def test_large_platoons_match_the_hessenberg_sweep():
    setup = TrafficSetup()
    for shape in (Platoon(0, 39, "add"), Platoon(39, 0, "replace"), Platoon(15, 15, "add")):
        loop = setup.closed_loop(shape)
        assert agrees(loop.frequency_response(OMEGA[::7]), loop.frequency_response(OMEGA[::7], "hessenberg")), shape


@pytest.mark.parametrize("shape, sweep_error", [(Platoon(1, 2, "add"), 1e-11), (Platoon(3, 4, "add"), 1e-7),
                                                 (Platoon(15, 15, "add"), 1e10)], ids=str)
def test_where_the_routes_part_the_chain_agrees_with_50_digits(shape, sweep_error):
    """At the frequencies where chain and sweep part most, the chain holds 1e-14 of 50 digits; the sweep does not."""
    loop = TrafficSetup().closed_loop(shape)
    chain, sweep = loop.frequency_response(OMEGA, "chain"), loop.frequency_response(OMEGA, "hessenberg")
    worst = np.argsort(np.abs(chain - sweep) / np.abs(chain))[-2:]
    mpmath.mp.dps = 50
    n = loop.A.shape[0]
    for i in worst:
        w = OMEGA[i]
        M = mpmath.matrix([[(1j * w if r == c else 0) - mpmath.mpf(loop.A[r, c]) for c in range(n)] for r in range(n)])
        exact = complex(mpmath.lu_solve(M, mpmath.matrix([mpmath.mpf(h) for h in loop.H[:, 0]]))[n - 1])
        assert abs(chain[i] - exact) / abs(exact) < 1e-14
        assert abs(sweep[i] - exact) / abs(exact) > sweep_error


def test_heterogeneous_drivers_take_the_block_sweep_and_agree():
    setup = TrafficSetup()
    members = [ovm(alpha=a).linearize(15.0) for a in (0.45, 0.8, 0.5, 0.7)]
    for shape in (Platoon(2, 2, "add"), Platoon(0, 4, "add"), Platoon(4, 0, "replace")):
        loop = delayed_subsystem_model(setup, shape, members=members)
        batch = ChainBatch([loop.chain_form])
        assert None in batch.uniform.values()  # the HDVs differ: no uniform phase on their side
        assert agrees(batch.frequency_response(OMEGA)[0], loop.frequency_response(OMEGA, "hessenberg")), shape


@pytest.mark.parametrize("delays", [Delays(hdv=0.6), Delays(cav=0.2), Delays(hdv=0.3, cav=0.2, actuation=0.1)],
                         ids=str)
def test_delayed_chains_match_the_dense_solve(delays):
    setup = TrafficSetup(delays=delays)
    keys = ["hdv", "cav", Platoon(0, 3, "add"), Platoon(3, 0, "replace"), Platoon(2, 2, "add"),
            Platoon(1, 3, "replace")]
    models = [m for m in (delayed_subsystem_model(setup, k) for k in keys) if hasattr(m, "terms")]
    batch = ChainBatch([m.chain_form for m in models])
    sweep = generic(ChainBatch([m.chain_form for m in models])).frequency_response(OMEGA)
    for model, g_fast, g_sweep in zip(models, batch.frequency_response(OMEGA), sweep):
        reference = model.frequency_response(OMEGA, method="solve")
        assert relative(g_fast, reference) < AGREEMENT
        assert relative(g_sweep, reference) < AGREEMENT


def test_delayed_heterogeneous_platoon_matches_the_dense_solve():
    setup = TrafficSetup(hdv=idm(), delays=Delays(hdv=0.4, cav=0.1))
    members = [idm(T=t).linearize(15.0) for t in (1.2, 1.8, 1.5)]
    model = delayed_subsystem_model(setup, Platoon(1, 2, "add"), members=members)
    assert relative(model.frequency_response(OMEGA, "chain"), model.frequency_response(OMEGA, "solve")) < AGREEMENT


def undamped_follower_loop() -> StateSpaceResponse:
    """A CAV-led pair (law ``"add"``) whose follower is undamped (``alpha2 = 0``: poles +-1j), stabilized by LQR."""
    import synthesis

    A = np.array([[0.0, -1.0, 0.0, 0.0],
                  [1.0, -1.0, 0.0, 0.0],    # the CAV's own law
                  [0.0, 1.0, 0.0, -1.0],
                  [0.0, 0.5, 1.0, 0.0]])    # follower: alpha1 = 1, alpha2 = 0, alpha3 = 0.5
    B = np.array([[0.0], [1.0], [0.0], [0.0]])
    K = synthesis.lqr(A, B, np.eye(4), 1.0).K
    assert abs(K[0, 2]) + abs(K[0, 3]) > 0.1 and np.max(np.linalg.eigvals(A - B @ K).real) < 0
    return StateSpaceResponse(A=A - B @ K, H=np.array([[1.0], [1.0], [0.0], [0.0]]), C=np.array([[0.0, 0.0, 0.0, 1.0]]))


def test_a_cancelling_block_is_redone_densely(monkeypatch):
    """At w = 1 the follower's block is singular though the loop is not: the 2x2 solve is redone by LU."""
    import symplatoon.linear.chain as chain_module

    redone = []
    dense = chain_module._dense_response
    monkeypatch.setattr(chain_module, "_dense_response", lambda form, w: redone.append(w) or dense(form, w))
    loop = undamped_follower_loop()
    omega = np.array([1.0 - 1e-9, 1.0, 1.0 + 1e-9, 0.5, 2.0])
    chain = loop.frequency_response(omega, "chain")
    assert redone == [1.0 - 1e-9, 1.0, 1.0 + 1e-9]  # the three at the block's resonance, not the others
    assert np.all(np.isfinite(chain))
    assert relative(chain, loop.frequency_response(omega, "hessenberg")) < AGREEMENT


def test_structure_detection():
    assert chain_form([(0.0, np.ones((4, 4)), np.ones(4))], np.ones(4)) is None  # two rows leave the pattern
    assert chain_form([(0.0, np.ones((3, 3)), np.ones(3))], np.ones(3)) is None  # odd dimension
    A = np.zeros((4, 4))
    A[0, 3] = 1.0  # one full row, the first
    assert chain_form([(0.0, A, np.ones(4))], np.ones(4)).row == 0
    # a second delay term may add the full row's entries, the pattern is their union
    B = np.zeros((4, 4))
    B[1, 3] = 1.0
    assert chain_form([(0.0, A, np.ones(4)), (0.3, B, np.zeros(4))], np.ones(4)) is None
    with pytest.raises(ParameterError, match="distinct delays"):
        chain_form([(0.2, A, np.ones(4)), (0.2, A, np.ones(4))], np.ones(4))


def test_non_chains_fall_back_to_the_hessenberg_sweep():
    rng = np.random.default_rng(3)
    A = rng.normal(size=(6, 6)) - 6.0 * np.eye(6)
    loop = StateSpaceResponse(A=A, H=rng.normal(size=(6, 1)), C=rng.normal(size=(1, 6)))
    assert loop.chain_form is None
    assert np.array_equal(loop.frequency_response(OMEGA[:50]), loop.frequency_response(OMEGA[:50], "hessenberg"))
    with pytest.raises(ParameterError, match="not a chain"):
        loop.frequency_response([1.0], "chain")
    with pytest.raises(ParameterError, match="method must be one of"):
        loop.frequency_response([1.0], "modal")


def test_bad_arguments():
    with pytest.raises(ParameterError, match="non-empty sequence of ChainForm"):
        ChainBatch([])
    batch = ChainBatch([undamped_follower_loop().chain_form])
    with pytest.raises(ParameterError, match="non-negative frequencies"):
        batch.frequency_response([-1.0])
