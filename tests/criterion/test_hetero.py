"""Heterogeneous drivers in the criterion, the robust box, the realization analysis and the CLI."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy.integrate import quad

from symplatoon.cli import main
from symplatoon.traffic.composition import decompose
from symplatoon.models.drivers import Fixed, Uniform
from symplatoon.criterion.expectation import ExpectedSubsystem
from symplatoon.models import CarFollowingModel, ovm
from symplatoon.criterion.realization import string_frequency_response, string_stability_of
from symplatoon.criterion.robust import robust_critical_penetration
from symplatoon.setup import TrafficSetup
from symplatoon.criterion.spectra import SubsystemSpectra
from symplatoon.criterion.stability import StringStabilityAnalysis
from symplatoon.traffic.topology import Platoon, Topology

DEEP_LCC = {"alpha": [0.45, 0.75, 0.60, 0.70, 0.50, 0.60, 0.40, 0.80],
            "beta": [0.60, 0.95, 0.90, 0.95, 0.75, 0.90, 0.80, 1.00],
            "s_max": [38, 31, 35, 33, 37, 35, 39, 34]}


def test_zero_width_reproduces_the_homogeneous_numbers_bit_for_bit():
    topology = Topology.msl(4)
    base = StringStabilityAnalysis(topology, TrafficSetup())
    zero = StringStabilityAnalysis(topology, TrafficSetup().with_drivers({"alpha": Uniform(0.6, 0.6),
                                                                          "beta": Fixed((0.9,))}))
    assert np.array_equal(base.spectra.logs, zero.spectra.logs)
    assert np.array_equal(base.spectra.coefficients, zero.spectra.coefficients)
    assert base.critical_penetration().to_dict() == zero.critical_penetration().to_dict()
    assert np.array_equal(base.at(0.2).magnitude_db, zero.at(0.2).magnitude_db)


def test_hdv_expectation_matches_an_independent_integral():
    hdv = ExpectedSubsystem(TrafficSetup().with_drivers({"alpha": Uniform(0.5, 0.7)}, nodes=6), "hdv")

    def log_gain(a, w):  # eq. 20 of an OVM driver with headway sensitivity a at v* = 15 (V'(s*) = pi / 2)
        s = 1j * w
        return math.log(abs((0.9 * s + a * math.pi / 2) / (s * s + (a + 0.9) * s + a * math.pi / 2)))

    mean, se = hdv.log_moments(np.array([0.05, 0.4, 2.0]))
    expected = [quad(lambda a: log_gain(a, w), 0.5, 0.7)[0] / 0.2 for w in (0.05, 0.4, 2.0)]
    assert mean == pytest.approx(expected, rel=1e-9) and not se.any()
    c = quad(lambda a: (0.81 - (a + 0.9) ** 2 + a * math.pi) / (a * math.pi / 2) ** 2, 0.5, 0.7)[0] / 0.2
    assert hdv.low_frequency_coefficient == pytest.approx(c, rel=1e-10)


def test_monte_carlo_agrees_with_quadrature_within_its_standard_error():
    distributions = {"alpha": Uniform(0.5, 0.7), "beta": Uniform(0.8, 1.0)}
    key = Platoon(0, 2, "add")
    exact = ExpectedSubsystem(TrafficSetup().with_drivers(distributions, nodes=4, max_nodes=256), key)
    sampled = ExpectedSubsystem(TrafficSetup().with_drivers(distributions, max_nodes=1, samples=400, seed=2), key)
    assert (exact.method, sampled.method) == ("quadrature", "monte carlo")
    omega = np.logspace(-2, 1, 40)
    mean_q, se_q = exact.log_moments(omega)
    mean_mc, se_mc = sampled.log_moments(omega)
    assert not se_q.any() and (se_mc > 0).all()
    assert np.all(np.abs(mean_mc - mean_q) <= 3.0 * se_mc)
    assert abs(sampled.low_frequency_coefficient - exact.low_frequency_coefficient) <= 3.0 * sampled.coefficient_se


def test_confidence_band_brackets_the_critical_rate():
    setup = TrafficSetup().with_drivers({"alpha": Uniform(0.5, 0.7)}, max_nodes=9, samples=48)
    analysis = StringStabilityAnalysis(Topology.msl(4), setup)
    assert analysis.spectra.sampled
    critical = analysis.critical_penetration(resolution=1e-3).critical
    low, high = analysis.critical_band(resolution=1e-3)
    assert low <= critical <= high and low < high


def test_internally_unstable_draws_make_the_flow_unstable_and_are_counted():
    model = CarFollowingModel("linear", "k*(s/2 - v) + c*ds", {"k": 0.5, "c": 0.2})
    setup = TrafficSetup(hdv=model).with_drivers({"c": Uniform(-1.2, 0.2)}, nodes=5)
    spectra = SubsystemSpectra(setup, ["hdv"])
    expected = ExpectedSubsystem(setup, "hdv")
    unstable = expected.abscissae >= 0  # characteristic s^2 + (c + k) s + k/2: unstable iff c < -0.5
    assert unstable.any() and not unstable.all()
    assert spectra.unstable_fractions["hdv"] == pytest.approx(float(expected.weights[unstable].sum()))
    ev = spectra.evaluate(spectra.weight_matrix([{"hdv": 10.0}]))
    assert not ev.string_stable[0] and "hdv" in ev.unstable_subsystems[0]


@pytest.mark.slow
def test_robust_rate_over_alpha_is_the_worst_homogeneous_rate():
    # CACC: no platoon gain and no CAV base law, so each vertex is exactly a homogeneous flow of that OVM
    result = robust_critical_penetration(Topology.cacc(), percent=10, parameters=["alpha"], search=False)
    rates = [StringStabilityAnalysis(Topology.cacc(), TrafficSetup(hdv=ovm(alpha=a))).critical_penetration().critical
             for a in (0.54, 0.66)]
    assert result.critical == pytest.approx(max(rates), abs=1e-4)
    assert result.critical >= result.nominal_critical and len(result.points) == 2


@pytest.mark.slow
def test_deep_lcc_string_matches_python_control():
    import control

    cav = [0, 0, 1, 0, 0, 0, 1, 0, 0, 0]  # two CACC vehicles among the eight DeeP-LCC drivers
    params = {n: np.array([v for v in values[:2]] + [0.0] + values[2:5] + [0.0] + values[5:], dtype=float)
              for n, values in DEEP_LCC.items()}
    for n, nominal in ovm().values.items():
        if n in params:
            params[n][np.array(cav, bool)] = nominal  # CAV entries are ignored; give them valid values
    omega = np.logspace(-3, 1, 50)
    d = decompose(cav, Topology.cacc())
    ours = string_frequency_response(d, omega, hdv_parameters=params)
    chain = 1
    hdv_index = 0
    for is_cav in cav:
        if is_cav:
            lin = TrafficSetup().cav_linearization
        else:
            lin = ovm(alpha=DEEP_LCC["alpha"][hdv_index], beta=DEEP_LCC["beta"][hdv_index],
                      s_max=DEEP_LCC["s_max"][hdv_index]).linearize(15.0)
            hdv_index += 1
        chain = chain * control.tf([lin.alpha3, lin.alpha1], [1.0, lin.alpha2, lin.alpha1])
    reference = np.asarray(control.frequency_response(chain, omega).complex).ravel()
    assert np.max(np.abs(ours - reference) / np.abs(reference)) < 1e-10
    result = string_stability_of(d, hdv_parameters=params)
    assert result.counts == {"hdv": 8, "cav": 2}
    peak_check = 20 * np.log10(np.abs(reference)).max()
    assert result.peak_db >= peak_check - 1e-9


@pytest.mark.slow
def test_platoon_segments_with_own_drivers_match_python_control():
    import control

    cav = [1, 0, 0, 0, 0, 1, 0, 0]
    params = {"alpha": np.array([0.6, 0.45, 0.75, 0.6, 0.7, 0.6, 0.5, 0.4])}
    d = decompose(cav, Topology.msl(4))
    setup = TrafficSetup()
    omega = np.logspace(-3, 1, 30)
    ours = string_frequency_response(d, omega, setup, hdv_parameters=params)
    systems = []
    for first, key in d.subsystems():
        members = [ovm(alpha=float(params["alpha"][first - 1 + i])).linearize(15.0)
                   for i in range(key.size) if i != key.cav_index] if key != "hdv" else []
        if key == "hdv":
            lin = ovm(alpha=float(params["alpha"][first - 1])).linearize(15.0)
            systems.append(control.tf([lin.alpha3, lin.alpha1], [1.0, lin.alpha2, lin.alpha1]))
            continue
        from symplatoon.traffic.plant import assemble
        plant = assemble(key, setup.hdv_linearization, members)
        systems.append(plant.to_control(setup.gain(setup.plant(key))))
    reference = np.ones(omega.size, complex)
    for system in systems:
        reference *= np.asarray(control.frequency_response(system, omega).complex).ravel()
    assert np.max(np.abs(ours - reference) / np.abs(reference)) < 1e-10
    nominal = string_stability_of(d, setup, hdv_parameters={"alpha": np.full(8, 0.6)})
    assert nominal.peak_db == pytest.approx(string_stability_of(d, setup).peak_db, abs=1e-9)


def _cli(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_cli_zero_width_spread_is_the_homogeneous_output(capsys):
    base = ["critical", "--topology", "MPF", "--mps", "3", "--json"]
    code, out, _ = _cli(capsys, *base)
    code_zero, out_zero, _ = _cli(capsys, *base, "--hdv-spread", "alpha=0.6:0.6", "--hdv-values", "beta=0.9,0.9")
    assert code == code_zero == 0 and out == out_zero
    payload = json.loads(out)
    assert payload["critical_penetration_low"] == payload["critical_penetration_high"] == payload["critical_penetration"]


@pytest.mark.slow
def test_cli_robust_and_spread_keys(capsys):
    code, out, _ = _cli(capsys, "critical", "--topology", "MSL", "--mps", "2", "--robust", "10",
                        "--robust-param", "alpha", "--json")
    payload = json.loads(out)
    assert code == 0 and payload["robust_critical_penetration"] >= payload["critical_penetration"]
    code, out, _ = _cli(capsys, "stability", "--topology", "MSL", "--mps", "2", "--penetration", "0.5",
                        "--hdv-spread", "alpha=0.5:0.7", "--json")
    assert code == 0 and json.loads(out)["string_stable"] in (True, False)


@pytest.mark.parametrize("option, message", [
    (["--hdv-spread", "alpha=0.7:0.5"], "--hdv-spread alpha: LOW must be <= HIGH; got 0.7:0.5"),
    (["--hdv-spread", "gamma=0:1"], "has no parameter gamma"),
    (["--hdv-spread", "alpha=x:1"], "--hdv-spread alpha: expected numbers; got 'x'"),
    (["--hdv-spread", "alpha=0.5"], "--hdv-spread alpha: expected LOW:HIGH; got '0.5'"),
    (["--hdv-values", "alpha=0.5,,0.6"], "--hdv-values alpha: expected numbers"),
    (["--hdv-spread", "v_max=10:14"], "no equilibrium at v = 15"),
    (["--robust", "10", "--hdv-spread", "alpha=0.5:0.7"], "cannot be combined"),
    (["--robust", "-5"], "--robust must be > 0"),
])
def test_cli_bad_driver_input_is_one_line_exit_2(capsys, option, message):
    code, out, err = _cli(capsys, "critical", "--topology", "MSL", "--mps", "2", *option)
    assert code == 2 and out == ""
    assert err.count("\n") == 1 and err.startswith("symplatoon: error: ") and message in err


def test_cli_bad_robust_percent_is_refused_before_any_analysis(capsys, monkeypatch):
    import symplatoon.criterion.stability

    def no_work(*args, **kwargs):
        raise AssertionError("the analysis started before --robust was checked")

    monkeypatch.setattr(symplatoon.criterion.stability, "StringStabilityAnalysis", no_work)
    code, out, err = _cli(capsys, "critical", "--topology", "MSL", "--mps", "2", "--robust", "150")
    assert code == 2 and out == "" and "--robust must be < 100" in err
