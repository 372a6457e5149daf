"""Internal stability before any string-stability verdict (issue 9, item 1).

A linearized law with ``dF/ds < 0`` (here ``1/s - v/10``: ``alpha1 = -2.25``, a real pole at
+1.45) used to be reported string stable at p = 0 with critical rate 0.0, because its formal
``|G(jw)|`` never exceeds 1. The built-in OVM, IDM and CACC laws cannot be made unstable from
the command line (their parameter ranges keep ``alpha1 > 0`` and ``alpha2 > 0``), so the CLI is
tested with the setup swapped in.
"""

from __future__ import annotations

import json
import re
import math

import numpy as np
import pytest

from symplatoon import AnalysisError, StringStabilityAnalysis, TrafficSetup, critical_penetration, string_stability
from symplatoon.cli import critical as critical_cli
from symplatoon.cli import main
from symplatoon.cli import stability as stability_cli
from symplatoon.models import S, V, CarFollowingModel, ovm
from symplatoon.criterion.spectra import SubsystemSpectra
from symplatoon.traffic.composition import decompose
from symplatoon.criterion.realization import string_stability_of
from symplatoon.linear.state_space import StateSpaceResponse
from symplatoon.traffic.topology import Topology

REASON = "the independent HDV is not internally stable (spectral abscissa +1.45)"
POLE = (-0.1 + math.sqrt(0.01 + 9.0)) / 2  # s^2 + 0.1 s - 2.25 = 0


def repelled() -> CarFollowingModel:
    return CarFollowingModel("repelled", 1 / S - V / 10, {})


@pytest.fixture(scope="module")
def unstable_hdv() -> TrafficSetup:
    return TrafficSetup(hdv=repelled())


@pytest.mark.parametrize("strategy", ["CACC", "MSL"])
def test_unstable_hdv_is_not_string_stable_at_p_zero(strategy, unstable_hdv):
    result = string_stability(Topology.parse(strategy, 4), 0.0, unstable_hdv)
    assert result.string_stable is False  # was True, peak 0 dB
    assert list(result.unstable_subsystems) == ["hdv"]
    assert result.unstable_subsystems["hdv"] == pytest.approx(POLE, rel=1e-9)
    assert result.reason == REASON
    assert math.isnan(result.peak_db) and math.isnan(result.low_frequency_coefficient)
    assert np.isnan(result.magnitude_db).all()
    payload = json.loads(json.dumps(result.to_dict(), allow_nan=False))
    assert payload["peak_db"] is None and payload["string_stable"] is False
    assert payload["unstable_subsystems"] == {"hdv": pytest.approx(POLE, rel=1e-9)} and payload["reason"] == REASON


@pytest.mark.parametrize("strategy", ["CACC", "MSL"])
def test_unstable_hdv_critical_rate_is_one_with_a_reason(strategy, unstable_hdv):
    """Independent HDVs have weight (1 - p)^M > 0 (MSL) or 1 - p (CACC) below p = 1."""
    result = critical_penetration(Topology.parse(strategy, 4), unstable_hdv)
    assert result.critical == 1.0 and result.grid_critical == 1.0  # was 0.0
    assert result.reason == f"unstable below the critical rate: {REASON}"
    assert list(result.unstable_subsystems) == ["hdv"]
    assert json.loads(json.dumps(result.to_dict(), allow_nan=False))["unstable_subsystems"].keys() == {"hdv"}


def test_mpf_with_unstable_hdvs_is_a_one_line_analysis_error(unstable_hdv):
    """The tail CAV cannot reach the HDV modes ahead of it: LQR has no solution."""
    with pytest.raises(AnalysisError) as info:
        StringStabilityAnalysis(Topology.mpf(3), unstable_hdv)
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith("LQRDesign failed for the platoon 1C0 (size 2): (A, B) is not stabilizable")
    assert message.endswith("(the repelled HDVs are not internally stable at v* = 15 m/s: spectral abscissa +1.45)")
    with pytest.raises(AnalysisError, match=r"platoon 1C0 \(size 2\)"):
        unstable_hdv.precomputed([Topology.mpf(3)])  # the precomputing path names the platoon too


def test_design_raising_linalg_error_names_the_platoon():
    def broken(plant):
        raise np.linalg.LinAlgError("singular matrix")

    setup = TrafficSetup(design=broken)
    with pytest.raises(AnalysisError, match=r"^design broken failed for the platoon 0C2\+ \(size 3\): singular matrix$"):
        setup.gain(setup.plant(Topology.msl(3)))


def test_unstable_cav_makes_every_flow_with_cavs_unstable():
    setup = TrafficSetup(cav=repelled())
    result = critical_penetration(Topology.cacc(), setup)
    assert result.critical is None  # p = 0: OVM HDVs, string unstable; p > 0: an unstable CAV
    assert result.reason == ("not string stable for any p in [0, 1] (scan of 101 rates): "
                             "the independent CAV (CACC) is not internally stable (spectral abscissa +1.45)")
    assert string_stability(Topology.cacc(), 0.0, setup).unstable_subsystems == {}  # no CAV at p = 0


def test_rows_without_the_unstable_subsystem_keep_their_figures(unstable_hdv):
    spectra = SubsystemSpectra(unstable_hdv, Topology.msl(4).subsystems())
    assert spectra.abscissae["hdv"] > 0 and all(spectra.abscissae[shape] < 0 for shape in Topology.msl(4).platoons)
    msl4 = Topology.msl(4).platoons[-1]
    ev = spectra.evaluate(spectra.weight_matrix([{msl4: 250.0}, {"hdv": 1e-9, msl4: 250.0}]))
    assert ev.unstable_subsystems[0] == {} and list(ev.unstable_subsystems[1]) == ["hdv"]
    assert np.isfinite(ev.magnitude_db[0]).all() and np.isfinite(ev.peak_db[0])
    assert ev.string_stable.tolist() == [bool(ev.peak_db[0] <= spectra.frequency_grid.tolerance_db
                                       and ev.low_frequency_coefficient[0] <= 0), False]


def test_realization_names_its_unstable_subsystem(unstable_hdv):
    free = string_stability_of(decompose([0, 1, 0, 0, 0], Topology.msl(4)), unstable_hdv)
    assert free.string_stable is False and free.reason == REASON
    assert json.loads(json.dumps(free.to_dict(), allow_nan=False))["unstable_subsystems"].keys() == {"hdv"}
    grabbed = string_stability_of(decompose([1, 0, 0, 0], Topology.msl(4)), unstable_hdv)
    assert grabbed.unstable_subsystems == {} and math.isfinite(grabbed.peak_db)


def test_marginal_mode_counts_as_unstable():
    """The rule is ``spectral abscissa < 0`` strictly: an undamped oscillator is not stable."""
    loop = StateSpaceResponse(np.array([[0.0, -1.0], [1.0, 0.0]]), np.array([[1.0], [0.0]]), np.array([[0.0, 1.0]]))
    assert loop.spectral_abscissa == 0.0 and not loop.is_internally_stable


def test_paper_setup_has_no_unstable_subsystem():
    analysis = StringStabilityAnalysis(Topology.msl(4))
    assert all(a < 0 for a in analysis.spectra.abscissae.values())
    result = analysis.critical_penetration(4)
    assert result.unstable_subsystems == {} and result.reason == ""
    assert result.critical == pytest.approx(0.2253, abs=1e-4)


@pytest.fixture()
def cli_with_unstable_hdv(monkeypatch):
    def setup_from_args(args, **options):
        return TrafficSetup(hdv=repelled(), v_eq=args.v_eq, **options)

    monkeypatch.setattr(critical_cli, "setup_from_args", setup_from_args)
    monkeypatch.setattr(stability_cli, "setup_from_args", setup_from_args)


def test_cli_stability_reports_the_unstable_hdv(cli_with_unstable_hdv, capsys):
    assert main(["stability", "--topology", "MSL", "--mps", "4", "--penetration", "0"]) == 0
    out = capsys.readouterr().out
    assert out.splitlines() == ["MSL (M = 4), p = 0: unstable",
                                f"  {REASON}, so the flow is unstable whatever its frequency response"]
    assert main(["stability", "--topology", "MSL", "--mps", "4", "--penetration", "0", "--json"]) == 0
    payload = json.loads(capsys.readouterr().out)
    assert payload["string_stable"] is False and payload["peak_db"] is None and payload["reason"] == REASON


def test_cli_critical_reports_the_unstable_hdv(cli_with_unstable_hdv, capsys):
    assert main(["critical", "--topology", "CACC", "--mps", "4"]) == 0
    out = capsys.readouterr().out
    assert "critical penetration rate = 1.0000" in out
    assert f"  warning: unstable below the critical rate: {REASON}" in out.splitlines()
    assert main(["critical", "--topology", "CACC", "--mps", "4", "--json"]) == 0
    payload = json.loads(capsys.readouterr().out)
    assert payload["critical_penetration"] == 1.0 and payload["unstable_subsystems"].keys() == {"hdv"}


def test_cli_critical_mpf_is_one_line_on_stderr(cli_with_unstable_hdv, capsys):
    assert main(["critical", "--topology", "MPF", "--mps", "3"]) == 2
    out, err = capsys.readouterr()
    assert out == "" and len(err.splitlines()) == 1
    assert err.startswith("symplatoon: error: LQRDesign failed for the platoon 1C0 (size 2): ")


def test_plot_refuses_a_flow_without_magnitudes(unstable_hdv):
    result = string_stability(Topology.msl(4), 0.0, unstable_hdv)
    with pytest.raises(AnalysisError, match=re.escape(f"no magnitude to plot for MSL (M = 4), p = 0: {REASON}")):
        result.plot()


def test_a_magnitude_bounded_law_that_is_not_internally_stable_is_not_string_stable():
    """One meaning of string stable: the closed-form |G| <= 1 test alone is magnitude bounded (issue 19)."""
    lin = repelled().linearize(15.0)  # alpha1 = -2.25: |G(jw)| <= 1 for all w, but a pole at +1.45
    assert lin.is_magnitude_bounded and not lin.is_internally_stable and not lin.is_string_stable
    assert np.max(np.abs(lin.transfer_function().frequency_response(np.logspace(-3, 2, 400)))) <= 1.0 + 1e-12
    assert ovm().linearize(15.0).is_internally_stable


def test_response_and_linearize_json_say_magnitude_bounded_and_string_stable_apart(capsys):
    assert main(["response", "--subsystem", "hdv", "--hdv-param", "s_max=35", "--json"]) == 0
    payload = json.loads(capsys.readouterr().out)
    assert payload["string_stable"] is (payload["magnitude_bounded"] and payload["plant_stable"])
    assert payload["peak_db"] == pytest.approx(20 * math.log10(payload["peak_magnitude"]), abs=1e-12)
    assert main(["linearize", "--model", "ovm", "--v-eq", "15", "--json"]) == 0
    lin = json.loads(capsys.readouterr().out)
    assert lin["string_stable"] is (lin["magnitude_bounded"] and lin["internally_stable"]) is False
