"""Time the criterion-optimal design at M = 4, and one NLP solve by IPOPT (exact CasADi derivatives)
against scipy's SLSQP on the same formulation.

The peer route is what a scipy user would write for this NLP: SLSQP with the same objective,
constraints, trust region and floor on t, the constant per-frequency data precomputed once (the
compiled CasADi evaluation of the constraints is reused, so the peer pays no Python-loop
penalty), the objective's gradient in closed form and the constraint Jacobians by scipy's
2-point finite differences. A third route, SLSQP with the exact CasADi Jacobians, separates what
the derivatives buy from what the solver buys. Every route starts from the LQR gains at the same
trial rate and reports the t it reaches (t <= 0: the grid criterion holds; -0.01 is the floor).
One NLP far from the optimum is easy; the search's NLPs near the lowest rate are not, so the
whole search is also run with SLSQP + finite differences in place of IPOPT (same search, same
verification; the solver swapped by patching :meth:`CriterionProblem.solve` for the run).

Run: ``python benchmarks/bench_optimize.py``. Timings are printed, never asserted.
"""

from __future__ import annotations

import statistics
import time
import unittest.mock
from collections.abc import Callable

import numpy as np

from symplatoon import Topology
from symplatoon.errors import AnalysisError
from symplatoon.optimal import CriterionProblem, OptimizedGains, optimize_gains

#: Repetitions of each single-NLP timing (the median is printed).
REPEATS = 3


def slsqp_solve(problem: CriterionProblem, p: float, x0: np.ndarray,
                exact: bool = False) -> tuple[np.ndarray, float, bool, str]:
    """The same NLP (objective, constraints, trust region, floor on t) by SLSQP: ``(x, t, success, message)``.

    ``exact``: constraint Jacobians from CasADi; otherwise scipy's 2-point finite differences.
    """
    import casadi
    import scipy.optimize

    options = problem.options
    x0 = np.clip(np.asarray(x0, dtype=float).reshape(-1), -options.gain_bound, options.gain_bound)
    weights = problem.weight_vector(p)
    radius = options.trust_region * (1.0 + np.abs(x0))
    bounds = [(max(-options.gain_bound, a - r), min(options.gain_bound, a + r)) for a, r in zip(x0, radius)]
    bounds.append((-options.target, None))
    t0 = max(float(np.max(np.asarray(problem.aggregate(x0, weights)))), -options.target)
    n = x0.size

    def objective(z: np.ndarray) -> float:
        return z[-1] + options.regularization * float(np.sum((z[:-1] - x0) ** 2))

    def gradient(z: np.ndarray) -> np.ndarray:
        return np.append(2.0 * options.regularization * (z[:-1] - x0), 1.0)

    def criterion(z: np.ndarray) -> np.ndarray:
        return z[-1] - np.asarray(problem.aggregate(z[:-1], weights)).ravel()

    def stability(z: np.ndarray) -> np.ndarray:
        return np.asarray(problem.stability(z[:-1])).ravel()

    constraints = [{"type": "ineq", "fun": criterion}, {"type": "ineq", "fun": stability}]  # jac: 2-point differences
    if exact:
        x = casadi.SX.sym("x", n)
        J_l = casadi.Function("J_l", [x], [casadi.jacobian(problem.aggregate(x, weights), x)])
        J_r = casadi.Function("J_r", [x], [casadi.jacobian(problem.stability(x), x)])

        def criterion_jac(z: np.ndarray) -> np.ndarray:
            J = -np.asarray(J_l(z[:-1]))
            return np.hstack([J, np.ones((J.shape[0], 1))])

        def stability_jac(z: np.ndarray) -> np.ndarray:
            J = np.asarray(J_r(z[:-1]))
            return np.hstack([J, np.zeros((J.shape[0], 1))])

        constraints[0]["jac"], constraints[1]["jac"] = criterion_jac, stability_jac
    result = scipy.optimize.minimize(objective, np.append(x0, t0), jac=gradient, method="SLSQP", bounds=bounds,
                                     constraints=constraints, options={"maxiter": 500})
    feasible = float(np.min(stability(result.x))) >= -1e-9
    message = f"{result.message}{'' if feasible else ', Routh constraint violated'}"
    return result.x[:-1], float(result.x[-1]), bool(result.success and feasible), message


def slsqp_method(problem: CriterionProblem, p: float, x0: np.ndarray) -> tuple[np.ndarray, float, str]:
    """:meth:`CriterionProblem.solve` by SLSQP + finite differences (same contract: failures raise)."""
    x, t, success, message = slsqp_solve(problem, p, x0)
    if not success:
        raise AnalysisError(f"SLSQP failed for {problem.topology.label} at p = {p:.4f}: status {message}")
    return x, t, "Solve_Succeeded"


def whole_search(topology: Topology) -> tuple[OptimizedGains, float]:
    """:func:`optimize_gains` with every NLP solved by SLSQP + finite differences instead of IPOPT."""
    start = time.perf_counter()
    with unittest.mock.patch.object(CriterionProblem, "solve", slsqp_method):
        result = optimize_gains(topology)
    return result, time.perf_counter() - start


def timed(function: Callable[[], object]) -> tuple[float, object]:
    """Median wall time over ``REPEATS`` calls, and the last call's value."""
    times, value = [], None
    for _ in range(REPEATS):
        start = time.perf_counter()
        value = function()
        times.append(time.perf_counter() - start)
    return statistics.median(times), value


def main() -> None:
    for topology in (Topology.mpf(4), Topology.msl(4)):
        result = optimize_gains(topology)
        print(f"{topology.label}: optimize_gains {result.seconds:.1f} s, {len(result.trials)} solves, critical "
              f"{result.lqr_critical_penetration:.4f} (LQR) -> {result.critical_penetration:.4f}")
        start = time.perf_counter()
        problem = CriterionProblem(topology)
        build = time.perf_counter() - start
        x0 = problem.vector(problem.reference_gains())
        p = 0.5 * result.lqr_critical_penetration
        ipopt, (_, t_ipopt, status) = timed(lambda: problem.solve(p, x0))
        exact, (_, t_exact, _, message_exact) = timed(lambda: slsqp_solve(problem, p, x0, exact=True))
        fd, (_, t_fd, _, message_fd) = timed(lambda: slsqp_solve(problem, p, x0))
        print(f"  {problem.n_variables} gains, {problem.aggregate.size1_out(0)} criterion and "
              f"{problem.stability.size1_out(0)} Routh constraints; CasADi build {build:.2f} s (once per grid)")
        print(f"  one NLP at p = {p:.4f}, median of {REPEATS}:")
        print(f"    IPOPT, exact derivatives     {ipopt:7.3f} s  t = {t_ipopt:+.4f}  ({status})")
        print(f"    SLSQP, exact Jacobians       {exact:7.3f} s  t = {t_exact:+.4f}  ({message_exact})")
        print(f"    SLSQP, finite differences    {fd:7.3f} s  t = {t_fd:+.4f}  ({message_fd})")
        print(f"  ratio SLSQP + finite differences / IPOPT: {fd / ipopt:.1f}; SLSQP exact / IPOPT: {exact / ipopt:.1f}")
        try:
            peer, seconds = whole_search(topology)
        except AnalysisError as exc:
            print(f"  the whole search by SLSQP + finite differences failed: {exc}")
            continue
        print(f"  the whole search, every NLP by SLSQP + finite differences: {seconds:.1f} s, {len(peer.trials)} "
              f"solves ({sum(s != 'Solve_Succeeded' for _, s, _ in peer.trials)} failed), critical "
              f"{peer.critical_penetration:.4f} (IPOPT: {result.seconds:.1f} s, {result.critical_penetration:.4f}); "
              f"time ratio {seconds / result.seconds:.1f}")


if __name__ == "__main__":
    main()
