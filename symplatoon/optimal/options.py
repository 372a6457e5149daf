"""Settings of the criterion-optimal design (:class:`OptimizationOptions`) and the context that pins the BLAS
and OpenMP thread pools to one thread for its solves (:func:`single_threaded`).

The method the options steer (the NLP, the eigenvalue gate, the spacing policy, the uncertainty set, the searches
on p) is described in :mod:`symplatoon.optimal`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from .._validation import integer, real
from ..errors import ParameterError
from ..linear.frequency import FrequencyGrid

if TYPE_CHECKING:  # pragma: no cover
    from threadpoolctl import threadpool_limits

__all__ = ["DEFAULT_MAX_ACCELERATION_GAIN", "DEFAULT_MAX_TIME_GAP", "NLP_GRID", "SOLVERS", "SPACING_GRID", "OptimizationOptions", "single_threaded"]

#: NLP solvers of :class:`OptimizationOptions` (both get CasADi's exact derivatives).
SOLVERS: tuple[str, ...] = ("ipopt", "slsqp")
#: The NLP's default frequency grid: 120 frequencies from 1e-3 to 10 rad/s.
NLP_GRID = FrequencyGrid(omega_min=1e-3, omega_max=10.0, n_omega=120)
#: The spacing constraint's default frequency grid (w = 0 is always added): 40 frequencies from 1e-3 to 10 rad/s.
SPACING_GRID = FrequencyGrid(omega_min=1e-3, omega_max=10.0, n_omega=40)
#: Default bound on every vehicle's spacing peak, s: a common adaptive-cruise time-gap setting (ACC systems offer
#: settings of about 1 to 2 s; 2 s is also the "two-second rule" of driver training), loose enough to cost little
#: rate (MPF(4): 0.0044 without a bound, 0.021 at 2 s, 0.053 at 1 s; LQR 0.34). A human driver of the default OVM
#: has 0.64 s at w = 0 (0.81 s at its peak); LQR's platoons 0.81-1.39 s.
DEFAULT_MAX_TIME_GAP = 2.0
#: Default bound on the control effort, 1/s: per m/s of the lead's velocity oscillation, a CAV (and each vehicle
#: behind it) accelerates by at most 2 m/s^2 at any frequency, in every scenario: the acceleration limit of adaptive
#: cruise control (ISO 15622: 2 m/s^2) for a 1 m/s oscillation, and the simulator's default clip. LQR asks for at
#: most 0.92 delay-free and 1.75 with HDV delays of 0.3 s (M = 2..8), an HDV of the default OVM 0.95 (1.67 with the
#: delay); the criterion-optimal MSL(2) design without the bound asked for 5.7, and MSL(4)'s (H = 1.5 s, robust to
#: delays <= 0.3 s) for up to 12 under the delay, which collided in the simulator where LQR did not.
DEFAULT_MAX_ACCELERATION_GAIN = 2.0


def single_threaded() -> threadpool_limits:
    """A context that pins the BLAS and OpenMP thread pools to one thread (restored on exit).

    Loads scipy's LAPACK first (SLSQP's), so that its OpenBLAS is among the pinned libraries.
    :func:`~symplatoon.optimal.search.optimize_gains` and :class:`~symplatoon.optimal.nlp.CriterionProblem` run
    inside it, so their results do not depend on the thread count.

    Examples
    --------
    >>> from threadpoolctl import threadpool_info
    >>> with single_threaded():
    ...     {pool["num_threads"] for pool in threadpool_info() if pool["user_api"] == "blas"}
    {1}
    """
    import scipy.linalg  # noqa: F401  (loads scipy's OpenBLAS before the limits are set)
    import scipy.optimize  # noqa: F401
    from threadpoolctl import threadpool_limits

    return threadpool_limits(limits=1)


@dataclass(frozen=True)
class OptimizationOptions:
    """Settings of the criterion-optimal design.

    Parameters
    ----------
    margin : float
        Every platoon's closed loop must have spectral abscissa ``<= -margin`` (1/s), checked by
        the eigenvalues of ``A - B K`` (the hard gate); with an uncertainty set also in every scenario where the
        HDVs keep it (rightmost roots with delays, :meth:`~symplatoon.optimal.uncertainty.WorstCase.check`).
    routh_slack : float
        The NLP's Routh constraint asks for abscissa ``<= -margin (1 + routh_slack)``: room
        between the solver's solutions and the eigenvalue gate.
    frequency_grid : FrequencyGrid
        The NLP's logarithmic frequency grid (only :attr:`FrequencyGrid.omega`: 120 frequencies from
        1e-3 to 10 rad/s; the w -> 0 side is the analytic coefficient, at least 8 frequencies). The
        verification uses the criterion's own grid.
    gain_bound : float
        ``|K_ij| <= gain_bound``.
    target : float
        The NLP stops pushing once the normalized aggregate is ``<= -target`` everywhere
        (``t >= -target``): room for the dense verification.
    regularization : float
        ``rho`` of the objective ``t + rho |x - x0|^2`` (keeps each step near the previous gains).
    trust_region : float
        Each solve moves every gain entry by at most ``trust_region (1 + |x0_i|)``.
    resolution : float
        The search on p stops when its step is below this.
    max_solves : int
        NLP solves per search.
    starts : int
        Searches (1..6), each with its own first step (module documentation); the best is
        reported.
    exchange_rounds : int
        How often a peak missed by the NLP grid may be added to it at one trial rate.
    max_iter : int
        Solver iterations per solve.
    solver : {"ipopt", "slsqp"}
        The NLP solver: scipy's SLSQP (sequential quadratic programming, the default) on the
        CasADi functions of the NLP with their exact Jacobians, or IPOPT (interior point, through
        CasADi). SLSQP is the default because on the README's M = 2..8 table it never failed,
        reached a lower or equal rate in most rows and took a fraction of IPOPT's time.
    max_time_gap : float or None
        Bound ``H`` (s) on every vehicle's spacing peak (:func:`~symplatoon.optimal.spacing.spacing_peak`: the
        largest gap deviation per m/s of the lead's velocity deviation, over all frequencies) in every platoon
        shape, nominal and delay-free: a constraint of the NLP on :attr:`spacing_grid` (and w = 0), and a gate
        by the exact peak afterwards. Default 2 s (:data:`DEFAULT_MAX_TIME_GAP`); None: no spacing policy (the
        design before this option).
    time_gap_slack : float
        The NLP asks for peaks ``<= max_time_gap (1 - time_gap_slack)``: room between its grid and the exact gate.
    spacing_grid : FrequencyGrid
        The spacing constraint's frequencies (w = 0 added); a peak the exact check finds between them joins them.
        The acceleration bound uses the same frequencies.
    max_acceleration_gain : float or None
        Bound ``A`` (1/s) on the control effort: the largest acceleration of every platoon's CAV and of the vehicles
        behind it per m/s of the velocity of the vehicle ahead of the platoon, over every frequency
        (:func:`~symplatoon.optimal.spacing.acceleration_peak`), nominally and in every scenario of the uncertainty
        set: rows of the NLP on :attr:`spacing_grid`, and a gate by the exact peaks afterwards (as the time gap).
        Default 2 1/s (:data:`DEFAULT_MAX_ACCELERATION_GAIN`); None: no bound (the design before this option).
    robust_delay : float
        ``TAU`` (s): the rate must hold for every HDV reaction delay in ``[0, TAU]`` (the CAV's delays are the
        setup's). 0: the setup's CAV delays only.
    robust_percent : float or None
        Half-width (percent) of the box of HDV parameters of :class:`~symplatoon.criterion.robust.RobustAnalysis`
        (every parameter of the HDV model, every HDV the same point): the rate must hold over the box.
    delay_samples : int
        HDV delays of ``[0, TAU]`` the NLP starts with (equally spaced on :meth:`verification_delays`, both ends
        included); a delay of the verification grid where a candidate fails joins them.
    delay_step : float
        Largest step (s) of the verification grid of HDV delays (:meth:`verification_delays`).

    Examples
    --------
    >>> import dataclasses
    >>> coarse = OptimizationOptions(frequency_grid=dataclasses.replace(NLP_GRID, n_omega=60))
    >>> OptimizationOptions().margin, coarse.omega.size, bool(coarse.omega[-1] == NLP_GRID.omega_max)
    (0.1, 60, True)
    >>> OptimizationOptions(solver="cobyla")
    Traceback (most recent call last):
    ...
    symplatoon.errors.ParameterError: solver must be one of ['ipopt', 'slsqp']; got 'cobyla'
    >>> OptimizationOptions(margin=0.0)
    Traceback (most recent call last):
    ...
    symplatoon.errors.ParameterError: margin must be > 0; got 0
    >>> OptimizationOptions().max_time_gap, OptimizationOptions(max_time_gap=None).uncertain
    (2.0, False)
    >>> OptimizationOptions(max_time_gap=0.0)
    Traceback (most recent call last):
    ...
    symplatoon.errors.ParameterError: max_time_gap must be > 0; got 0
    """

    margin: float = 0.1
    routh_slack: float = 1e-3
    frequency_grid: FrequencyGrid = NLP_GRID
    gain_bound: float = 100.0
    target: float = 0.01
    regularization: float = 1e-3
    trust_region: float = 0.5
    resolution: float = 1e-3
    max_solves: int = 40
    starts: int = 3
    exchange_rounds: int = 2
    max_iter: int = 300
    solver: str = "slsqp"
    max_time_gap: float | None = DEFAULT_MAX_TIME_GAP
    time_gap_slack: float = 1e-3
    spacing_grid: FrequencyGrid = SPACING_GRID
    max_acceleration_gain: float | None = DEFAULT_MAX_ACCELERATION_GAIN
    robust_delay: float = 0.0
    robust_percent: float | None = None
    delay_samples: int = 3
    delay_step: float = 0.05

    def __post_init__(self) -> None:
        if self.solver not in SOLVERS:
            raise ParameterError(f"solver must be one of {list(SOLVERS)}; got {self.solver!r}")
        object.__setattr__(self, "margin", real("margin", self.margin, low=0.0, low_open=True))
        if not isinstance(self.frequency_grid, FrequencyGrid):
            raise ParameterError(f"frequency_grid must be a FrequencyGrid; got {type(self.frequency_grid).__name__}")
        integer("frequency_grid.n_omega", self.frequency_grid.n_omega, low=8)
        for name in ("gain_bound", "target", "trust_region"):
            object.__setattr__(self, name, real(name, getattr(self, name), low=0.0, low_open=True))
        object.__setattr__(self, "regularization", real("regularization", self.regularization, low=0.0))
        object.__setattr__(self, "max_solves", integer("max_solves", self.max_solves, low=1))
        object.__setattr__(self, "starts", integer("starts", self.starts, low=1, high=6))
        object.__setattr__(self, "routh_slack", real("routh_slack", self.routh_slack, low=0.0, high=1.0))
        object.__setattr__(self, "resolution", real("resolution", self.resolution, low=0.0, low_open=True, high=0.5))
        object.__setattr__(self, "exchange_rounds", integer("exchange_rounds", self.exchange_rounds, low=0))
        object.__setattr__(self, "max_iter", integer("max_iter", self.max_iter, low=1))
        if self.max_time_gap is not None:
            object.__setattr__(self, "max_time_gap", real("max_time_gap", self.max_time_gap, low=0.0, low_open=True))
        object.__setattr__(self, "time_gap_slack", real("time_gap_slack", self.time_gap_slack, low=0.0, high=0.5))
        if self.max_acceleration_gain is not None:
            object.__setattr__(self, "max_acceleration_gain", real("max_acceleration_gain", self.max_acceleration_gain,
                                                                   low=0.0, low_open=True))
        if not isinstance(self.spacing_grid, FrequencyGrid):
            raise ParameterError(f"spacing_grid must be a FrequencyGrid; got {type(self.spacing_grid).__name__}")
        object.__setattr__(self, "robust_delay", real("robust_delay", self.robust_delay, low=0.0))
        if self.robust_percent is not None:
            object.__setattr__(self, "robust_percent", real("robust_percent", self.robust_percent, low=0.0,
                                                            low_open=True, high=100.0, high_open=True))
        object.__setattr__(self, "delay_samples", integer("delay_samples", self.delay_samples, low=2))
        object.__setattr__(self, "delay_step", real("delay_step", self.delay_step, low=0.0, low_open=True))

    @property
    def omega(self) -> NDArray[np.float64]:
        """The NLP's grid, rad/s (``frequency_grid.omega``)."""
        return self.frequency_grid.omega

    @property
    def uncertain(self) -> bool:
        """Whether the rate must hold over an uncertainty set (HDV delays or a parameter box)."""
        return bool(self.robust_delay) or self.robust_percent is not None

    def verification_delays(self) -> tuple[float, ...]:
        """The HDV delays (s) the verified worst case is taken over: ``[0, TAU]`` in ``n`` equal steps of at most
        :attr:`delay_step` (``n >= 6``), rounded to 1e-12 s; ``(0.0,)`` without :attr:`robust_delay`.

        Examples
        --------
        >>> OptimizationOptions(robust_delay=0.3).verification_delays()
        (0.0, 0.05, 0.1, 0.15, 0.2, 0.25, 0.3)
        >>> OptimizationOptions(robust_delay=0.3).nlp_delays(), OptimizationOptions().verification_delays()
        ((0.0, 0.15, 0.3), (0.0,))
        """
        if not self.robust_delay:
            return (0.0,)
        steps = max(6, math.ceil(self.robust_delay / self.delay_step - 1e-9))
        return tuple(round(self.robust_delay * i / steps, 12) for i in range(steps + 1))

    def nlp_delays(self) -> tuple[float, ...]:
        """The HDV delays the NLP starts with: :attr:`delay_samples` of :meth:`verification_delays`, equally spaced."""
        grid = self.verification_delays()
        picks = np.unique(np.round(np.linspace(0, len(grid) - 1, min(self.delay_samples, len(grid)))).astype(int))
        return tuple(grid[i] for i in picks)

    def first_steps(self) -> tuple[float, ...]:
        """First step of each search as a fraction of the starting rate: ``1 - 0.75 * 2^(-i / starts)``.

        Examples
        --------
        >>> [round(f, 3) for f in OptimizationOptions(starts=3).first_steps()]
        [0.25, 0.405, 0.528]
        """
        return tuple(1.0 - 0.75 * 2.0 ** (-i / self.starts) for i in range(self.starts))
