"""Time the criterion-optimal design at M = 4 with both NLP solvers, and one NLP solve by each route.

Routes of one NLP (same objective, constraints, trust region and floor on t, compiled CasADi
functions): IPOPT with CasADi's exact derivatives; scipy's SLSQP with CasADi's exact gradient and
Jacobians (the library's ``solver="slsqp"``, :meth:`CriterionProblem.slsqp_arguments`); and, as the
peer a scipy user would write without CasADi's derivatives, the same SLSQP call with the
constraint Jacobians replaced by scipy's 2-point finite differences. Every route starts from the
LQR gains at the same trial rate and reports the t it reaches (t <= 0: the grid criterion holds;
-0.01 is the floor). One NLP far from the optimum is easy; the search's NLPs near the lowest rate
are not, so the whole search is run with each solver too (``OptimizationOptions(solver=...)``,
its default ``starts`` searches). Every route runs with BLAS pinned to one thread, as the library's
solves do (:func:`symplatoon.optimal.options.single_threaded`), so the timings do not depend on the thread count.

The practical problems are larger (spacing and effort rows per vehicle and frequency), and their searches rebuild the
NLP whenever a frequency or a scenario joins it, so the build counts: at M = 8 the script times the SLSQP
constraint Jacobian as the library differentiates it (block by block: criterion and Routh rows, spacing rows,
effort rows) against CasADi's Jacobian of all rows at once (the peer: what a CasADi user writes), on the same
expressions, and checks that both give the same numbers to the bit; and it times the build of a problem grown by one
spacing frequency, the search's most frequent rebuild, as the library makes it (``previous=``: the criterion block and
the other frequencies' rows kept, ``symplatoon.optimal._row_pieces``) against a fresh build of the same problem (the
peer: rebuild the NLP with the new constraint rows), and checks their constraints and Jacobians to the bit; and one
evaluation of that Jacobian into the dense array SLSQP takes (the library: the nonzeros put in place by the sparsity
pattern; the peer: the faster of CasADi's own conversions, ``DM.full()`` and ``DM.sparse().toarray()``).

Run: ``python benchmarks/bench_optimize.py``; ``--smoke`` (the smoke test, tests/test_benchmarks.py) runs
MSL(2) with one search, each single NLP once. Timings are printed, never asserted.
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable

import numpy as np

from symplatoon import (
    SOLVERS,
    AnalysisError,
    CriterionProblem,
    OptimizationOptions,
    Topology,
    optimize_gains,
    single_threaded,
)

#: Repetitions of each single-NLP timing (the median is printed).
REPEATS = 3
#: The problem timed: without the spacing policy and the effort bound (``max_time_gap=None,
#: max_acceleration_gain=None``), the NLP the README's figures describe (the default bounds add rows per vehicle and
#: spacing frequency).
UNCONSTRAINED = {"max_time_gap": None, "max_acceleration_gain": None}


def slsqp_finite_differences(problem: CriterionProblem, p: float, x0: np.ndarray) -> tuple[float, str]:
    """The library's SLSQP call with the constraint Jacobians by 2-point finite differences: ``(t, status)``."""
    import scipy.optimize

    arguments = problem.slsqp_arguments(p, x0)
    arguments["constraints"] = [{key: value for key, value in c.items() if key != "jac"}
                                for c in arguments["constraints"]]
    with single_threaded():
        result = scipy.optimize.minimize(**arguments)
    return float(result.x[-1]), f"{result.message} (exit mode {result.status})"


def attempt(solve: Callable[[], tuple[object, float, str]]) -> tuple[float, str]:
    """One library NLP solve as ``(t, status)``; a failed solve (an :class:`AnalysisError`) is a status, t NaN."""
    try:
        _, t, status = solve()
    except AnalysisError as exc:
        return float("nan"), f"failed: {exc}"
    return float(t), status


def timed(function: Callable[[], object], repeats: int = REPEATS) -> tuple[float, object]:
    """Median wall time over ``repeats`` calls, and the last call's value."""
    times, value = [], None
    for _ in range(repeats):
        start = time.perf_counter()
        value = function()
        times.append(time.perf_counter() - start)
    return statistics.median(times), value


def jacobian_build(topology: Topology, robust_delay: float | None, repeats: int) -> None:
    """The SLSQP constraint Jacobian of a practical NLP (H = 1.5 s, the default effort bound): block by block (the
    library's :meth:`CriterionProblem._build`) against all rows at once, median seconds, and their equality."""
    import casadi

    from symplatoon import Scenario

    scenarios = None if robust_delay is None else [Scenario(0.0), Scenario(robust_delay)]
    delay = {} if robust_delay is None else {"robust_delay": robust_delay}
    problem = CriterionProblem(topology, options=OptimizationOptions(max_time_gap=1.5, **delay), scenarios=scenarios)
    k, t = casadi.SX.sym("k", problem.n_variables), casadi.SX.sym("t")
    weights = casadi.SX.sym("w", problem.weight_vector(0.2).size)
    z = casadi.vertcat(k, t)
    blocks = [casadi.vertcat(t - problem.aggregate(k, weights), problem.stability(k)), problem.spacing(k),
              problem.effort(k)]
    whole, (peer,) = timed(lambda: (casadi.Function("whole", [z, weights], [casadi.jacobian(casadi.vertcat(*blocks), z)]),),
                           repeats)
    blockwise, (library,) = timed(lambda: (casadi.Function("blocks", [z, weights], [casadi.vertcat(
        *[casadi.jacobian(block, z) for block in blocks])]),), repeats)
    point = np.append(problem.vector(problem.reference_gains()), 0.01)
    w = problem.weight_vector(0.2)
    same = all(np.array_equal(np.asarray(peer(point, w)), np.asarray(route(point, w)))
               for route in (library, problem._inequalities_jacobian))  # also the Jacobian the library's SLSQP gets
    where = "" if robust_delay is None else f", HDV delays <= {robust_delay:g} s"
    print(f"{topology.label}, H = 1.5 s{where}: {problem.n_variables} gains, {sum(b.numel() for b in blocks)} rows; "
          f"constraint Jacobian, median of {repeats}: all rows at once {whole:.3f} s, block by block {blockwise:.3f} s, "
          f"ratio {whole / blockwise:.2f}; the same numbers to the bit: {same}")


def grown_build(topology: Topology, robust_delay: float | None, repeats: int) -> None:
    """A practical NLP (H = 1.5 s, the default effort bound) grown by one spacing frequency: built from the problem it
    grows (``previous=``) against built afresh, median seconds, and their constraints and Jacobians' equality."""
    from symplatoon import Scenario, TrafficSetup

    setup = TrafficSetup()
    scenarios = [Scenario(0.0)] if robust_delay is None else [Scenario(0.0), Scenario(robust_delay)]
    options = OptimizationOptions(max_time_gap=1.5, **({} if robust_delay is None else {"robust_delay": robust_delay}))
    problem = CriterionProblem(topology, setup, options=options, scenarios=scenarios)
    spacing = np.append(problem.spacing_omega, 0.7321)
    settings = {"options": options, "scenarios": scenarios, "spacing_omega": spacing}
    fresh, (peer,) = timed(lambda: (CriterionProblem(topology, setup, **settings),), repeats)
    grown, (library,) = timed(lambda: (CriterionProblem(topology, setup, previous=problem, **settings),), repeats)
    point = np.append(problem.vector(problem.reference_gains()), 0.01)
    w = problem.weight_vector(0.2)
    same = all(np.array_equal(np.asarray(getattr(peer, name)(point, w)), np.asarray(getattr(library, name)(point, w)))
               for name in ("_inequalities", "_inequalities_jacobian"))
    where = "" if robust_delay is None else f", HDV delays <= {robust_delay:g} s"
    print(f"{topology.label}, H = 1.5 s{where}: grown by one spacing frequency, median of {repeats}: built afresh "
          f"{fresh:.3f} s, from the problem it grows {grown:.3f} s, ratio {fresh / grown:.1f}; the same constraints "
          f"and Jacobian to the bit: {same}")


def jacobian_evaluation(topology: Topology, robust_delay: float | None, repeats: int) -> None:
    """One evaluation of the SLSQP constraint Jacobian into the dense array SLSQP takes: the library's (the nonzeros
    put in place by the sparsity pattern) against the faster of CasADi's ``DM.full()`` and ``DM.sparse().toarray()``
    (the peer: what a CasADi user writes), median seconds of 100 calls, and their equality."""
    from symplatoon import Scenario

    scenarios = None if robust_delay is None else [Scenario(0.0), Scenario(robust_delay)]
    delay = {} if robust_delay is None else {"robust_delay": robust_delay}
    problem = CriterionProblem(topology, options=OptimizationOptions(max_time_gap=1.5, **delay), scenarios=scenarios)
    point = np.append(problem.vector(problem.reference_gains()), 0.01)
    library_route = problem.slsqp_arguments(0.2, point[:-1])["constraints"][0]["jac"]
    w = problem.weight_vector(0.2)
    calls = 100
    jacobian = problem._inequalities_jacobian
    full_time, full = timed(lambda: [jacobian(point, w).full() for _ in range(calls)][-1], repeats)
    sparse_time, sparse = timed(lambda: [jacobian(point, w).sparse().toarray() for _ in range(calls)][-1], repeats)
    library_time, library = timed(lambda: [library_route(point) for _ in range(calls)][-1], repeats)
    peer_time = min(full_time, sparse_time)
    rows, columns = full.shape
    same = np.array_equal(full, library) and np.array_equal(sparse, library)
    print(f"{topology.label}: constraint Jacobian ({rows} x {columns}) into numpy, per call: DM.full() "
          f"{full_time / calls * 1e3:.2f} ms, DM.sparse().toarray() {sparse_time / calls * 1e3:.2f} ms, by its "
          f"sparsity pattern {library_time / calls * 1e3:.2f} ms, ratio to the faster peer "
          f"{peer_time / library_time:.1f}; the same numbers to the bit: {same}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--smoke", action="store_true",
                        help="a tiny size for the smoke test: MSL(2), one search, each NLP once")
    args = parser.parse_args()
    topologies = (Topology.msl(2),) if args.smoke else (Topology.mpf(4), Topology.msl(4))
    search = {"starts": 1} if args.smoke else {}
    repeats = 1 if args.smoke else REPEATS
    for topology in topologies:
        results = {solver: optimize_gains(topology,
                                          options=OptimizationOptions(solver=solver, **UNCONSTRAINED, **search))
                   for solver in SOLVERS}
        for solver, result in results.items():
            print(f"{topology.label}, {solver.upper()}: optimize_gains {result.seconds:.1f} s, {len(result.trials)} "
                  f"solves, critical {result.lqr_critical_penetration:.4f} (LQR) -> {result.critical_penetration:.4f} "
                  f"(searches {[None if r is None else round(r, 4) for r in result.searches]})")
        print(f"  whole search, time ratio SLSQP / IPOPT: {results['slsqp'].seconds / results['ipopt'].seconds:.2f}")
        start = time.perf_counter()
        problem = CriterionProblem(topology, options=OptimizationOptions(solver="ipopt", **UNCONSTRAINED))
        build = time.perf_counter() - start
        slsqp = CriterionProblem(topology, options=OptimizationOptions(solver="slsqp", **UNCONSTRAINED))
        x0 = problem.vector(problem.reference_gains())
        p = 0.5 * results["ipopt"].lqr_critical_penetration
        ipopt, (t_ipopt, status) = timed(lambda: attempt(lambda: problem.solve(p, x0)), repeats)
        exact, (t_exact, status_exact) = timed(lambda: attempt(lambda: slsqp.solve(p, x0)), repeats)
        fd, (t_fd, status_fd) = timed(lambda: slsqp_finite_differences(slsqp, p, x0), repeats)
        print(f"  {problem.n_variables} gains, {problem.aggregate.size1_out(0)} criterion and "
              f"{problem.stability.size1_out(0)} Routh constraints; CasADi build {build:.2f} s (once per grid)")
        print(f"  one NLP at p = {p:.4f}, median of {repeats}:")
        print(f"    IPOPT, exact derivatives     {ipopt:7.3f} s  t = {t_ipopt:+.4f}  ({status})")
        print(f"    SLSQP, exact Jacobians       {exact:7.3f} s  t = {t_exact:+.4f}  ({status_exact})")
        print(f"    SLSQP, finite differences    {fd:7.3f} s  t = {t_fd:+.4f}  ({status_fd})")
        print(f"  ratio SLSQP exact / IPOPT: {exact / ipopt:.2f}; SLSQP + finite differences / IPOPT: {fd / ipopt:.2f}")
    for topology, robust_delay in (((Topology.msl(2), 0.3),) if args.smoke else
                                   ((Topology.lcc(0, 7, "replace"), None), (Topology.msl(8), 0.3))):
        jacobian_build(topology, robust_delay, repeats)
        grown_build(topology, robust_delay, repeats)
        jacobian_evaluation(topology, robust_delay, repeats)


if __name__ == "__main__":
    main()
