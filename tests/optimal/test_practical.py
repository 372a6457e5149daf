"""Criterion-optimal gains a practitioner could deploy: the spacing-policy constraint (closed form against the state
space, the exact peak against a refined grid, the gate), the delayed and box scenarios of the NLP against the ordinary
analyses, and the verified worst case against independent critical rates."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
import scipy.optimize

from symplatoon import Topology, TrafficSetup
from symplatoon.criterion.robust import RobustAnalysis
from symplatoon.criterion.stability import StringStabilityAnalysis, critical_penetration
from symplatoon.design.precomputed import PrecomputedDesign
from symplatoon.errors import AnalysisError, ParameterError
from symplatoon.linear.frequency import FrequencyGrid
from symplatoon.linear.state_space import frequency_response
from symplatoon.models import ovm
from symplatoon.optimal.closed_form import DelayedShape
from symplatoon.optimal.nlp import CriterionProblem
from symplatoon.optimal.options import OptimizationOptions
from symplatoon.optimal.search import optimize_gains
from symplatoon.optimal.spacing import fixed_time_gap, spacing_peak, time_gaps
from symplatoon.optimal.uncertainty import Scenario, WorstCase
from symplatoon.traffic.delays import Delays
from symplatoon.traffic.plant import assemble
from symplatoon.traffic.responses import delayed_closed_loop
from symplatoon.traffic.topology import Platoon

from .test_effort import _refined as _refined_acceleration

SMALL = FrequencyGrid(omega_min=1e-3, omega_max=10.0, n_omega=24)


def _perturbed(problem, scale=0.2, seed=0):
    rng = np.random.default_rng(seed)
    return problem.vector(problem.reference_gains()) + scale * rng.standard_normal(problem.n_variables)


def _gap_magnitudes(A, H, m, omega):
    """|S_i(jw)| of every gap by one linear solve per frequency (no closed form): (m, F)."""
    n = A.shape[0]
    omega = np.asarray(omega, dtype=float)
    X = np.linalg.solve(1j * omega[:, None, None] * np.eye(n) - A, np.broadcast_to(H.astype(complex), (omega.size, n, 1)))
    return np.abs(X[:, 0:2 * m:2, 0]).T


def _refined_peak(A, H, m):
    """sup_w max_i |S_i(jw)|: a dense grid, then a bounded scalar search around every vehicle's grid maximum."""
    omega = np.concatenate(([0.0], np.logspace(-4, 2, 3000)))
    magnitudes = _gap_magnitudes(A, H, m, omega)
    best = float(magnitudes.max())
    for i in range(m):
        j = int(magnitudes[i].argmax())
        if 0 < j < omega.size - 1:
            found = scipy.optimize.minimize_scalar(lambda w: -_gap_magnitudes(A, H, m, [w])[i, 0],
                                                   bounds=(omega[j - 1], omega[j + 1]), method="bounded",
                                                   options={"xatol": 1e-12})
            best = max(best, -found.fun)
    return best


@pytest.mark.parametrize("topology", [Topology.mpf(3), Topology.msl(3), Topology.lcc(1, 1, "add")],
                         ids=lambda t: t.label)
def test_exact_spacing_peak_is_the_supremum_over_frequencies(topology):
    """The H-infinity norm per vehicle against a refined dense grid; never above it (a value |S_i| takes)."""
    setup = TrafficSetup()
    plant = setup.plant(topology)
    rng = np.random.default_rng(4)
    for K in (setup.gain(plant), setup.gain(plant) + 0.1 * rng.standard_normal((1, plant.n_states))):
        A = plant.closed_loop_matrix(K)
        if np.max(np.linalg.eigvals(A).real) >= 0:
            continue
        peak, frequency, vehicle = spacing_peak(plant, K)
        reference = _refined_peak(A, plant.H, plant.m)
        assert peak == pytest.approx(reference, rel=1e-8)
        assert peak <= reference * (1 + 1e-12)
        assert _gap_magnitudes(A, plant.H, plant.m, [frequency])[vehicle, 0] == pytest.approx(peak, rel=1e-10)


def test_the_hdv_spacing_peak_is_above_its_static_policy():
    """The HDV in front of an MPF CAV (which no gain moves) has the gap response
    S = (s + alpha2 - alpha3) / (s^2 + alpha2 s + alpha1): its w = 0 slope (alpha2 - alpha3) / alpha1 = 0.637 s, its
    peak 0.809 s near 0.76 rad/s; it is the time gap of MPF(3)'s 2C0 under LQR (the other two gaps stay below)."""
    setup = TrafficSetup()
    a1, a2, a3 = setup.hdv_linearization.alphas

    def closed_form(w):
        return abs((1j * w + a2 - a3) / ((1j * w) ** 2 + a2 * 1j * w + a1))

    found = scipy.optimize.minimize_scalar(lambda w: -closed_form(w), bounds=(0.3, 1.5), method="bounded",
                                           options={"xatol": 1e-12})
    assert closed_form(0.0) == pytest.approx((a2 - a3) / a1, rel=1e-12) and closed_form(0.0) < -found.fun
    plants = [setup.plant(shape) for shape in Topology.mpf(3).platoons]
    gaps = time_gaps(plants, [setup.gain(plant) for plant in plants])
    assert gaps[1] == pytest.approx(-found.fun, rel=1e-9)
    assert spacing_peak(plants[1], setup.gain(plants[1]))[1:] == (pytest.approx(found.x, rel=1e-4), 0)
    with pytest.raises(ParameterError, match=r"gains: expected one per platoon \(2\); got 1"):
        time_gaps(plants, [setup.gain(plants[0])])


def test_spacing_rows_are_the_closed_form_gap_response():
    """The gap responses of the closed form against the state space, and each spacing row
    ``|den|^2 - |S|^2 / (H (1 - slack))^2`` with ``den = det(jwI - A + BK) / det(jwI - A + BK0)`` (the matrix
    determinant lemma), so the row is >= 0 exactly when the gap stays within the bound."""
    problem = CriterionProblem(Topology.msl(3), options=OptimizationOptions(frequency_grid=SMALL, max_time_gap=0.9))
    x = _perturbed(problem)
    omega = problem.spacing_omega
    rows = np.asarray(problem.spacing(x)).ravel()
    expected = []
    for shape, plant, K, K0 in zip(problem.shapes, problem.plants, problem.gains(x), problem.reference_gains()):
        A, A0 = plant.closed_loop_matrix(K), plant.closed_loop_matrix(K0)
        identity = np.eye(plant.n_states)
        den = np.array([np.linalg.det(1j * w * identity - A) / np.linalg.det(1j * w * identity - A0) for w in omega])
        for vehicle in range(plant.m):
            direct = frequency_response(A, plant.H, identity[[2 * vehicle]], omega)
            np.testing.assert_allclose(problem.gap_response(shape, vehicle, omega)(x), direct, rtol=1e-10, atol=1e-14)
            expected.append(np.abs(den) ** 2 * (1 - np.abs(direct) ** 2 / (0.9 * (1 - 1e-3)) ** 2))
    expected = np.concatenate(expected)
    np.testing.assert_allclose(rows, expected, rtol=1e-8, atol=1e-12)
    assert np.any(rows < 0) and np.any(rows > 0)  # the perturbed gains break the bound somewhere, not everywhere
    assert omega[0] == 0.0 and omega.size == 1 + OptimizationOptions().spacing_grid.n_omega
    none = CriterionProblem(Topology.msl(3), options=OptimizationOptions(frequency_grid=SMALL, max_time_gap=None))
    assert none.spacing.size1_out(0) == 0


@pytest.mark.parametrize("shape, delays", [(Platoon(2, 0, "replace"), Delays(hdv=0.3)),
                                           (Platoon(0, 2, "add"), Delays(hdv=0.2, cav=0.1, actuation=0.05)),
                                           (Platoon(1, 1, "add"), Delays(hdv=0.25, actuation=0.1))], ids=str)
def test_delayed_closed_form_matches_the_delayed_state_space(shape, delays):
    """Response and low-frequency coefficient at gains away from the reference, also with other HDV drivers."""
    setup = TrafficSetup()
    nominal = setup.plant(shape)
    K0 = setup.gain(nominal)
    slow = ovm(alpha=0.55, beta=0.8).linearize(15.0)
    rng = np.random.default_rng(5)
    for plant in (nominal, assemble(shape, setup.hdv_linearization, [slow] * (shape.size - 1))):
        data = DelayedShape(plant, K0, np.ones(plant.n_states, dtype=bool), delays)
        K = K0 + 0.2 * rng.standard_normal(K0.shape)
        row = np.concatenate(([1.0], (K - K0).ravel()))
        omega = np.logspace(-2, 1, 9)
        num, den = data.response_data(omega)
        exact = delayed_closed_loop(plant, K, delays)
        np.testing.assert_allclose((row @ num) / (row @ den), exact.frequency_response(omega), rtol=1e-10)
        N = [row @ v for v in data.taylor_num]
        D = [row @ v for v in data.taylor_den]
        g0 = N[0] / D[0]
        g1 = (N[1] - g0 * D[1]) / D[0]
        g2 = (N[2] - g0 * D[2] - g1 * D[1]) / D[0]
        assert g0 == pytest.approx(1.0, abs=1e-12)
        assert g1 * g1 - 2 * g0 * g2 == pytest.approx(exact.low_frequency_coefficient, rel=1e-9, abs=1e-12)


        for vehicle, (gap_num, gap_den) in enumerate(data.spacing_data(np.append(0.0, omega))):
            gap = dataclasses.replace(exact, C=np.eye(plant.n_states)[[2 * vehicle]])
            np.testing.assert_allclose((row @ gap_num) / (row @ gap_den),
                                       gap.frequency_response(np.append(0.0, omega), method="solve"), rtol=1e-10)


def _delayed_gap_magnitudes(terms, rows, omega):
    """|S_i(jw)| of the state rows ``rows`` with delays: one dense solve of (jw I - sum A_k e^{-jw tau_k}) x =
    sum H_k e^{-jw tau_k} per frequency, from the delayed model's terms (no chain, no batching): (len, F)."""
    omega = np.asarray(omega, dtype=float)
    n = terms[0][1].shape[0]
    jw = 1j * omega[:, None, None]
    matrix, rhs = jw * np.eye(n), np.zeros((omega.size, n, 1), dtype=complex)
    for delay, A, H in terms:
        phase = np.exp(-jw * delay)
        matrix, rhs = matrix - phase * A, rhs + phase * np.reshape(H, (n, 1))
    return np.abs(np.linalg.solve(matrix, rhs)[:, rows, 0]).T


def _delayed_gap_peak(plant, K, delays, first):
    """sup_w max_{i >= first} |S_i(jw)| with delays, from the linear layer's delayed closed loop (a dense grid, then a
    bounded scalar search around every gap's grid maximum): independent of spacing_peak's batched solve."""
    terms = delayed_closed_loop(plant, K, delays).terms
    rows = [2 * i for i in range(first, plant.m)]
    omega = np.concatenate(([0.0], np.logspace(-4, 1.7, 4000)))
    magnitudes = _delayed_gap_magnitudes(terms, rows, omega)
    best = float(magnitudes.max())
    for r, row in enumerate(rows):
        j = int(magnitudes[r].argmax())
        if 0 < j < omega.size - 1:
            found = scipy.optimize.minimize_scalar(lambda w: -_delayed_gap_magnitudes(terms, [row], [w])[0, 0],
                                                   bounds=(omega[j - 1], omega[j + 1]), method="bounded",
                                                   options={"xatol": 1e-12})
            best = max(best, -found.fun)
    return best


#: MSL(4) gains of an earlier practical design (H = 1.5 s, HDV delays <= 0.3 s, worst case 0.1131) that kept the
#: spacing policy only nominally: with every HDV reacting after 0.3 s, the 0C3+ CAV's gap peaks at 5.9 s near
#: 2 rad/s, and the flow collided in the simulator where LQR did not (test_the_nonlinear_check_under_a_reaction_delay).
RESONANT_MSL4 = [
    [-0.5820777573496014, 0.6181374193787249, 0.6336614852012423, 0.6630076469640322],
    [-0.7257934617884062, 0.44914988739846307, 0.4373380343979327, 0.4630159571820726, 0.692809372368752,
     0.2682644504931185],
    [-1.9861535782738722, -0.6267421781760013, 0.8697065596846352, 0.8442468821402214, 0.8946762441720207,
     0.23031430526047342, 1.8352885145255846, 1.0491131699333822]]


@pytest.mark.parametrize("topology, delays", [(Topology.mpf(3), Delays(hdv=0.3)), (Topology.msl(3), Delays(hdv=0.2)),
                                              (Topology.lcc(1, 1, "add"), Delays(hdv=0.25, cav=0.1))],
                         ids=lambda v: getattr(v, "label", str(v)))
def test_delayed_spacing_peak_is_the_refined_supremum(topology, delays):
    setup = TrafficSetup()
    plant = setup.plant(topology)
    K = setup.gain(plant)
    for first in range(plant.m):
        peak = spacing_peak(plant, K, delays=delays, first_vehicle=first)[0]
        assert peak == pytest.approx(_delayed_gap_peak(plant, K, delays, first), rel=1e-8)
    with pytest.raises(ParameterError, match=r"first_vehicle: expected an integer in 0..2 \(a vehicle of"):
        spacing_peak(plant, K, first_vehicle=3)


def test_the_spacing_policy_is_asked_over_the_uncertainty_set():
    """The resonant MSL(4) gains keep 1.5 s nominally and break it at a 0.3 s HDV delay (by the independent route
    too); the gate names that scenario, the NLP's rows of that scenario see it, and the saved file is refused."""
    setup = TrafficSetup()
    topology = Topology.msl(4)
    plants = [setup.plant(s) for s in topology.platoons]
    gains = [np.array([row]) for row in RESONANT_MSL4]
    assert max(time_gaps(plants, gains)) <= 1.5
    options = OptimizationOptions(max_time_gap=1.5, robust_delay=0.3)
    worst = WorstCase(topology, setup, options, plants)
    gap, scenario, frequency = worst.time_gaps(gains)[2]
    assert scenario == Scenario(0.3) and 1.5 < frequency < 2.5
    assert gap == pytest.approx(_delayed_gap_peak(plants[2], gains[2], Delays(hdv=0.3), 0), rel=1e-8)
    assert gap > 5.0
    problem = CriterionProblem(topology, setup, options=options, scenarios=[Scenario(0.0), Scenario(0.3)],
                               spacing_omega=[0.0, frequency])
    nominal = CriterionProblem(topology, setup, options=options, scenarios=[Scenario(0.0)],
                               spacing_omega=[0.0, frequency])
    x = problem.vector(gains)
    assert np.min(np.asarray(nominal.spacing(x))) > -1e-9  # at the bound (1 - slack) nominally: rows ~ 0
    assert np.min(np.asarray(problem.spacing(x))) < -0.1


def test_the_shared_closed_loops_follow_the_gains():
    """WorstCase's time gaps and acceleration gains share each scenario's delayed closed loop for the same gains only:
    after LQR's, other gains (LQR's at 80 %) get the same peaks, to the bit, as from a fresh WorstCase (no LQR loop
    reused), in either order, and they differ from LQR's."""
    setup = TrafficSetup()
    topology = Topology.msl(3)
    plants = [setup.plant(s) for s in topology.platoons]
    lqr = [setup.gain(plant) for plant in plants]
    slower = [0.8 * K for K in lqr]
    options = OptimizationOptions(max_time_gap=1.5, robust_delay=0.3)
    used = WorstCase(topology, setup, options, plants)
    assert used.time_gaps(lqr) != used.time_gaps(slower)
    for first, second in (("time_gaps", "acceleration_gains"), ("acceleration_gains", "time_gaps")):
        used.acceleration_gains(lqr)
        fresh = WorstCase(topology, setup, options, plants)
        assert getattr(used, first)(slower) == getattr(fresh, first)(slower)
        assert getattr(used, second)(slower) == getattr(WorstCase(topology, setup, options, plants), second)(slower)
    assert used.acceleration_gains(slower) != used.acceleration_gains(lqr)


@pytest.mark.slow
def test_the_nonlinear_check_under_a_reaction_delay():
    """The simulator with every HDV reacting after 0.3 s (the paper's head dip, N = 100, 20 placements): the
    resonant MSL(4) gains collide at p = 0.3 where LQR keeps every gap above 10 m; the shipped MPF(4) practical gains
    (H = 1.5 s, delays <= 0.3 s) keep every gap above 5 m at p = 0.2, and the shipped MSL(4) ones, whose effort is
    bounded, collide nowhere at p = 0.3 (the same row without the effort bound collided in 14 of 20: docs/optimal.md,
    the nonlinear check)."""
    from pathlib import Path

    from symplatoon.simulation import simulate

    setup = TrafficSetup()
    shipped = Path(__file__).resolve().parents[2] / "docs" / "gains" / "practical"
    resonant = PrecomputedDesign(tuple(setup.plant(s) for s in Topology.msl(4).platoons),
                                 tuple(np.array([row]) for row in RESONANT_MSL4))
    runs = {}
    for name, topology, p, design in (("resonant", Topology.msl(4), 0.3, resonant), ("LQR", Topology.msl(4), 0.3, None),
                                      ("MPF", Topology.mpf(4), 0.2,
                                       PrecomputedDesign.load(shipped / "mpf4_h1.5_delay0.3.json")),
                                      ("MSL", Topology.msl(4), 0.3,
                                       PrecomputedDesign.load(shipped / "msl4_h1.5_delay0.3.json"))):
        run_setup = TrafficSetup(delays=Delays(hdv=0.3)) if design is None \
            else TrafficSetup(design=design, delays=Delays(hdv=0.3))
        runs[name] = simulate(topology, p, seed=0, n_runs=20, n_vehicles=100, setup=run_setup)
    assert int(runs["resonant"].collision.sum()) >= 15
    assert not runs["LQR"].collision.any() and float(runs["LQR"].min_gap.min()) > 10.0
    assert not runs["MPF"].collision.any() and float(runs["MPF"].min_gap.min()) > 5.0
    assert not runs["MSL"].collision.any() and float(runs["MSL"].min_gap.min()) > 10.0


def _shipped_gains(name):
    """A shipped gains file of the practical table (docs/gains/practical/NAME.json)."""
    from pathlib import Path

    return Path(__file__).resolve().parents[2] / "docs" / "gains" / "practical" / f"{name}.json"


def _shipped_rate(name):
    """That row's reported rate, as its gains file records it (docs/optimal_rates/practical.csv)."""
    return json.loads(_shipped_gains(name).read_text())["metadata"]["worst_case_critical_penetration"]


def _delayed_setups(name):
    """The row's gains and LQR, every HDV at 0.3 s."""
    return {"optimized": TrafficSetup(design=PrecomputedDesign.load(_shipped_gains(name)), delays=Delays(hdv=0.3)),
            "LQR": TrafficSetup(delays=Delays(hdv=0.3))}


#: The MSL(4) practical row at H = 1 s robust to HDV delays <= 0.3 s, and its rate (0.22078125).
MSL4_H1_DELAY = "msl4_h1_delay0.3"
MSL4_H1_DELAY_RATE = _shipped_rate(MSL4_H1_DELAY)


def test_the_coarse_scheme_lifts_a_platoon_at_the_criterions_edge():
    """Why the MSL(4) H = 1 s delay row collided at the simulator's dt = 0.1 s where LQR did not (docs/optimal.md):
    under a 0.3 s HDV delay its 0C3+ platoon's continuous response peaks above 1 near 1.5 rad/s (the mixed criterion
    allows it: the HDVs attenuate there), LQR's stays below 1; semi-implicit Euler at dt = 0.1 s lifts both by ~40 %
    there (the z-domain response of the scheme), and by ~3 % at dt = 0.01 s."""
    from symplatoon.criterion.realization import string_frequency_response
    from symplatoon.simulation.linear import discrete_string_response
    from symplatoon.traffic.composition import decompose

    omega = np.linspace(0.05, 3.0, 600)
    band = (omega > 1.2) & (omega < 1.8)
    at = int(np.argmin(np.abs(omega - 1.5)))
    platoon = decompose([1, 0, 0, 0], Topology.msl(4))
    peaks = {}
    for name, setup in _delayed_setups(MSL4_H1_DELAY).items():
        continuous = np.abs(string_frequency_response(platoon, omega, setup))
        peaks[name] = float(continuous[band].max())
        coarse, fine = (np.abs(discrete_string_response(platoon, omega, dt, setup)) / continuous for dt in (0.1, 0.01))
        assert 1.3 < coarse[at] < 1.5 and 1.0 < fine[at] < 1.05
    assert peaks["optimized"] > 1.15 and peaks["LQR"] < 1.0


@pytest.mark.slow
def test_the_msl4_h1_delay_row_collides_nowhere_once_the_integration_converges():
    """At the row's rate with every HDV at 0.3 s: the time-domain linear recursion of the scheme (a route
    independent of the simulator) blows up at dt = 0.1 s for the optimized gains in a seed-0 placement where the
    simulator collides, and stays near the 3 m/s dip for LQR; the simulator at dt = 0.01 s collides nowhere over
    the 20 placements with the optimized gains, every gap above 10 m (LQR: docs/optimal_rates/practical_nonlinear.csv)."""
    from symplatoon import SimulationConfig
    from symplatoon.simulation import simulate
    from symplatoon.simulation.linear import linear_euler_trajectories
    from symplatoon.simulation.scenarios import PaperPerturbation
    from symplatoon.traffic.composition import decompose, random_placement

    topology = Topology.msl(4)
    t = np.arange(0.0, 150.05, 0.1)
    head = PaperPerturbation().velocity(t) - 15.0
    placement = decompose(random_placement(100, MSL4_H1_DELAY_RATE, seed=0, n_runs=20)[1], topology)
    setups = _delayed_setups(MSL4_H1_DELAY)
    largest = {name: float(np.abs(linear_euler_trajectories(placement, head, 0.1, setup)[1]).max())
               for name, setup in setups.items()}
    assert largest["optimized"] > 50.0 and largest["LQR"] < 6.0
    run = simulate(topology, MSL4_H1_DELAY_RATE, seed=0, n_runs=20, n_vehicles=100, setup=setups["optimized"],
                   config=SimulationConfig(dt=0.01))
    assert not run.collision.any() and float(run.min_gap.min()) > 10.0


def test_the_coarse_scheme_lifts_the_lcc6_delay_platoons_far_more():
    """The LCC(6) H = 2 s delay row collided in 20 of 20 placements at dt = 0.1 s where LQR collided in 3
    (docs/optimal.md): its 1+4 platoon (a CAV looking behind four HDVs at 0.3 s) responds below 0.75 in 1-2.5 rad/s,
    the dt = 0.1 s scheme lifts it above 3 there (a 7x lift at 1.8 rad/s), the dt = 0.01 s scheme by at most 12 %
    (below 0.8); LQR's response of the same platoon stays near 0.5 at both steps."""
    from symplatoon.criterion.realization import string_frequency_response
    from symplatoon.simulation.linear import discrete_string_response
    from symplatoon.traffic.composition import decompose

    omega = np.linspace(1.0, 2.5, 151)
    platoon = decompose([1, 0, 0, 0, 0], Topology.lcc(0, 5))
    responses = {}
    for name, setup in _delayed_setups("lcc6_h2_delay0.3").items():
        continuous = np.abs(string_frequency_response(platoon, omega, setup))
        coarse, fine = (np.abs(discrete_string_response(platoon, omega, dt, setup)) for dt in (0.1, 0.01))
        assert np.all(fine / continuous < 1.15)
        responses[name] = continuous.max(), coarse.max(), fine.max()
    assert responses["optimized"][0] < 0.75 and responses["optimized"][1] > 3.0 and responses["optimized"][2] < 0.8
    assert max(responses["LQR"]) < 0.6


@pytest.mark.slow
def test_the_lcc6_delay_collision_at_a_converged_step_is_the_hdvs_ahead_of_every_cav():
    """At dt = 0.01 s the LCC(6) H = 2 s delay row's one collision common to both designs (placement 14 of seed 0,
    every HDV at 0.3 s) is among the 31 HDVs ahead of its first CAV: the CAVs look behind, nothing upstream of them
    depends on the design, and both designs collide at the same vehicle with the same gap, bit for bit."""
    from symplatoon import SimulationConfig
    from symplatoon.simulation.engine import Simulator
    from symplatoon.traffic.composition import random_placement

    topology = Topology.lcc(0, 5)
    placement = random_placement(100, _shipped_rate("lcc6_h2_delay0.3"), seed=0, n_runs=20)[14]
    first_cav = int(np.argmax(placement))
    runs = {name: Simulator(topology, setup, SimulationConfig(dt=0.01)).run(placement)
            for name, setup in _delayed_setups("lcc6_h2_delay0.3").items()}
    for run in runs.values():
        assert bool(run.collision[0]) and 0 < int(run.stop_vehicle[0]) < first_cav
    assert runs["optimized"].stop_vehicle[0] == runs["LQR"].stop_vehicle[0]
    assert runs["optimized"].min_gap[0] == runs["LQR"].min_gap[0]


def _criterion_rows(topology, setup, omega, p):
    """The criterion's per-vehicle aggregate on ``omega`` (ln units) times (1 + w^2) / w^2, and c / 2."""
    spectra = StringStabilityAnalysis(topology, setup).spectra
    table = topology.weights(p).table(1)
    logs = spectra.log_magnitudes(omega)
    aggregate = sum(table.get(key, 0.0) * logs[i] for i, key in enumerate(spectra.keys)) * (1 + omega**2) / omega**2
    coefficient = sum(table.get(key, 0.0) * c for key, c in zip(spectra.keys, spectra.coefficients))
    return np.append(aggregate, coefficient / 2)


def test_scenario_rows_are_the_delayed_and_the_box_criterion():
    """Each scenario's block of the NLP's aggregate is the ordinary criterion of that flow (delayed HDVs and CAV
    delays; one point of the parameter box through RobustAnalysis), at gains away from LQR."""
    topology = Topology.msl(3)
    base = TrafficSetup(delays=Delays(cav=0.1))
    point = {"alpha": 0.54, "beta": 0.99, "s_min": 2.2, "s_max": 28.8, "v_max": 27.0}
    scenarios = [Scenario(0.0), Scenario(0.3), Scenario(0.2, tuple(point.items()))]
    problem = CriterionProblem(topology, base, options=OptimizationOptions(frequency_grid=SMALL),
                               omega=np.logspace(-2, 1, 7), scenarios=scenarios)
    x = _perturbed(problem, scale=0.1, seed=6)
    design = PrecomputedDesign(problem.plants, tuple(problem.gains(x)))
    p = 0.3
    values = np.asarray(problem.aggregate(x, problem.weight_vector(p))).ravel().reshape(len(scenarios), -1)
    for block, scenario in zip(values, scenarios):
        setup = dataclasses.replace(base, design=design, delays=scenario.delays(base.delays))
        if scenario.parameters:
            setup = RobustAnalysis(topology, setup, percent=10).analysis(dict(scenario.parameters)).setup
        np.testing.assert_allclose(block, _criterion_rows(topology, setup, problem.omega, p), rtol=1e-8, atol=1e-10)
    # with a CAV delay on the feedback to the other vehicles only, no scenario's Pade polynomial is affine in the
    # gain: the Routh column is the nominal delay-free one alone
    assert problem.stability.size1_out(0) == sum(plant.n_states for plant in problem.plants)


def test_pade_routh_column_steers_the_delayed_margin():
    """Without CAV delays the (2, 2) Pade polynomial of a delayed platoon is affine in the gain: its Routh column is
    positive exactly when the Pade realization's eigenvalues are left of -shift, and that realization's abscissa is
    within 0.01 of the exact rightmost root at 0.3 s; a box point adds its delay-free column."""
    from symplatoon.optimal.closed_form import PadeRouth

    topology = Topology.msl(3)
    point = (("alpha", 0.54), ("beta", 0.99))
    problem = CriterionProblem(topology, options=OptimizationOptions(frequency_grid=SMALL, max_time_gap=None),
                               scenarios=[Scenario(0.0), Scenario(0.3), Scenario(0.0, point)])
    sizes = [plant.n_states for plant in problem.plants]
    pade = [PadeRouth(plant, K, Delays(hdv=0.3), 0.1 * (1 + 1e-3)) for plant, K
            in zip(problem.plants, problem.reference_gains())]
    assert problem.stability.size1_out(0) == 2 * sum(sizes) + sum(r.charpoly.shape[1] - 1 for r in pade)
    agree = 0
    for seed in range(12):
        x = _perturbed(problem, scale=0.6, seed=seed)
        start = 2 * sum(sizes)  # the blocks: nominal, the box point (delay-free), then the delayed shapes
        column = np.asarray(problem.stability(x)).ravel()[start:start + pade[0].charpoly.shape[1] - 1]
        plant, K = problem.plants[0], problem.gains(x)[0]
        model = delayed_closed_loop(plant, K, Delays(hdv=0.3))
        approximate = np.max(np.linalg.eigvals(model.pade(PadeRouth.ORDER).A).real)
        if abs(approximate + 0.1 * (1 + 1e-3)) > 1e-6:
            assert bool(np.all(column > 0)) == (approximate < -0.1 * (1 + 1e-3))
            agree += 1
        if approximate < 0:
            assert approximate == pytest.approx(model.spectral_abscissa, abs=0.01)
    assert agree >= 10


def test_verification_delays_and_the_scenarios_of_a_box():
    options = OptimizationOptions(robust_delay=0.3, robust_percent=10)
    assert options.verification_delays() == (0.0, 0.05, 0.1, 0.15, 0.2, 0.25, 0.3)
    assert OptimizationOptions(robust_delay=1.0).verification_delays()[1] == 0.05  # steps of at most 0.05 s
    assert OptimizationOptions(robust_delay=0.1).verification_delays() == tuple(round(0.1 * i / 6, 12) for i in range(7))
    setup = TrafficSetup()
    topology = Topology.msl(2)
    worst = WorstCase(topology, setup, options, [setup.plant(s) for s in topology.platoons])
    vertices = RobustAnalysis(topology, setup, percent=10).vertices
    assert len(worst.scenarios) == 7 * (1 + len(vertices)) and len(vertices) == 2 ** len(setup.hdv.values)
    assert [s.hdv_delay for s in worst.nlp_scenarios()] == [0.0, 0.15, 0.3]
    with pytest.raises(ParameterError, match="got a fixed HDV delay 0.2 s"):
        WorstCase(topology, TrafficSetup(delays=Delays(hdv=0.2)), options, [])


@pytest.mark.slow
def test_worst_case_is_the_largest_independent_critical_rate():
    """LQR's worst case over HDV delays in [0, 0.2] is the largest of the ordinary critical rates at each delay of
    the verification grid (critical_penetration with those delays), and at least that of every box vertex."""
    setup = TrafficSetup()
    topology = Topology.mpf(3)
    plants = [setup.plant(s) for s in topology.platoons]
    lqr = [setup.gain(p) for p in plants]
    result = WorstCase(topology, setup, OptimizationOptions(robust_delay=0.2), plants).critical(lqr)
    independent = [critical_penetration(topology, TrafficSetup(delays=Delays(hdv=tau))).critical
                   for tau in (0.0, 0.1, 0.2)]
    rows = {row["hdv_delay"]: row["critical_penetration"] for row in result.by_delay}
    assert [rows[0.0], rows[0.1], rows[0.2]] == independent
    assert result.critical == max(rows.values()) >= max(independent)
    box = WorstCase(topology, setup, OptimizationOptions(robust_percent=5), plants).critical(lqr)
    robust = RobustAnalysis(topology, setup, percent=5).critical_penetration()
    assert box.critical == max(robust.critical, robust.nominal_critical)
    assert box.by_delay[0]["robust_worst_parameters"] == robust.worst_parameters


def _deployable(result, limit):
    """Every saved-style gain set: internally stable with the margin, spacing peak <= limit by a second method."""
    for plant, K in zip(result.design().plants, result.gains):
        A = plant.closed_loop_matrix(K)
        assert np.max(np.linalg.eigvals(A).real) <= -result.options.margin
        assert _refined_peak(A, plant.H, plant.m) <= limit


@pytest.mark.slow
def test_a_time_gap_bound_holds_by_a_second_method_and_costs_rate():
    """MSL(2) at H = 1.0 s: the gains keep every gap within 1 s per m/s (a refined grid, not the H-inf norm), the
    reported time gaps are those peaks, and the rate is between the unconstrained one and LQR's."""
    options = OptimizationOptions(resolution=0.01, starts=1, max_time_gap=1.0)
    result = optimize_gains(Topology.msl(2), options=options)
    _deployable(result, 1.0)
    plant = result.design().plants[0]
    assert result.time_gaps[0] == pytest.approx(_refined_peak(plant.closed_loop_matrix(result.gains[0]), plant.H, 2),
                                                rel=1e-8)
    free = optimize_gains(Topology.msl(2), options=dataclasses.replace(options, max_time_gap=None))
    assert max(free.time_gaps) > 1.0  # the bound binds
    assert free.critical_penetration <= result.critical_penetration < result.lqr_critical_penetration
    assert result.worst_case_critical_penetration == result.critical_penetration  # no uncertainty set


@pytest.mark.slow
def test_robust_delay_result_holds_at_every_delay_by_the_ordinary_criterion():
    options = OptimizationOptions(resolution=0.01, starts=1, max_time_gap=1.5, robust_delay=0.3)
    result = optimize_gains(Topology.msl(2), options=options)
    _deployable(result, 1.5)
    setup = TrafficSetup(design=result.design())
    rates = [critical_penetration(Topology.msl(2), dataclasses.replace(setup, delays=Delays(hdv=tau))).critical
             for tau in (0.0, 0.1, 0.2, 0.3)]
    assert rates[0] == result.critical_penetration
    assert max(rates) <= result.worst_case_critical_penetration
    assert result.worst_case_critical_penetration < result.lqr_worst_case_critical_penetration
    assert [row["hdv_delay"] for row in result.worst_case] == list(options.verification_delays())
    payload = result.to_dict()
    assert payload["robust_delay"] == 0.3 and payload["max_time_gap"] == 1.5 and payload["robust_percent"] is None
    assert payload["worst_case_critical_penetration"] == min(payload["searches"])


def test_the_last_resort_at_p_1_finds_gains_where_the_exchanges_ran_out():
    """Without exchanges (``exchange_rounds=0``) LCC(3)'s first trial at p = 1 misses a spacing peak between grid
    points (above 1 s); before the last resort that was "no gains found". It exchanges on the grown problem until the
    gains pass: their time gap holds by the exact peak and by an independent dense grid, and they were accepted at
    p = 1 before the search went down."""
    setup = TrafficSetup()
    topology = Topology.lcc(0, 2, "replace")
    result = optimize_gains(topology, options=OptimizationOptions(max_time_gap=1.0, exchange_rounds=0, starts=1))
    first_accepted = next(i for i, (_, _, accepted) in enumerate(result.trials) if accepted)
    assert first_accepted >= 2 and all(p == 1.0 for p, _, _ in result.trials[:first_accepted + 1])
    assert "rejected: time gap" in result.trials[0][1]
    assert result.worst_case_critical_penetration < 1.0
    for plant, K in zip([setup.plant(s) for s in topology.platoons], result.gains):
        exact = spacing_peak(plant, K)[0]
        assert exact <= 1.0 and _refined_peak(plant.closed_loop_matrix(K), plant.H, plant.m) == pytest.approx(
            exact, rel=1e-7)


def test_saving_gains_beyond_their_time_gap_writes_nothing(tmp_path):
    options = OptimizationOptions(resolution=0.05, max_solves=2, starts=1, max_time_gap=None, frequency_grid=SMALL)
    result = optimize_gains(Topology.msl(2), options=options)
    tight = dataclasses.replace(result, options=dataclasses.replace(result.options, max_time_gap=0.5))
    with pytest.raises(AnalysisError, match=r"expected time gaps <= 0.5 s for every platoon; got 0C1\+ 1\.\d+ s"):
        tight.save(tmp_path / "gains.json")
    assert not any(tmp_path.iterdir())
    path = dataclasses.replace(result, options=dataclasses.replace(result.options, max_time_gap=3.0)).save(
        tmp_path / "gains.json")
    metadata = json.loads(path.read_text())["metadata"]
    assert metadata["max_time_gap"] == 3.0 and metadata["robust_delay"] == 0.0 and metadata["robust_percent"] is None
    assert metadata["time_gap"] == {"2": result.time_gaps[0]}


def test_bad_options():
    for kwargs, message in (({"max_time_gap": -1.0}, "max_time_gap must be > 0; got -1"),
                            ({"robust_delay": -0.1}, "robust_delay must be >= 0; got -0.1"),
                            ({"robust_percent": 100.0}, "robust_percent must be < 100; got 100"),
                            ({"delay_samples": 1}, "delay_samples must be >= 2; got 1"),
                            ({"spacing_grid": (0.0, 1.0)}, "spacing_grid must be a FrequencyGrid; got tuple")):
        with pytest.raises(ParameterError, match=message):
            OptimizationOptions(**kwargs)
    with pytest.raises(ParameterError, match="scenarios: expected one or more Scenario"):
        CriterionProblem(Topology.msl(2), scenarios=[])


def test_a_time_gap_below_what_the_hdvs_ahead_keep_is_refused_before_any_solve():
    """MPF's HDVs ahead of the CAV keep their own gap response (peak 0.809 s, the closed form of
    test_the_hdv_spacing_peak_is_above_its_static_policy) whatever the gains; MSL's CAV leads, nothing is fixed."""
    setup = TrafficSetup()
    assert fixed_time_gap(setup.plant(Topology.mpf(3))) == pytest.approx(0.80896, abs=1e-5)
    assert fixed_time_gap(setup.plant(Topology.msl(3))) == 0.0
    # 1C0 and 2C0 share that peak (their first HDV's), so the last bits of the linearization pick the platoon named
    with pytest.raises(ParameterError, match=r"max_time_gap: expected at least 0.809 s, the time gap of an HDV ahead "
                                             r"of the CAV of platoon [12]C0, which no gain moves; got 0.5 s"):
        optimize_gains(Topology.mpf(3), options=OptimizationOptions(max_time_gap=0.5))


@pytest.mark.slow
def test_the_practical_design_is_the_same_on_any_blas_thread_count():
    """The time gap, the delayed scenarios, their exchange and the worst case run inside the one-thread limits too."""
    from threadpoolctl import threadpool_limits

    options = OptimizationOptions(resolution=0.02, starts=1, max_time_gap=1.2, robust_delay=0.2)
    results = []
    for threads in (1, 2):
        with threadpool_limits(limits=threads):
            results.append(optimize_gains(Topology.mpf(2), options=options))
    one, two = results
    assert all(np.array_equal(a, b) for a, b in zip(one.gains, two.gains)) and one.trials == two.trials
    assert one.worst_case == two.worst_case and one.time_gaps == two.time_gaps


def _shipped_practical_gains():
    from pathlib import Path

    gains = Path(__file__).resolve().parents[2] / "docs" / "gains"
    return sorted(gains.glob("practical/*.json")) + sorted(gains.glob("practical_unbounded/*.json"))


@pytest.mark.parametrize("path", _shipped_practical_gains(), ids=lambda path: path.stem)
def test_shipped_practical_gains_keep_their_margin_and_time_gap(path):
    """Every gains file of the practical table keeps the margin (eigenvalues), the time gap and the acceleration gain
    it records (a refined grid of the saved matrices, H built from the kinematics: ds_0/dt = v_lead - v_0, the front
    law's alpha3; the acceleration from the CAV back as python-control's response of the closed loop's velocity rows
    times j w)."""

    saved = json.loads(path.read_text())
    metadata = saved["metadata"]
    assert metadata["max_time_gap"] is not None and metadata["worst_case_critical_penetration"] is not None
    for platoon in saved["platoons"]:
        A, B, K = (np.array(platoon[key], dtype=float) for key in ("A", "B", "gain"))
        closed = A - B.reshape(-1, 1) @ K.reshape(1, -1)
        assert np.max(np.linalg.eigvals(closed).real) <= -metadata["margin"]
        H = np.zeros((A.shape[0], 1))
        H[0, 0] = 1.0
        human_front = platoon["ahead"] > 0 or platoon["cav_law"] == "add"
        H[1, 0] = platoon["linearization"]["alpha3"] if human_front else 0.0
        assert _refined_peak(closed, H, A.shape[0] // 2) <= metadata["max_time_gap"]
        if metadata.get("max_acceleration_gain") is not None:
            rows = [2 * i + 1 for i in range(platoon["ahead"], A.shape[0] // 2)]
            assert _refined_acceleration(closed, H, rows) <= metadata["max_acceleration_gain"]
    if metadata["robust_delay"]:  # the policy at the largest delay too, from the CAV back (the linear layer's route)
        design = PrecomputedDesign.load(path)
        for plant, K in zip(design.plants, design.gains):
            peak = _delayed_gap_peak(plant, K, Delays(hdv=metadata["robust_delay"]), plant.platoon.cav_index)
            assert peak <= metadata["max_time_gap"]
            assert peak <= metadata["worst_case_time_gap"][str(plant.platoon.size)] * (1 + 1e-8)


#: MSL(4) gains an earlier verification accepted for HDV delays up to 0.3 s (string stable there at p = 0.1068) although
#: the 0C3+ closed loop had its rightmost root at -0.0096 with a 0.3 s delay: a barely damped platoon that collided
#: in every simulated placement at that delay.
BARELY_DAMPED_MSL4 = [
    [-0.7627464470848264, 0.45238446342963007, 0.8351849888109802, 0.9711987874866076],
    [-0.9479318206171906, 0.1556499988553669, 0.4782288790536214, 0.6052585483085745, 1.0124211701841583,
     0.522892968426731],
    [-2.4469366279894715, -0.7932464887408909, 0.8107253425017876, 1.0544048799026065, 1.0319899713451894,
     0.28758670961014277, 2.6915951533603133, 1.04366071621421]]


def test_the_margin_is_asked_in_every_delayed_scenario():
    setup = TrafficSetup()
    topology = Topology.msl(4)
    plants = [setup.plant(s) for s in topology.platoons]
    gains = [np.array([row]) for row in BARELY_DAMPED_MSL4]
    assert max(np.max(np.linalg.eigvals(p.closed_loop_matrix(K)).real) for p, K in zip(plants, gains)) <= -0.1
    roots = delayed_closed_loop(plants[2], gains[2], Delays(hdv=0.3)).spectral_abscissa
    assert -0.1 < roots < 0  # internally stable, not with the margin (rightmost roots of the quasi-polynomial)
    worst = WorstCase(topology, setup, OptimizationOptions(robust_delay=0.3), plants)
    verdict = worst.check(gains, 0.11)
    assert not verdict.stable and verdict.margin_broken and verdict.scenario == Scenario(0.3)
    assert not worst.margin_holds(gains)
    assert WorstCase(topology, setup, OptimizationOptions(robust_delay=0.2), plants).margin_holds(gains)
