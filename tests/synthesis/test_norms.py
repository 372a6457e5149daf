"""H-infinity and H2 norms against python-control (slycot AB13DD), a dense sweep and closed forms."""

from __future__ import annotations

import control
import numpy as np
import pytest

from synthesis import ArgumentError, NotStableError, h2_norm, hinf_norm, max_singular_value

from symplatoon.design.lqr import LQRDesign
from symplatoon.traffic.plant import assemble
from symplatoon.traffic.topology import Topology
from symplatoon.traffic.responses import closed_loop

from .synthesis_helpers import random_stable

SWEEP = np.concatenate([[0.0], np.logspace(-4, 3, 3000)])


def _random_systems(count: int, seed: int):
    rng = np.random.default_rng(seed)
    for _ in range(count):
        n, m, p = int(rng.integers(1, 9)), int(rng.integers(1, 4)), int(rng.integers(1, 4))
        yield random_stable(rng, n, m, p, feedthrough=bool(rng.random() < 0.4))


@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 1])
def test_random_systems_agree_with_slycot_and_sweep(seed):
    for A, B, C, D in _random_systems(110, seed):
        result = hinf_norm(A, B, C, D)
        reference, _ = control.linfnorm(control.ss(A, B, C, D))
        assert result.norm == pytest.approx(reference, rel=1e-6)
        sweep = max_singular_value(A, B, C, D, omega=SWEEP).max()
        assert sweep <= result.norm * (1 + 1e-9)  # a lower bound never exceeds the norm
        at_peak = max_singular_value(A, B, C, D, omega=[result.peak_frequency])[0]
        assert at_peak == pytest.approx(result.norm, rel=1e-12)  # the norm is a value of sigma_max
        if not D.any():
            assert h2_norm(A, B, C) == pytest.approx(control.norm(control.ss(A, B, C, D), p=2), rel=1e-6)


@pytest.mark.parametrize("topology", ["MPF", "MSL"])
def test_platoon_closed_loops(topology, paper_lin):
    """MPF keeps repeated, defective HDV eigenvalues: the Hamiltonian iteration must not care."""
    for m in range(2, 9):
        plant = assemble(Topology.parse(topology, m), paper_lin)
        loop = closed_loop(plant, LQRDesign()(plant))
        result = hinf_norm(loop.A, loop.H, loop.C)
        reference, _ = control.linfnorm(loop.to_control())
        assert result.norm == pytest.approx(reference, rel=1e-6)
        assert result.norm >= 1.0 - 1e-12  # G_m(0) = 1
        sweep = np.abs(loop.frequency_response(SWEEP)).max()
        assert sweep <= result.norm * (1 + 1e-9)
        assert sweep >= result.norm * (1 - 1e-4)
        assert h2_norm(loop.A, loop.H, loop.C) == pytest.approx(
            control.norm(loop.to_control(), p=2), rel=1e-6)


def test_closed_forms():
    # 1/(s + a): H-inf 1/a at w = 0, H2 1/sqrt(2a)
    result = hinf_norm(-4.0, 1.0, 1.0)
    assert (result.norm, result.peak_frequency) == (pytest.approx(0.25), 0.0)
    assert h2_norm(-4.0, 1.0, 1.0) == pytest.approx(1 / np.sqrt(8.0))
    # resonance 1/(s^2 + 2 zeta s + 1): peak 1/(2 zeta sqrt(1 - zeta^2)) at sqrt(1 - 2 zeta^2)
    zeta = 0.05
    result = hinf_norm([[0, 1], [-1, -2 * zeta]], [[0], [1]], [[1, 0]])
    assert result.norm == pytest.approx(1 / (2 * zeta * np.sqrt(1 - zeta**2)), rel=1e-9)
    assert result.peak_frequency == pytest.approx(np.sqrt(1 - 2 * zeta**2), rel=1e-6)
    # pure feedthrough dominates: peak at infinity
    result = hinf_norm(-1.0, 1.0, -0.1, 2.0)  # |2 - 0.1 / (1 + jw)| grows to 2
    assert result.norm == pytest.approx(2.0) and result.peak_frequency >= 1e3
    assert hinf_norm(-np.eye(2), np.zeros((2, 1)), np.ones((1, 2))).norm == 0.0


def test_unstable_and_bad_arguments():
    with pytest.raises(NotStableError, match="Hurwitz"):
        hinf_norm([[0.1]], [[1.0]], [[1.0]])
    with pytest.raises(NotStableError):
        h2_norm([[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0]], [[1.0, 0.0]])
    with pytest.raises(ArgumentError, match="tol"):
        hinf_norm(-1.0, 1.0, 1.0, tol=0.5)
    with pytest.raises(TypeError):
        hinf_norm(-1.0, 1.0, 1.0, None, 1e-8)  # type: ignore[misc]
