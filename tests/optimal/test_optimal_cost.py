"""The price of criterion-optimal gains and their reuse: the gap-deviation peak (spacing_peak)
against python-control and the equilibrium spacing policy, the stability margin on the command
line, and gains files refused by every analysis command when made for another v*."""

from __future__ import annotations

import json

import control
import numpy as np
import pytest

from symplatoon import Topology, TrafficSetup
from symplatoon.cli import main
from symplatoon.design.lqr import LQRDesign
from symplatoon.design.precomputed import PrecomputedDesign
from symplatoon.errors import AnalysisError
from symplatoon.optimal.spacing import spacing_peak


@pytest.mark.parametrize("topology", [Topology.mpf(3), Topology.msl(3), Topology.lcc(1, 1, "add")],
                         ids=lambda t: t.label)
def test_spacing_peak_matches_python_control(topology):
    setup = TrafficSetup()
    plant = setup.plant(topology)
    K = setup.gain(plant)
    omega = np.concatenate(([0.0], np.logspace(-3, 1.5, 300)))
    peak, frequency, vehicle = spacing_peak(plant, K, omega)
    A = plant.closed_loop_matrix(K)
    # every gap's response by python-control, one output per gap
    gaps = np.eye(plant.n_states)[0::2]
    response = control.ss(A, plant.H, gaps, np.zeros((plant.m, 1))).frequency_response(omega)
    magnitudes = np.abs(np.asarray(response.frdata)[:, 0, :])
    assert peak == pytest.approx(magnitudes.max(), rel=1e-10)
    assert (vehicle, frequency) == (np.unravel_index(magnitudes.argmax(), magnitudes.shape)[0],
                                    omega[magnitudes.argmax() % omega.size])


def test_spacing_peak_at_zero_frequency_is_the_hdv_spacing_policy():
    # MPF(2): the HDV at the front follows the disturbance; at w = 0 its gap moves by the slope of its
    # equilibrium spacing policy, (alpha2 - alpha3) / alpha1 = -f_v / f_s, per m/s
    setup = TrafficSetup()
    lin = setup.hdv_linearization
    plant = setup.plant(Topology.mpf(2))
    K = setup.gain(plant)
    A = plant.closed_loop_matrix(K)
    dc = np.linalg.solve(-A, plant.H).reshape(-1)
    assert dc[0] == pytest.approx((lin.alpha2 - lin.alpha3) / lin.alpha1, rel=1e-12)
    assert spacing_peak(plant, K, [0.0])[0] == pytest.approx(np.abs(dc[0::2]).max(), rel=1e-12)


def test_spacing_peak_refuses_an_unstable_gain():
    plant = TrafficSetup().plant(Topology.mpf(2))
    with pytest.raises(AnalysisError, match="K: expected a gain that makes platoon 1C0 internally stable"):
        spacing_peak(plant, np.zeros((1, plant.n_states)))


@pytest.mark.slow
@pytest.mark.parametrize("solver", ["ipopt", "slsqp"])
def test_cli_margin(solver, capsys):
    assert main(["optimize", "--topology", "MSL", "--mps", "2", "--margin", "0.5", "--solver", solver, "--json"]) == 0
    payload = json.loads(capsys.readouterr().out)
    assert payload["margin"] == 0.5 and payload["solver"] == solver
    # the Routh column is held >= 0 only to the solver's constraint tolerance (SLSQP: its exit, then >= -1e-9 on
    # the rescaled column): the margin holds to 1e-3 relative (-0.49990 IPOPT, -0.49998 SLSQP at 0.5), not to 1e-6
    assert payload["spectral_abscissa"]["2"] <= -0.5 * (1 - 1e-3)
    assert payload["critical_penetration"] < payload["lqr_critical_penetration"]


@pytest.mark.parametrize("value", ["0", "-0.1", "nan"])
def test_cli_bad_margin(value, capsys):
    assert main(["optimize", "--topology", "MSL", "--mps", "2", "--margin", value]) == 2
    err = capsys.readouterr().err
    assert err.startswith("symplatoon: error: --margin must be") and err.count("\n") == 1


@pytest.fixture(scope="module")
def gains_file(tmp_path_factory):
    """LQR gains of every platoon shape the M = 3 commands below form, saved for v* = 15 m/s."""
    setup = TrafficSetup()
    shapes = {s for a in range(3) for law in ("replace", "add") for s in Topology(a, 2 - a, law).platoons}
    design = PrecomputedDesign.of(LQRDesign(), [setup.plant(s) for s in sorted(shapes, key=str)])
    return design.save(tmp_path_factory.mktemp("gains") / "gains.json")


@pytest.mark.parametrize("argv", [
    ["stability", "--topology", "MSL", "--mps", "3", "--penetration", "0.3"],
    ["split", "--mps", "3"],
    ["critical-delay", "--topology", "MSL", "--mps", "3", "--penetration", "0.3"],
], ids=lambda argv: argv[0])
def test_gains_for_another_speed_are_refused(argv, gains_file, capsys):
    assert main([*argv, "--gains", str(gains_file), "--json"]) == 0
    capsys.readouterr()
    assert main([*argv, "--gains", str(gains_file), "--v-eq", "20"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("symplatoon: error:") and err.count("\n") == 1 and "Traceback" not in err
    assert "with other matrices" in err and "were made for OVM HDVs at v* = 15 m/s" in err
