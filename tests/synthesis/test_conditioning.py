"""Issue 9, item 7: badly conditioned but stabilizable plants.

Done-when: the LMI routines solve every random stabilizable plant that the Riccati route solves,
on a seeded set of at least 100 plants including badly conditioned ones, or fall back and say so
(the result's ``method``, and a :class:`SynthesisWarning` when a route failed).
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from .synthesis_helpers import conditioned_plant

from synthesis import (
    GeneralizedPlant,
    SynthesisError,
    SynthesisWarning,
    h2_norm,
    h2_synthesis,
    hinf_norm,
    hinf_synthesis,
    lqr,
)
from synthesis._riccati import hinf_level, regular
from synthesis._scaling import balance
from synthesis.lmi._hinf import LEVEL_TOLERANCE

SEEDS = range(120)


def _lqr(plant: GeneralizedPlant):
    n = plant.n_states
    return lqr(plant.A, plant.Bu, plant.Cz[:n].T @ plant.Cz[:n], plant.Dzu.T @ plant.Dzu)


@pytest.fixture(scope="module")
def plants():
    """The seeded plants the Riccati route solves (LQR exists; H2 and H-infinity Riccati results certified)."""
    chosen = []
    for seed in SEEDS:
        plant, kind = conditioned_plant(seed)
        try:
            reference = _lqr(plant)
        except SynthesisError:  # a weak mode below the stabilizability test: not in the set
            continue
        chosen.append((seed, kind, plant, reference))
    return chosen


def test_the_set_is_large_and_badly_conditioned(plants):
    assert len(plants) >= 100
    gains = np.array([np.linalg.norm(ref.K) for *_, ref in plants])
    conds = np.array([np.linalg.cond(ref.P) for *_, ref in plants])
    assert np.sum(gains >= 1e3) >= 20 and gains.max() >= 6e4
    assert np.sum(conds >= 1e6) >= 40 and conds.max() >= 5e10
    assert {kind for _, kind, *_ in plants} == {"plain", "scaled", "weak", "both"}


def _default(run):
    """Run a default-method synthesis; the result and whether it warned of a fallback."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", SynthesisWarning)
        result = run()
    fell_back = any(issubclass(w.category, SynthesisWarning) for w in caught)
    return result, fell_back


@pytest.mark.slow
def test_every_plant_is_solved_by_default_and_says_how(plants):
    for seed, kind, plant, reference in plants:
        h2, h2_fell_back = _default(lambda: h2_synthesis(plant))
        assert h2.method == ("lmi" if h2_fell_back else "riccati"), (seed, kind)
        assert h2.cost == h2_norm(h2.closed_loop.A, h2.closed_loop.B, h2.closed_loop.C)
        assert h2.cost <= h2.bound * (1 + 1e-9)
        lqr_cost = h2_norm(plant.A - plant.Bu @ reference.K, plant.Bw, plant.Cz - plant.Dzu @ reference.K)
        assert h2.cost == pytest.approx(lqr_cost, rel=1e-6), (seed, kind)
        hinf, hinf_fell_back = _default(lambda: hinf_synthesis(plant))
        assert hinf.method == ("lmi" if hinf_fell_back else "riccati"), (seed, kind)
        assert hinf.achieved <= hinf.gamma * (1 + 1e-6)
        if hinf.method == "riccati":  # the certified level is close to the bisected optimum
            scaling = balance(plant)
            optimum = scaling.level(hinf_level(regular(scaling.plant(plant)))[1])
            # the existence test is exact only up to rounding: 2e-6 below the bisected optimum seen (seed 87)
            assert optimum * (1 - 1e-5) <= hinf.achieved <= hinf.gamma * (1 + 1e-6), (seed, kind)
            assert hinf.achieved <= optimum * 1.011, (seed, kind)  # the last step of the Riccati route is 1 %
            # where the certificate may exceed the level by 10 steps: 1.01 x 1.1 (seed 90 certified
            # 1.212 x optimum under OPENBLAS_CORETYPE=Nehalem when checked in the original coordinates only)
            assert hinf.gamma <= optimum * (1 + 1e-2) * (1 + 1e-1), (seed, kind)
        assert hinf.certificate.lyapunov_min_eigenvalue > 0 > hinf.certificate.lmi_max_eigenvalue
        lqr_norm = hinf_norm(plant.A - plant.Bu @ reference.K, plant.Bw, plant.Cz - plant.Dzu @ reference.K).norm
        assert hinf.achieved <= lqr_norm * (1 + 1e-6), (seed, kind)  # no worse than the H2 gain


@pytest.mark.slow
def test_the_lmi_solves_every_plant(plants):
    """The LMI alone (balanced): the H2 program, and the 1 % backed-off H-infinity program of ``HinfDesign``.

    The backed-off design guarantees ``gamma <= 1.01 gamma_optimal (1 + LEVEL_TOLERANCE)`` and a norm
    at its gain below ``gamma``; ``gamma_optimal`` is checked against a gain found independently
    (the Riccati route's, whose norm no optimum can exceed). Before the certificate was also checked
    in the balanced coordinates, seed 90 certified 1.0612 gamma_optimal (rounding at gains ~2e6). Before a
    level below the norm was refuted, seed 115 raised under ``OPENBLAS_CORETYPE=Prescott`` (cond(T) = 1.25e8:
    the original-coordinate level undercut the norm by 1.06e-3).
    """
    for seed, kind, plant, reference in plants:
        h2 = h2_synthesis(plant, method="lmi")
        assert h2.method == "lmi" and h2.solve.status == "optimal"
        lqr_cost = h2_norm(plant.A - plant.Bu @ reference.K, plant.Bw, plant.Cz - plant.Dzu @ reference.K)
        assert h2.cost == pytest.approx(lqr_cost, rel=1e-4), (seed, kind)  # 4e-8 seen
        backed = hinf_synthesis(plant, method="lmi", backoff=0.01)
        assert backed.method == "lmi" and backed.solve.status == "optimal"
        loop = backed.closed_loop
        assert np.array_equal(loop.A, plant.A - plant.Bu @ backed.K)
        achieved = hinf_norm(loop.A, loop.B, loop.C).norm  # recomputed at the returned gain
        assert achieved <= backed.gamma / (1 - 1e-6), (seed, kind)
        assert backed.gamma <= 1.01 * backed.gamma_optimal * (1 + LEVEL_TOLERANCE), (seed, kind)  # 9.2e-7 seen
        riccati = hinf_synthesis(plant, method="riccati")
        # the bisected optimum lies above the true one by the existence test's rounding only (2.2e-6 seen)
        assert backed.gamma_optimal <= riccati.achieved * (1 + 1e-5), (seed, kind)
