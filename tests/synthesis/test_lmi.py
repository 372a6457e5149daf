"""LMI synthesis: H2 == LQR, certified H-infinity level == closed-loop norm, structured gains, failure modes."""

from __future__ import annotations

import cvxpy as cp
import numpy as np
import pytest
from .synthesis_helpers import random_stable

from synthesis import (
    ArgumentError,
    DimensionError,
    GeneralizedPlant,
    InaccurateError,
    InfeasibleError,
    SolverError,
    SolverUnavailableError,
    SynthesisWarning,
    UnboundedError,
    h2_norm,
    h2_synthesis,
    hinf_lmi_bound,
    hinf_norm,
    hinf_synthesis,
    lqr,
    structured_hinf_synthesis,
)
from synthesis.lmi import hinf_gradient
from synthesis.lmi._solve import solve_program
from symplatoon.traffic.topology import Topology


def _random_plant(seed: int) -> tuple[GeneralizedPlant, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    n, nu = int(rng.integers(2, 6)), int(rng.integers(1, 3))
    M = rng.standard_normal((n, n))  # spectral abscissa in [-0.5, 1]: often unstable
    A = M - (np.linalg.eigvals(M).real.max() - rng.uniform(-1.0, 0.5)) * np.eye(n)
    L = rng.standard_normal((n, n))
    Q, R = L @ L.T + 0.1 * np.eye(n), np.diag(rng.uniform(0.5, 2.0, nu))
    plant = GeneralizedPlant.from_weights(A=A, Bw=rng.standard_normal((n, int(rng.integers(1, 3)))),
                                          Bu=rng.standard_normal((n, nu)), Q=Q, R=R)
    return plant, Q, R


def _assert_lqr(result, plant, Q, R):
    reference = lqr(plant.A, plant.Bu, Q, R).K
    assert np.linalg.norm(result.K - reference) <= 1e-4 * np.linalg.norm(reference)
    assert result.solve.status == "optimal"
    assert result.certificate.lyapunov_min_eigenvalue > 0 > result.certificate.lmi_max_eigenvalue
    assert result.cost <= result.bound * (1 + 1e-9)


@pytest.mark.parametrize("topology", ["MPF", "MSL"])
def test_h2_gain_is_the_lqr_gain_on_platoons(topology, platoon_plant):
    for m in range(2, 9):
        plant = platoon_plant(topology, m)
        Q, R = plant.Cz[:-1].T @ plant.Cz[:-1], plant.Dzu[-1:].T @ plant.Dzu[-1:]
        _assert_lqr(h2_synthesis(plant), plant, Q, R)


@pytest.mark.parametrize("seed", range(8))
def test_h2_gain_is_the_lqr_gain_on_random_plants(seed):
    plant, Q, R = _random_plant(seed)
    _assert_lqr(h2_synthesis(plant), plant, Q, R)


def _assert_certified(result):
    # many optima are approached only by gains of 1e7..1e9 (singular problems): a few 1e-7 apart
    assert result.gamma == pytest.approx(result.achieved, rel=2e-6)
    assert result.achieved <= result.gamma * (1 + 1e-9)
    norm = hinf_norm(result.closed_loop.A, result.closed_loop.B, result.closed_loop.C)
    assert norm.norm == result.achieved
    assert np.all(result.closed_loop_poles.real < 0)


@pytest.mark.parametrize("topology", ["MPF", "MSL"])
def test_hinf_gamma_is_the_closed_loop_norm_on_platoons(topology, platoon_plant):
    for m in range(2, 7):
        _assert_certified(hinf_synthesis(platoon_plant(topology, m)))


@pytest.mark.parametrize("seed", range(8))
def test_hinf_gamma_is_the_closed_loop_norm_on_random_plants(seed):
    plant, _, _ = _random_plant(seed)
    result = hinf_synthesis(plant)
    _assert_certified(result)
    assert result.gamma == result.gamma_optimal


def test_hinf_scalar_closed_form():
    # dx = -x + w + u, z = [x; u]: ||T|| = sqrt(1 + k^2) / (1 + k), minimal at k = 1
    result = hinf_synthesis(GeneralizedPlant.from_weights(A=-1.0, Bw=1.0, Bu=1.0, Q=1.0, R=1.0))
    assert result.gamma == pytest.approx(np.sqrt(0.5), rel=1e-6)
    assert result.K[0, 0] == pytest.approx(1.0, rel=1e-3)


def test_hinf_backoff_trades_level_for_gain(platoon_plant):
    plant = platoon_plant("MSL", 4)
    sharp, backed = hinf_synthesis(plant), hinf_synthesis(plant, backoff=0.01)
    assert backed.gamma == pytest.approx(1.01 * sharp.gamma, rel=1e-5)
    assert backed.achieved <= backed.gamma * (1 + 1e-9)
    assert np.abs(backed.K).max() < 1e-3 * np.abs(sharp.K).max()


def test_lmi_bound_of_a_fixed_system():
    rng = np.random.default_rng(11)
    A, B, C, _ = random_stable(rng, 4, 2, 2, feedthrough=False)
    bound = hinf_lmi_bound(A, B, C)
    assert bound.gamma == pytest.approx(hinf_norm(A, B, C).norm, rel=1e-6)


def _nearest_pattern(topology: str, m: int, k: int) -> np.ndarray:
    vehicles = np.arange(m)
    cav = Topology.parse(topology, m).ahead  # the CAV's place in its platoon
    return np.repeat(np.abs(vehicles - cav) <= k, 2).reshape(1, -1)


@pytest.mark.parametrize("topology", ["MPF", "MSL"])
def test_structured_gains(topology, platoon_plant):
    m = 4
    plant, pattern = platoon_plant(topology, m), _nearest_pattern(topology, m, 1)
    convex = structured_hinf_synthesis(plant, pattern, backoff=0.01)
    local = structured_hinf_synthesis(plant, pattern, method="nonsmooth", backoff=0.01, max_iter=40)
    full = hinf_synthesis(plant)
    for result in (convex, local):
        assert np.all(result.K[~pattern] == 0.0)  # exact zeros
        assert np.all(result.closed_loop_poles.real < 0)
        assert result.achieved <= result.bound * (1 + 1e-7)
        assert result.achieved >= full.gamma_optimal * (1 - 1e-6)  # cannot beat the unstructured optimum
        assert result.certificate.lmi_max_eigenvalue < 0
    assert local.initial_achieved == pytest.approx(convex.achieved, rel=1e-9)
    assert local.achieved <= convex.achieved
    assert local.bound == pytest.approx(local.achieved, rel=1e-5)
    assert local.evaluations > 0


def test_structured_from_a_given_gain_and_full_pattern():
    plant, _, _ = _random_plant(2)
    full = hinf_synthesis(plant, backoff=0.05)
    pattern = np.ones_like(full.K, dtype=bool)
    result = structured_hinf_synthesis(plant, pattern, method="nonsmooth", initial=full.K, max_iter=30)
    assert result.achieved <= full.achieved + 1e-12
    with pytest.raises(ArgumentError, match="off the pattern"):
        structured_hinf_synthesis(plant, np.zeros_like(pattern), method="nonsmooth", initial=full.K)


def test_gradient_matches_finite_differences():
    plant, _, _ = _random_plant(4)
    K = hinf_synthesis(plant, backoff=0.2).K
    omega = 0.7
    value, gradient = hinf_gradient(plant, K, omega)
    step = 1e-6
    for i, j in np.ndindex(K.shape):
        bumped = K.copy()
        bumped[i, j] += step
        numeric = (hinf_gradient(plant, bumped, omega)[0] - value) / step
        assert numeric == pytest.approx(gradient[i, j], rel=1e-3, abs=1e-6)


def _unstabilizable() -> GeneralizedPlant:
    return GeneralizedPlant.from_weights(A=np.diag([1.0, -1.0]), Bw=np.eye(2), Bu=[[0.0], [1.0]],
                                         Q=np.eye(2), R=1.0)


def test_infeasible():
    with pytest.raises(InfeasibleError, match="not stabilizable"):
        hinf_synthesis(_unstabilizable())
    with pytest.raises(InfeasibleError):
        h2_synthesis(_unstabilizable())
    unstable = GeneralizedPlant.from_weights(A=np.eye(2), Bw=np.eye(2), Bu=np.eye(2), Q=np.eye(2), R=np.eye(2))
    with pytest.raises(InfeasibleError):
        structured_hinf_synthesis(unstable, np.zeros((2, 2), dtype=bool))


def test_unbounded():
    x = cp.Variable()
    with pytest.raises(UnboundedError):
        solve_program(cp.Problem(cp.Minimize(x), [x <= 1]), lambda info: x.value)


def test_inaccurate():
    plant = GeneralizedPlant.from_weights(A=[[0, 1], [0, 0]], Bw=np.eye(2), Bu=[[0], [1]], Q=np.eye(2), R=1.0)
    with pytest.raises(InaccurateError, match="user_limit"):
        hinf_synthesis(plant, solver="CLARABEL", solver_options={"max_iter": 1})
    with pytest.raises(InaccurateError):
        h2_synthesis(plant, solver="SCS", solver_options={"max_iters": 2})


def test_solver_unavailable_and_fallback():
    plant = GeneralizedPlant.from_weights(A=-1.0, Bw=1.0, Bu=1.0, Q=1.0, R=1.0)
    with pytest.raises(SolverUnavailableError, match="not installed"):
        hinf_synthesis(plant, solver="NO_SUCH_SOLVER")
    with pytest.raises(SolverUnavailableError, match="semidefinite"):
        hinf_synthesis(plant, solver="OSQP")
    assert hinf_synthesis(plant, solver="scs").solve.solver == "SCS"
    x = cp.Variable()

    def refuse_clarabel(info):
        if info.solver == "CLARABEL":
            raise InaccurateError("pretend the certificate failed")
        return info.solver

    assert solve_program(cp.Problem(cp.Minimize(x), [x >= 1]), refuse_clarabel) == "SCS"


def test_bad_arguments():
    plant = GeneralizedPlant.from_weights(A=-1.0, Bw=1.0, Bu=1.0, Q=1.0, R=1.0)
    with pytest.raises(ArgumentError, match="margin"):
        hinf_synthesis(plant, margin=0.5)
    with pytest.raises(ArgumentError, match="backoff"):
        hinf_synthesis(plant, backoff=-1.0)
    with pytest.raises(ArgumentError, match="method"):
        structured_hinf_synthesis(plant, [[True]], method="magic")
    with pytest.raises(DimensionError, match="pattern"):
        structured_hinf_synthesis(plant, [[True, False]])
    with pytest.raises(ArgumentError, match="GeneralizedPlant"):
        hinf_synthesis("plant")  # type: ignore[arg-type]
    with pytest.raises(DimensionError, match="Dzu"):
        h2_synthesis(GeneralizedPlant(A=-1.0, Bw=1.0, Bu=1.0, Cz=1.0, Dzu=0.0))
    with pytest.raises(TypeError):
        hinf_synthesis(plant, "CLARABEL")  # type: ignore[misc]


@pytest.mark.parametrize("topology", ["MPF", "MSL"])
def test_riccati_and_lmi_routes_agree_on_platoons(topology, platoon_plant):
    for m in (2, 4, 6):
        plant = platoon_plant(topology, m)
        h2r, h2l = h2_synthesis(plant, method="riccati"), h2_synthesis(plant, method="lmi")
        assert (h2r.method, h2l.method) == ("riccati", "lmi")
        loop = h2r.closed_loop
        assert h2r.cost == h2_norm(loop.A, loop.B, loop.C)
        assert h2r.cost == pytest.approx(h2l.cost, rel=1e-6)
        hr, hl = hinf_synthesis(plant, method="riccati"), hinf_synthesis(plant, method="lmi")
        _assert_certified(hr)
        assert hr.gamma == pytest.approx(hl.gamma, rel=2e-6)
        assert hr.achieved == hinf_norm(hr.closed_loop.A, hr.closed_loop.B, hr.closed_loop.C).norm


@pytest.mark.parametrize("seed", [4, 10])
def test_riccati_gamma_matches_slicot_hinfsyn(seed):
    control = pytest.importorskip("control")
    pytest.importorskip("slycot")
    from .synthesis_helpers import conditioned_plant

    plant, _ = conditioned_plant(seed)
    n, nw, nu, nz = plant.n_states, plant.n_disturbances, plant.n_inputs, plant.n_outputs
    delta = 1e-4  # hinfsyn needs a measurement noise y = x + delta v; its level tends to ours as delta -> 0
    system = control.ss(plant.A, np.hstack([plant.Bw, np.zeros((n, n)), -plant.Bu]), np.vstack([plant.Cz, np.eye(n)]),
                        np.block([[np.zeros((nz, nw + n)), -plant.Dzu],
                                  [np.zeros((n, nw)), delta * np.eye(n), np.zeros((n, nu))]]))
    reference = control.hinfsyn(system, n, nu)[2]
    assert hinf_synthesis(plant, method="riccati").gamma == pytest.approx(reference, rel=1e-4)


def test_method_argument_and_fallback_warning(monkeypatch):
    plant = GeneralizedPlant.from_weights(A=-1.0, Bw=1.0, Bu=1.0, Q=1.0, R=1.0)
    assert hinf_synthesis(plant).method == "riccati" and h2_synthesis(plant).method == "riccati"
    assert hinf_synthesis(plant, solver="CLARABEL").method == "lmi"  # naming a solver asks for the SDP
    with pytest.raises(ArgumentError, match="method"):
        hinf_synthesis(plant, method="newton")
    singular = GeneralizedPlant(A=-1.0, Bw=1.0, Bu=1.0, Cz=[[1.0], [0.0]], Dzu=[[0.0], [0.0]])
    assert hinf_synthesis(singular).method == "lmi"  # Dzu rank deficient: no Riccati route
    with pytest.raises(DimensionError, match="Dzu"):
        hinf_synthesis(singular, method="riccati")
    import synthesis.lmi._hinf as hinf_module

    def broken(*args, **kwargs):
        raise SolverError("pretend the bisection failed")

    monkeypatch.setattr(hinf_module, "hinf_level", broken)
    with pytest.warns(SynthesisWarning, match="Riccati route"):
        result = hinf_synthesis(plant)
    assert result.method == "lmi" and result.gamma == pytest.approx(np.sqrt(0.5), rel=1e-6)
    with pytest.raises(SolverError, match="pretend"):
        hinf_synthesis(plant, method="riccati")



def test_backed_off_lmi_certifies_its_design_level_on_a_badly_balanced_plant():
    from .synthesis_helpers import conditioned_plant

    from synthesis.lmi._hinf import LEVEL_TOLERANCE

    plant, _ = conditioned_plant(90)  # gains ~2e6, Riccati balancing with cond(T) ~ 4e5
    backed = hinf_synthesis(plant, method="lmi", backoff=0.01)
    # checked in the original coordinates alone, this certificate gave 1.0612 gamma_optimal (Haswell kernel)
    assert backed.gamma <= 1.01 * backed.gamma_optimal * (1 + LEVEL_TOLERANCE)
    loop = backed.closed_loop
    assert hinf_norm(loop.A, loop.B, loop.C).norm <= backed.gamma / (1 - 1e-6)
    assert backed.gamma_optimal <= hinf_synthesis(plant, method="riccati").achieved * (1 + 1e-5)


def test_backed_off_lmi_refines_with_the_feasibility_program(monkeypatch, platoon_plant):
    import synthesis.lmi._hinf as hinf_module

    plant = platoon_plant("MSL", 3)
    sharp = hinf_synthesis(plant, method="lmi", backoff=0.01)
    calls = []

    def first_fails(problem, verify, **kwargs):
        calls.append(problem.objective.args[0].is_constant())
        if len(calls) == 1:  # the minimal-gain program
            raise InaccurateError("pretend the minimal-gain program broke down")
        return solve_program(problem, verify, **kwargs)

    monkeypatch.setattr(hinf_module, "solve_program", first_fails)
    refined = hinf_synthesis(plant, method="lmi", backoff=0.01)
    assert calls == [False, True]  # then the feasibility program (a constant objective)
    assert refined.gamma_optimal == sharp.gamma_optimal
    assert refined.gamma <= 1.01 * refined.gamma_optimal * (1 + hinf_module.LEVEL_TOLERANCE)
    loop = refined.closed_loop
    assert hinf_norm(loop.A, loop.B, loop.C).norm <= refined.gamma / (1 - 1e-6)
    monkeypatch.setattr(hinf_module, "solve_program", lambda *a, **k: (_ for _ in ()).throw(InaccurateError("no")))
    with pytest.raises(InaccurateError, match="no"):
        hinf_synthesis(plant, method="lmi", backoff=0.01)


def test_riccati_certificate_at_a_badly_balanced_plant():
    from .synthesis_helpers import conditioned_plant

    plant, _ = conditioned_plant(90)  # the central gain at 1.01 gamma_opt is ~2e6
    result = hinf_synthesis(plant, method="riccati", backoff=0.01)
    level = 1.01 * result.gamma_optimal
    loop = result.closed_loop
    assert hinf_norm(loop.A, loop.B, loop.C).norm <= result.gamma / (1 - 1e-6)
    # the central gain achieves the level; its certificate checked in the original coordinates only
    # gave 1.037 x level (Haswell kernel; 1.20 with Nehalem's), in balanced ones 1 + 3e-6
    assert result.gamma <= level * (1 + 1e-4)


def test_a_certified_level_below_the_norm_is_refuted():
    """``tighter_certificate`` drops a level that undercuts the computed norm, and raises when none is left."""
    from synthesis._scaling import balance
    from synthesis.lmi._hinf import tighter_certificate
    from synthesis.lmi._solve import Certificate

    cert = Certificate(lyapunov_min_eigenvalue=1.0, lmi_max_eigenvalue=-1.0, margin=1e-8)
    plant = GeneralizedPlant.from_weights(A=-1.0, Bw=4.0, Bu=1.0, Q=1.0, R=1.0)
    scaling = balance(plant)
    to_balanced = scaling.sz / scaling.sw  # balanced level -> original level
    assert to_balanced != 1.0  # the mapping of the balanced level is exercised
    level, chosen = tighter_certificate(lambda: (0.998, cert), lambda: (1.003 / to_balanced, cert), scaling,
                                        achieved=1.0)
    assert chosen.coordinates == "balanced" and level == pytest.approx(1.003, rel=1e-12)
    level, chosen = tighter_certificate(lambda: (1.002, cert), lambda: (1.003 / to_balanced, cert), scaling,
                                        achieved=1.0)
    assert chosen.coordinates == "original" and level == 1.002  # both valid: the tighter one
    with pytest.raises(InaccurateError, match="below the computed norm"):
        tighter_certificate(lambda: (0.99, cert), lambda: (0.98 / to_balanced, cert), scaling, achieved=1.0)


@pytest.mark.slow
def test_backed_off_lmi_on_the_prescott_kernel_at_a_balancing_of_cond_1e8():
    """Seed 115 (balancing ``cond(T) = 1.25e8``, gains ~8e8) under OpenBLAS's Prescott kernel.

    There the original-coordinate check certified 1.06e-3 below the closed loop's norm and the
    design raised; the balanced check (0.997 x the design level) is above the norm and is taken.
    The kernel is chosen when OpenBLAS loads, so the design runs in a fresh interpreter.
    """
    import json
    import os
    import subprocess
    import sys
    from pathlib import Path

    code = """if True:
        import json
        from synthesis import hinf_norm, hinf_synthesis, SynthesisError
        from tests.synthesis.synthesis_helpers import conditioned_plant
        plant, _ = conditioned_plant(115)
        try:
            r = hinf_synthesis(plant, method="lmi", backoff=0.01)
        except SynthesisError as exc:
            print(json.dumps({"error": repr(exc)}))
        else:
            loop = r.closed_loop
            print(json.dumps({"gamma": r.gamma, "optimal": r.gamma_optimal,
                              "norm": hinf_norm(loop.A, loop.B, loop.C).norm}))
    """
    root = Path(__file__).resolve().parents[2]
    env = {**os.environ, "OPENBLAS_CORETYPE": "Prescott", "OPENBLAS_NUM_THREADS": "1",
           "PYTHONPATH": os.pathsep.join([str(root), os.environ.get("PYTHONPATH", "")])}
    done = subprocess.run([sys.executable, "-c", code], cwd=root, env=env, capture_output=True, text=True,
                          timeout=600, check=True)
    result = json.loads(done.stdout.strip().splitlines()[-1])
    assert "error" not in result, result
    from synthesis.lmi._hinf import LEVEL_TOLERANCE

    assert result["norm"] <= result["gamma"] / (1 - 1e-6)
    assert result["gamma"] <= 1.01 * result["optimal"] * (1 + LEVEL_TOLERANCE)
