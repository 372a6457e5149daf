"""Topology objects: the decomposition rule and the mixture weights, checked independently.

- the weights' closed form against an exact brute-force count over every binary string of the
  window that decides a vehicle's fate (polynomials in p compared at exact rationals);
- the paper's eq. 16 at the two endpoints (MPF, MSL) and pure CACC;
- the decomposition against hand-written strings covering every boundary case.
"""

from __future__ import annotations

import itertools
from fractions import Fraction

import numpy as np
import pytest

from symplatoon.traffic.composition import Role, decompose, random_placement
from symplatoon.errors import ParameterError
from symplatoon.traffic.topology import Platoon, Topology

RATES = (Fraction(1, 7), Fraction(1, 2), Fraction(5, 6))
SPLITS = [(a, b) for a in range(8) for b in range(8) if 1 <= a + b <= 7]


def _polynomial(counts: dict, length: int, p: Fraction) -> Fraction:
    """``sum_k counts[k] p^k (1-p)^(length-k)``: the probability of strings with k CAVs among ``length``."""
    return sum((n * p**k * (1 - p) ** (length - k) for k, n in counts.items()), Fraction(0))


def _brute_force_cav(topology: Topology) -> tuple[dict[tuple[int, int], dict[int, int]], int]:
    """How many strings of the decisive window give a CAV each sub-system (i, j), by number of CAVs.

    The window is the a + b vehicles ahead of the CAV and the b behind it; its fate depends on
    nothing further away, so a CAV is placed on both sides of the window (one further ahead
    claims its b first, one further behind claims nothing of ours).
    """
    a, b = topology.ahead, topology.behind
    out: dict[tuple[int, int], dict[int, int]] = {}
    for bits in itertools.product((0, 1), repeat=a + 2 * b):
        d = decompose([1, *bits[:a + b], 1, *bits[a + b:], 1], topology)
        match = np.flatnonzero(d.platoon_cav == a + b + 2)  # 1-based index of our CAV
        key = (0, 0) if match.size == 0 else (int(d.platoon_ahead[match[0]]), int(d.platoon_behind[match[0]]))
        out.setdefault(key, {}).setdefault(sum(bits), 0)
        out[key][sum(bits)] += 1
    return out, a + 2 * b


def _brute_force_hdv(topology: Topology) -> tuple[dict[int, int], int]:
    """How many strings of the b vehicles ahead of an HDV and the a behind it leave it independent."""
    a, b = topology.ahead, topology.behind
    out: dict[int, int] = {}
    for bits in itertools.product((0, 1), repeat=a + b):
        if decompose([1, *bits[:b], 0, *bits[b:], 1], topology).roles[b + 1] == Role.HDV:
            out[sum(bits)] = out.get(sum(bits), 0) + 1
    return out, a + b


@pytest.mark.slow
@pytest.mark.parametrize(("ahead", "behind"), SPLITS)
def test_weights_match_brute_force(ahead, behind):
    topology = Topology(ahead, behind, "add")
    count, length = _brute_force_cav(topology)
    hdv_count, hdv_length = _brute_force_hdv(topology)
    assert set(count) <= {(0, 0)} | {(s.ahead, s.behind) for s in topology.platoons}
    for p in RATES:
        w = topology.weights(float(p))
        assert w.cav == pytest.approx(float(p * _polynomial(count.get((0, 0), {}), length, p)), abs=1e-14)
        for shape, value in w.platoons.items():
            expected = p * _polynomial(count.get((shape.ahead, shape.behind), {}), length, p)
            assert value == pytest.approx(float(expected), abs=1e-14)
        assert w.hdv == pytest.approx(float((1 - p) * _polynomial(hdv_count, hdv_length, p)), abs=1e-14)
        assert w.expected_vehicles == pytest.approx(1.0, abs=1e-13)
        assert w.expected_cavs == pytest.approx(float(p), abs=1e-14)
        replace = Topology(ahead, behind, "replace").weights(float(p))  # the law does not move a weight
        assert list(replace.platoons.values()) == list(w.platoons.values()) and replace.hdv == w.hdv


@pytest.mark.parametrize("mps", [2, 3, 4, 7, 10])
@pytest.mark.parametrize("p", [0.0, 0.1, 0.35, 0.8, 1.0])
def test_endpoints_are_the_papers_eq16(mps, p):
    q = 1.0 - p
    for topology in (Topology.mpf(mps), Topology.msl(mps)):
        w = topology.weights(p)
        by_size = {shape.size: value for shape, value in w.platoons.items()}
        assert len(by_size) == mps - 1
        assert w.hdv == pytest.approx(q**mps, abs=1e-15) and w.cav == pytest.approx(p * p, abs=1e-15)
        for m in range(2, mps):
            assert by_size[m] == pytest.approx(p * p * q ** (m - 1), abs=1e-15)
        assert by_size[mps] == pytest.approx(p * q ** (mps - 1), abs=1e-15)
    cacc = Topology.cacc().weights(p)
    assert (cacc.hdv, cacc.cav, cacc.platoons) == (pytest.approx(q), pytest.approx(p), {})


@pytest.mark.parametrize(("cav", "topology", "expected"), [
    # MPF: HDVs ahead only; the head gap is claimable; adjacent CAVs; CAV at the head
    ("1001100", Topology.mpf(3), "CppPChh"),
    ("0001", Topology.mpf(3), "hppP"),
    ("11", Topology.mpf(4), "CC"),
    # MSL: HDVs behind only; the tail gap is claimable; a CAV at the end is independent
    ("0100011", Topology.msl(3), "hPpphCC"),
    ("1000", Topology.msl(5), "Pppp"),
    # LCC: the front CAV claims behind first, the rear one takes what is left ahead
    ("0010001", Topology.lcc(2, 1), "ppPpppP"),
    ("0100001", Topology.lcc(1, 1), "pPphhpP"),
    ("0100001", Topology.lcc(1, 2), "pPpphpP"),
    ("010010", Topology.lcc(1, 1, "add"), "pPppPp"),
    ("0110", Topology.lcc(1, 1), "pPPp"),
    ("1", Topology.lcc(2, 3), "C"),
    ("0000", Topology.lcc(2, 3), "hhhh"),
    ("1111", Topology.cacc(), "CCCC"),
])
def test_decomposition_boundary_cases(cav, topology, expected):
    d = decompose([int(c) for c in cav], topology)
    assert d.describe() == expected.replace(" ", "")
    # every platoon is consecutive, holds its CAV, and respects the slots
    for c, first, size, i, j in zip(d.platoon_cav, d.platoon_first, d.platoon_size, d.platoon_ahead, d.platoon_behind):
        assert first + i == c and size == i + j + 1 and i <= topology.ahead and j <= topology.behind
        assert d.roles[first - 1:first - 1 + size].tolist().count(Role.PLATOON_CAV) == 1


def test_decomposition_partitions_long_random_strings():
    rng = np.random.default_rng(4)
    for _ in range(30):
        topology = Topology(int(rng.integers(0, 4)), int(rng.integers(0, 4)), "add")
        cav = rng.random(int(rng.integers(1, 60))) < rng.random()
        d = decompose(cav, topology)
        firsts = [first for first, _ in d.subsystems()]
        sizes = [1 if key in ("hdv", "cav") else key.size for _, key in d.subsystems()]
        assert firsts == (np.cumsum([0] + sizes[:-1]) + 1).tolist()  # consecutive blocks covering 1..N
        assert sum(sizes) == cav.size
        assert ((d.roles == Role.CAV) | (d.roles == Role.PLATOON_CAV)).tolist() == cav.tolist()


def test_empirical_frequencies_approach_the_weights():
    topology = Topology.lcc(2, 3, "add")
    cav = random_placement(400_000, 0.3, seed=0, method="bernoulli")
    empirical = decompose(cav, topology).frequencies()
    w = topology.weights(0.3)
    assert empirical["hdv"] == pytest.approx(w.hdv, abs=3e-3)
    assert empirical["cav"] == pytest.approx(w.cav, abs=3e-3)
    for shape, value in w.platoons.items():
        assert empirical[shape] == pytest.approx(value, abs=3e-3)


def test_parse_and_names():
    assert Topology.parse("mpf", 4) == Topology(3, 0, "replace")
    assert Topology.parse("MSL", 4) == Topology(0, 3, "add")
    assert Topology.parse("LCC", ahead=3, behind=0, cav_law="replace").name == "MPF"
    assert Topology.parse("LCC", ahead=0, behind=3, cav_law="add") == Topology.msl(4)
    assert Topology(0, 0, "add") == Topology.cacc()
    assert str(Platoon(1, 2, "add")) == "1C2+"
    for bad, message in [(lambda: Topology.parse("XYZ", 4), "topology must be one of"),
                         (lambda: Topology.parse("MPF"), "needs the maximum platoon size"),
                         (lambda: Topology.parse("LCC", ahead=1), "needs ahead and behind"),
                         (lambda: Topology.parse("MSL", 4, ahead=1), "LCC topology only"),
                         (lambda: Topology(-1, 2), "ahead must be >= 0"),
                         (lambda: Topology(1, 2, "mix"), "cav_law must be one of"),
                         (lambda: Topology.lcc(0, 0), r"ahead \+ behind >= 1"),
                         (lambda: Topology.parse(Topology.mpf(4), 5), "mps must equal")]:
        with pytest.raises(ParameterError, match=message):
            bad()


@pytest.mark.parametrize(("args", "message"), [
    ((-1, 2, "add"), r"Platoon ahead must be >= 0; got -1"),
    ((1, -2, "replace"), r"Platoon behind must be >= 0; got -2"),
    ((0, 0, "add"), r"at least one HDV \(ahead \+ behind >= 1\); got ahead=0, behind=0"),
    ((1, 1, "mix"), r"Platoon cav_law must be one of \['replace', 'add'\]; got 'mix'"),
    ((1.5, 1, "add"), r"Platoon ahead must be an integer; got 1.5"),
])
def test_platoon_is_checked_when_built(args, message):
    """Issue 18.6: Platoon(-1, 2, "add") used to construct and fail only in assemble."""
    with pytest.raises(ParameterError, match=message):
        Platoon(*args)
    with pytest.raises(ParameterError, match=message.replace("Platoon ahead", "Platoon (ahead|behind)")):
        Platoon(1, 1, "add")._replace(**dict(zip(("ahead", "behind", "cav_law"), args)))


def test_platoon_stays_a_plain_tuple():
    shape = Platoon(np.int64(2), 1, "add")
    assert shape == (2, 1, "add") and type(shape.ahead) is int and hash(shape) == hash((2, 1, "add"))
    import pickle

    assert pickle.loads(pickle.dumps(shape)) == shape and repr(shape) == "Platoon(ahead=2, behind=1, cav_law='add')"
