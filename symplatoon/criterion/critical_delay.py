"""Critical delay: the largest reaction (or communication) delay that keeps a flow string stable.

At a topology, a penetration rate ``p`` and a traffic setup, the delay chosen by ``which``
(``"hdv"``: the human reaction time tau; ``"cav"``: the V2V delay sigma) is scanned upwards
from 0 in steps of ``step`` (at most ``max_delay``) until the verdict of the criterion (internal
stability of every sub-system included) turns unstable, then bisected until the bracket is no
wider than ``resolution``. The other delays stay those of the setup. The design is computed
once, on the delay-free model, and looked up afterwards. The verdict need not be monotone in
the delay: the result is the first loss of string stability on the scan, refined.

The answer is a bracket: ``critical`` is the largest delay verified string stable,
``unstable_delay`` the smallest verified not to be, and the loss lies between them. The
bracket is at most ``resolution`` wide, or one scan step when ``resolution`` is coarser: such a
resolution is not refused, the result states the bracket it leaves.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

from .._progress import progress_bar
from .._validation import penetration, real
from ..errors import ParameterError
from ..setup import TrafficSetup
from ..linear.frequency import FrequencyGrid
from .spectra import SubsystemKey, describe_unstable
from ..traffic.topology import Topology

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
        Largest delay verified string stable (the bracket's lower end); None when the flow is
        unstable at 0; ``max_delay`` when it is stable over the whole search.
    resolution, max_delay : float
        As requested.
    unstable_delay : float or None
        Smallest delay verified not string stable (the bracket's upper end, at most
        ``resolution`` or one scan step above ``critical``); 0 when unstable at 0; None when
        stable up to ``max_delay``.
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
    >>> bool(0 < result.uncertainty <= 0.01), result.to_dict()["bracket"] == [result.critical, result.unstable_delay]
    (True, True)
    """

    topology: Topology
    p: float
    which: str
    critical: float | None
    resolution: float
    max_delay: float
    reason: str = ""
    unstable_subsystems: dict[SubsystemKey, float] = field(default_factory=dict)
    unstable_delay: float | None = None

    @property
    def uncertainty(self) -> float | None:
        """Width of the bracket ``unstable_delay - critical``; None when either end is missing."""
        if self.critical is None or self.unstable_delay is None:
            return None
        return self.unstable_delay - self.critical

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary (keys ``critical_delay``, ``unstable_delay``, ``bracket``, ``uncertainty``)."""
        return {**self.topology.to_dict(), "p": self.p, "which": self.which, "critical_delay": self.critical,
                "unstable_delay": self.unstable_delay, "bracket": [self.critical, self.unstable_delay],
                "uncertainty": self.uncertainty, "resolution": self.resolution, "max_delay": self.max_delay,
                "reason": self.reason, "unstable_subsystems": {str(k): a for k, a in self.unstable_subsystems.items()}}


def critical_delay(topology: Topology, p: float, setup: TrafficSetup | None = None, *, which: str = "hdv",
                   max_delay: float = 3.0, step: float = 0.1, resolution: float = 1e-3,
                   frequency_grid: FrequencyGrid | None = None, progress: bool = False) -> CriticalDelay:
    """Largest delay ``which`` (tau or sigma) with a string-stable flow at ``(topology, p)`` (module docs).

    Parameters
    ----------
    topology : Topology
    p : float
        CAV penetration rate in [0, 1].
    setup : TrafficSetup, optional
        The other delays, the models and the design (default: the paper's setup).
    which : {"hdv", "cav"}
        The delay searched: the human reaction time tau or the V2V delay sigma.
    max_delay : float
        Search bound, s (> 0).
    step : float
        Scan step, s (> 0); a step larger than ``max_delay`` scans ``max_delay`` alone.
    resolution : float
        The bisection stops once the bracket is no wider (> 0); a value coarser than the scan
        step leaves the scan's bracket.
    frequency_grid : FrequencyGrid, optional
        The criterion's grid and tolerance (its defaults when omitted).
    progress : bool
        Draw a progress bar on stderr, one tick per verdict; its total is an upper bound (the
        scan may stop early).

    Examples
    --------
    The paper's OVM flow under MSL (M = 4) at 50 % CAVs (stable down to 22.5 % without
    delays) tolerates a human reaction time of about 0.47 s:

    >>> result = critical_delay(Topology.msl(4), 0.5, resolution=0.01)
    >>> round(result.critical, 2), result.which
    (0.47, 'hdv')
    >>> critical_delay(Topology.msl(4), 0.1).critical is None  # unstable without any delay
    True

    A bound below the scan step is searched, not skipped; a resolution coarser than the step
    leaves the scan's bracket, one step wide:

    >>> critical_delay(Topology.msl(4), 0.5, max_delay=1e-15).reason
    'string stable up to the search bound max_delay = 1e-15 s'
    >>> coarse = critical_delay(Topology.msl(4), 0.5, resolution=10.0)
    >>> round(coarse.critical, 6), round(coarse.unstable_delay, 6)
    (0.4, 0.5)
    """
    import math

    from .stability import StringStabilityAnalysis

    if not isinstance(topology, Topology):
        raise ParameterError(f"topology must be a Topology (e.g. Topology.msl(4)); got {topology!r}")
    if which not in WHICH:
        raise ParameterError(f"which must be one of {list(WHICH)}; got {which!r}")
    p = penetration(p)
    max_delay = real("max_delay", max_delay, low=0.0, low_open=True)
    step = min(real("step", step, low=0.0, low_open=True), max_delay)
    resolution = real("resolution", resolution, low=0.0, low_open=True)
    setup = TrafficSetup() if setup is None else setup
    if not isinstance(setup, TrafficSetup):
        raise ParameterError(f"setup must be a TrafficSetup; got {type(setup).__name__}")
    if topology.platoons:
        setup = setup.precomputed([topology])
    scans = math.ceil(max_delay / step - 1e-9)
    bisections = max(0, math.ceil(math.log2(step / resolution))) if resolution < step else 0

    with progress_bar(1 + scans + bisections, f"critical {which} delay", enabled=progress, unit="verdict") as tick:

        def verdict(delay: float) -> tuple[bool, dict[SubsystemKey, float]]:
            delays = dataclasses.replace(setup.delays, **{which: delay})
            result = StringStabilityAnalysis(topology, dataclasses.replace(setup, delays=delays),
                                             frequency_grid=frequency_grid).at(p)
            tick(1)
            return result.string_stable, result.unstable_subsystems

        stable, unstable = verdict(0.0)
        if not stable:
            reason = f"not string stable at {which} delay 0" + (f": {describe_unstable(unstable)}" if unstable else "")
            return CriticalDelay(topology, p, which, None, resolution, max_delay, reason, unstable, unstable_delay=0.0)
        low, high = 0.0, None
        for i in range(1, scans + 1):
            delay = min(i * step, max_delay)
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
            if not low < mid < high:
                break  # the bracket is as narrow as floating point allows
            ok, found = verdict(mid)
            if ok:
                low = mid
            else:
                high, unstable = mid, found
    internal = describe_unstable(unstable)
    reason = f"past it: {internal}" if internal else "past it the aggregate magnitude exceeds 0 dB"
    return CriticalDelay(topology, p, which, low, resolution, max_delay, reason, unstable, unstable_delay=high)
