"""Tiny delays: the rightmost roots of a retarded system tend to the delay-free spectrum as tau -> 0.

The systems are retarded, so their rightmost roots are continuous at tau = 0: for tau = 10^-k,
k = 1..300, the spectral abscissa must lie within ``C tau`` of the delay-free one (the first-order
shift; the measured C is below 0.8 for these systems) and, once ``C tau`` is below the distance to
the imaginary axis, give the same verdict. The delay-free references are computed independently
of the quasi-polynomial code: the OVM HDV's from its quadratic ``s^2 + a2 s + a1``, the platoons'
from the eigenvalues of their delay-free closed-loop matrices (an MPF platoon's from its diagonal
blocks, its triple HDV root being only good to eps^(1/3) in the full matrix), and a scalar
equation's from Lambert's W at every tau.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.special import lambertw

from symplatoon.cli import main
from symplatoon.traffic.responses import delayed_car_following
from symplatoon.traffic.delays import Delays
from symplatoon.traffic.responses import delayed_closed_loop
from symplatoon.linear.quasipolynomial import rightmost_roots, spectral_abscissa_delayed
from symplatoon.traffic.topology import Platoon

TAUS = [10.0 ** -k for k in range(1, 301)]
#: First-order shift of the abscissa per second of delay, an upper bound (measured: at most 0.8).
SLOPE = 2.0
#: Agreement at the smallest delays (the references are eigenvalues of small, well-conditioned blocks).
FLOOR = 1e-9


def _platoon(setup, key, kind):
    plant = setup.plant(key)
    K = setup.gain(plant)

    def model(tau):
        delays = {"hdv": Delays(hdv=tau), "cav": Delays(cav=tau),
                  "all": Delays(hdv=tau, cav=tau / 2, actuation=tau / 3)}[kind]
        return delayed_closed_loop(plant, K, delays)

    return model, plant.closed_loop_matrix(K)


def _hdv_reference(lin):
    a1, a2, _ = lin.alphas
    return float(np.roots([1.0, a2, a1]).real.max())


@pytest.fixture(scope="module")
def systems(paper_setup):
    """name -> (tau -> DelayedStateSpace, delay-free spectral abscissa)."""
    lin = paper_setup.hdv_linearization
    out = {"OVM HDV": (lambda tau: delayed_car_following(lin, tau), _hdv_reference(lin))}
    for name, key, kind in [("MSL(4) 0C3+, tau", Platoon(0, 3, "add"), "hdv"),
                            ("MSL(4) 0C3+, sigma", Platoon(0, 3, "add"), "cav"),
                            ("MSL(4) 1C2+, all three", Platoon(1, 2, "add"), "all"),
                            ("MPF(4) 3C0, tau", Platoon(3, 0, "replace"), "hdv")]:
        model, A = _platoon(paper_setup, key, kind)
        if key.ahead == 3:  # block triangular: three copies of the HDV, then the CAV's own 2 x 2 block
            reference = max(_hdv_reference(lin), float(np.linalg.eigvals(A[-2:, -2:]).real.max()))
        else:
            reference = float(np.linalg.eigvals(A).real.max())
        out[name] = (model, reference)
    return out


@pytest.mark.parametrize("name", ["OVM HDV", "MSL(4) 0C3+, tau", "MSL(4) 0C3+, sigma", "MSL(4) 1C2+, all three",
                                  "MPF(4) 3C0, tau"])
def test_the_spectral_abscissa_tends_to_the_delay_free_one(systems, name):
    model, reference = systems[name]
    assert reference < 0  # every system here is stable without delay
    # the model's terms at tau = 1, their delays scaled: one model built, 300 root searches
    unit = [(d, A) for d, A, _ in model(1.0).terms]
    for tau in TAUS:
        abscissa = spectral_abscissa_delayed([(d * tau, A) for d, A in unit])
        assert abs(abscissa - reference) <= SLOPE * tau + FLOOR, (name, tau, abscissa, reference)
        if SLOPE * tau < -reference:
            assert abscissa < 0, (name, tau, abscissa)
    for tau in (1e-12, 1e-300):  # and through the model itself
        assert abs(model(tau).spectral_abscissa - reference) <= FLOOR


def test_the_rightmost_roots_tend_to_the_delay_free_eigenvalues(paper_setup):
    """Not only the abscissa: every delay-free eigenvalue is continued by one root, and no other root is near."""
    model, A = _platoon(paper_setup, Platoon(0, 3, "add"), "all")
    eigenvalues = np.linalg.eigvals(A)
    upper = np.sort_complex(eigenvalues[eigenvalues.imag >= 0])
    unit = [(d, A) for d, A, _ in model(1.0).terms]
    for tau in TAUS[2:]:
        roots = rightmost_roots([(d * tau, A) for d, A in unit])
        near = roots[roots.real > -10.0]
        assert near.size == upper.size, (tau, roots)
        distance = np.abs(np.sort_complex(near) - upper)
        assert np.all(distance <= SLOPE * 10 * tau + FLOOR), (tau, distance)


@pytest.mark.parametrize("a, b", [(-0.5, -1.2), (0.4, -0.1)])
def test_scalar_roots_match_lambert_w_for_every_tiny_delay(a, b):
    """``x' = a x + b x(t - tau)``: the rightmost root is ``a + W_0(b tau e^{-a tau}) / tau``, stable or not."""
    for tau in TAUS:
        exact = a + lambertw(b * tau * np.exp(-a * tau)) / tau
        root = rightmost_roots([(0.0, [[a]]), (tau, [[b]])])[0]
        assert abs(root - exact) <= 1e-9 * max(1.0, abs(exact)), (a, b, tau, root, exact)
        if abs(b) * tau < 1e-3:
            assert (root.real < 0) == (a + b < 0)


def test_a_delay_below_the_smallest_double_gives_the_delay_free_roots():
    """5e-324 (subnormal): ``2 / tau`` overflows; the roots are still those of ``A0 + A1``."""
    A0, A1 = np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[0.0, 0.0], [-2.0, -0.5]])
    roots = rightmost_roots([(0.0, A0), (5e-324, A1)])
    exact = np.roots([1.0, 0.5, 2.0])
    assert np.allclose(roots, exact[exact.imag > 0], rtol=0, atol=1e-12)
    assert spectral_abscissa_delayed([(0.0, A0), (5e-324, A1)]) == pytest.approx(-0.25, abs=1e-12)


def test_moderate_delays_keep_only_true_roots(paper_setup):
    """A returned root satisfies the characteristic equation (the discretization's spurious eigenvalues,
    which the search used to return unrefined, are left out), and none is lost: the count to the right
    of a vertical line matches the argument principle."""
    from symplatoon.linear.quasipolynomial import characteristic_matrix, winding_number

    model, _ = _platoon(paper_setup, Platoon(0, 1, "add"), "cav")
    for tau in (0.05, 0.3, 1.0, 1.5):
        terms = [(d, A) for d, A, _ in model(tau).terms]
        roots = model(tau).rightmost_roots()
        smallest = np.linalg.svd(characteristic_matrix(terms, roots), compute_uv=False)[:, -1]
        assert np.all(smallest <= 1e-8 * (1.0 + np.abs(roots))), (tau, roots, smallest)
        # every root right of a line between the last two listed is listed (conjugates count twice)
        line = 0.5 * (roots[-1].real + roots[-2].real)
        found = sum(1 if r.imag == 0 else 2 for r in roots if r.real > line)
        assert winding_number(terms, (line, 5.0), (-60.0, 60.0), points=20000) == found, tau


# -- the command line, the cases of the issue ---------------------------------------------------

def _json(capsys, argv):
    assert main(argv + ["--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_critical_rate_with_a_tiny_delay_is_the_delay_free_one(capsys):
    """The delay-free MSL(4) rate is 0.2254 (README; tests/test_delays.py computes it on the command line)."""
    for option in ("--hdv-delay", "--cav-delay"):
        payload = _json(capsys, ["critical", "--topology", "MSL", "--mps", "4", option, "1e-12"])
        assert payload["critical_penetration"] == pytest.approx(0.2254, abs=1e-4), option
        assert not payload["unstable_subsystems"]


@pytest.mark.parametrize("tau", ["1e-300", "1e-30"])
def test_response_of_an_hdv_with_a_tiny_reaction_time(capsys, tau):
    payload = _json(capsys, ["response", "--subsystem", "hdv", "--hdv-delay", tau])
    assert payload["plant_stable"] and payload["spectral_abscissa"] == pytest.approx(-0.75, abs=1e-6)


def test_lcc_with_a_tiny_reaction_time(capsys):
    free = _json(capsys, ["lcc", "--ahead", "2", "--behind", "2"])
    tiny = _json(capsys, ["lcc", "--ahead", "2", "--behind", "2", "--hdv-delay", "1e-20"])
    # the delay-free value is the eigenvalue of a 5-fold root of the full matrix: good to about 1e-3
    assert tiny["plant_stable"] and tiny["spectral_abscissa"] == pytest.approx(free["spectral_abscissa"], abs=2e-3)
    assert tiny["spectral_abscissa"] == pytest.approx(-0.75, abs=1e-9)  # the HDVs' own root, -a2 / 2


def test_region_with_a_tiny_reaction_time(capsys):
    argv = ["region", "--ahead", "1", "--behind", "1", "--vary", "1", "--mu-range", "-2", "2", "--k-range", "-2", "2",
            "--step", "0.5"]
    free = _json(capsys, argv)
    tiny = _json(capsys, argv + ["--hdv-delay", "1e-20"])
    assert free["plant_stable_fraction"] > 0.5
    assert tiny["plant_stable_fraction"] == free["plant_stable_fraction"]
    assert tiny["magnitude_bounded_fraction"] == free["magnitude_bounded_fraction"]
    assert tiny["string_stable_fraction"] == free["string_stable_fraction"]
