"""Edges of the API and of the numbers (issue 18, item 6), at the library and at the command line.

Each case used to end in a foreign exception, a wall of RuntimeWarnings, a misleading message
or a plausible-looking result; each must now be one error of :mod:`symplatoon.errors` naming
the argument, the expected and the actual value (one stderr line and exit status 2 on the
command line), or be refused before it computes nonsense.
"""

from __future__ import annotations

import re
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
            f"recovers at a rate of about alpha1 / alpha2 = {lin.alpha1 / lin.alpha2:.3g} 1/s") in message
    from symplatoon.traffic.responses import car_following_state_space

    assert car_following_state_space(lin).spectral_abscissa == pytest.approx(-lin.alpha1 / lin.alpha2, rel=1e-3)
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


@pytest.mark.parametrize("alpha", ["1e30", "1e200"])
def test_cli_huge_sensitivities_are_gap_blind_relative_to_the_speed(capsys, alpha):
    """alpha = 1e30: alpha1 / alpha2^2 = 1.6e-30, the gap mode (1.57 1/s) is below the test's tolerance, which grows
    with the plant (the message said "a rate of -0"); alpha = 1e200 raised OverflowError (alpha2 ** 2) in the
    message itself, after numpy's overflow warnings."""
    line = _cli_error(capsys, ["critical", "--topology", "MSL", "--mps", "4", "--hdv-param", f"alpha={alpha}"])
    assert "the OVM HDVs barely react to their gap at v* = 15 m/s" in line
    assert "recovers at a rate of about alpha1 / alpha2 = 1.57 1/s" in line


# -- the simulator's step and its delays -----------------------------------------------------
def test_euler_step_limit_of_one_hdv_is_jurys_closed_form():
    """Semi-implicit Euler on one HDV: M has trace 2 - dt a2 - dt^2 a1 and det 1 - dt a2; Jury's test gives
    stability iff dt a2 < 2 and dt^2 a1 + 2 dt a2 < 4 (the second binds for the OVM)."""
    import numpy as np

    from symplatoon.simulation._step import largest_stable_step, step_matrix
    from symplatoon.traffic.responses import car_following_state_space

    lin = ovm().linearize(15.0)
    a1, a2 = lin.alpha1, lin.alpha2
    A = car_following_state_space(lin).A
    M = step_matrix(A, 0.3, "euler")
    assert np.trace(M) == pytest.approx(2 - 0.3 * a2 - 0.09 * a1) and np.linalg.det(M) == pytest.approx(1 - 0.3 * a2)
    jury = (-2 * a2 + np.sqrt(4 * a2 ** 2 + 16 * a1)) / (2 * a1)
    assert jury < 2 / a2
    assert largest_stable_step(A, "euler", 10.0) == pytest.approx(jury, rel=1e-9)
    assert largest_stable_step(A, "euler", 0.999 * jury) is None


def test_rk4_step_limit_is_the_scalar_stability_region():
    """RK4 of x' = A x is R(dt A): its radius is max |R(dt lambda)|; the limit solves |R(dt lambda)| = 1 per eigenvalue."""
    import numpy as np
    from scipy.optimize import brentq

    from symplatoon.simulation._step import largest_stable_step
    from symplatoon.traffic.responses import car_following_state_space

    A = car_following_state_space(ovm().linearize(15.0)).A

    def excess(dt: float) -> float:
        z = dt * np.linalg.eigvals(A)
        return float(np.max(np.abs(1 + z + z ** 2 / 2 + z ** 3 / 6 + z ** 4 / 24))) - 1.0

    assert largest_stable_step(A, "rk4", 10.0) == pytest.approx(brentq(excess, 1.0, 5.0, xtol=1e-14), rel=1e-9)


@pytest.mark.slow
def test_simulator_refuses_a_step_beyond_the_stable_one_and_keeps_the_usual_ones():
    """dt = 10 s reported a collision that was an artifact of the step; the paper's 0.01 s and the tests' steps pass."""
    from symplatoon import Topology
    from symplatoon.simulation import SimulationConfig, Simulator

    with pytest.raises(ParameterError, match=r"dt must be <= 0\.726 s, the largest step at which the euler integrator is "
                                             r"stable for the linearized dynamics of the platoon 0C1\+ .* got dt = 10 s"):
        Simulator(Topology.msl(4), config=SimulationConfig(dt=10.0))
    with pytest.raises(ParameterError, match=r"dt must be <= 2\.51 s, .* rk4 .* independent CACC CAV"):
        Simulator(Topology.cacc(), config=SimulationConfig(dt=3.0, integrator="rk4"))
    for topology in (Topology.msl(8), Topology.mpf(8), Topology.lcc(2, 2, "add")):
        for dt in (0.01, 0.05, 0.1, 0.2):
            Simulator(topology, config=SimulationConfig(duration=1.0, dt=dt))


@pytest.mark.slow
@pytest.mark.parametrize("name", ["hdv", "cav", "actuation"])
def test_simulator_refuses_a_delay_as_long_as_the_run(name):
    """hdv delay 1e6 s in a 20 s run: the HDVs read the equilibrium throughout; it reported SD 1e-12, status ok."""
    from symplatoon import Topology, TrafficSetup
    from symplatoon.traffic.delays import Delays
    from symplatoon.simulation import SimulationConfig, Simulator

    config = SimulationConfig(duration=20.0)
    for delay in (1e6, 20.0):
        with pytest.raises(ParameterError, match=rf"setup.delays.{name} must be shorter than the run's duration = 20 s; "
                                                 rf"got {re.escape(f'{delay:g}')} s: .* would never react within the run"):
            Simulator(Topology.msl(3), TrafficSetup(delays=Delays(**{name: delay})), config)
    Simulator(Topology.msl(3), TrafficSetup(delays=Delays(**{name: 19.5})), config)


@pytest.mark.parametrize(("argv", "fragment"), [
    (["--dt", "10"], "dt must be <= 0.726 s"),
    (["--hdv-delay", "1e6", "--duration", "20"], "setup.delays.hdv must be shorter than the run's duration = 20 s"),
])
def test_cli_simulate_refuses_artifacts(capsys, argv, fragment):
    line = _cli_error(capsys, ["simulate", "--topology", "MSL", "--mps", "4", "--penetration", "0.3",
                               "--n-vehicles", "20", *argv])
    assert fragment in line
