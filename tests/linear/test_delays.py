"""Delays: exact delayed responses, rightmost roots of the quasi-polynomial, zero delays = today."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.special import lambertw

from symplatoon import FrequencyGrid, StringStabilityAnalysis, Topology, TrafficSetup
from symplatoon.criterion.subsystems import delayed_subsystem_model
from symplatoon.linear.delayed import DelayedStateSpace
from symplatoon.traffic.responses import delayed_car_following
from symplatoon.traffic.delays import Delays
from symplatoon.errors import ParameterError
from symplatoon.models import range_policy
from symplatoon.linear.quasipolynomial import characteristic_matrix, rightmost_roots, winding_number
from symplatoon.criterion.spectra import SubsystemSpectra, subsystem_model
from symplatoon.traffic.topology import Platoon

SHAPES = [Platoon(3, 0, "replace"), Platoon(0, 3, "add"), Platoon(1, 2, "add"), Platoon(2, 1, "replace")]
DELAYS = Delays(hdv=0.7, cav=0.3, actuation=0.1)


# -- Delays -------------------------------------------------------------------------------

@pytest.mark.parametrize("value, message", [(-0.1, ">= 0"), (float("nan"), "finite"), ("1", "real number"),
                                            (float("inf"), "finite")])
def test_bad_delays_are_one_line_parameter_errors(value, message):
    with pytest.raises(ParameterError, match=message) as info:
        Delays(hdv=value)
    assert "\n" not in str(info.value) and "hdv delay" in str(info.value)


def test_the_setup_refuses_anything_but_delays():
    with pytest.raises(ParameterError, match="delays must be a Delays"):
        TrafficSetup(delays=0.5)


# -- the delayed models -------------------------------------------------------------------

def _independent_route(setup: TrafficSetup, key, omega):
    """Per frequency: the characteristic matrix written entry by entry from the delay rules."""
    tau, sigma, act = setup.delays.hdv, setup.delays.cav, setup.delays.actuation
    if key in ("hdv", "cav"):
        a1, a2, a3 = (setup.hdv_linearization if key == "hdv" else setup.cav_linearization).alphas
        d = tau if key == "hdv" else sigma
        s = 1j * omega
        return (a3 * s + a1) * np.exp(-s * d) / (s**2 + (a2 * s + a1) * np.exp(-s * d))
    plant = setup.plant(key)
    K = setup.gain(plant).ravel()
    a1, a2, a3 = setup.hdv_linearization.alphas
    n, cav = plant.n_states, key.cav_index
    out = []
    for w in omega:
        s = 1j * w
        e_tau, e_sigma, e_act = np.exp(-s * tau), np.exp(-s * sigma), np.exp(-s * act)
        M = np.zeros((n, n), dtype=complex)
        rhs = np.zeros(n, dtype=complex)
        for i in range(key.size):
            r = 2 * i
            M[r, r] = s
            M[r, r + 1] = 1.0
            if i:
                M[r, r - 1] = -1.0
            else:
                rhs[r] = 1.0
            M[r + 1, r + 1] = s
            if i != cav or key.cav_law == "add":
                M[r + 1, r] -= a1 * e_tau
                M[r + 1, r + 1] += a2 * e_tau
                if i:
                    M[r + 1, r - 1] -= a3 * e_tau
                else:
                    rhs[r + 1] = a3 * e_tau
            if i == cav:
                for j in range(n):
                    own = j in (2 * cav, 2 * cav + 1)
                    M[r + 1, j] += K[j] * (e_act if own else e_sigma)
        out.append(np.linalg.solve(M, rhs)[-1])
    return np.array(out)


@pytest.mark.parametrize("key", ["hdv", "cav"] + SHAPES, ids=str)
def test_delayed_responses_match_a_per_frequency_evaluation(key):
    setup = TrafficSetup(delays=DELAYS)
    omega = np.logspace(-3, 1.5, 60)
    model = delayed_subsystem_model(setup, key)
    assert isinstance(model, DelayedStateSpace)
    np.testing.assert_allclose(model.frequency_response(omega), _independent_route(setup, key, omega),
                               rtol=1e-10, atol=1e-12)


@pytest.mark.parametrize("key", ["hdv", "cav"] + SHAPES, ids=str)
def test_taylor_coefficients_match_finite_differences_of_the_response(key):
    model = delayed_subsystem_model(TrafficSetup(delays=DELAYS), key)
    g0, g1, g2 = model.taylor()
    assert g0 == pytest.approx(1.0, abs=1e-10)
    h = 1e-3  # G(jh) = g0 + g1 jh - g2 h^2 + O(h^3)
    G = model.frequency_response([h])[0]
    assert G.imag / h == pytest.approx(g1, rel=1e-4, abs=1e-6)
    # |G(jw)|^2 = 1 + c w^2 + O(w^4)
    w = np.array([1e-3, 2e-3])
    excess = (np.abs(model.frequency_response(w)) ** 2 - 1.0) / w**2
    extrapolated = (4 * excess[0] - excess[1]) / 3
    assert extrapolated == pytest.approx(model.low_frequency_coefficient, rel=1e-5, abs=1e-7)


@pytest.mark.parametrize("tau", [0.0, 0.3, 1.1])
def test_the_hdv_low_frequency_coefficient_does_not_depend_on_the_reaction_time(tau):
    lin = range_policy(kappa=0.5).linearize(12.0)
    a1, a2, a3 = lin.alphas
    model = delayed_car_following(lin, tau)
    assert model.low_frequency_coefficient == pytest.approx((a3**2 - a2**2 + 2 * a1) / a1**2, rel=1e-12)


def test_zero_delays_keep_todays_models_and_numbers_bit_for_bit():
    topology = Topology.lcc(1, 2, "add")
    today = SubsystemSpectra(TrafficSetup(), topology.subsystems())
    zero = SubsystemSpectra(TrafficSetup(delays=Delays()), topology.subsystems())
    assert all(type(m).__name__ == "StateSpaceResponse" for m in zero.models.values())
    assert np.array_equal(today.logs, zero.logs) and np.array_equal(today.coefficients, zero.coefficients)
    assert today.abscissae == zero.abscissae


def test_a_delay_on_one_kind_leaves_the_others_on_todays_path():
    setup = TrafficSetup(delays=Delays(cav=0.2))
    hdv = subsystem_model(setup, "hdv")
    assert type(hdv).__name__ == "StateSpaceResponse"
    assert np.array_equal(hdv.A, subsystem_model(TrafficSetup(), "hdv").A)


def test_a_vanishing_delay_tends_to_the_delay_free_response():
    setup, free = TrafficSetup(delays=Delays(hdv=1e-9, cav=1e-9, actuation=1e-9)), TrafficSetup()
    omega = np.logspace(-2, 1, 30)
    for key in ["hdv", "cav"] + SHAPES:
        delayed = subsystem_model(setup, key)
        np.testing.assert_allclose(delayed.frequency_response(omega), subsystem_model(free, key).frequency_response(omega),
                                   rtol=1e-7)
        # the delay-free reference per strongly connected block: eigvals of the whole MPF matrix
        # is only eps^(1/k) accurate on its defective repeated HDV roots (-0.749997 here)
        reference = rightmost_roots([(0.0, subsystem_model(free, key).A)])[0].real
        assert delayed.spectral_abscissa == pytest.approx(reference, abs=1e-7)


# -- the done-when number and a second closed-form case ------------------------------------

def test_range_policy_hdv_with_reaction_time_gives_the_published_peak():
    """Orosz and Molnar: kappa = 0.6, alpha = 0.4, beta = 0.25, tau = 0.6: peak |G| = 1.09506 at 0.4153 rad/s."""
    setup = TrafficSetup(hdv=range_policy(alpha=0.4, beta=0.25, kappa=0.6), delays=Delays(hdv=0.6))
    lin = setup.hdv_linearization
    assert lin.alphas == pytest.approx((0.24, 0.65, 0.25), abs=1e-12)
    model = subsystem_model(setup, "hdv")
    omega = np.linspace(0.35, 0.5, 150001)
    magnitude = np.abs(model.frequency_response(omega))
    assert magnitude.max() == pytest.approx(1.09506, abs=5e-6)
    assert omega[magnitude.argmax()] == pytest.approx(0.4153, abs=5e-5)
    assert model.is_internally_stable


@pytest.mark.parametrize("tau", [0.3, 0.6, 1.0])
def test_hdv_plant_stability_boundary_in_closed_form(tau):
    """D-subdivision: a root at j w iff a2 = w sin(w tau) and a1 = w^2 cos(w tau) (Orosz, Stepan)."""
    from scipy.optimize import brentq

    a2 = 0.65
    w = brentq(lambda x: x * np.sin(x * tau) - a2, 1e-6, np.pi / (2 * tau))
    a1 = w**2 * np.cos(w * tau)
    A0 = np.array([[0.0, -1.0], [0.0, 0.0]])  # s~' = -v~ (kinematics, no delay)

    def roots(scale):
        return rightmost_roots([(0.0, A0), (tau, np.array([[0.0, 0.0], [scale * a1, -a2]]))])

    on = roots(1.0)[0]
    assert on.real == pytest.approx(0.0, abs=1e-10) and on.imag == pytest.approx(w, rel=1e-10)
    assert roots(0.98)[0].real < 0 < roots(1.02)[0].real


# -- rightmost roots: Lambert W, triangular systems, the argument principle -------------------

def test_scalar_rightmost_roots_match_lambert_w_on_random_cases():
    rng = np.random.default_rng(11)
    for _ in range(100):
        a, b, tau = rng.uniform(-3, 3), rng.uniform(-3, 3), rng.uniform(0.05, 2.5)
        expected = a + lambertw(b * tau * np.exp(-a * tau), 0) / tau
        root = rightmost_roots([(0.0, [[a]]), (tau, [[b]])])[0]
        assert abs(root.real - expected.real) < 1e-8 and abs(abs(root.imag) - abs(expected.imag)) < 1e-8


def test_random_similar_triangular_systems_have_the_roots_of_their_diagonal():
    """A_k = P T_k P^-1 with T_k upper triangular: det Delta = prod_i (s - t0_ii - t1_ii e^{-s tau})."""
    rng = np.random.default_rng(3)
    for _ in range(20):
        n, tau = int(rng.integers(2, 5)), rng.uniform(0.1, 2.0)
        T0, T1 = np.triu(rng.normal(size=(n, n))), np.triu(rng.normal(size=(n, n)))
        P = rng.normal(size=(n, n)) + 3 * np.eye(n)
        A0, A1 = P @ T0 @ np.linalg.inv(P), P @ T1 @ np.linalg.inv(P)
        expected = max((T0[i, i] + lambertw(T1[i, i] * tau * np.exp(-T0[i, i] * tau), 0) / tau).real
                       for i in range(n))
        assert rightmost_roots([(0.0, A0), (tau, A1)])[0].real == pytest.approx(expected, abs=1e-8)


def test_the_discretization_has_converged_at_the_default_number_of_nodes():
    setup = TrafficSetup(delays=Delays(hdv=1.2, cav=0.5))
    for key in ["hdv", "cav"] + SHAPES:
        model = subsystem_model(setup, key)
        assert model.rightmost_roots()[0].real == pytest.approx(model.rightmost_roots(nodes=48)[0].real, abs=1e-10)


@pytest.mark.parametrize("key", ["hdv"] + SHAPES, ids=str)
def test_root_counts_agree_with_the_argument_principle(key):
    setup = TrafficSetup(delays=Delays(hdv=0.9, cav=0.4))
    model = subsystem_model(setup, key)
    terms = [(d, A) for d, A, _ in model.terms]
    shift = model.spectral_abscissa - 0.05  # a line just left of the rightmost root
    roots = model.rightmost_roots(nodes=48)
    inside = sum((2 if abs(r.imag) > 1e-9 else 1) for r in roots if r.real > shift and abs(r.imag) < 30)
    assert inside >= 1
    assert winding_number(terms, real=(shift, shift + 20.0), imag=(-30.0, 30.0), points=6000) == inside


def test_the_characteristic_matrix_is_singular_at_a_root():
    model = subsystem_model(TrafficSetup(delays=DELAYS), SHAPES[1])
    root = model.rightmost_roots()[0]
    matrix = characteristic_matrix([(d, A) for d, A, _ in model.terms], [root])[0]
    assert np.linalg.svd(matrix, compute_uv=False)[-1] < 1e-10 * np.linalg.norm(matrix)


# -- the criterion ------------------------------------------------------------------------------

def test_the_criterion_names_subsystems_made_unstable_by_delays():
    setup = TrafficSetup(delays=Delays(hdv=0.6, cav=0.2))
    result = StringStabilityAnalysis(Topology.msl(4), setup, frequency_grid=FrequencyGrid(n_omega=400)).at(0.5)
    assert not result.string_stable
    assert Platoon(0, 3, "add") in result.unstable_subsystems
    assert "is not internally stable" in result.reason


def test_an_hdv_past_its_stability_limit_makes_the_flow_unstable():
    # x' = ... with a1 = 0.24, a2 = 0.65: loses plant stability near tau = 1.63 s
    setup = TrafficSetup(hdv=range_policy(), delays=Delays(hdv=2.0))
    result = StringStabilityAnalysis(Topology.mpf(3), setup, frequency_grid=FrequencyGrid(n_omega=400)).at(0.1)
    assert "hdv" in result.unstable_subsystems and np.isnan(result.peak_db)


# -- critical delay and the command line ----------------------------------------------------------

def test_critical_reaction_time_of_a_pure_hdv_flow_matches_the_closed_form_condition():
    """|G(jw)| <= 1 for all w iff w^2 + a2^2 - a3^2 - 2 a1 cos(w tau) - 2 a2 w sin(w tau) >= 0."""
    from symplatoon.criterion.critical_delay import critical_delay

    hdv = range_policy(alpha=0.4, beta=0.25, kappa=0.3)
    a1, a2, a3 = hdv.linearize(15.0).alphas
    w = np.linspace(1e-4, 5.0, 200001)

    def stable(tau):
        return bool(np.all(w**2 + a2**2 - a3**2 - 2 * a1 * np.cos(w * tau) - 2 * a2 * w * np.sin(w * tau) >= 0))

    low, high = 0.0, 3.0
    while high - low > 1e-6:
        low, high = ((low + high) / 2, high) if stable((low + high) / 2) else (low, (low + high) / 2)
    result = critical_delay(Topology.mpf(3), 0.0, TrafficSetup(hdv=hdv), resolution=1e-4)
    assert result.critical == pytest.approx(low, abs=2e-4)
    assert result.to_dict()["critical_delay"] == result.critical


def test_critical_delay_is_none_when_the_flow_is_unstable_without_delay():
    from symplatoon.criterion.critical_delay import critical_delay

    result = critical_delay(Topology.msl(4), 0.1, which="cav", frequency_grid=FrequencyGrid(n_omega=300))
    assert result.critical is None and "delay 0" in result.reason


def test_response_command_gives_the_published_peak(capsys):
    import json

    from symplatoon.cli import main

    assert main(["response", "--subsystem", "hdv", "--hdv", "range", "--hdv-param", "kappa=0.6", "--hdv-param",
                 "alpha=0.4", "--hdv-param", "beta=0.25", "--hdv-delay", "0.6", "--json"]) == 0
    payload = json.loads(capsys.readouterr().out)
    assert round(payload["peak_magnitude"], 5) == 1.09506 and round(payload["peak_frequency"], 4) == 0.4153
    assert payload["plant_stable"] and not payload["string_stable"] and payload["spectral_abscissa"] < 0


def test_critical_delay_command_prints_the_key(capsys):
    import json

    from symplatoon.cli import main

    assert main(["critical-delay", "--topology", "MPF", "--mps", "3", "--penetration", "0.6", "--which", "cav",
                 "--resolution", "0.05", "--json"]) == 0
    payload = json.loads(capsys.readouterr().out)
    assert payload["which"] == "cav" and payload["critical_delay"] > 0


@pytest.mark.parametrize("argv", [
    ["critical", "--topology", "MSL", "--mps", "4", "--hdv-delay", "-0.5"],
    ["stability", "--topology", "MSL", "--mps", "4", "--penetration", "0.5", "--cav-delay", "nan"],
    ["split", "--mps", "3", "--hdv-delay", "abc"],
    ["critical-delay", "--topology", "MSL", "--mps", "4", "--penetration", "0.5", "--hdv-delay", "0.2"],
])
def test_bad_delays_are_one_line_and_exit_2(capsys, argv):
    from symplatoon.cli import main

    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "delay" in err


def test_delays_change_the_critical_rate_on_the_command_line(capsys):
    import json

    from symplatoon.cli import main

    rates = []
    for tau in ("0", "0.4"):
        assert main(["critical", "--topology", "MSL", "--mps", "4", "--hdv-delay", tau, "--json"]) == 0
        rates.append(json.loads(capsys.readouterr().out)["critical_penetration"])
    assert rates[0] == pytest.approx(0.2254, abs=1e-4) and rates[1] > rates[0] + 0.05


# -- critical-delay edges: a bound below the scan step, the bracket, the progress bar --------------

def _critical_delay_cli(capsys, *extra):
    import json

    from symplatoon.cli import main

    code = main(["critical-delay", "--topology", "MSL", "--mps", "4", "--penetration", "0.5", *extra])
    captured = capsys.readouterr()
    return code, (json.loads(captured.out) if "--json" in extra and code == 0 else captured.out), captured.err


def test_a_search_bound_below_the_scan_step_is_searched():
    """max_delay < step: the step shrinks to the bound (it used to be refused); stable there, so the bound."""
    from symplatoon.criterion.critical_delay import critical_delay

    result = critical_delay(Topology.msl(4), 0.5, max_delay=0.05)
    assert result.critical == 0.05 and result.unstable_delay is None and "search bound" in result.reason


def test_critical_delay_command_with_a_bound_below_the_scan_step(capsys):
    code, payload, _ = _critical_delay_cli(capsys, "--max-delay", "1e-15", "--json", "--no-progress")
    assert code == 0 and payload["critical_delay"] == 1e-15 and payload["unstable_delay"] is None
    assert payload["bracket"] == [1e-15, None] and payload["uncertainty"] is None
    code, text, _ = _critical_delay_cli(capsys, "--max-delay", "1e-15", "--no-progress")
    assert code == 0 and ">= 1e-15 s" in text and "string stable up to the search bound" in text


@pytest.mark.slow
def test_a_coarse_resolution_states_the_bracket_it_leaves(capsys):
    """--resolution 10 stops at the scan's bracket, one 0.1 s step wide, and says so; it holds the fine answer
    (about 0.47 s, README and the critical_delay doctest)."""
    code, payload, _ = _critical_delay_cli(capsys, "--resolution", "10", "--json", "--no-progress")
    assert code == 0 and payload["resolution"] == 10.0
    low, high = payload["bracket"]
    assert (low, high) == (payload["critical_delay"], payload["unstable_delay"])
    assert high - low == pytest.approx(0.1, abs=1e-12) and payload["uncertainty"] == pytest.approx(0.1, abs=1e-12)
    assert low < 0.47 < high
    code, text, _ = _critical_delay_cli(capsys, "--resolution", "10", "--no-progress")
    assert code == 0 and f"between {low:.6g} and {high:.6g} s" in text


@pytest.mark.parametrize("option, value", [("--resolution", "0"), ("--resolution", "-1"), ("--max-delay", "0"),
                                           ("--max-delay", "nan")])
def test_bad_critical_delay_bounds_are_one_line_and_exit_2(capsys, option, value):
    code, _, err = _critical_delay_cli(capsys, option, value, "--no-progress")
    assert code == 2 and err.count("\n") == 1 and option in err and value in err


def test_critical_delay_draws_a_progress_bar_on_stderr_only(capsys):
    code, payload, err = _critical_delay_cli(capsys, "--max-delay", "0.05", "--json")
    assert code == 0 and payload["critical_delay"] == 0.05 and "critical hdv delay" in err
    code, payload, err = _critical_delay_cli(capsys, "--max-delay", "0.05", "--json", "--no-progress")
    assert code == 0 and payload["critical_delay"] == 0.05 and err == ""
