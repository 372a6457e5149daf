"""Criterion-optimal gains: the closed forms against transfer.py, CasADi gradients against finite
differences, the Routh margin against eigenvalues, the search's verified result, the gains file."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from symplatoon import Topology, TrafficSetup
from symplatoon.cli import main
from symplatoon.criterion.stability import critical_penetration
from symplatoon.design.lmi import HinfDesign
from symplatoon.design.precomputed import PrecomputedDesign
from symplatoon.errors import AnalysisError, ParameterError
from symplatoon.linear.state_space import spectral_abscissa
from symplatoon.optimal.nlp import CriterionProblem
from symplatoon.optimal.options import OptimizationOptions
from symplatoon.optimal.search import optimize_gains
from symplatoon.traffic.delays import Delays
from symplatoon.traffic.responses import closed_loop

TOPOLOGIES = [Topology.mpf(4), Topology.msl(4), Topology.lcc(1, 1, "add")]


@pytest.fixture(scope="module", params=TOPOLOGIES, ids=lambda t: t.label)
def problem(request):
    return CriterionProblem(request.param)


def _perturbed(problem, scale=0.3, seed=0):
    rng = np.random.default_rng(seed)
    return problem.vector(problem.reference_gains()) + scale * rng.standard_normal(problem.n_variables)


def test_closed_form_response_matches_the_state_space(problem):
    x = _perturbed(problem)
    omega = np.logspace(-3, 1.5, 25)
    for shape, plant, K in zip(problem.shapes, problem.plants, problem.gains(x)):
        reference = closed_loop(plant, K).frequency_response(omega)
        np.testing.assert_allclose(problem.response(shape, omega)(x), reference, rtol=1e-10, atol=0)


def test_low_frequency_coefficient_matches_the_taylor_series_of_the_state_space(problem):
    x = _perturbed(problem, seed=1)
    for shape, plant, K in zip(problem.shapes, problem.plants, problem.gains(x)):
        expected = closed_loop(plant, K).low_frequency_coefficient
        assert problem.coefficient(shape)(x) == pytest.approx(expected, rel=1e-9, abs=1e-12)


def _central_differences(function, x, h=1e-4):
    """Jacobian of ``function`` (vector or scalar valued) at ``x`` by central differences, one column per entry.

    h = 1e-4: the low-frequency rows are ln|G| ~ 1e-7 scaled by 1e6, so rounding limits smaller steps."""
    columns = []
    for i in range(x.size):
        e = np.zeros(x.size)
        e[i] = h
        columns.append((np.asarray(function(x + e), dtype=float).ravel()
                        - np.asarray(function(x - e), dtype=float).ravel()) / (2 * h))
    return np.stack(columns, axis=1)


def _relative_error(numeric, exact):
    """Largest error per row relative to the row's largest exact entry, or to 1e-4 if that is smaller: rows that
    (almost) do not depend on the gains, as the gap of an HDV ahead of an MPF CAV (exact derivatives ~1e-32), meet
    central differences' rounding of ~1e-12 there."""
    scale = np.maximum(np.max(np.abs(exact), axis=1, keepdims=True), 1e-4)
    return np.max(np.abs(numeric - exact) / scale)


def test_aggregate_jacobian_matches_central_differences(problem):
    import casadi

    x = _perturbed(problem, scale=0.1, seed=2)
    weights = problem.weight_vector(0.2)
    k = casadi.MX.sym("k", problem.n_variables)
    jacobian = casadi.Function("J", [k], [casadi.jacobian(problem.aggregate(k, weights), k)])
    exact = np.asarray(jacobian(x))
    numeric = _central_differences(lambda v: problem.aggregate(v, weights), x)
    assert _relative_error(numeric, exact) < 1e-6


@pytest.mark.parametrize("topology, robust_delay", [(Topology.msl(3), 0.3), (Topology.lcc(1, 1, "add"), None)],
                         ids=lambda v: getattr(v, "label", str(v)))
def test_the_blockwise_constraint_jacobian_is_the_whole_ones_to_the_bit(topology, robust_delay):
    """SLSQP's constraint Jacobian is differentiated block by block (criterion and Routh rows, spacing rows, effort
    rows): the same numbers as CasADi's Jacobian of all rows at once, bit for bit, so the searches and the table do
    not depend on how the Jacobian is assembled."""
    import casadi

    from symplatoon.optimal.uncertainty import Scenario

    scenarios = None if robust_delay is None else [Scenario(0.0), Scenario(robust_delay)]
    options = OptimizationOptions(max_time_gap=1.5, **({} if robust_delay is None else {"robust_delay": robust_delay}))
    problem = CriterionProblem(topology, options=options, scenarios=scenarios)
    k, t = casadi.SX.sym("k", problem.n_variables), casadi.SX.sym("t")
    weights = casadi.SX.sym("w", problem.weight_vector(0.2).size)
    z = casadi.vertcat(k, t)
    rows = casadi.vertcat(t - problem.aggregate(k, weights), problem.stability(k), problem.spacing(k), problem.effort(k))
    whole = casadi.Function("whole", [z, weights], [casadi.jacobian(rows, z)])
    rng = np.random.default_rng(4)
    for _ in range(5):
        point = np.append(_perturbed(problem, scale=0.1, seed=int(rng.integers(1 << 30))), 0.01)
        w = rng.uniform(0.0, 1.0, problem.weight_vector(0.2).size)
        assert np.array_equal(np.asarray(problem._inequalities_jacobian(point, w)), np.asarray(whole(point, w)))


def test_a_grown_problem_reuses_the_criterion_block_to_the_bit():
    """A problem grown by spacing frequencies (``previous=``) takes the criterion and Routh rows and their Jacobian
    of the problem it grows, and compiles only the new frequencies' spacing and effort rows (the newer pieces merge
    pairwise); after one and after six growths its constraints and Jacobian equal a fresh build's bit for bit; a
    grown grid or a scenario more builds the criterion anew."""
    from symplatoon.optimal.uncertainty import Scenario

    setup, options = TrafficSetup(), OptimizationOptions(max_time_gap=1.5, robust_delay=0.3)
    first = CriterionProblem(Topology.msl(3), setup, options=options, scenarios=[Scenario(0.0)])
    grown, rng = first, np.random.default_rng(5)
    for growth, frequency in enumerate((0.7321, 2.5, 0.05, 1.3, 0.7321, 4.2)):
        spacing = np.append(grown.spacing_omega, frequency)
        grown = CriterionProblem(Topology.msl(3), setup, options=options, scenarios=first.scenarios,
                                 spacing_omega=spacing, previous=grown)
        assert grown.aggregate is first.aggregate and grown._criterion_jacobian is first._criterion_jacobian
        assert grown._row_pieces[0][0] is first._row_pieces[0][0]  # the first grid's rows are compiled once
        if growth not in (0, 5):
            continue
        fresh = CriterionProblem(Topology.msl(3), setup, options=options, scenarios=first.scenarios,
                                 spacing_omega=spacing)
        assert fresh.aggregate is not first.aggregate and len(fresh._row_pieces[0]) == 1
        for _ in range(5):
            x = _perturbed(first, scale=0.1, seed=int(rng.integers(1 << 30)))
            z, w = np.append(x, 0.01), rng.uniform(0.0, 1.0, first.weight_vector(0.2).size)
            for name in ("_inequalities", "_inequalities_jacobian"):
                assert np.array_equal(np.asarray(getattr(grown, name)(z, w)), np.asarray(getattr(fresh, name)(z, w)))
            assert np.array_equal(np.asarray(grown.spacing(x)), np.asarray(fresh.spacing(x)))
    assert [piece.omega.size for piece in grown._row_pieces[0][1:]] == [4, 2]  # six added: 4 + 2 after the merges
    for changes in ({"omega": np.append(first.omega, 0.5)}, {"scenarios": (Scenario(0.0), Scenario(0.3))}):
        settings = {"omega": first.omega, "scenarios": first.scenarios, **changes}
        assert CriterionProblem(Topology.msl(3), setup, options=options, previous=first,
                                **settings).aggregate is not first.aggregate


@pytest.mark.parametrize("topology", TOPOLOGIES[:2], ids=lambda t: t.label)
def test_slsqp_receives_exact_derivatives(topology):
    """The gradient and constraint Jacobian handed to SLSQP equal central differences of its objective and constraints."""
    problem = CriterionProblem(topology, options=OptimizationOptions(solver="slsqp"))
    x0 = problem.vector(problem.reference_gains())
    arguments = problem.slsqp_arguments(0.2, x0)
    z = np.append(_perturbed(problem, scale=0.1, seed=3), -0.005)
    gradient = arguments["jac"](z).reshape(1, -1)
    assert _relative_error(_central_differences(arguments["fun"], z), gradient) < 1e-6
    (constraint,) = arguments["constraints"]
    jacobian = constraint["jac"](z)
    n, n_routh = problem.aggregate.size1_out(0), problem.stability.size1_out(0)
    n_spacing = problem.spacing.size1_out(0)
    assert n_spacing == sum(plant.m for plant in problem.plants) * problem.spacing_omega.size
    # the effort rows: the CAV and the vehicles behind it
    assert problem.effort.size1_out(0) == sum(p.m - p.platoon.cav_index for p in problem.plants) * problem.spacing_omega.size
    assert jacobian.shape == (n + n_routh + n_spacing + problem.effort.size1_out(0), problem.n_variables + 1)
    assert _relative_error(_central_differences(constraint["fun"], z), jacobian) < 1e-6
    # the constraints are the NLP's: t - l(w) on the grid and at w -> 0, the Routh column, the spacing rows, then the
    # effort rows
    values = constraint["fun"](z)
    np.testing.assert_allclose(values[:n], z[-1] - np.asarray(problem.aggregate(z[:-1], problem.weight_vector(0.2))).ravel())
    np.testing.assert_allclose(values[n:n + n_routh], np.asarray(problem.stability(z[:-1])).ravel())
    np.testing.assert_allclose(values[n + n_routh:n + n_routh + n_spacing], np.asarray(problem.spacing(z[:-1])).ravel())
    np.testing.assert_allclose(values[n + n_routh + n_spacing:], np.asarray(problem.effort(z[:-1])).ravel())


def test_aggregate_is_the_criterion_normalized():
    """The NLP's aggregate at the LQR gains is the criterion's, times (1 + w^2) / w^2 per vehicle."""
    from symplatoon.criterion.stability import StringStabilityAnalysis

    topology = Topology.msl(3)
    omega = np.logspace(-2, 1, 9)
    problem = CriterionProblem(topology, omega=omega)
    p = 0.25
    values = np.asarray(problem.aggregate(problem.vector(problem.reference_gains()), problem.weight_vector(p))).ravel()
    spectra = StringStabilityAnalysis(topology).spectra
    table = topology.weights(p).table(1)
    logs = spectra.log_magnitudes(omega)
    expected = sum(table.get(key, 0.0) * logs[i] for i, key in enumerate(spectra.keys)) * (1 + omega**2) / omega**2
    np.testing.assert_allclose(values[:-1], expected, rtol=1e-9)
    coefficient = sum(table.get(key, 0.0) * c for key, c in zip(spectra.keys, spectra.coefficients))
    assert values[-1] == pytest.approx(coefficient / 2, rel=1e-9)


def test_routh_column_is_positive_exactly_when_the_margin_holds(problem):
    margin = problem.options.margin * (1.0 + problem.options.routh_slack)  # the NLP's shift: room for the gate
    agree = 0
    for seed in range(40):
        x = _perturbed(problem, scale=1.5, seed=seed)
        column = np.asarray(problem.stability(x)).ravel()
        offsets = np.cumsum([0] + [plant.n_states for plant in problem.plants])
        for i, (plant, K) in enumerate(zip(problem.plants, problem.gains(x))):
            abscissa = spectral_abscissa(plant.closed_loop_matrix(K))
            if abs(abscissa + margin) < 1e-6:
                continue
            assert bool(np.all(column[offsets[i]:offsets[i + 1]] > 0)) == (abscissa < -margin)
            agree += 1
    assert agree > 60


@pytest.mark.slow
def test_failed_ipopt_solve_is_an_error_with_its_status():
    problem = CriterionProblem(Topology.mpf(3), options=OptimizationOptions(max_iter=1, solver="ipopt"))
    with pytest.raises(AnalysisError, match="IPOPT failed .* status Maximum_Iterations_Exceeded"):
        problem.solve(0.1, problem.vector(problem.reference_gains()))
    with pytest.raises(AnalysisError, match="IPOPT did not succeed in any of .* Maximum_Iterations_Exceeded"):
        optimize_gains(Topology.mpf(3), options=OptimizationOptions(max_iter=1, max_solves=3, solver="ipopt"))


@pytest.mark.slow
def test_failed_slsqp_solve_is_an_error_with_its_message_and_exit_mode():
    options = OptimizationOptions(max_iter=1, solver="slsqp")
    problem = CriterionProblem(Topology.mpf(3), options=options)
    with pytest.raises(AnalysisError, match=r"SLSQP failed .* status Iteration limit reached \(exit mode 9\)"):
        problem.solve(0.1, problem.vector(problem.reference_gains()))
    with pytest.raises(AnalysisError, match=r"SLSQP did not succeed in any of .* \(exit mode 9\) x"):
        optimize_gains(Topology.mpf(3), options=dataclasses.replace(options, max_solves=3))
    with pytest.raises(ParameterError, match="expected 'slsqp'"):
        CriterionProblem(Topology.mpf(3), options=OptimizationOptions(solver="ipopt")).slsqp_arguments(0.1, [0.0])


def test_slsqp_solution_that_breaks_the_routh_column_is_not_a_result(monkeypatch):
    """A converged SLSQP step whose Routh column is below the tolerance is refused (here every step is)."""
    import symplatoon.optimal.nlp

    problem = CriterionProblem(Topology.msl(2), options=OptimizationOptions(solver="slsqp"))
    monkeypatch.setattr(symplatoon.optimal.nlp, "_ROUTH_TOLERANCE", -np.inf)
    with pytest.raises(AnalysisError, match=r"\(exit mode 0\), Routh column violated"):
        problem.solve(0.2, problem.vector(problem.reference_gains()))


@pytest.mark.slow
@pytest.mark.parametrize("solver", ["ipopt", "slsqp"])
@pytest.mark.parametrize("make", [Topology.mpf, Topology.msl], ids=["MPF", "MSL"])
def test_m4_beats_lqr_and_hinf_and_is_verified(make, solver):
    topology = make(4)
    result = optimize_gains(topology, options=OptimizationOptions(resolution=0.01, max_solves=12, solver=solver, starts=1))
    hinf = critical_penetration(topology, TrafficSetup(design=HinfDesign()).precomputed([topology])).critical
    assert result.critical_penetration <= min(result.lqr_critical_penetration, hinf)
    assert result.solver_status == {"ipopt": "Solve_Succeeded",
                                    "slsqp": "Optimization terminated successfully (exit mode 0)"}[solver]
    assert result.to_dict()["solver"] == solver
    # the reported rate is the ordinary criterion's on the returned gains, and they keep the margin
    again = critical_penetration(topology, TrafficSetup(design=result.design())).critical
    assert again == result.critical_penetration
    assert max(result.spectral_abscissa) <= -OptimizationOptions().margin


def test_structure_keeps_the_pattern():
    result = optimize_gains(Topology.mpf(3), structure=0, options=OptimizationOptions(resolution=0.02, max_solves=6))
    for shape, K in zip(result.shapes, result.gains):
        assert np.all(K[0, :2 * shape.ahead] == 0.0)  # only the CAV's own states (it is the tail)
    assert result.critical_penetration <= result.start_critical_penetration


def test_bad_input():
    with pytest.raises(ParameterError, match="start must be one of"):
        optimize_gains(Topology.msl(2), start="pid")
    with pytest.raises(ParameterError, match=r"HDV reaction delay .* range \[0, options.robust_delay\]; got a fixed HDV delay 0.3 s"):
        CriterionProblem(Topology.msl(2), TrafficSetup(delays=Delays(hdv=0.3)))
    with pytest.raises(ParameterError, match="forms platoons"):
        CriterionProblem(Topology.cacc())


@pytest.mark.slow
@pytest.mark.parametrize("solver", ["ipopt", "slsqp"])
def test_cli_optimize_writes_gains_that_critical_reproduces(solver, tmp_path, capsys):
    optimized_dir = tmp_path / "msl3"
    # without the spacing policy (the pipeline, not the policy, is tested here; test_cli_optimize.py has the policy)
    assert main(["optimize", "--topology", "MSL", "--mps", "3", "--out", str(optimized_dir), "--solver", solver,
                 "--max-time-gap", "none", "--max-acceleration-gain", "none", "--json"]) == 0
    captured = capsys.readouterr()
    payload = json.loads(captured.out)
    assert "NLP solves" in captured.err  # the bar, on stderr; stdout holds only the JSON
    for key in ("critical_penetration", "lqr_critical_penetration", "gains", "spectral_abscissa", "seconds",
                "solver_status", "solver", "topology", "ahead", "behind", "cav_law", "mps"):
        assert key in payload
    assert payload["solver"] == solver and payload["critical_penetration"] < payload["lqr_critical_penetration"]
    assert sorted(payload["gains"]) == ["2", "3"] and len(payload["gains"]["3"]) == 6
    assert sorted(p.name for p in optimized_dir.iterdir()) == ["bode.png", "gains.json"]
    assert payload["critical_penetration"] == min(payload["searches"]) and len(payload["searches"]) == 3
    assert payload["spread"] == max(payload["searches"]) - min(payload["searches"])
    assert main(["critical", "--topology", "MSL", "--mps", "3", "--gains", str(optimized_dir / "gains.json"),
                 "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["critical_penetration"] == payload["critical_penetration"]
    loaded = PrecomputedDesign.load(optimized_dir / "gains.json")
    assert dataclasses.replace(TrafficSetup(), design=loaded).gain(TrafficSetup().plant(Topology.msl(3))).tolist() \
        == [payload["gains"]["3"]]
    # another equilibrium speed: refused, naming what the gains were made for
    assert main(["critical", "--topology", "MSL", "--mps", "3", "--gains", str(optimized_dir / "gains.json"),
                 "--v-eq", "20"]) == 2
    assert "were made for OVM HDVs at v* = 15 m/s" in capsys.readouterr().err


@pytest.mark.parametrize("argv, message", [
    (["optimize", "--topology", "CACC"], "CACC forms no platoon"),
    (["optimize", "--topology", "MPF", "--mps", "3", "--structure", "-1"], "--structure must be >= 0"),
    (["optimize", "--topology", "MPF", "--mps", "3", "--from", "pid"], "invalid choice"),
    (["optimize", "--topology", "MPF", "--mps", "3", "--solver", "cobyla"], "invalid choice: 'cobyla'"),
    (["critical", "--topology", "MPF", "--mps", "3", "--gains", "/nonexistent/g.json"], "--gains: gains file"),
])
def test_cli_bad_input(argv, message, capsys, tmp_path):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("symplatoon: error:") and message in err and "Traceback" not in err
    assert not any(tmp_path.iterdir())


def test_gains_file_with_wrong_format_is_refused(tmp_path, capsys):
    path = tmp_path / "g.json"
    path.write_text(json.dumps({"format": "something else"}))
    assert main(["critical", "--topology", "MPF", "--mps", "3", "--gains", str(path)]) == 2
    assert "expected format 'symplatoon-gains/1'" in capsys.readouterr().err


@pytest.mark.slow
def test_same_gains_on_any_blas_thread_count():
    """The solve pins BLAS to one thread: the caller's thread count changes no bit (it did, by 1e-14, before)."""
    from threadpoolctl import threadpool_limits

    options = OptimizationOptions(resolution=0.02, starts=1)
    results = []
    for threads in (1, 2):
        with threadpool_limits(limits=threads):
            results.append(optimize_gains(Topology.msl(2), options=options))
    one, two = results
    assert all(np.array_equal(a, b) for a, b in zip(one.gains, two.gains))
    assert one.critical_penetration == two.critical_penetration and one.trials == two.trials


#: The gains docs/gains/mpf4.json held before the eigenvalue gate: the 3C0 CAV's velocity gain at 0.2 - 3.9e-13,
#: where the first Routh column is degenerate; it passed the -1e-9 tolerance with a pole at -0.0786 (margin 0.1).
DEGENERATE_MPF4 = [
    [-0.5130901333110645, -0.2662305117573025, -0.8358531704316783, 1.8629449228678499],
    [-0.32985075837187583, -0.22443760799367807, -0.49333652029194397, -0.2452643267110201, -0.8918367529118069,
     1.8415448722939867],
    [-0.7459848685309776, 0.606006421709796, -0.227248876000957, 0.3382821487559979, 0.0493011660091576,
     -0.3439436311989744, -0.009543995873369661, 0.1999999999996113]]


@pytest.mark.slow
def test_gains_at_a_degenerate_routh_point_are_rejected_by_their_eigenvalues(monkeypatch):
    problem = CriterionProblem(Topology.mpf(4), options=OptimizationOptions(routh_slack=0.0))
    x = problem.vector([np.array(row) for row in DEGENERATE_MPF4])
    assert float(np.min(np.asarray(problem.stability(x)))) >= -1e-9  # what the old acceptance asked
    plant = problem.plants[2]
    poles = np.roots(np.poly(plant.closed_loop_matrix(np.array([DEGENERATE_MPF4[2]]))))
    assert np.max(poles.real) == pytest.approx(-0.0786, abs=1e-3)  # a second method: the characteristic roots
    assert not problem.admissible(x)
    # a solver that always lands there: no trial accepts it, the result is the (admissible) LQR start
    monkeypatch.setattr(CriterionProblem, "solve",
                        lambda self, p, x0: (x, -0.01, "Optimization terminated successfully (exit mode 0)"))
    result = optimize_gains(Topology.mpf(4), options=OptimizationOptions(resolution=0.05, max_solves=2, starts=1))
    assert result.trials and all(not accepted and "rejected: spectral abscissa -0.0786" in status
                                 for _, status, accepted in result.trials)
    assert result.solver_status == "start" and result.critical_penetration == result.lqr_critical_penetration
    assert max(result.spectral_abscissa) <= -0.1


@pytest.mark.parametrize("name", ["mpf4", "msl4"])
def test_shipped_gains_files_keep_their_margin_by_eigenvalues(name):
    from pathlib import Path

    path = Path(__file__).resolve().parents[2] / "docs" / "gains" / f"{name}.json"
    margin = json.loads(path.read_text())["metadata"]["margin"]
    design = PrecomputedDesign.load(path)
    for plant, K in zip(design.plants, design.gains):
        assert np.max(np.linalg.eigvals(plant.closed_loop_matrix(K)).real) <= -margin


def test_saving_gains_that_break_their_margin_writes_nothing(tmp_path):
    result = optimize_gains(Topology.msl(2), options=OptimizationOptions(resolution=0.05, max_solves=2, starts=1))
    broken = dataclasses.replace(result, options=dataclasses.replace(result.options, margin=5.0))
    with pytest.raises(AnalysisError, match=r"expected spectral abscissa <= -5 for every platoon; got 0C1\+ -0\."):
        broken.save(tmp_path / "gains.json")
    assert not any(tmp_path.iterdir())


@pytest.mark.slow
def test_progress_bar_on_stderr_only_when_asked(capsys):
    options = OptimizationOptions(resolution=0.05, max_solves=2, starts=1)
    optimize_gains(Topology.msl(2), options=options)
    assert capsys.readouterr().err == ""
    optimize_gains(Topology.msl(2), options=options, progress=True)
    captured = capsys.readouterr()
    assert "MSL (M = 2): NLP solves" in captured.err and captured.out == ""
    with pytest.raises(ParameterError, match="progress must be True or False; got 'yes'"):
        optimize_gains(Topology.msl(2), options=options, progress="yes")


@pytest.mark.slow
def test_cli_no_progress_keeps_stderr_empty(capsys):
    assert main(["optimize", "--topology", "MSL", "--mps", "2", "--starts", "1", "--no-progress", "--json"]) == 0
    captured = capsys.readouterr()
    assert captured.err == "" and json.loads(captured.out)["searches"] != []


def test_nan_in_a_gains_file_is_named(tmp_path, capsys):
    setup = TrafficSetup()
    plants = [setup.plant(s) for s in Topology.mpf(3).platoons]
    path = PrecomputedDesign.of(setup.design, plants).save(tmp_path / "g.json")
    payload = json.loads(path.read_text())
    payload["platoons"][1]["gain"][4] = float("nan")
    path.write_text(json.dumps(payload))  # Python's json writes NaN, and reads it back
    assert main(["critical", "--topology", "MPF", "--mps", "3", "--gains", str(path)]) == 2
    err = capsys.readouterr().err
    assert "platoon 2C0's gain: expected finite entries; got K[0, 4] = nan" in err and "Traceback" not in err
    with pytest.raises(ParameterError, match=r"gains\[0\] \(platoon 1C0\): expected finite entries; got K\[0, 1\] = inf"):
        PrecomputedDesign(tuple(plants[:1]), (np.array([[1.0, np.inf, 0.0, 0.0]]),))


@pytest.mark.parametrize("name", ["mpf", "msl", "lcc", "mpf_slsqp", "msl_slsqp", "lcc_slsqp", "margins"])
def test_shipped_rate_tables_report_only_gains_that_keep_their_margin(name):
    """docs/optimal_rates/*.json hold no gains, only the eigenvalue abscissa recorded for each optimized design
    when it was made: every one must be <= -margin (tables made before the eigenvalue gate broke this), and a
    rate table's rows must come from several searches (they record each search's rate)."""
    from pathlib import Path

    table = json.loads((Path(__file__).resolve().parents[2] / "docs" / "optimal_rates" / f"{name}.json").read_text())
    checked = 0
    for row in table["rows"]:
        if name == "margins":
            if row["design"] == "optimized" and row["critical_penetration"] is not None:
                assert row["spectral_abscissa"] <= -row["margin"], row
                checked += 1
            continue
        for start in ("lqr", "hinf"):
            if row[f"optimized_from_{start}"] is None:
                continue
            assert row[f"spectral_abscissa_from_{start}"] <= -OptimizationOptions().margin, (row["mps"], start)
            assert len(row[f"searches_from_{start}"]) == OptimizationOptions().starts, (row["mps"], start)
            assert row[f"optimized_from_{start}"] == min(r for r in row[f"searches_from_{start}"] if r is not None)
            checked += 1
    assert checked >= 8


def test_the_nlp_grid_is_a_frequency_grid_of_at_least_eight_frequencies():
    from symplatoon.linear.frequency import FrequencyGrid

    grid = OptimizationOptions().frequency_grid
    assert isinstance(grid, FrequencyGrid) and grid.n_omega == 120
    assert np.array_equal(OptimizationOptions().omega, np.logspace(-3.0, 1.0, 120))
    with pytest.raises(ParameterError, match="frequency_grid.n_omega must be >= 8; got 4"):
        OptimizationOptions(frequency_grid=FrequencyGrid(omega_min=1e-3, omega_max=10.0, n_omega=4))
    with pytest.raises(ParameterError, match="frequency_grid must be a FrequencyGrid; got tuple"):
        OptimizationOptions(frequency_grid=(1e-3, 10.0, 120))
