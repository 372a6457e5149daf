"""The delay-aware LQR design: Pade filters, the augmented closed loop, its cost, and the comparison / CLI."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
import scipy.linalg

from symplatoon import Topology, TrafficSetup
from symplatoon.cli import main
from symplatoon.criterion.comparison import compare_designs, default_designs
from symplatoon.design.delay_aware import AugmentedPlatoon, DelayAwareLQRDesign, _minimize
from symplatoon.linear.delayed import pade_realization
from symplatoon.criterion.subsystems import delayed_subsystem_model
from symplatoon.design.lqr import LQRDesign
from symplatoon.errors import AnalysisError, ParameterError
from symplatoon.traffic.delays import Delays

SETUP = TrafficSetup()


def _tf(a, b, c, d, s):
    return (c @ np.linalg.solve(s * np.eye(a.shape[0]) - a, b))[0, 0] + d


@pytest.mark.parametrize("delay, order", [(0.1, 1), (0.6, 3), (1.0, 5), (0.35, 8)])
def test_pade_realization_matches_python_control(delay, order):
    import control

    num, den = control.pade(delay, order)
    a, b, c, d = pade_realization(delay, order)
    for w in (0.01, 0.4, 3.0, 40.0):
        s = 1j * w
        assert _tf(a, b, c, d, s) == pytest.approx(np.polyval(num, s) / np.polyval(den, s), rel=1e-10, abs=1e-12)
    assert abs(_tf(a, b, c, d, 0.3j) - np.exp(-0.3j * delay)) < 1e-3  # and it approximates the delay


def _pythoncontrol_loop(plant, delays, order, K):
    """The same Pade-approximated closed loop, assembled independently with control.interconnect."""
    import control

    n = plant.n_states
    rows = [r for r in range(1, n, 2) if np.any(plant.A[r] != 0.0)]
    A0 = plant.A.copy()
    A0[rows] = 0.0
    E = np.zeros((n, len(rows)))
    E[rows, range(len(rows))] = 1.0
    x = [f"x{i}" for i in range(n)]
    w = [f"w{i}" for i in range(len(rows))]
    z = [f"z{i}" for i in range(len(rows))]
    plant_sys = control.ss(A0, np.hstack([E, plant.B]), np.vstack([np.eye(n), plant.A[rows]]), 0.0,
                           inputs=w + ["ua"], outputs=x + z, name="plant")

    def delay(tau, inp, out, name):
        if tau == 0:
            return control.ss([], [], [], [[1.0]], inputs=inp, outputs=out, name=name)
        return control.tf2ss(*control.pade(tau, order), inputs=inp, outputs=out, name=name)

    own = np.zeros(n, dtype=bool)
    own[2 * plant.platoon.cav_index:2 * plant.platoon.cav_index + 2] = True
    blocks = [plant_sys] + [delay(delays.hdv, z[i], w[i], f"f{i}") for i in range(len(rows))]
    blocks += [delay(delays.actuation, "u1", "ua1", "fa"), delay(delays.cav, "u2", "ua2", "fs"),
               control.summing_junction(["ua1", "ua2"], "ua", name="sum"),
               control.ss([], [], [], -K * own, inputs=x, outputs="u1", name="k_own"),
               control.ss([], [], [], -K * ~own, inputs=x, outputs="u2", name="k_other")]
    loop = control.interconnect(blocks, inplist=["ua1"], outlist=x)
    return loop.A


@pytest.mark.parametrize("delays", [Delays(hdv=0.6), Delays(hdv=0.4, cav=0.3, actuation=0.1),
                                    Delays(cav=0.2, actuation=0.2)])
def test_augmented_loop_and_cost_agree_with_python_control(delays):
    import control

    plant = SETUP.plant(Topology.msl(3))
    loop = AugmentedPlatoon.of(plant, delays, order=3)
    # with sigma = actuation one filter carries both channels: python-control's second copy only adds its poles
    merged = delays.cav == delays.actuation and delays.cav > 0
    copies = np.linalg.eigvals(pade_realization(delays.cav, 3)[0]) if merged else []
    for K in (LQRDesign()(plant), DelayAwareLQRDesign(delays)(plant)):
        ours = np.linalg.eigvals(loop.closed_loop_matrix(K))
        theirs = list(np.linalg.eigvals(_pythoncontrol_loop(plant, delays, 3, K)))
        worst = 0.0
        for root in [*ours, *copies]:  # match root by root (identical filters give clustered roots)
            worst = max(worst, abs(root - theirs.pop(int(np.argmin(np.abs(np.array(theirs) - root))))))
        assert theirs == [] and worst < 1e-6
    # the cost: trace of the Lyapunov solution over the physical states (x comes first in both)
    Q, R = LQRDesign().weights(plant)
    A = loop.closed_loop_matrix(K)
    weight = scipy.linalg.block_diag(Q + K.T @ R @ K, np.zeros((A.shape[0] - plant.n_states,) * 2))
    P = control.lyap(A.T, weight)
    J, gradient = loop.cost(K, Q, R)
    assert J == pytest.approx(np.trace(P[:plant.n_states, :plant.n_states]), rel=1e-10)
    assert np.linalg.norm(gradient) < 1e-6 * J  # K is the design: a stationary point
    K = 1.05 * K  # the gradient away from it, against central differences
    h = 1e-6
    gradient = loop.cost(K, Q, R)[1].ravel()
    finite = [(loop.cost(K + h * e, Q, R)[0] - loop.cost(K - h * e, Q, R)[0]) / (2 * h) for e in np.eye(K.size)]
    assert np.abs(gradient).max() > 1e-2 and np.allclose(gradient, finite, rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize("topology", [Topology.msl(4), Topology.mpf(4), Topology.lcc(1, 2)])
def test_without_delays_the_iteration_reaches_the_riccati_gain(topology):
    plant = SETUP.plant(topology)
    Q, R = LQRDesign().weights(plant)
    lqr = LQRDesign()(plant)
    loop = AugmentedPlatoon.of(plant, Delays(), order=3)
    assert loop.n_states == plant.n_states  # no filter without delays
    K, _, iterations = _minimize(loop, 1.5 * lqr, Q, R, 1e-12, 500)
    assert iterations > 5 and np.abs(K - lqr).max() < 1e-8
    assert np.array_equal(DelayAwareLQRDesign()(plant), lqr)  # starts at the optimum and stays
    small = DelayAwareLQRDesign(Delays(hdv=1e-4, cav=1e-4))(plant)
    assert np.abs(small - lqr).max() < 1e-3  # continuous in the delays


def test_the_exact_delayed_platoon_is_stable_where_lqr_is_not():
    platoon = Topology.msl(4).platoons[-1]
    for tau in (0.55, 0.7):
        delayed = TrafficSetup(delays=Delays(hdv=tau))
        aware = dataclasses.replace(delayed, design=DelayAwareLQRDesign(delayed.delays))
        assert delayed_subsystem_model(delayed, platoon).spectral_abscissa > 0  # LQR's: unstable
        assert delayed_subsystem_model(aware, platoon).spectral_abscissa < -0.1


def test_the_pade_loop_converges_to_the_exact_delayed_loop():
    """Same gain, every delay channel positive and different: the approximated rightmost root tends to the exact one."""
    delays = Delays(hdv=0.5, cav=0.3, actuation=0.1)
    setup = dataclasses.replace(TrafficSetup(delays=delays), design=DelayAwareLQRDesign(delays))
    plant = setup.plant(Topology.msl(3))
    K = setup.gain(plant)
    exact = delayed_subsystem_model(setup, plant.platoon).spectral_abscissa
    errors = [abs(np.linalg.eigvals(AugmentedPlatoon.of(plant, delays, n).closed_loop_matrix(K)).real.max() - exact)
              for n in (1, 3, 6)]
    assert errors[2] < 1e-6 and errors[2] < errors[0]


def test_the_design_is_a_stationary_point_of_its_cost():
    design = DelayAwareLQRDesign(Delays(hdv=0.6, cav=0.2))
    plant = SETUP.plant(Topology.mpf(3))
    K = design(plant)
    Q, R = design.weights.weights(plant)
    J, gradient = design.approximation(plant).cost(K, Q, R)
    assert np.linalg.norm(gradient) < 1e-6 * J
    assert J < design.approximation(plant).cost(LQRDesign()(plant), Q, R)[0]  # better than LQR on its own cost


def test_no_stabilizing_gain_is_one_line():
    plant = SETUP.plant(Topology.mpf(3))  # the HDVs ahead of the CAV are unreachable, unstable at tau = 0.8
    with pytest.raises(AnalysisError, match="no static gain found that stabilizes the Pade-approximated platoon 2C0"):
        DelayAwareLQRDesign(Delays(hdv=0.8))(plant)


@pytest.mark.parametrize("kwargs, message", [
    ({"order": 0}, "order must be >= 1; got 0"), ({"order": 9}, "order must be <= 8; got 9"),
    ({"delays": 0.6}, "delays must be a Delays"), ({"tolerance": -1.0}, "tolerance must be > 0"),
    ({"weights": None}, "weights must be an LQRDesign"),
])
def test_bad_parameters(kwargs, message):
    with pytest.raises(ParameterError, match=message):
        DelayAwareLQRDesign(**kwargs)


def test_compare_designs_with_delays():
    delays = Delays(hdv=0.6)
    designs = {name: design for name, design in default_designs(delays=delays).items()
               if name in ("LQR", "delay-LQR")}
    rows = {row.design: row for row, _ in compare_designs(designs, [Topology.msl(3)], TrafficSetup(delays=delays))}
    lqr, aware = rows["LQR"], rows["delay-LQR"]
    assert lqr.hinf_norm is None and lqr.critical_penetration == 1.0  # its delayed platoon is not stable
    assert aware.hinf_norm >= 1.0 and aware.critical_penetration < 1.0 and aware.effort_h2 is None
    assert aware.to_dict()["delays"] == {"hdv": 0.6, "cav": 0.0, "actuation": 0.0}


def test_compare_controllers_cli_with_delays(capsys):
    assert main(["compare-controllers", "--mps", "3", "--topology", "MSL", "--design", "LQR", "--design",
                 "delay-LQR", "--hdv-delay", "0.6", "--actuation-delay", "0.05", "--json"]) == 0
    payload = json.loads(capsys.readouterr().out)
    assert payload["delays"] == {"hdv": 0.6, "cav": 0.0, "actuation": 0.05}
    assert [row["design"] for row in payload["results"]] == ["LQR", "delay-LQR"]
    assert all(row["delays"] == payload["delays"] for row in payload["results"])
    assert payload["results"][1]["critical_penetration"] < 1.0


def test_critical_cli_takes_the_delay_aware_design(capsys):
    rates = {}
    for design in ("lqr", "delay-lqr"):
        assert main(["critical", "--topology", "MSL", "--mps", "3", "--hdv-delay", "0.6", "--design", design,
                     "--json"]) == 0
        rates[design] = json.loads(capsys.readouterr().out)["critical_penetration"]
    assert rates["lqr"] == 1.0 and rates["delay-lqr"] < 0.9


@pytest.mark.parametrize("argv, message", [
    (["critical", "--topology", "MSL", "--mps", "3", "--actuation-delay", "-0.1"], "--actuation-delay must be >= 0"),
    (["compare-controllers", "--mps", "3", "--cav-delay", "nan"], "--cav-delay must be finite"),
    (["critical", "--topology", "MSL", "--mps", "3", "--design", "h2"], "--design"),
])
def test_bad_cli_values_are_one_line_and_exit_2(capsys, argv, message):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("symplatoon: error:") and message in err


def test_gains_file_and_delay_aware_design_are_refused_together(tmp_path, capsys):
    gains = tmp_path / "gains.json"
    gains.write_text("{}")  # never read: the conflict is reported first
    assert main(["critical", "--topology", "MSL", "--mps", "3", "--design", "delay-lqr", "--gains", str(gains)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--gains and --design delay-lqr" in err[0]
