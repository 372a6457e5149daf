"""Heterogeneous drivers together with delays, and per-realization gains."""

from __future__ import annotations

import json

import numpy as np
import pytest

from symplatoon.cli import main
from symplatoon.traffic.composition import decompose
from symplatoon.criterion.subsystems import delayed_subsystem_model
from symplatoon.design.lmi import HinfDesign
from symplatoon.models.drivers import Fixed, Uniform
from symplatoon.errors import ParameterError
from symplatoon.criterion.expectation import ExpectedSubsystem, realization_gain
from symplatoon.models import ovm
from symplatoon.traffic.plant import assemble
from symplatoon.criterion.realization import segment_models, string_frequency_response, string_stability_of
from symplatoon.criterion.robust import robust_critical_penetration
from symplatoon.setup import TrafficSetup
from symplatoon.traffic.delays import Delays
from symplatoon.criterion.spectra import Segment
from symplatoon.criterion.stability import StringStabilityAnalysis
from symplatoon.traffic.topology import Platoon, Topology

DELAYS = Delays(hdv=0.3, cav=0.2, actuation=0.1)
OMEGA = np.logspace(-2, 1, 25)
DEEP_LCC = {"alpha": [0.45, 0.75, 0.60, 0.70, 0.50, 0.60, 0.40, 0.80],
            "beta": [0.60, 0.95, 0.90, 0.95, 0.75, 0.90, 0.80, 1.00],
            "s_max": [38, 31, 35, 33, 37, 35, 39, 34]}


def _delayed_vehicle(lin, delay, omega):
    """Closed form of one delayed car-following vehicle: (a3 s + a1) e^{-s d} / (s^2 + (a2 s + a1) e^{-s d})."""
    s = 1j * omega
    e = np.exp(-s * delay)
    return (lin.alpha3 * s + lin.alpha1) * e / (s * s + (lin.alpha2 * s + lin.alpha1) * e)


def _delayed_platoon(key, lins, cav_lin, K, delays, omega):
    """Per frequency: the platoon's characteristic matrix written entry by entry, each HDV with its own alphas."""
    n, cav = 2 * key.size, key.cav_index
    K = np.ravel(K)
    out = []
    for w in omega:
        s = 1j * w
        e_tau, e_sigma, e_act = np.exp(-s * delays.hdv), np.exp(-s * delays.cav), np.exp(-s * delays.actuation)
        M = np.zeros((n, n), dtype=complex)
        rhs = np.zeros(n, dtype=complex)
        hdvs = iter(lins)
        for i in range(key.size):
            lin = cav_lin if i == cav else next(hdvs)
            r = 2 * i
            M[r, r], M[r, r + 1], M[r + 1, r + 1] = s, 1.0, s
            if i:
                M[r, r - 1] = -1.0
            else:
                rhs[r] = 1.0
            if i != cav or key.cav_law == "add":
                M[r + 1, r] -= lin.alpha1 * e_tau
                M[r + 1, r + 1] += lin.alpha2 * e_tau
                if i:
                    M[r + 1, r - 1] -= lin.alpha3 * e_tau
                else:
                    rhs[r + 1] = lin.alpha3 * e_tau
            if i == cav:
                for j in range(n):
                    M[r + 1, j] += K[j] * (e_act if j in (2 * cav, 2 * cav + 1) else e_sigma)
        out.append(np.linalg.solve(M, rhs)[-1])
    return np.array(out)


# -- drivers with delays ------------------------------------------------------------------

def test_zero_width_with_delays_reproduces_the_delayed_homogeneous_numbers():
    topology = Topology.msl(3)
    base = StringStabilityAnalysis(topology, TrafficSetup(delays=DELAYS))
    zero = StringStabilityAnalysis(topology, TrafficSetup(delays=DELAYS).with_drivers({"alpha": Uniform(0.6, 0.6)}))
    assert np.array_equal(base.spectra.logs, zero.spectra.logs)
    assert base.critical_penetration().to_dict() == zero.critical_penetration().to_dict()


@pytest.mark.parametrize("key", ["hdv", Platoon(0, 2, "add"), Platoon(2, 0, "replace"), Platoon(1, 1, "add")], ids=str)
def test_each_zero_width_node_is_the_delayed_homogeneous_model(key):
    # ExpectedSubsystem does not short-circuit a zero-width population: its one node goes through
    # the vectorized linearization and the members path of the delayed builder
    setup = TrafficSetup(delays=DELAYS).with_drivers({"alpha": Uniform(0.6, 0.6), "beta": Fixed((0.9,))})
    expected = ExpectedSubsystem(setup, key)
    reference = delayed_subsystem_model(TrafficSetup(delays=DELAYS), key)
    assert expected.weights.size == 1 and type(expected.responses[0]) is type(reference)
    mean, se = expected.log_moments(OMEGA)
    assert np.max(np.abs(mean - np.log(np.abs(reference.frequency_response(OMEGA))))) < 1e-12 and not se.any()
    assert expected.spectral_abscissa == pytest.approx(reference.spectral_abscissa, abs=1e-9)
    assert expected.low_frequency_coefficient == pytest.approx(reference.low_frequency_coefficient, abs=1e-9)


def test_a_zero_width_population_off_nominal_is_the_delayed_flow_of_those_drivers():
    # CACC forms no platoon: the flow of alpha = 0.5 drivers is exactly the homogeneous one
    delays = Delays(hdv=0.4, cav=0.2)
    zero = StringStabilityAnalysis(Topology.cacc(), TrafficSetup(delays=delays).with_drivers({"alpha": Fixed((0.5,))}))
    homogeneous = StringStabilityAnalysis(Topology.cacc(), TrafficSetup(hdv=ovm(alpha=0.5), delays=delays))
    assert np.max(np.abs(zero.spectra.logs - homogeneous.spectra.logs)) < 1e-12
    assert zero.critical_penetration().critical == homogeneous.critical_penetration().critical


@pytest.mark.slow
def test_monte_carlo_agrees_with_quadrature_within_its_standard_error_with_delays():
    distributions = {"alpha": Uniform(0.5, 0.7), "beta": Uniform(0.8, 1.0)}
    key = Platoon(0, 1, "add")
    setup = TrafficSetup(delays=DELAYS)
    exact = ExpectedSubsystem(setup.with_drivers(distributions, nodes=5), key)
    sampled = ExpectedSubsystem(setup.with_drivers(distributions, max_nodes=1, samples=200, seed=4), key)
    assert (exact.method, sampled.method) == ("quadrature", "monte carlo")
    mean_q, _ = exact.log_moments(OMEGA)
    mean_mc, se_mc = sampled.log_moments(OMEGA)
    assert (se_mc > 0).all() and np.all(np.abs(mean_mc - mean_q) <= 3.0 * se_mc)
    assert abs(sampled.low_frequency_coefficient - exact.low_frequency_coefficient) <= 3.0 * sampled.coefficient_se


def test_a_reaction_time_past_some_drivers_limit_makes_the_kind_unstable():
    tau = 0.7
    setup = TrafficSetup(delays=Delays(hdv=tau)).with_drivers({"alpha": Uniform(0.3, 1.5)}, nodes=6)
    expected = ExpectedSubsystem(setup, "hdv")
    # closed form: s^2 + (a2 s + a1) e^{-s tau} first has a root j w, w^4 = a2^2 w^2 + a1^2, at
    # tau_c = atan2(a2 w, a1) / w (OVM at v* = 15: a1 = alpha pi / 2, a2 = alpha + beta)
    alpha = setup.drivers.driver_nodes()[0]["alpha"]
    a1, a2 = alpha * np.pi / 2, alpha + 0.9
    w = np.sqrt((a2**2 + np.sqrt(a2**4 + 4 * a1**2)) / 2)
    unstable = tau > np.arctan2(a2 * w, a1) / w
    assert unstable.any() and not unstable.all()
    assert np.array_equal(expected.abscissae >= 0, unstable)
    assert expected.unstable_fraction == pytest.approx(float(expected.weights[unstable].sum()))
    result = StringStabilityAnalysis(Topology.cacc(), setup).at(0.2)
    assert not result.string_stable and "hdv" in result.unstable_subsystems


@pytest.mark.slow
def test_a_delayed_deep_lcc_string_is_the_product_of_each_vehicles_closed_form():
    cav = [0, 0, 1, 0, 0, 0, 1, 0, 0, 0]  # two CACC vehicles among the eight DeeP-LCC drivers
    nominal = ovm().values
    params = {n: np.array(values[:2] + [nominal[n]] + values[2:5] + [nominal[n]] + values[5:], dtype=float)
              for n, values in DEEP_LCC.items()}
    delays = Delays(hdv=0.4, cav=0.2)
    setup = TrafficSetup(delays=delays)
    d = decompose(cav, Topology.cacc())
    ours = string_frequency_response(d, OMEGA, setup, hdv_parameters=params)
    reference = np.ones(OMEGA.size, complex)
    for i, is_cav in enumerate(cav):
        if is_cav:
            reference *= _delayed_vehicle(setup.cav_linearization, delays.cav, OMEGA)
        else:
            lin = ovm(**{n: float(params[n][i]) for n in params}).linearize(15.0)
            reference *= _delayed_vehicle(lin, delays.hdv, OMEGA)
    assert np.max(np.abs(ours - reference) / np.abs(reference)) < 1e-10
    result = string_stability_of(d, setup, hdv_parameters=params)
    assert result.peak_db >= 20 * np.log10(np.abs(reference)).max() - 1e-9


@pytest.mark.slow
def test_delayed_platoon_segments_with_own_drivers_match_a_per_frequency_solve():
    cav = [1, 0, 0, 0, 0, 0, 1, 0]
    alpha = np.array([0.6, 0.45, 0.75, 0.6, 0.7, 0.5, 0.6, 0.4])
    setup = TrafficSetup(delays=DELAYS)
    d = decompose(cav, Topology.msl(3))
    ours = string_frequency_response(d, OMEGA, setup, hdv_parameters={"alpha": alpha})
    reference = np.ones(OMEGA.size, complex)
    for first, key in d.subsystems():
        if key == "hdv":
            reference *= _delayed_vehicle(ovm(alpha=float(alpha[first - 1])).linearize(15.0), DELAYS.hdv, OMEGA)
            continue
        lins = [ovm(alpha=float(alpha[first - 1 + i])).linearize(15.0) for i in range(key.size) if i != key.cav_index]
        K = setup.gain(setup.plant(key))  # nominal gains
        reference *= _delayed_platoon(key, lins, setup.hdv_linearization, K, DELAYS, OMEGA)
    assert np.max(np.abs(ours - reference) / np.abs(reference)) < 1e-10


def test_robust_box_with_delays_is_the_worst_delayed_homogeneous_rate():
    delays = Delays(hdv=0.3, cav=0.2)
    result = robust_critical_penetration(Topology.cacc(), TrafficSetup(delays=delays), percent=10,
                                         parameters=["alpha"], search=False)
    rates = [StringStabilityAnalysis(Topology.cacc(), TrafficSetup(hdv=ovm(alpha=a), delays=delays))
             .critical_penetration().critical for a in (0.54, 0.66)]
    assert result.critical == pytest.approx(max(rates), abs=1e-4)
    assert result.nominal_critical == StringStabilityAnalysis(
        Topology.cacc(), TrafficSetup(delays=delays)).critical_penetration().critical


# -- per-realization gains ----------------------------------------------------------------

@pytest.mark.parametrize("delays", [Delays(), DELAYS], ids=["no delay", "delays"])
def test_per_realization_gains_of_a_zero_width_population_are_the_nominal_gains(delays):
    key = Platoon(0, 3, "add")
    distributions = {"alpha": Uniform(0.6, 0.6)}
    own = ExpectedSubsystem(TrafficSetup(delays=delays).with_drivers(distributions, gains="per-realization"), key)
    nominal = ExpectedSubsystem(TrafficSetup(delays=delays).with_drivers(distributions), key)
    assert np.max(np.abs(own.log_moments(OMEGA)[0] - nominal.log_moments(OMEGA)[0])) < 1e-9


@pytest.mark.slow
def test_per_realization_gains_are_lqr_on_each_realizations_plant():
    import control

    setup = TrafficSetup().with_drivers({"alpha": Uniform(0.5, 0.7)}, nodes=2, gains="per-realization")
    key = Platoon(0, 2, "add")
    expected = ExpectedSubsystem(setup, key)
    alphas = setup.drivers.driver_nodes()[0]["alpha"]
    for p, (i, j) in enumerate([(i, j) for i in range(2) for j in range(2)]):
        members = [ovm(alpha=float(alphas[i])).linearize(15.0), ovm(alpha=float(alphas[j])).linearize(15.0)]
        plant = assemble(key, setup.hdv_linearization, members)
        K, _, _ = control.lqr(plant.A, plant.B, np.eye(plant.n_states), np.eye(1))  # Table I: Q = I, R = 1
        assert np.allclose(expected.responses[p].A, plant.A - plant.B @ K, atol=1e-8)


def test_per_realization_gains_on_an_mpf_platoon_give_the_homogeneous_flow_of_those_drivers():
    # under the "replace" law the CAV's own row has no HDV law, so a zero-width population at
    # alpha = 0.5 with per-realization gains is exactly the homogeneous flow of alpha = 0.5 drivers
    topology = Topology.mpf(3)
    own = StringStabilityAnalysis(topology, TrafficSetup().with_drivers({"alpha": Fixed((0.5,))}, gains="per-realization"))
    homogeneous = StringStabilityAnalysis(topology, TrafficSetup(hdv=ovm(alpha=0.5)))
    nominal = StringStabilityAnalysis(topology, TrafficSetup().with_drivers({"alpha": Fixed((0.5,))}))
    assert np.max(np.abs(own.spectra.logs - homogeneous.spectra.logs)) < 1e-9
    assert np.max(np.abs(nominal.spectra.logs - homogeneous.spectra.logs)) > 1e-3  # the option does act


def test_segment_models_with_per_realization_gains_design_each_platoon_on_its_drivers():
    cav = [1, 0, 0, 1, 0, 0]
    alpha = np.array([0.6, 0.45, 0.75, 0.6, 0.5, 0.7])
    setup = TrafficSetup(delays=DELAYS).with_drivers({"alpha": Uniform(0.5, 0.7)}, gains="per-realization")
    d = decompose(cav, Topology.msl(3))
    models = segment_models(d, setup, {"alpha": alpha})
    for first in (1, 4):
        key = Platoon(0, 2, "add")
        lins = [ovm(alpha=float(alpha[first])).linearize(15.0), ovm(alpha=float(alpha[first + 1])).linearize(15.0)]
        K = realization_gain(setup, key, lins)
        reference = _delayed_platoon(key, lins, setup.hdv_linearization, K, DELAYS, OMEGA)
        got = models[Segment(first, key)].frequency_response(OMEGA)
        assert np.max(np.abs(got - reference) / np.abs(reference)) < 1e-10


def test_per_realization_gains_refuse_costly_or_fixed_designs():
    distributions = {"alpha": Uniform(0.5, 0.7), "beta": Uniform(0.8, 1.0)}
    costly = TrafficSetup(design=HinfDesign()).with_drivers(distributions, gains="per-realization")
    with pytest.raises(ParameterError, match=r"per-realization gains: 81 designs of the platoon 0C2\+ with HinfDesign"):
        ExpectedSubsystem(costly, Platoon(0, 2, "add"))
    fixed = TrafficSetup().precomputed([Topology.msl(2)]).with_drivers(distributions, gains="per-realization")
    with pytest.raises(ParameterError, match="got a PrecomputedDesign"):
        ExpectedSubsystem(fixed, Platoon(0, 1, "add"))
    with pytest.raises(ParameterError, match="gains must be one of"):
        TrafficSetup().with_drivers(distributions, gains="own")


# -- command line -------------------------------------------------------------------------

def _cli(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.parametrize("command", [
    ["critical", "--topology", "MSL", "--mps", "3"],
    ["split", "--mps", "2"],
    ["critical-delay", "--topology", "MSL", "--mps", "2", "--penetration", "0.6", "--resolution", "0.05"],
], ids=lambda argv: argv[0])
def test_cli_zero_width_spread_with_a_delay_is_the_homogeneous_output(capsys, command):
    delay = [] if command[0] == "critical-delay" else ["--hdv-delay", "0.3"]
    code, out, _ = _cli(capsys, *command, *delay, "--json")
    code_zero, out_zero, _ = _cli(capsys, *command, *delay, "--hdv-spread", "alpha=0.6:0.6", "--json")
    assert code == code_zero == 0 and out == out_zero


@pytest.mark.slow
def test_cli_spread_with_a_delay_and_per_realization_gains(capsys):
    base = ["critical", "--topology", "MSL", "--mps", "2", "--hdv-delay", "0.3", "--hdv-spread", "alpha=0.5:0.7", "--json"]
    code, out, _ = _cli(capsys, *base)
    code_own, out_own, _ = _cli(capsys, *base, "--per-realization-gains")
    payload, own = json.loads(out), json.loads(out_own)
    assert code == code_own == 0 and payload["delays"]["hdv"] == 0.3
    setup = TrafficSetup(delays=Delays(hdv=0.3)).with_drivers({"alpha": Uniform(0.5, 0.7)}, gains="per-realization")
    assert own["critical_penetration"] == StringStabilityAnalysis(Topology.msl(2), setup).critical_penetration().critical
    assert own["critical_penetration"] != payload["critical_penetration"]
    code, out, _ = _cli(capsys, "stability", "--topology", "MPF", "--mps", "2", "--penetration", "0.5",
                        "--hdv-delay", "0.2", "--hdv-spread", "alpha=0.5:0.7", "--per-realization-gains", "--json")
    assert code == 0 and json.loads(out)["string_stable"] in (True, False)


def test_cli_per_realization_gains_without_drivers_is_one_line_exit_2(capsys):
    code, out, err = _cli(capsys, "critical", "--topology", "MSL", "--mps", "2", "--per-realization-gains")
    assert code == 2 and out == "" and err.count("\n") == 1
    assert err.startswith("symplatoon: error: --per-realization-gains: needs heterogeneous drivers")
