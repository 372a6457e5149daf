"""Pade approximants on request: DelayedStateSpace.pade and ``response --pade N``."""

from __future__ import annotations

import json

import control
import numpy as np
import pytest

from symplatoon.cli import main
from symplatoon.criterion.subsystems import delayed_subsystem_model
from symplatoon.traffic.responses import delayed_car_following
from symplatoon.errors import ParameterError
from symplatoon.models import range_policy
from symplatoon.setup import TrafficSetup
from symplatoon.traffic.delays import Delays
from symplatoon.traffic.topology import Platoon

OMEGA = np.logspace(-3, np.log10(5.0), 600)


@pytest.fixture(scope="module")
def orosz():
    lin = range_policy(kappa=0.6, alpha=0.4, beta=0.25).linearize(15.0)
    return lin, delayed_car_following(lin, 0.6)


def test_the_error_falls_with_the_order(orosz):
    _, G = orosz
    exact = G.frequency_response(OMEGA)
    errors = [np.abs(G.pade(n).frequency_response(OMEGA) - exact).max() for n in range(1, 9)]
    assert all(b < a for a, b in zip(errors, errors[1:]))
    assert errors[-1] < 1e-6 and errors[0] > 1e-2
    assert G.pade(8).spectral_abscissa == pytest.approx(G.spectral_abscissa, abs=1e-9)


@pytest.mark.parametrize("order", [1, 3, 6])
def test_the_state_space_matches_control_pade_and_feedback(orosz, order):
    # dv/dt = P(s) [a1 s~ - a2 v~ + a3 v~_p], ds~/dt = v~_p - v~: a loop built with python-control alone
    lin, G = orosz
    a1, a2, a3 = lin.alphas
    s = control.tf("s")
    P = control.tf(*control.pade(0.6, order))
    forward = P / s  # law -> v
    loop = control.feedback(forward, a2 + a1 / s)  # law feeds back -(a2 + a1/s) v
    reference = loop * (a3 + a1 / s)  # the law's part driven by v_p
    expected = reference(1j * OMEGA)
    got = G.pade(order).frequency_response(OMEGA)
    np.testing.assert_allclose(got, expected, rtol=1e-9)
    assert G.pade(order).A.shape == (2 + order, 2 + order)  # one delayed row: order extra states


def test_a_platoon_with_several_delays():
    setup = TrafficSetup(delays=Delays(hdv=0.4, cav=0.2, actuation=0.1))
    model = delayed_subsystem_model(setup, Platoon(1, 2, "add"))
    exact = model.frequency_response(OMEGA)
    errors = [np.abs(model.pade(n).frequency_response(OMEGA) - exact).max() for n in (2, 4, 8)]
    assert errors[0] > errors[1] > errors[2] and errors[2] < 1e-8
    assert model.pade(8).spectral_abscissa == pytest.approx(model.spectral_abscissa, abs=1e-7)


def test_bad_orders_are_refused(orosz):
    _, G = orosz
    for order in (0, 13):
        with pytest.raises(ParameterError, match="order must be"):
            G.pade(order)


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


OROSZ = ["response", "--subsystem", "hdv", "--hdv", "range", "--hdv-param", "kappa=0.6", "--hdv-param", "alpha=0.4",
         "--hdv-param", "beta=0.25", "--hdv-delay", "0.6", "--json"]


def test_response_with_pade_reports_the_order(capsys):
    exact = json.loads(run(capsys, *OROSZ)[1])
    approx = json.loads(run(capsys, *OROSZ, "--pade", "8")[1])
    rough = json.loads(run(capsys, *OROSZ, "--pade", "1")[1])
    assert exact["pade_order"] is None and approx["pade_order"] == 8
    assert approx["peak_magnitude"] == pytest.approx(exact["peak_magnitude"], abs=1e-9)
    assert abs(rough["peak_magnitude"] - exact["peak_magnitude"]) > 1e-4


def test_a_bad_pade_order_is_one_line_and_exit_2(capsys):
    code, out, err = run(capsys, *OROSZ, "--pade", "0")
    assert code == 2 and out == "" and err.count("\n") == 1 and "--pade must be >= 1" in err


@pytest.mark.parametrize("tau", [1e-9, 1e-20, 1e-160, 1e-300])
def test_a_tiny_delay_gives_the_delay_free_pade_model(orosz, tau):
    """Below tau ||A|| = sqrt(eps) the realization would lose every digit (at 1e-20 a root at +4e4, at 1e-160
    an overflow): the delay adds no states and the model is the delay-free one, within tau ||A|| of exact."""
    import warnings

    lin, _ = orosz
    G = delayed_car_following(lin, tau)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        model = G.pade(6)
    assert model.A.shape == (2, 2)
    assert np.abs(model.frequency_response(OMEGA) - G.frequency_response(OMEGA)).max() < 1e-7
    assert model.spectral_abscissa == pytest.approx(G.delay_free.spectral_abscissa, abs=1e-12)


def test_a_small_but_resolvable_delay_keeps_its_states(orosz):
    lin, _ = orosz
    G = delayed_car_following(lin, 1e-6)
    model = G.pade(2)
    assert model.A.shape == (4, 4)
    assert np.abs(model.frequency_response(OMEGA) - G.frequency_response(OMEGA)).max() < 1e-8
