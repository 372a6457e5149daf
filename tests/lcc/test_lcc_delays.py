"""LCC with delays: the affine response per frequency, D-subdivision plant stability, maps, CLI."""

from __future__ import annotations

import json

import numpy as np
import pytest

from symplatoon import ovm
from symplatoon.cli import main
from symplatoon.lcc.crossings import crossing_gains, plant_stability
from symplatoon.traffic.responses import delayed_closed_loop
from symplatoon.errors import AnalysisError, ParameterError
from symplatoon.design.static import StaticGainDesign, state_index
from symplatoon.lcc.affine import AffineResponse
from symplatoon.lcc.analysis import analyze_lcc
from symplatoon.lcc.regions import _Chunk, _evaluate, hurwitz, region_map
from symplatoon.setup import TrafficSetup
from symplatoon.traffic.delays import Delays
from symplatoon.traffic.plant import assemble
from symplatoon.traffic.topology import Platoon

SHAPE = Platoon(2, 2, "add")
AXIS = np.linspace(-10.0, 10.0, 21)
DELAYS = [Delays(hdv=0.3), Delays(cav=0.25), Delays(hdv=0.4, cav=0.2, actuation=0.1)]


HDV = ovm(s_min=5, s_max=35)


def delayed(delays=None):
    """The LCC papers' OVM setup with ``delays``."""
    return TrafficSetup(hdv=HDV) if delays is None else TrafficSetup(hdv=HDV, delays=delays)


@pytest.fixture(scope="module")
def lin():
    return HDV.linearize(15.0)


@pytest.fixture(scope="module")
def plant(lin):
    return assemble(SHAPE, lin)


def by_hand(lin, platoon, gains, delays, omega):
    """Head-to-tail G(jw) from the vehicle equations written out, one linear solve per frequency."""
    a1, a2, a3 = lin.alphas
    m = platoon.size
    cav = platoon.cav_index
    out = []
    for w in omega:
        s = 1j * w
        M = np.zeros((2 * m, 2 * m), dtype=complex)
        rhs = np.zeros(2 * m, dtype=complex)
        late = np.exp(-s * delays.hdv)
        for i in range(m):
            sp, vp = 2 * i, 2 * i + 1
            M[sp, sp] = s
            M[sp, vp] = 1.0  # ds/dt = v_ahead - v
            M[vp, vp] = s + late * a2
            M[vp, sp] = -late * a1
            if i == 0:
                rhs[sp] = 1.0
                rhs[vp] = late * a3
            else:
                M[sp, vp - 2] = -1.0
                M[vp, vp - 2] = -late * a3
        for vehicle, mu, k in gains:
            position = vehicle + platoon.ahead
            lag = np.exp(-s * (delays.actuation if position == cav else delays.cav))
            M[2 * cav + 1, 2 * position] -= lag * mu
            M[2 * cav + 1, 2 * position + 1] -= lag * k
        out.append(np.linalg.solve(M, rhs)[-1])
    return np.array(out)


@pytest.mark.parametrize("delays", DELAYS)
@pytest.mark.parametrize("vary", [-2, 0, 1])
def test_the_delayed_affine_form_matches_the_delayed_loop_and_the_equations(lin, plant, delays, vary):
    fixed = StaticGainDesign({-1: (0.3, 0.2), 2: (-0.5, 0.4)})
    response = AffineResponse.of(plant, vary, fixed, delays=delays)
    omega = np.logspace(-3, 2, 300)
    for mu, k in [(1.0, -1.0), (-3.0, 2.5), (7.0, 0.0)]:
        design = StaticGainDesign({**{v: (a, b) for v, a, b in fixed.without(vary).gains}, vary: (mu, k)})
        loop = delayed_closed_loop(plant, design(plant), delays)
        g = response.evaluate(omega, mu, k)
        scale = np.maximum(1.0, np.abs(g))
        assert np.max(np.abs(g - loop.frequency_response(omega)) / scale) < 1e-10
        assert np.max(np.abs(g - by_hand(lin, SHAPE, design.gains, delays, omega)) / scale) < 1e-10


def test_no_gains_give_the_fifth_power_of_the_delayed_hdv(lin, plant):
    # the CAV keeps the delayed HDV law: five delayed HDVs, G = ((a3 s + a1) / (s^2 e^{s tau} + a2 s + a1))^5
    a1, a2, a3 = lin.alphas
    tau = 0.35
    omega = np.logspace(-2, 1, 200)
    s = 1j * omega
    hdv = (a3 * s + a1) / (s ** 2 * np.exp(s * tau) + a2 * s + a1)
    g = AffineResponse.of(plant, 1, delays=Delays(hdv=tau)).evaluate(omega, 0.0, 0.0)
    np.testing.assert_allclose(g, hdv ** 5, rtol=1e-11)


@pytest.mark.parametrize("delays", DELAYS)
def test_the_delayed_low_frequency_form_has_the_sign_of_the_loops_coefficient(plant, delays):
    response = AffineResponse.of(plant, 1, StaticGainDesign({-2: (1.0, -1.0)}), delays=delays)
    form = response.low_frequency_form()
    rng = np.random.default_rng(1)
    for mu, k in rng.uniform(-10, 10, (25, 2)):
        loop = delayed_closed_loop(plant, StaticGainDesign({-2: (1.0, -1.0), 1: (mu, k)})(plant), delays)
        c = loop.low_frequency_coefficient
        value = form @ np.array([1.0, mu, k, mu * mu, mu * k, k * k])
        if abs(c) > 1e-9:
            assert np.sign(value) == np.sign(c), (mu, k)
        g = response.taylor(3)
        z = np.array([1.0, mu, k])
        # G(0) = 1 whatever the gains and delays
        assert (g[:3, 0] @ z) / (1.0 + g[3, 0] * mu + g[4, 0] * k) == pytest.approx(1.0, abs=1e-12)


def test_crossing_gains_solve_the_crossing_condition():
    rng = np.random.default_rng(0)
    d1, d2 = rng.normal(size=50) + 1j * rng.normal(size=50), rng.normal(size=50) + 1j * rng.normal(size=50)
    mu, k = crossing_gains(d1, d2).T
    np.testing.assert_allclose(1.0 + mu * d1 + k * d2, 0.0, atol=1e-10)
    assert np.isnan(crossing_gains([1.0 + 0j], [2.0 + 0j])).all()  # parallel: no single crossing


@pytest.mark.slow
@pytest.mark.parametrize("vary, delays", [(0, DELAYS[2]), (1, DELAYS[2]), (2, DELAYS[1])])
def test_d_subdivision_agrees_with_a_root_search_at_every_point(plant, delays, vary):
    rng = np.random.default_rng(vary)
    mu, k = rng.uniform(-10, 10, 17), rng.uniform(-10, 10, 13)  # unsorted axes on purpose
    response = AffineResponse.of(plant, vary, StaticGainDesign({-1: (0.2, 0.1)}), delays=delays)
    result = plant_stability(response, mu, k)
    abscissa = np.array([[response.spectral_abscissa(a, b) for b in k] for a in mu])
    decided = np.abs(abscissa) > 1e-6
    assert decided.sum() > 0.95 * abscissa.size
    assert np.array_equal(result.plant_stable[decided], abscissa[decided] < 0.0)
    assert 0.0 < result.plant_stable.mean() < 1.0 and result.regions < 20


def test_d_subdivision_without_delays_agrees_with_routh_hurwitz(plant):
    axis = np.linspace(-10.0, 10.0, 121)
    for vary in (0, 2):
        response = AffineResponse.of(plant, vary)
        stable = plant_stability(response, axis, axis).plant_stable
        parts = response.characteristic_parts()
        mu, k = np.meshgrid(axis, axis, indexing="ij")
        routh = hurwitz(parts[0] + mu.reshape(-1, 1) * parts[1] + k.reshape(-1, 1) * parts[2]).reshape(mu.shape)
        differ = np.argwhere(stable != routh)
        for i, j in differ:  # only points on a boundary (a root on the axis) may differ
            assert abs(response.spectral_abscissa(axis[i], axis[j])) < 1e-9
        assert differ.shape[0] <= 121


@pytest.mark.slow
def test_delays_shrink_the_string_and_plant_stable_area(plant):
    both = [region_map(SHAPE, 1, AXIS, AXIS, delayed(Delays(hdv=tau))).string_stable_fraction
            for tau in (0.0, 0.2, 0.4)]
    assert both[0] > both[1] > both[2] > 0.0


@pytest.mark.parametrize("vary", [-1, 1])
def test_delayed_map_verdicts_agree_with_the_one_point_analysis(plant, vary):
    delays = Delays(hdv=0.2, cav=0.2)
    region = region_map(SHAPE, vary, AXIS, AXIS, delayed(delays))
    assert region.delays == delays and region.to_dict()["delays"] == delays.to_dict()
    for i in range(0, AXIS.size, 3):
        for j in range(0, AXIS.size, 3):
            result = analyze_lcc(SHAPE, delayed(delays), design=StaticGainDesign({vary: (AXIS[i], AXIS[j])}))
            assert region.magnitude_bounded[i, j] == result.magnitude_bounded, (AXIS[i], AXIS[j],
                                                                                 result.peak_magnitude)
            if abs(result.spectral_abscissa) > 1e-6:
                assert region.plant_stable[i, j] == result.plant_stable, (AXIS[i], AXIS[j])
                assert region.string_stable[i, j] == result.string_stable, (AXIS[i], AXIS[j])


def test_zero_delays_reproduce_the_delay_free_results_bit_for_bit(plant):
    axis = np.linspace(-10.0, 10.0, 31)
    for vary in (-2, 1):
        free = region_map(SHAPE, vary, axis, axis, delayed())
        zero = region_map(SHAPE, vary, axis, axis, delayed(Delays()))
        assert np.array_equal(free.magnitude_bounded, zero.magnitude_bounded)
        assert np.array_equal(free.plant_stable, zero.plant_stable)
    design = StaticGainDesign({-2: (1.0, -1.0)})
    a, b = analyze_lcc(SHAPE, delayed(), design=design), analyze_lcc(SHAPE, delayed(Delays()), design=design)
    assert a == b and a.peak_magnitude == analyze_lcc(SHAPE, delayed(), design=design).peak_magnitude


def test_the_refinement_bound_never_changes_a_verdict(plant):
    # without the bound every interior maximum is refined: the verdicts must be the same
    from symplatoon.lcc.affine import _forms
    from symplatoon.lcc.analysis import LCC_GRID
    from symplatoon.lcc.regions import _window_extremes

    grid = LCC_GRID
    for delays in (Delays(), Delays(hdv=0.3)):
        response = AffineResponse.of(plant, 2, delays=delays)
        n0, n1, n2, d1, d2 = response.coefficients(grid.finest)
        forms = _forms((n0, n1, n2), (np.ones_like(d1), d1, d2), grid.magnitude_limit)
        upper, lower = _window_extremes(forms, grid)
        low = response.low_frequency_form()
        pruned = _Chunk(forms, upper, lower, low, None, AXIS, AXIS, grid)
        full = _Chunk(forms, np.full_like(upper, 1e300), np.full_like(lower, -1e300), low, None, AXIS, AXIS, grid)
        assert np.array_equal(_evaluate(pruned)[0], _evaluate(full)[0])


def test_the_delayed_structure_has_no_polynomial(plant):
    response = AffineResponse.of(plant, 1, delays=Delays(hdv=0.2))
    assert response.delayed and response.feedback_delay == 0.0  # sigma = 0: vehicle 1 is fed back at once
    assert AffineResponse.of(plant, 0, delays=Delays(cav=0.3, actuation=0.1)).feedback_delay == 0.1
    assert state_index(SHAPE, 1) == (6, 7)
    with pytest.raises(AnalysisError, match="quasi-polynomial"):
        response.characteristic_parts()
    with pytest.raises(ParameterError, match="delays must be a Delays"):
        TrafficSetup(delays=0.3)


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


OVM_LCC = ["--hdv-param", "s_min=5", "--hdv-param", "s_max=35"]


def test_lcc_command_takes_the_delays(capsys, plant):
    code, out, err = run(capsys, "lcc", "--ahead", "2", "--behind", "2", "--gain", "-2:1:-1", *OVM_LCC,
                         "--hdv-delay", "0.2", "--cav-delay", "0.1", "--json")
    assert code == 0 and err == ""
    payload = json.loads(out)
    delays = Delays(hdv=0.2, cav=0.1)
    expected = analyze_lcc(SHAPE, delayed(delays), design=StaticGainDesign({-2: (1.0, -1.0)}))
    assert payload["delays"] == delays.to_dict()
    assert payload["peak_magnitude"] == pytest.approx(expected.peak_magnitude, rel=1e-12)
    assert payload["peak_magnitude"] > 1.1 and payload["plant_stable"] is True
    code, out, _ = run(capsys, "lcc", "--ahead", "2", "--behind", "2", "--hdv-delay", "0.2")
    assert code == 0 and "delays tau = 0.2 s" in out


def test_region_command_takes_the_delays(capsys, plant):
    code, out, err = run(capsys, "region", "--ahead", "2", "--behind", "2", "--vary", "1", "--mu-range", "-10", "10",
                         "--k-range", "-10", "10", "--step", "1", *OVM_LCC, "--hdv-delay", "0.2", "--json",
                         "--no-progress")
    assert code == 0 and err == ""
    payload = json.loads(out)
    expected = region_map(SHAPE, 1, AXIS, AXIS, delayed(Delays(hdv=0.2)))
    assert payload["delays"]["hdv"] == 0.2
    assert payload["both_fraction"] == payload["string_stable_fraction"] == expected.string_stable_fraction
    assert payload["magnitude_bounded_fraction"] == expected.magnitude_bounded_fraction
    assert payload["plant_stable_fraction"] < 1.0


@pytest.mark.parametrize("command", ["lcc", "region"])
@pytest.mark.parametrize("option, value, message", [
    ("--hdv-delay", "-0.1", "--hdv-delay must be >= 0"),
    ("--cav-delay", "nan", "--cav-delay must be finite"),
])
def test_bad_delays_are_one_line_and_exit_2(capsys, command, option, value, message):
    argv = ["lcc", "--ahead", "1", "--behind", "1"] if command == "lcc" else [
        "region", "--ahead", "1", "--behind", "1", "--vary", "1", "--mu-range", "-1", "1", "--k-range", "-1", "1",
        "--step", "1"]
    code, out, err = run(capsys, *argv, option, value)
    assert code == 2 and out == ""
    assert err.count("\n") == 1 and err.startswith("symplatoon: error:") and message in err
