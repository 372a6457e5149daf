"""The time delays of a traffic setup: human reaction time, V2V communication delay, actuation delay.

**Delayed models.** A vehicle's kinematics ``ds~_i/dt = v~_{i-1} - v~_i`` carry no delay. Its
acceleration acts on delayed information:

- an HDV (Orosz's form): ``dv~_i/dt(t) = a1 s~_i(t - tau) - a2 v~_i(t - tau) + a3 v~_{i-1}(t - tau)``;
- the independent CAV (CACC) with ``sigma`` on the same three terms;
- a platoon's CAV: its feedback ``-K x`` on the *other* vehicles' states is delayed by
  ``sigma`` (V2V data), on its own two states by ``actuation``. Under the ``"add"`` law its
  HDV part ``a1 s~ - a2 v~ + a3 v~_ahead`` is delayed by ``tau``, like an HDV's: the
  additive law keeps the human-like base law and only adds the connected feedback, so it
  reacts to it as a human would (a modeling choice; with ``tau = sigma`` nothing depends on it).

Each sub-system becomes ``dx/dt = sum_k A_k x(t - tau_k) + sum_k H_k v~_p(t - tau_k)``,
``y = C x`` (:class:`~symplatoon.linear.delayed.DelayedStateSpace`), split row by row from the same block pattern as
the delay-free model (:func:`~symplatoon.traffic.plant.block_pattern`), so the HDV blocks are
written once. Its frequency response
``C (jw I - sum_k A_k e^{-jw tau_k})^-1 sum_k H_k e^{-jw tau_k}`` is exact (no Pade).

The designs are computed on the delay-free model and evaluated with the delays. With every
delay of a sub-system zero, :func:`~symplatoon.criterion.subsystems.delayed_subsystem_model` returns today's
:class:`~symplatoon.linear.state_space.StateSpaceResponse`, so zero delays reproduce every number bit
for bit.
"""

from __future__ import annotations

from dataclasses import dataclass

from .._validation import real
from ..errors import ParameterError

__all__ = ["Delays", "as_delays"]


@dataclass(frozen=True)
class Delays:
    """Delays of the traffic setup, s (all zero by default).

    Parameters
    ----------
    hdv : float
        Human reaction time ``tau`` (HDVs, and the HDV part of a CAV under the ``"add"`` law).
    cav : float
        Communication delay ``sigma`` (the independent CAV, and a platoon CAV's feedback on
        the other vehicles' states).
    actuation : float
        Delay of a platoon CAV's feedback on its own states.

    Examples
    --------
    >>> Delays(hdv=0.6).any, Delays().any
    (True, False)
    >>> Delays(cav=-0.1)
    Traceback (most recent call last):
    ...
    symplatoon.errors.ParameterError: cav delay must be >= 0; got -0.1
    """

    hdv: float = 0.0
    cav: float = 0.0
    actuation: float = 0.0

    def __post_init__(self) -> None:
        for name in ("hdv", "cav", "actuation"):
            object.__setattr__(self, name, real(f"{name} delay", getattr(self, name), low=0.0))

    @property
    def any(self) -> bool:
        """Whether some delay is positive."""
        return bool(self.hdv or self.cav or self.actuation)

    def to_dict(self) -> dict[str, float]:
        """``{"hdv": tau, "cav": sigma, "actuation": ...}``."""
        return {"hdv": self.hdv, "cav": self.cav, "actuation": self.actuation}


def as_delays(value: object, *, none_is_zero: bool = False) -> Delays:
    """``value`` checked to be a :class:`Delays` (``None`` is no delay when ``none_is_zero``).

    Examples
    --------
    >>> as_delays(None, none_is_zero=True), as_delays(Delays(hdv=0.6)).hdv
    (Delays(hdv=0.0, cav=0.0, actuation=0.0), 0.6)
    >>> as_delays(0.6)
    Traceback (most recent call last):
    ...
    symplatoon.errors.ParameterError: delays must be a Delays (e.g. Delays(hdv=0.6)); got float
    """
    if value is None and none_is_zero:
        return Delays()
    if not isinstance(value, Delays):
        raise ParameterError(f"delays must be a Delays (e.g. Delays(hdv=0.6)); got {type(value).__name__}")
    return value
