"""The control-effort bound of the criterion-optimal design: the CAV's (and its followers') acceleration per m/s of the
platoon lead's velocity (``acceleration_peak``, ``max_acceleration_gain``), checked against responses computed
without the closed forms (python-control's frequency response, the linear layer's delayed state space)."""

from __future__ import annotations

import dataclasses
import json

import control
import numpy as np
import pytest
import scipy.optimize

from symplatoon import Topology, TrafficSetup
from symplatoon.criterion.stability import critical_penetration
from symplatoon.errors import AnalysisError, ParameterError
from symplatoon.linear.frequency import FrequencyGrid
from symplatoon.optimal.closed_form import DelayedShape, DelayFreeShape
from symplatoon.optimal.nlp import CriterionProblem
from symplatoon.optimal.options import OptimizationOptions
from symplatoon.optimal.search import optimize_gains
from symplatoon.optimal.spacing import acceleration_gains, acceleration_peak
from symplatoon.optimal.uncertainty import WorstCase
from symplatoon.traffic.delays import Delays
from symplatoon.traffic.responses import delayed_closed_loop

SMALL = FrequencyGrid(omega_min=1e-3, omega_max=10.0, n_omega=24)


def _accelerations(A, H, rows, omega):
    """|j w V_i(jw)| of the velocity rows ``rows`` by python-control (an independent frequency response): (len, F)."""
    n = A.shape[0]
    system = control.ss(A, H.reshape(n, 1), np.eye(n)[rows], np.zeros((len(rows), 1)))
    response = control.frequency_response(system, omega)
    return np.abs(1j * omega * np.asarray(response.complex).reshape(len(rows), -1))


def _refined(A, H, rows):
    """sup over w of the largest ``_accelerations``: a dense grid, then a bounded search around each row's maximum."""
    omega = np.logspace(-3, 2, 4000)
    magnitudes = _accelerations(A, H, rows, omega)
    best = float(magnitudes.max())
    for r in range(len(rows)):
        j = int(magnitudes[r].argmax())
        if 0 < j < omega.size - 1:
            found = scipy.optimize.minimize_scalar(lambda w: -_accelerations(A, H, [rows[r]], np.array([w]))[0, 0],
                                                   bounds=(omega[j - 1], omega[j + 1]), method="bounded",
                                                   options={"xatol": 1e-12})
            best = max(best, -found.fun)
    return best


@pytest.mark.parametrize("topology", [Topology.mpf(3), Topology.msl(3), Topology.lcc(1, 1, "add")],
                         ids=lambda t: t.label)
def test_exact_acceleration_peak_is_the_supremum_over_frequencies(topology):
    """The H-infinity norm of (A - BK, H, e'(A - BK), e'H) per vehicle from the CAV back against python-control on a
    refined grid; never above it; the vehicle and frequency it names take the value."""
    setup = TrafficSetup()
    plant = setup.plant(topology)
    rng = np.random.default_rng(2)
    rows = [2 * i + 1 for i in range(plant.platoon.cav_index, plant.m)]
    for K in (setup.gain(plant), setup.gain(plant) + 0.1 * rng.standard_normal((1, plant.n_states))):
        A = plant.closed_loop_matrix(K)
        if np.max(np.linalg.eigvals(A).real) >= 0:
            continue
        peak, frequency, vehicle = acceleration_peak(plant, K)
        reference = _refined(A, plant.H, rows)
        assert peak == pytest.approx(reference, rel=1e-8)
        assert peak <= reference * (1 + 1e-12)
        assert vehicle >= plant.platoon.cav_index
        assert _accelerations(A, plant.H, [2 * vehicle + 1], np.array([frequency]))[0, 0] == pytest.approx(peak,
                                                                                                          rel=1e-9)


def test_an_hdv_reaches_its_velocity_difference_gain():
    """``first_vehicle=0`` of MPF(2) counts the HDV ahead of the CAV: ``j w (a3 jw + a1) / ((jw)^2 + a2 jw + a1)``
    tends to ``alpha3 = beta = 0.9`` at high frequency, and its supremum (a closed form here) is the exact peak."""
    setup = TrafficSetup()
    a1, a2, a3 = setup.hdv_linearization.alphas
    plant = setup.plant(Topology.mpf(2))

    def closed_form(w):
        s = 1j * w
        return abs(s * (a3 * s + a1) / (s * s + a2 * s + a1))

    found = scipy.optimize.minimize_scalar(lambda w: -closed_form(w), bounds=(0.1, 30.0), method="bounded",
                                           options={"xatol": 1e-12})
    assert closed_form(1e6) == pytest.approx(a3, rel=1e-6)
    peak, frequency, vehicle = acceleration_peak(plant, setup.gain(plant), first_vehicle=0)
    assert max(peak, 0.0) >= -found.fun * (1 - 1e-9)
    if vehicle == 0:
        assert peak == pytest.approx(-found.fun, rel=1e-8)
    with pytest.raises(ParameterError, match=r"first_vehicle: expected an integer in 0..1"):
        acceleration_peak(plant, setup.gain(plant), first_vehicle=2)


@pytest.mark.parametrize("delays", [Delays(hdv=0.3), Delays(hdv=0.2, cav=0.1, actuation=0.05)], ids=str)
def test_delayed_acceleration_peak_is_the_refined_supremum(delays):
    """With delays: the refined grid maximum against the linear layer's delayed state space on a dense grid."""
    setup = TrafficSetup()
    plant = setup.plant(Topology.msl(3))
    K = setup.gain(plant)
    peak, frequency, vehicle = acceleration_peak(plant, K, delays=delays)
    omega = np.linspace(1e-3, 30.0, 60001)
    model = delayed_closed_loop(plant, K, delays)
    dense = max(np.abs(1j * omega * dataclasses.replace(model, C=np.eye(plant.n_states)[[2 * i + 1]])
                       .frequency_response(omega, method="solve")).max() for i in range(plant.m))
    assert dense <= peak * (1 + 1e-12) and peak - dense < 1e-6 * peak
    at = dataclasses.replace(model, C=np.eye(plant.n_states)[[2 * vehicle + 1]]).frequency_response(
        [frequency], method="solve")[0]
    assert abs(1j * frequency * at) == pytest.approx(peak, rel=1e-10)


@pytest.mark.parametrize("delays", [None, Delays(hdv=0.3, cav=0.1)], ids=str)
def test_acceleration_rows_are_the_closed_form_velocity_response(delays):
    """The closed form at a perturbed gain ``K0 + dK`` (the Sherman-Morrison ratio of the module docs) against the
    state space at ``K0 + dK`` itself, for every vehicle."""
    setup = TrafficSetup()
    plant = setup.plant(Topology.msl(3))
    K0 = setup.gain(plant)
    dK = 0.05 * np.random.default_rng(1).standard_normal(plant.n_states)
    omega = np.array([0.0, 0.3, 1.7, 4.0])
    mask = np.ones(plant.n_states, dtype=bool)
    shape = DelayFreeShape(plant, K0, mask, 0.1) if delays is None else DelayedShape(plant, K0, mask, delays)
    data = shape.acceleration_data(omega)
    weights = np.concatenate(([1.0], dK))
    for i in range(plant.m):
        closed = (weights @ data[i, 0]) / (weights @ data[i, 1])
        K = K0 + dK.reshape(1, -1)
        if delays is None:
            A = plant.closed_loop_matrix(K)
            direct = np.linalg.solve(1j * omega[:, None, None] * np.eye(plant.n_states) - A,
                                     np.broadcast_to(plant.H.astype(complex), (omega.size, plant.n_states, 1)))
            velocity = direct[:, 2 * i + 1, 0]
        else:
            model = dataclasses.replace(delayed_closed_loop(plant, K, delays), C=np.eye(plant.n_states)[[2 * i + 1]])
            velocity = model.frequency_response(omega, method="solve")
        np.testing.assert_allclose(closed, 1j * omega * velocity, rtol=1e-10, atol=1e-13)


def test_effort_rows_hold_exactly_when_the_acceleration_is_within_the_bound():
    """Each row ``|den|^2 - |j w V|^2 / (A (1 - slack))^2`` has the sign of ``A (1 - slack) - |j w V|``: the CAV and
    the HDVs behind it of MSL(3), on the spacing grid, at a perturbed gain (state space, not the closed form)."""
    limit = 0.95
    options = OptimizationOptions(frequency_grid=SMALL, max_time_gap=None, max_acceleration_gain=limit)
    problem = CriterionProblem(Topology.msl(3), options=options)
    assert problem.spacing.size1_out(0) == 0
    x = problem.vector(problem.reference_gains()) + 0.05 * np.random.default_rng(3).standard_normal(problem.n_variables)
    rows = np.asarray(problem.effort(x)).ravel()
    omega = problem.spacing_omega
    gains = problem.gains(x)
    bound = limit * (1 - options.time_gap_slack)
    expected = []
    for plant, K in zip(problem.plants, gains):
        A = plant.closed_loop_matrix(K)
        velocity_rows = [2 * i + 1 for i in range(plant.platoon.cav_index, plant.m)]
        expected.append(np.sign(bound - _accelerations(A, plant.H, velocity_rows, omega[omega > 0])).ravel())
    signs = np.sign(rows[np.tile(omega > 0, rows.size // omega.size)])
    np.testing.assert_array_equal(signs, np.concatenate(expected))


def test_an_effort_bound_holds_by_a_second_method_and_costs_little_rate():
    """MSL(2), nominal, H = 2 s and A = 1 1/s: the gains keep the CAV's acceleration per m/s <= 1 by python-control
    on a refined grid (the unbounded design asks for several times more), and the verified rate lies between the
    unbounded one and LQR's."""
    options = OptimizationOptions(starts=1, max_acceleration_gain=1.0)
    result = optimize_gains(Topology.msl(2), options=options)
    plant = result.design().plants[0]
    A = plant.closed_loop_matrix(result.gains[0])
    assert np.max(np.linalg.eigvals(A).real) <= -options.margin
    assert _refined(A, plant.H, [1, 3]) <= 1.0
    assert result.acceleration_gains[0] == pytest.approx(_refined(A, plant.H, [1, 3]), rel=1e-8)
    free = optimize_gains(Topology.msl(2), options=dataclasses.replace(options, max_acceleration_gain=None))
    assert free.acceleration_gains[0] > 2.0  # the bound binds
    assert free.critical_penetration <= result.critical_penetration < result.lqr_critical_penetration
    rate = critical_penetration(Topology.msl(2), TrafficSetup(design=result.design())).critical
    assert rate == result.critical_penetration
    payload = result.to_dict()
    assert payload["max_acceleration_gain"] == 1.0 and payload["acceleration_gain"] == {"2": result.acceleration_gains[0]}


def test_worst_case_acceleration_over_the_delays_is_the_largest_delayed_peak():
    """LQR's MSL(3) over HDV delays in [0, 0.3] s: the worst case is the largest exact delayed peak of the
    verification delays (each computed on its own), at 0.3 s."""
    setup = TrafficSetup()
    topology = Topology.msl(3)
    plants = [setup.plant(s) for s in topology.platoons]
    gains = [setup.gain(p) for p in plants]
    options = OptimizationOptions(robust_delay=0.3)
    worst = WorstCase(topology, setup, options, plants)
    found = worst.acceleration_gains(gains)
    for (value, scenario, _), plant, K in zip(found, plants, gains):
        each = [acceleration_peak(plant, K, delays=Delays(hdv=tau))[0] if tau else acceleration_peak(plant, K)[0]
                for tau in options.verification_delays()]
        assert value == pytest.approx(max(each), rel=1e-12)
        assert scenario.hdv_delay == 0.3 and value > 1.5 * each[0]
    assert acceleration_gains(plants, gains) == tuple(acceleration_peak(p, K)[0] for p, K in zip(plants, gains))


def test_saving_gains_beyond_their_acceleration_bound_writes_nothing(tmp_path):
    options = OptimizationOptions(resolution=0.05, max_solves=2, starts=1, frequency_grid=SMALL)
    result = optimize_gains(Topology.msl(2), options=options)
    tight = dataclasses.replace(result, options=dataclasses.replace(result.options, max_acceleration_gain=0.1))
    with pytest.raises(AnalysisError, match=r"expected acceleration gains <= 0.1 1/s for every platoon; got 0C1\+ "):
        tight.save(tmp_path / "gains.json")
    assert not any(tmp_path.iterdir())
    loose = dataclasses.replace(result, options=dataclasses.replace(result.options, max_acceleration_gain=100.0))
    metadata = json.loads(loose.save(tmp_path / "gains.json").read_text())["metadata"]
    assert metadata["max_acceleration_gain"] == 100.0
    assert metadata["worst_case_acceleration_gain"] == {"2": result.acceleration_gains[0]}


def test_bad_effort_options():
    with pytest.raises(ParameterError, match="max_acceleration_gain must be > 0; got 0"):
        OptimizationOptions(max_acceleration_gain=0.0)
    assert OptimizationOptions().max_acceleration_gain == 2.0
