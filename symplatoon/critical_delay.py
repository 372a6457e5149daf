"""Critical delay: the largest reaction (or communication) delay that keeps a flow string stable.

At a topology, a penetration rate ``p`` and a traffic setup, the delay chosen by ``which``
(``"hdv"``: the human reaction time tau; ``"cav"``: the V2V delay sigma) is scanned upwards
from 0 in steps of ``step`` until the verdict of the criterion (internal stability of every
sub-system included) turns unstable, then bisected to ``resolution``. The other delays stay
those of the setup. The design is computed once, on the delay-free model, and looked up
afterwards. The verdict need not be monotone in the delay: the result is the first loss of
string stability on the scan, refined.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

from ._validation import penetration, real
from .errors import ParameterError
from .setup import TrafficSetup
from .spectra import CriterionOptions, SubsystemKey, describe_unstable
from .topology import Topology

__all__ = ["CriticalDelay", "critical_delay"]

WHICH = ("hdv", "cav")


@dataclass(frozen=True)
class CriticalDelay:
    """The largest delay of one kind for which a flow stays string stable.

    Attributes
    ----------
    topology : Topology
    p : float
    which : {"hdv", "cav"}
    critical : float or None
        Largest string-stable delay (to ``resolution``); None when the flow is unstable at 0;
        ``max_delay`` when it is stable over the whole search.
    resolution, max_delay : float
    reason : str
        Why ``critical`` is None or equals the search bound, or what made the flow unstable
        just past it (sub-systems that lost internal stability, or the magnitude).
    unstable_subsystems : dict
        Sub-systems not internally stable just past the critical delay.

    Examples
    --------
    >>> result = critical_delay(Topology.mpf(4), 0.6, which="cav", resolution=0.01)
    >>> round(result.critical, 2), result.to_dict()["critical_delay"] == result.critical
    (0.53, True)
    """

    topology: Topology
    p: float
    which: str
    critical: float | None
    resolution: float
    max_delay: float
    reason: str = ""
    unstable_subsystems: dict[SubsystemKey, float] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary (key ``critical_delay``)."""
        return {**self.topology.to_dict(), "p": self.p, "which": self.which, "critical_delay": self.critical,
                "resolution": self.resolution, "max_delay": self.max_delay, "reason": self.reason,
                "unstable_subsystems": {str(k): a for k, a in self.unstable_subsystems.items()}}


def critical_delay(topology: Topology, p: float, setup: TrafficSetup | None = None, *, which: str = "hdv",
                   max_delay: float = 3.0, step: float = 0.1, resolution: float = 1e-3,
                   options: CriterionOptions | None = None) -> CriticalDelay:
    """Largest delay ``which`` (tau or sigma) with a string-stable flow at ``(topology, p)`` (module docs).

    Examples
    --------
    The paper's OVM flow under MSL (M = 4) at 50 % CAVs (stable down to 22.5 % without
    delays) tolerates a human reaction time of about 0.47 s:

    >>> result = critical_delay(Topology.msl(4), 0.5, resolution=0.01)
    >>> round(result.critical, 2), result.which
    (0.47, 'hdv')
    >>> critical_delay(Topology.msl(4), 0.1).critical is None  # unstable without any delay
    True
    """
    from .stability import StringStabilityAnalysis

    if not isinstance(topology, Topology):
        raise ParameterError(f"topology must be a Topology (e.g. Topology.msl(4)); got {topology!r}")
    if which not in WHICH:
        raise ParameterError(f"which must be one of {list(WHICH)}; got {which!r}")
    p = penetration(p)
    max_delay = real("max_delay", max_delay, low=0.0, low_open=True)
    step = real("step", step, low=0.0, low_open=True, high=max_delay)
    resolution = real("resolution", resolution, low=0.0, low_open=True, high=step)
    setup = TrafficSetup() if setup is None else setup
    if not isinstance(setup, TrafficSetup):
        raise ParameterError(f"setup must be a TrafficSetup; got {type(setup).__name__}")
    if topology.platoons:
        setup = setup.precomputed([topology])

    def verdict(delay: float) -> tuple[bool, dict[SubsystemKey, float]]:
        delays = dataclasses.replace(setup.delays, **{which: delay})
        result = StringStabilityAnalysis(topology, dataclasses.replace(setup, delays=delays), options=options).at(p)
        return result.stable, result.unstable_subsystems

    stable, unstable = verdict(0.0)
    if not stable:
        reason = f"not string stable at {which} delay 0" + (f": {describe_unstable(unstable)}" if unstable else "")
        return CriticalDelay(topology, p, which, None, resolution, max_delay, reason, unstable)
    low, high = 0.0, None
    delay = 0.0
    while delay < max_delay:
        delay = min(delay + step, max_delay)
        stable, unstable = verdict(delay)
        if not stable:
            high = delay
            break
        low = delay
    if high is None:
        return CriticalDelay(topology, p, which, max_delay, resolution, max_delay,
                             f"string stable up to the search bound max_delay = {max_delay:g} s")
    while high - low > resolution:
        mid = 0.5 * (low + high)
        ok, found = verdict(mid)
        if ok:
            low = mid
        else:
            high, unstable = mid, found
    internal = describe_unstable(unstable)
    reason = f"past it: {internal}" if internal else "past it the aggregate magnitude exceeds 0 dB"
    return CriticalDelay(topology, p, which, round(low, 10), resolution, max_delay, reason, unstable)
