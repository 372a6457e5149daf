"""Edges of the API and of the numbers (issue 18, item 6), at the library and at the command line.

Each case used to end in a foreign exception, a wall of RuntimeWarnings, a misleading message
or a plausible-looking result; each must now be one error of :mod:`symplatoon.errors` naming
the argument, the expected and the actual value (one stderr line and exit status 2 on the
command line), or be refused before it computes nonsense.
"""

from __future__ import annotations

import warnings

import pytest

from symplatoon.cli import main
from symplatoon.errors import EquilibriumError, ParameterError
from symplatoon.models import CarFollowingModel, ovm


def _cli_error(capsys: pytest.CaptureFixture[str], argv: list[str]) -> str:
    """Run the command line, check it failed cleanly (exit 2, one stderr line, no warning), return that line."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        status = main(argv)
    captured = capsys.readouterr()
    lines = captured.err.splitlines()
    assert status == 2, captured
    assert len(lines) == 1 and lines[0].startswith("symplatoon: error: "), lines
    assert "Traceback" not in captured.err and "RuntimeWarning" not in captured.err
    assert not [w for w in caught if issubclass(w.category, RuntimeWarning)], [str(w.message) for w in caught]
    return lines[0]


# -- an overflowing parameter ----------------------------------------------------------------
def test_an_overflowing_parameter_is_named_not_called_no_equilibrium():
    """alpha = 1e308: 1e308 * v overflows at every gap; it was "no equilibrium" after RuntimeWarnings."""
    model = ovm().with_parameters(alpha=1e308)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        with pytest.raises(ParameterError, match=r"model OVM: the acceleration overflows float64 at v = 15 m/s "
                                                 r"\(f\(s, 0, v\) is not finite at 3999 of 3999 gaps in 2 < s < 32 m\)"
                                                 r".*got alpha = 1e\+308, its largest parameter"):
            model.linearize(15.0)
    assert not [w for w in caught if issubclass(w.category, RuntimeWarning)]
    assert ovm().with_parameters(alpha=1e3).linearize(15.0).s_eq == pytest.approx(17.0)  # large is not too large


def test_a_domain_error_is_still_no_equilibrium():
    """NaN from sqrt of a negative number is no overflow: the model simply has no equilibrium."""
    model = CarFollowingModel("root", "sqrt(10 - s) + 1 + 0*v", {})
    with pytest.raises(EquilibriumError, match="model root has no equilibrium at v = 15 m/s"):
        model.linearize(15.0)


def test_cli_overflowing_parameter(capsys):
    line = _cli_error(capsys, ["stability", "--topology", "MPF", "--mps", "4", "--penetration", "0.5",
                               "--hdv-param", "alpha=1e308"])
    assert "overflows float64" in line and "alpha = 1e+308" in line and "no equilibrium can be computed" in line


# -- an HDV law that barely depends on the gap -----------------------------------------------
@pytest.mark.parametrize("topology", ["mpf", "msl"])
def test_a_gap_blind_hdv_is_explained_in_traffic_words(topology):
    """alpha = 1e-12: alpha1 ~ 1.6e-12, the HDVs' slow mode -alpha1/alpha2 is within the PBH test's tolerance."""
    from symplatoon import AnalysisError, Topology, TrafficSetup

    setup = TrafficSetup(hdv=ovm().with_parameters(alpha=1e-12))
    lin = setup.hdv_linearization
    plant = setup.plant(getattr(Topology, topology)(2))
    with pytest.raises(AnalysisError) as info:
        setup.gain(plant)
    message = str(info.value)
    # the slow real root of s^2 + alpha2 s + alpha1 is about -alpha1 / alpha2 (closed form, alpha1 << alpha2^2)
    assert (f"failed for the platoon {plant.platoon} (size 2): the OVM HDVs barely react to their gap at v* = 15 m/s: "
            f"alpha1 = df/ds = {lin.alpha1:.3g} 1/s^2 against alpha2 = {lin.alpha2:.3g} 1/s, so a disturbed gap "
            f"recovers at a rate of {lin.alpha1 / lin.alpha2:.3g} 1/s") in message
    assert "the platoon is not stabilizable ((A, B) is not stabilizable" in message


def test_a_slow_but_reachable_hdv_gets_no_note():
    """alpha = 1e-7: the slow mode (1.7e-7 1/s) is outside the test's tolerance (about 2e-9): the design works."""
    from symplatoon import Topology, TrafficSetup

    setup = TrafficSetup(hdv=ovm().with_parameters(alpha=1e-7))
    assert setup.closed_loop(Topology.mpf(2)).is_internally_stable


def test_cli_gap_blind_hdv(capsys):
    line = _cli_error(capsys, ["stability", "--topology", "MPF", "--mps", "4", "--penetration", "0.5",
                               "--hdv-param", "alpha=1e-12"])
    assert "the OVM HDVs barely react to their gap at v* = 15 m/s: alpha1 = df/ds = 1.57e-12 1/s^2" in line
