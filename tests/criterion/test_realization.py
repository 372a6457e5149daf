"""Platoon decomposition (Sec. II-A) of the paper's topologies, eq. 16 against empirical frequencies, and the
exact linear analysis of realizations (the general rule is checked in test_topology.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from symplatoon import ParameterError, Platoon, StringStabilityAnalysis, TrafficSetup
from symplatoon.traffic.composition import Role, decompose, random_placement
from symplatoon.criterion.realization import monte_carlo_stability, string_frequency_response, string_stability_of
from symplatoon.criterion.spectra import subsystem_model
from symplatoon.traffic.topology import Topology

MPF, MSL, CACC = Topology.mpf, Topology.msl, lambda mps: Topology.cacc()


def placement(text):
    """'hhChC' -> booleans (C = CAV)."""
    return [c == "C" for c in text]


# Legend of describe(): h independent HDV, p platoon HDV, C independent CAV, P platoon CAV.
@pytest.mark.parametrize("cars, family, mps, expected", [
    # MPF: a CAV takes up to M - 1 HDVs immediately ahead of it.
    ("hhChhhhChC", MPF, 2, "hpPhhhpPpP"),
    ("hhChhhhChC", MPF, 3, "ppPhhppPpP"),
    ("hhChhhhChC", MPF, 6, "ppPppppPpP"),
    ("ChhCCh", MPF, 4, "CppPCh"),  # vehicle 1 has no HDV ahead: independent; CAV behind a CAV: independent
    # MSL: a CAV takes up to M - 1 HDVs immediately behind it.
    ("hhChhhhChC", MSL, 2, "hhPphhhPpC"),
    ("hhChhhhChC", MSL, 3, "hhPpphhPpC"),
    ("hhChhhhChC", MSL, 6, "hhPppppPpC"),  # last vehicle CAV: independent
    ("ChhCCh", MSL, 4, "PppCPp"),  # CAV followed by a CAV: independent
    ("CCCC", MSL, 3, "CCCC"),
    ("hhhh", MPF, 3, "hhhh"),
    ("hhChC", CACC, 6, "hhChC"),
])
def test_hand_written_placements(cars, family, mps, expected):
    d = decompose(placement(cars), family(mps))
    assert d.describe() == expected
    assert d.platoon_size.max(initial=0) <= mps
    # the sub-systems partition 1..N into consecutive blocks
    firsts = [first for first, _ in d.subsystems()]
    sizes = [key.size if isinstance(key, Platoon) else 1 for _, key in d.subsystems()]
    assert firsts == list(np.cumsum([1] + sizes[:-1]))
    assert sum(sizes) == len(cars)


def test_platoon_members_and_cav_position():
    d = decompose(placement("hhhhChhhhhC"), Topology.mpf(3))
    assert (d.platoon_cav.tolist(), d.platoon_first.tolist(), d.platoon_size.tolist()) == ([5, 11], [3, 9], [3, 3])
    d = decompose(placement("hChhhhChh"), Topology.msl(4))  # the MSL CAV is the head of its platoon
    assert (d.platoon_cav.tolist(), d.platoon_first.tolist(), d.platoon_size.tolist()) == ([2, 7], [2, 7], [4, 3])
    assert d.counts() == {"hdv": 2, "cav": 0, Platoon(0, 1, "add"): 0, Platoon(0, 2, "add"): 1,
                          Platoon(0, 3, "add"): 1}
    assert d.roles[0] == Role.HDV and d.roles[1] == Role.PLATOON_CAV and d.roles[2] == Role.PLATOON_HDV


@pytest.mark.parametrize("family", [MPF, MSL])
@pytest.mark.parametrize("p, mps", [(0.2, 6), (0.5, 3), (0.35, 8)])
def test_eq16_matches_empirical_frequencies(family, p, mps):
    n = 400_000
    cav = random_placement(n, p, seed=12345, method="bernoulli")
    freq = decompose(cav, family(mps)).frequencies()
    w = family(mps).weights(p)
    expected = {"hdv": w.hdv, "cav": w.cav, **w.platoons}
    for key, value in expected.items():
        sigma = math.sqrt(value * (1 - value) / n)
        assert freq[key] == pytest.approx(value, abs=5 * sigma + 20 / n), key


def test_cacc_frequencies():
    cav = random_placement(10_000, 0.3, seed=1)
    assert decompose(cav, Topology.cacc()).frequencies() == {"hdv": 0.7, "cav": 0.3}


def test_random_placement_count_bernoulli_and_determinism():
    a = random_placement(100, 0.25, seed=3, n_runs=50)
    assert a.shape == (50, 100) and (a.sum(axis=1) == 25).all()
    assert np.array_equal(a, random_placement(100, 0.25, seed=3, n_runs=50))
    assert not np.array_equal(a, random_placement(100, 0.25, seed=4, n_runs=50))
    assert random_placement(10, 0.05, seed=0).sum() == 1  # round half up: 0.5 -> 1
    b = random_placement(100_000, 0.25, seed=np.random.default_rng(0), method="bernoulli")
    assert b.mean() == pytest.approx(0.25, abs=0.005)


@pytest.mark.parametrize("call", [
    lambda: random_placement(0, 0.2, seed=0),
    lambda: random_placement(10, 1.5, seed=0),
    lambda: random_placement(10, 0.5, seed=-1),
    lambda: random_placement(10, 0.5, seed=0, method="poisson"),
    lambda: decompose([], Topology.mpf(3)),
    lambda: decompose([0, 2, 1], Topology.mpf(3)),
    lambda: decompose([0, 1], "MPF"),
    lambda: string_stability_of([0, 1]),
])
def test_bad_input_raises_parameter_error(call):
    with pytest.raises(ParameterError):
        call()


def test_realization_product_equals_mean_field_when_counts_equal_expectations(paper_setup):
    """With exactly N p CAVs under CACC, the counts are the eq. 16 weights times N."""
    setup = TrafficSetup(n_vehicles=100)
    d = decompose(random_placement(100, 0.3, seed=0), Topology.cacc())
    exact = string_stability_of(d, setup)
    mean_field = StringStabilityAnalysis(Topology.cacc(), setup).at(0.3, refine=False)
    assert np.allclose(exact.magnitude_db, mean_field.magnitude_db, atol=1e-9)
    assert exact.string_stable == mean_field.string_stable


def test_string_response_is_product_of_subsystems(paper_setup):
    d = decompose(placement("hChhhCCh"), Topology.msl(3))
    omega = np.array([0.05, 0.3, 1.0])
    assert d.describe() == "hPpphCPp"
    g = {key: subsystem_model(paper_setup, key).frequency_response(omega)
         for key in ("hdv", "cav", Platoon(0, 1, "add"), Platoon(0, 2, "add"))}
    expected = g["hdv"] ** 2 * g[Platoon(0, 2, "add")] * g["cav"] * g[Platoon(0, 1, "add")]
    assert np.allclose(string_frequency_response(d, omega, paper_setup), expected, rtol=1e-12)


def test_all_hdv_string_peak_matches_closed_form():
    d = decompose(np.zeros(50, bool), Topology.mpf(4))
    result = string_stability_of(d, TrafficSetup(n_vehicles=50))
    a1, a2, a3 = 0.3 * math.pi, 1.5, 0.9
    w = np.logspace(-3, 1, 200001)
    closed = 50 * 10 * np.log10((a1**2 + (a3 * w) ** 2) / ((a1 - w**2) ** 2 + (a2 * w) ** 2))
    assert result.peak_db == pytest.approx(closed.max(), rel=1e-6)
    assert not result.string_stable and result.low_frequency_coefficient > 0


def test_monte_carlo_against_mean_field():
    setup = TrafficSetup(n_vehicles=1000)
    unstable = monte_carlo_stability(Topology.msl(6), 0.1, placements=40, seed=0, setup=setup)
    stable = monte_carlo_stability(Topology.msl(6), 0.3, placements=40, seed=0, setup=setup)
    assert not unstable.mean_field.string_stable and unstable.string_stable_fraction == 0.0
    assert stable.mean_field.string_stable and stable.string_stable_fraction > 0.5
    # the mean-field peak sits inside the Monte-Carlo distribution of exact peaks
    assert unstable.peaks_db.min() <= unstable.mean_field.peak_db <= unstable.peaks_db.max()
    summary = stable.to_dict()
    assert summary["placements"] == 40 and summary["mean_field_string_stable"] is True
