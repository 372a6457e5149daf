"""The criterion on the chain route against the same criterion on the Hessenberg sweep and the dense solve.

:class:`SubsystemSpectra` evaluates every sub-system that is a chain in one batch
(:mod:`symplatoon.linear.chain`); here the same spectra are built from models that only answer
through the routes the package used before (``"hessenberg"`` delay-free, ``"solve"`` with
delays), and the log-magnitudes, the critical rates and their peaks must agree.
"""

from __future__ import annotations

import numpy as np
import pytest

from symplatoon.criterion.spectra import SubsystemSpectra, subsystem_model
from symplatoon.criterion.stability import StringStabilityAnalysis
from symplatoon.linear.state_space import StateSpaceResponse
from symplatoon.setup import TrafficSetup
from symplatoon.traffic.delays import Delays
from symplatoon.traffic.topology import Topology


class OldRoute:
    """A sub-system model whose frequency response is the Hessenberg sweep (or the dense solve with delays)."""

    def __init__(self, model):
        self.model = model
        self.spectral_abscissa = model.spectral_abscissa
        self.low_frequency_coefficient = model.low_frequency_coefficient
        self.method = "hessenberg" if isinstance(model, StateSpaceResponse) else "solve"

    def frequency_response(self, omega):
        return self.model.frequency_response(omega, method=self.method)


CASES = [(Topology.msl(8), Delays()), (Topology.mpf(8), Delays()), (Topology.lcc(1, 2, "add"), Delays()),
         (Topology.lcc(2, 1, "replace"), Delays()), (Topology.msl(6), Delays(hdv=0.3, cav=0.1)),
         (Topology.mpf(5), Delays(hdv=0.2, cav=0.1, actuation=0.05))]


@pytest.mark.parametrize("topology, delays", CASES, ids=lambda c: getattr(c, "label", str(c)))
def test_critical_rates_and_magnitudes_agree_with_the_old_routes(topology, delays):
    setup = TrafficSetup(delays=delays)
    keys = topology.subsystems()
    chain = SubsystemSpectra(setup, keys)
    assert chain._chain_batch(tuple(range(len(keys)))) is not None  # every kind is a chain
    old = SubsystemSpectra(setup, keys, models={k: OldRoute(subsystem_model(setup, k)) for k in keys})
    assert np.abs(chain.logs - old.logs).max() < 1e-10
    new_rate = StringStabilityAnalysis(topology, setup, spectra=chain).critical_penetration()
    old_rate = StringStabilityAnalysis(topology, setup, spectra=old).critical_penetration()
    assert (new_rate.critical, new_rate.grid_critical, new_rate.monotone) == (
        old_rate.critical, old_rate.grid_critical, old_rate.monotone)
    assert abs(new_rate.peak_db_at_critical - old_rate.peak_db_at_critical) < 1e-9


def test_active_kinds_only():
    setup = TrafficSetup()
    spectra = SubsystemSpectra(setup, Topology.msl(6).subsystems())
    omega = np.array([[0.1, 0.3, 0.45], [1.0, 2.0, 3.0]])
    full, _ = spectra.log_moments(omega)
    active = np.zeros(len(spectra.keys), dtype=bool)
    active[[0, 3, 5]] = True
    part, se = spectra.log_moments(omega, active=active)
    assert part.shape == full.shape == (len(spectra.keys), 2, 3)
    assert np.abs(part[active] - full[active]).max() < 1e-14
    assert not part[~active].any() and not se.any()
