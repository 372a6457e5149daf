"""Time the criterion-optimal design at M = 4, and one NLP solve by IPOPT (exact CasADi derivatives)
against scipy's SLSQP with finite-difference gradients on the same formulation.

Run: ``python benchmarks/bench_optimize.py``. Timings are printed, never asserted.
"""

from __future__ import annotations

import time

import numpy as np

from symplatoon import Topology
from symplatoon.optimal import CriterionProblem, optimize_gains


def slsqp_solve(problem: CriterionProblem, p: float, x0: np.ndarray) -> tuple[float, float]:
    """The same NLP (objective, constraints, trust region, floor on t) by SLSQP with 2-point differences."""
    import scipy.optimize

    options = problem.options
    weights = problem.weight_vector(p)
    radius = options.trust_region * (1.0 + np.abs(x0))
    bounds = [(max(-options.gain_bound, a - r), min(options.gain_bound, a + r)) for a, r in zip(x0, radius)]
    bounds.append((-options.target, None))
    t0 = max(float(np.max(np.asarray(problem.aggregate(x0, weights)))), -options.target)

    def objective(z: np.ndarray) -> float:
        return z[-1] + options.regularization * float(np.sum((z[:-1] - x0) ** 2))

    constraints = [{"type": "ineq", "fun": lambda z: z[-1] - np.asarray(problem.aggregate(z[:-1], weights)).ravel()},
                   {"type": "ineq", "fun": lambda z: np.asarray(problem.stability(z[:-1])).ravel()}]
    start = time.perf_counter()
    result = scipy.optimize.minimize(objective, np.append(x0, t0), method="SLSQP", bounds=bounds,
                                     constraints=constraints, options={"maxiter": 500})
    return time.perf_counter() - start, float(result.x[-1])


def main() -> None:
    for topology in (Topology.mpf(4), Topology.msl(4)):
        result = optimize_gains(topology)
        print(f"{topology.label}: optimize_gains {result.seconds:.1f} s, {len(result.trials)} solves, critical "
              f"{result.lqr_critical_penetration:.4f} (LQR) -> {result.critical_penetration:.4f}")
        problem = CriterionProblem(topology)
        x0 = problem.vector(problem.reference_gains())
        p = 0.5 * result.lqr_critical_penetration
        start = time.perf_counter()
        _, t_ipopt, status = problem.solve(p, x0)
        ipopt = time.perf_counter() - start
        slsqp, t_slsqp = slsqp_solve(problem, p, x0)
        print(f"  one NLP at p = {p:.4f}: IPOPT {ipopt:.3f} s (t = {t_ipopt:.4f}, {status}), SLSQP + finite "
              f"differences {slsqp:.3f} s (t = {t_slsqp:.4f}); ratio {slsqp / ipopt:.1f}")


if __name__ == "__main__":
    main()
