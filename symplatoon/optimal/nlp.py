"""Criterion-optimal platoon gains: the lowest critical penetration rate a topology can reach.

The existing designs (LQR, H2, H-infinity) optimise a proxy and only then ask whether the
mixed flow is string stable. Here the gains ``K_m`` of every platoon shape of a topology are
the decision variables of a nonlinear program (CasADi; solved by IPOPT or by scipy's SLSQP, both
with CasADi's exact derivatives) built on the criterion itself.

**Formulation.** At a fixed penetration rate ``p`` the mixture weights ``w_k(p)`` are
constants and the per-vehicle aggregate ``L(w) = sum_k w_k ln|G_k(jw)|`` must stay ``<= 0``.
Every ``G_k(jw) -> 1`` as ``w -> 0``, so ``L(w) ~ (sum_k w_k c_k / 2) w^2`` there; the NLP
therefore bounds the *normalised* aggregate

    l(w) = L(w) (1 + w^2) / w^2 <= t   on a frequency grid,   sum_k w_k c_k / 2 <= t   (its w -> 0 limit),

and minimises ``t`` (``t < 0``: string stable with room to spare). ``c_k`` is the exact
second-order coefficient of ``|G_k(jw)|^2 = 1 + c_k w^2 + ...`` (the criterion's analytic
low-frequency side), so no grid has to reach w = 0.

**Closed-form responses.** ``B`` has rank one, so with a reference gain ``K0`` (the LQR gain,
which always stabilises) and ``R0(s) = (sI - A + B K0)^-1`` the Sherman-Morrison formula gives

    G(s; K) = (C R0 H + dK alpha(s)) / (1 + dK R0 B),  alpha = (C R0 H) R0 B - (C R0 B) R0 H,  dK = K - K0,

a ratio of two affine functions of the gain: ``R0`` is solved once per frequency (numpy),
and CasADi differentiates the rest exactly. The Taylor coefficients of ``G`` at ``s = 0``
(hence ``c_k``) follow the same way from ``R0(s) = -(X + s X^2 + s^2 X^3 + ...)``,
``X = (A - B K0)^-1``.

**Internal stability with a margin.** The closed-loop characteristic polynomial
``det(sI - A + B K)`` is affine in ``K`` (rank-one update). Shifted to
``z = s + margin (1 + routh_slack)``, it is Hurwitz iff the first column of its Routh array is
positive; the NLP bounds that column (rows rescaled to unit norm, which keeps the signs and the
magnitudes finite) below by 0. The Routh column only steers the solver: near a degenerate
column (a leading entry at 0) a sign flip hides in a rescaled entry of size 1e-13, so no
tolerance on it means anything. The **hard gate** is the eigenvalues: a candidate is accepted
only if ``max Re eig(A - B K) <= -margin`` (numpy.linalg.eigvals, no tolerance) for every
platoon shape; the slack (relative 1e-3 by default) keeps the solutions off that boundary, so
rounding in the eigenvalues cannot decide it. The starting gains are a result only if they pass
the same gate.

**Search over p.** A step search down from the starting design's critical rate (first step a
quarter of it; the step halves after a trial that fails and grows by half after one that
succeeds, until it is below ``options.resolution``): at each trial ``p``
the NLP is solved (warm start from the best gains so far) and the gains are judged by the
ordinary criterion (:class:`~symplatoon.criterion.stability.StringStabilityAnalysis`, dense grid,
refinement, analytic low-frequency side). If the dense criterion finds a peak the NLP's grid
missed, that frequency joins the grid and the NLP is solved again. The reported rate is the
verified one: :meth:`StringStabilityAnalysis.critical_penetration` of the final gains.

**Several searches.** The search is local, and its last accepted trial decides the rate: a
search that lands one trial lower or higher gives a rate 25-50 % apart. ``options.starts``
searches run from the same starting gains with first steps ``1 - 0.75 * 2^(-i / starts)`` of the
starting rate (i = 0, 1, ...), so that their halving sequences of trial rates interleave over an
octave; the lowest verified rate is reported (ties: the earlier search), with every search's rate
and their spread.

**Determinism.** The same input gives the same gains, bit for bit, on any BLAS thread count:
everything of :func:`optimize_gains` (the problem data, numpy's solves and eigenvalues, SLSQP's
LAPACK calls in scipy, IPOPT's MUMPS/BLAS in CasADi, the criterion checks) runs with the BLAS and
OpenMP pools pinned to one thread (``threadpoolctl.threadpool_limits(1)``, restored afterwards);
CasADi's own function evaluations use no BLAS. The searches are deterministic by design (fixed
starts, no random numbers). Another CPU kernel (OpenBLAS picks one per processor) can still round
differently; the acceptance decisions keep their distance from rounding (the margin slack, the
criterion's own tolerances), and the spread of the searches says how much a different landing
moves the rate.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from .._validation import integer, real
from ..design.lmi import HinfDesign, StructuredHinfDesign
from ..design.lqr import LQRDesign
from ..design.precomputed import PrecomputedDesign
from ..errors import AnalysisError, ParameterError
from .._progress import progress_bar
from ..traffic.plant import PlatoonPlant
from ..setup import TrafficSetup
from ..traffic.topology import Platoon, Topology
from ..linear.state_space import spectral_abscissa

if TYPE_CHECKING:  # pragma: no cover
    import casadi
    from threadpoolctl import threadpool_limits

__all__ = ["SOLVERS", "STARTS", "OptimizationOptions", "CriterionProblem", "OptimizedGains", "optimize_gains", "plot_aggregate",
           "single_threaded", "spacing_peak"]

#: Starting designs of :func:`optimize_gains`.
STARTS: tuple[str, ...] = ("lqr", "hinf")
#: NLP solvers of :class:`OptimizationOptions` (both get CasADi's exact derivatives).
SOLVERS: tuple[str, ...] = ("ipopt", "slsqp")
#: IPOPT return statuses accepted as a solution.
_SUCCESS = ("Solve_Succeeded", "Solved_To_Acceptable_Level")
#: Largest Routh-column violation an SLSQP solution may keep (SLSQP holds constraints only to its tolerance);
#: a solver status only: the eigenvalue gate (:meth:`CriterionProblem.admissible`) decides acceptance.
_ROUTH_TOLERANCE = 1e-9


def single_threaded() -> threadpool_limits:
    """A context that pins the BLAS and OpenMP thread pools to one thread (restored on exit).

    Loads scipy's LAPACK first (SLSQP's), so that its OpenBLAS is among the pinned libraries.
    :func:`optimize_gains` and :class:`CriterionProblem` run inside it, so their results do not
    depend on the thread count.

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
        the eigenvalues of ``A - B K`` (the hard gate).
    routh_slack : float
        The NLP's Routh constraint asks for abscissa ``<= -margin (1 + routh_slack)``: room
        between the solver's solutions and the eigenvalue gate.
    omega_min, omega_max : float
        The NLP's logarithmic frequency grid, rad/s (the w -> 0 side is the analytic coefficient).
    n_omega : int
        Grid frequencies of the NLP (the verification uses the criterion's own grid).
    gain_bound : float
        ``|K_ij| <= gain_bound``.
    target : float
        The NLP stops pushing once the normalised aggregate is ``<= -target`` everywhere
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

    Examples
    --------
    >>> OptimizationOptions().margin, OptimizationOptions(n_omega=60).omega.size
    (0.1, 60)
    >>> OptimizationOptions(solver="cobyla")
    Traceback (most recent call last):
    ...
    symplatoon.errors.ParameterError: solver must be one of ['ipopt', 'slsqp']; got 'cobyla'
    >>> OptimizationOptions(margin=0.0)
    Traceback (most recent call last):
    ...
    symplatoon.errors.ParameterError: margin must be > 0; got 0
    """

    margin: float = 0.1
    routh_slack: float = 1e-3
    omega_min: float = 1e-3
    omega_max: float = 10.0
    n_omega: int = 120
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

    def __post_init__(self) -> None:
        if self.solver not in SOLVERS:
            raise ParameterError(f"solver must be one of {list(SOLVERS)}; got {self.solver!r}")
        object.__setattr__(self, "margin", real("margin", self.margin, low=0.0, low_open=True))
        low = real("omega_min", self.omega_min, low=0.0, low_open=True)
        object.__setattr__(self, "omega_min", low)
        object.__setattr__(self, "omega_max", real("omega_max", self.omega_max, low=low, low_open=True))
        object.__setattr__(self, "n_omega", integer("n_omega", self.n_omega, low=8))
        for name in ("gain_bound", "target", "trust_region"):
            object.__setattr__(self, name, real(name, getattr(self, name), low=0.0, low_open=True))
        object.__setattr__(self, "regularization", real("regularization", self.regularization, low=0.0))
        object.__setattr__(self, "max_solves", integer("max_solves", self.max_solves, low=1))
        object.__setattr__(self, "starts", integer("starts", self.starts, low=1, high=6))
        object.__setattr__(self, "routh_slack", real("routh_slack", self.routh_slack, low=0.0, high=1.0))
        object.__setattr__(self, "resolution", real("resolution", self.resolution, low=0.0, low_open=True, high=0.5))
        object.__setattr__(self, "exchange_rounds", integer("exchange_rounds", self.exchange_rounds, low=0))
        object.__setattr__(self, "max_iter", integer("max_iter", self.max_iter, low=1))

    @property
    def omega(self) -> NDArray[np.float64]:
        """The NLP's grid, rad/s."""
        return np.logspace(math.log10(self.omega_min), math.log10(self.omega_max), self.n_omega)

    def first_steps(self) -> tuple[float, ...]:
        """First step of each search as a fraction of the starting rate: ``1 - 0.75 * 2^(-i / starts)``.

        Examples
        --------
        >>> [round(f, 3) for f in OptimizationOptions(starts=3).first_steps()]
        [0.25, 0.405, 0.528]
        """
        return tuple(1.0 - 0.75 * 2.0 ** (-i / self.starts) for i in range(self.starts))


class _Shape:
    """Numeric data of one platoon around its reference gain: what makes ``G(jw; K)`` closed form."""

    def __init__(self, plant: PlatoonPlant, reference: NDArray[np.float64], mask: NDArray[np.bool_],
                 margin: float) -> None:
        self.plant, self.reference, self.mask = plant, reference.reshape(-1), mask.reshape(-1)
        A0 = plant.closed_loop_matrix(reference)
        n = plant.n_states
        self.A0, self.n = A0, n
        B, H, C = plant.B.reshape(n), plant.H.reshape(n), plant.C.reshape(n)
        self.B, self.H, self.C = B, H, C
        # Taylor series of R0(s) v = -(X + s X^2 + s^2 X^3) v, X = A0^-1
        rB, rH = [], []
        xB, xH = B.copy(), H.copy()
        for _ in range(3):
            xB, xH = np.linalg.solve(A0, xB), np.linalg.solve(A0, xH)
            rB.append(-xB)
            rH.append(-xH)
        a = [C @ r for r in rH]
        b = [C @ r for r in rB]
        self.taylor_num = [np.concatenate(([a[k]], sum(a[i] * rB[k - i] - b[i] * rH[k - i] for i in range(k + 1))))
                           for k in range(3)]
        self.taylor_den = [np.concatenate(([1.0 if k == 0 else 0.0], rB[k])) for k in range(3)]
        # characteristic polynomial det(sI - A0 + B dK) = p0 + sum_j dK_j (poly(A0 - B e_j') - p0), then s = z - margin
        p0 = np.real(np.poly(A0))
        basis = [p0] + [np.real(np.poly(A0 - np.outer(B, np.eye(n)[j]))) - p0 for j in range(n)]
        shift = [np.poly1d([1.0, -margin]) ** (n - i) for i in range(n + 1)]
        self.charpoly = np.array([_compose(c, shift) for c in basis])  # (n + 1, n + 1): rows p0, e_1..e_n

    def response_data(self, omega: NDArray[np.float64]) -> NDArray[np.complex128]:
        """Rows ``[C R0 H, alpha]`` (numerator) and ``[1, R0 B]`` (denominator) per frequency: (2, n + 1, F)."""
        n = self.n
        jw = 1j * omega[:, None, None] * np.eye(n) - self.A0
        X = np.linalg.solve(jw, np.repeat(np.stack([self.B, self.H], axis=1)[None].astype(complex), omega.size, 0))
        rB, rH = X[:, :, 0], X[:, :, 1]
        a, b = rH @ self.C, rB @ self.C
        alpha = a[:, None] * rB - b[:, None] * rH
        num = np.concatenate([a[:, None], alpha], axis=1).T
        den = np.concatenate([np.ones((omega.size, 1)), rB], axis=1).T
        return np.stack([num, den])


def _compose(coefficients: NDArray[np.float64], shift: Sequence[np.poly1d]) -> NDArray[np.float64]:
    """Coefficients of ``p(z - margin)`` from those of ``p(s)`` (highest first); ``shift[i] = (z - margin)^(n - i)``."""
    n = coefficients.size - 1
    total = np.poly1d([0.0])
    for c, power in zip(coefficients, shift):
        total = total + c * power
    out = np.zeros(n + 1)
    out[n + 1 - total.coeffs.size:] = total.coeffs
    return out


def _routh_column(q: Any) -> list[Any]:
    """First Routh column of the monic polynomial ``q`` (CasADi expressions), rows rescaled.

    Each new row is the division-free one, ``l0 u[i+1] - u0 l[i+1]`` (``u``, ``l`` the two rows
    above), divided by ``|u| |l|``: a positive factor, so the column is positive exactly when
    the true Routh column is (induction on the rows), and its entries stay bounded.
    """
    import casadi

    n = q.numel() - 1
    rows = [[q[i] for i in range(0, n + 1, 2)], [q[i] for i in range(1, n + 1, 2)]]
    column = []
    for _ in range(n):
        upper, lower = rows[-2], rows[-1]
        column.append(lower[0])
        width = len(upper) - 1
        new = [lower[0] * (upper[i + 1] if i + 1 < len(upper) else 0) - upper[0] * (lower[i + 1] if i + 1 < len(lower) else 0)
               for i in range(max(width, 1))]
        scale = casadi.sqrt((sum(v * v for v in upper) + 1e-300) * (sum(v * v for v in lower) + 1e-300))
        rows.append([v / scale for v in new])
    return column


class CriterionProblem:
    """The NLP of the module documentation for one topology: decision variables, responses, constraints.

    Parameters
    ----------
    topology : Topology
        Its :attr:`~Topology.platoons` are designed together.
    setup : TrafficSetup, optional
        Models and v*; its design gives the reference gains ``K0`` (LQR by default).
    options : OptimizationOptions, optional
    structure : int, optional
        Neighbours the CAV may feed back (the sparsity of
        :class:`~symplatoon.design.lmi.StructuredHinfDesign`); None: full rows.
    omega : sequence of float, optional
        The NLP grid (default: ``options.omega``).

    Examples
    --------
    >>> import numpy as np
    >>> problem = CriterionProblem(Topology.mpf(3), options=OptimizationOptions(n_omega=20))
    >>> problem.n_variables, [str(s) for s in problem.shapes]
    (10, ['1C0', '2C0'])
    >>> x = problem.vector(problem.reference_gains())
    >>> G = problem.response(Platoon(2, 0, "replace"), [0.5])(x)
    >>> from symplatoon.traffic.responses import closed_loop
    >>> plant = problem.plants[1]
    >>> bool(np.isclose(G, closed_loop(plant, problem.reference_gains()[1]).frequency_response([0.5])[0]))
    True
    >>> from symplatoon.models.drivers import Uniform
    >>> CriterionProblem(Topology.msl(2), TrafficSetup().with_drivers({"alpha": Uniform(0.5, 0.7)}))
    Traceback (most recent call last):
    ...
    symplatoon.errors.ParameterError: setup: the optimal design uses the nominal HDV model; got heterogeneous drivers {'alpha': Uniform(low=0.5, high=0.7)}
    """

    def __init__(self, topology: Topology, setup: TrafficSetup | None = None, *,
                 options: OptimizationOptions | None = None, structure: int | None = None,
                 omega: Sequence[float] | None = None) -> None:
        with single_threaded():  # the problem data (solves, characteristic polynomials) on one BLAS thread
            self._setup(topology, setup, options, structure, omega)

    def _setup(self, topology: Topology, setup: TrafficSetup | None, options: OptimizationOptions | None,
               structure: int | None, omega: Sequence[float] | None) -> None:
        if not isinstance(topology, Topology) or not topology.platoons:
            raise ParameterError(f"topology: expected a topology that forms platoons (MPF, MSL, LCC); got {topology!r}")
        self.topology = topology
        self.setup = TrafficSetup() if setup is None else setup
        if not isinstance(self.setup, TrafficSetup):
            raise ParameterError(f"setup must be a TrafficSetup; got {type(self.setup).__name__}")
        if self.setup.delays.any:
            raise ParameterError(f"setup: the optimal design uses the delay-free criterion; got delays "
                                 f"{self.setup.delays.to_dict()}")
        if self.setup.drivers is not None and not self.setup.drivers.nominal:
            raise ParameterError("setup: the optimal design uses the nominal HDV model; got heterogeneous drivers "
                                 f"{dict(self.setup.drivers.distributions)}")
        self.options = OptimizationOptions() if options is None else options
        if not isinstance(self.options, OptimizationOptions):
            raise ParameterError(f"options must be OptimizationOptions; got {type(self.options).__name__}")
        self.structure = None if structure is None else integer("structure", structure, low=0)
        self.omega = np.sort(np.asarray(self.options.omega if omega is None else omega, dtype=float))
        if self.omega.ndim != 1 or not np.all(self.omega > 0) or not np.all(np.isfinite(self.omega)):
            raise ParameterError(f"omega: expected positive finite frequencies; got {omega!r}")
        self.shapes: tuple[Platoon, ...] = topology.platoons
        self.plants = tuple(self.setup.plant(shape) for shape in self.shapes)
        masks = [np.ones(p.n_states, dtype=bool) if self.structure is None
                 else StructuredHinfDesign(neighbours=self.structure).pattern(p).reshape(-1) for p in self.plants]
        references = [self.setup.gain(p).reshape(-1) for p in self.plants]
        shift = self.options.margin * (1.0 + self.options.routh_slack)
        self._shapes = [_Shape(p, K, mask, shift) for p, K, mask in zip(self.plants, references, masks)]
        self._slices = []
        start = 0
        for data in self._shapes:
            self._slices.append(slice(start, start + int(data.mask.sum())))
            start += int(data.mask.sum())
        self.n_variables = start
        self._build()

    # -- layout ------------------------------------------------------------------------
    def reference_gains(self) -> list[NDArray[np.float64]]:
        """The reference gains ``K0`` (the setup's design), one ``(1, 2m)`` row per shape."""
        return [d.reference.reshape(1, -1).copy() for d in self._shapes]

    def vector(self, gains: Sequence[NDArray[np.float64]]) -> NDArray[np.float64]:
        """The decision vector of per-shape gain rows (entries outside the structure dropped)."""
        if len(gains) != len(self._shapes):
            raise ParameterError(f"gains: expected {len(self._shapes)} rows; got {len(gains)}")
        return np.concatenate([np.asarray(K, dtype=float).reshape(-1)[d.mask] for K, d in zip(gains, self._shapes)])

    def gains(self, x: NDArray[np.float64]) -> list[NDArray[np.float64]]:
        """Per-shape ``(1, 2m)`` gain rows of a decision vector (zeros outside the structure)."""
        x = np.asarray(x, dtype=float).reshape(-1)
        out = []
        for d, sl in zip(self._shapes, self._slices):
            K = np.zeros(d.n)
            K[d.mask] = x[sl]
            out.append(K.reshape(1, -1))
        return out

    def spectral_abscissae(self, x: NDArray[np.float64]) -> tuple[float, ...]:
        """``max Re eig(A - B K)`` per shape (numpy.linalg.eigvals) for the decision vector ``x``."""
        with single_threaded():
            return tuple(spectral_abscissa(plant.closed_loop_matrix(K)) for plant, K in zip(self.plants, self.gains(x)))

    def admissible(self, x: NDArray[np.float64]) -> bool:
        """The hard gate: every shape's spectral abscissa ``<= -options.margin`` by its eigenvalues.

        The Routh column of the NLP is not asked: at a degenerate column it can pass while a
        pole sits to the right of ``-margin``.

        Examples
        --------
        >>> problem = CriterionProblem(Topology.msl(2), options=OptimizationOptions(margin=0.5, n_omega=16))
        >>> lqr = problem.vector(problem.reference_gains())
        >>> [round(a, 3) for a in problem.spectral_abscissae(lqr)], problem.admissible(lqr)
        ([-0.705], True)
        >>> problem = CriterionProblem(Topology.msl(2), options=OptimizationOptions(margin=0.75, n_omega=16))
        >>> problem.admissible(lqr)
        False
        """
        return all(a <= -self.options.margin for a in self.spectral_abscissae(x))

    def _delta(self, x: Any, index: int) -> Any:
        """``dK = K - K0`` of shape ``index`` as a CasADi row (zeros outside the structure)."""
        import casadi

        d = self._shapes[index]
        entries, k = [], self._slices[index].start
        for j in range(d.n):
            if d.mask[j]:
                entries.append(x[k] - d.reference[j])
                k += 1
            else:
                entries.append(casadi.DM(-d.reference[j]))
        return casadi.horzcat(*entries)

    # -- expressions -------------------------------------------------------------------
    def _response_parts(self, x: Any, index: int, omega: NDArray[np.float64]) -> list[Any]:
        """Real and imaginary parts of the numerator and the denominator of ``G(jw; K)`` (four 1 x F CasADi rows)."""
        import casadi

        data = self._shapes[index].response_data(omega)
        dK = casadi.horzcat(1, self._delta(x, index))
        return [casadi.mtimes(dK, casadi.DM(part)) for part in (data[0].real, data[0].imag, data[1].real, data[1].imag)]

    def _log_magnitude(self, x: Any, index: int, omega: NDArray[np.float64]) -> Any:
        """``ln|G(jw; K)|`` for the grid ``omega`` (1 x F CasADi row)."""
        import casadi

        parts = self._response_parts(x, index, omega)
        return 0.5 * (casadi.log(parts[0] ** 2 + parts[1] ** 2) - casadi.log(parts[2] ** 2 + parts[3] ** 2))

    def _coefficient(self, x: Any, index: int) -> Any:
        """``c`` of ``|G(jw)|^2 = 1 + c w^2 + ...`` (exact, from the Taylor coefficients)."""
        import casadi

        d = self._shapes[index]
        dK = casadi.horzcat(1, self._delta(x, index))
        N = [casadi.mtimes(dK, casadi.DM(v)) for v in d.taylor_num]
        D = [casadi.mtimes(dK, casadi.DM(v)) for v in d.taylor_den]
        g0 = N[0] / D[0]
        g1 = (N[1] - g0 * D[1]) / D[0]
        g2 = (N[2] - g0 * D[2] - g1 * D[1]) / D[0]
        return g1 * g1 - 2.0 * g0 * g2

    def _routh(self, x: Any, index: int) -> Any:
        import casadi

        d = self._shapes[index]
        q = casadi.mtimes(casadi.horzcat(1, self._delta(x, index)), casadi.DM(d.charpoly))
        return casadi.vertcat(*_routh_column(q.T))

    def _build(self) -> None:
        import casadi

        from ..criterion.spectra import subsystem_model

        x = casadi.SX.sym("k", self.n_variables)
        weights = casadi.SX.sym("w", 2 + len(self._shapes))  # hdv, cav, platoons (per vehicle)
        fixed = [subsystem_model(self.setup, key) for key in ("hdv", "cav")]
        scale = (1.0 + self.omega**2) / self.omega**2
        aggregate = sum(weights[i] * casadi.DM(np.log(np.abs(model.frequency_response(self.omega)))).T
                        for i, model in enumerate(fixed))
        coefficient = sum(weights[i] * model.low_frequency_coefficient for i, model in enumerate(fixed))
        for index in range(len(self._shapes)):
            aggregate = aggregate + weights[2 + index] * self._log_magnitude(x, index, self.omega)
            coefficient = coefficient + weights[2 + index] * self._coefficient(x, index)
        normalised = casadi.vertcat(aggregate.T * casadi.DM(scale), 0.5 * coefficient)
        self.aggregate = casadi.Function("aggregate", [x, weights], [normalised], ["k", "w"], ["l"])
        self.stability = casadi.Function("routh", [x], [casadi.vertcat(*[self._routh(x, i) for i in
                                                                          range(len(self._shapes))])])
        t = casadi.SX.sym("t")
        anchor = casadi.SX.sym("x0", self.n_variables)
        z, parameters = casadi.vertcat(x, t), casadi.vertcat(weights, anchor)
        objective = t + self.options.regularization * casadi.sumsqr(x - anchor)
        routh = self.stability(x)
        self._n_criterion = normalised.numel()
        if self.options.solver == "ipopt":
            nlp = {"x": z, "p": parameters, "f": objective, "g": casadi.vertcat(normalised - t, routh)}
            self.solver = casadi.nlpsol("criterion", "ipopt", nlp, {
                "ipopt.print_level": 0, "print_time": False, "ipopt.max_iter": self.options.max_iter,
                "ipopt.sb": "yes"})
            return
        # SLSQP: the same objective and constraints as "value >= 0" rows, with CasADi's exact derivatives
        inequalities = casadi.vertcat(t - normalised, routh)
        self._objective = casadi.Function("objective", [z, parameters], [objective])
        self._objective_gradient = casadi.Function("objective_gradient", [z, parameters],
                                                   [casadi.gradient(objective, z)])
        self._inequalities = casadi.Function("inequalities", [z, weights], [inequalities])
        self._inequalities_jacobian = casadi.Function("inequalities_jacobian", [z, weights],
                                                      [casadi.jacobian(inequalities, z)])

    def response(self, shape: Platoon, omega: Sequence[float]) -> Callable[[NDArray[np.float64]], NDArray[np.complex128]]:
        """``x -> G(j omega; K)`` of one shape through the NLP's closed form (for checks)."""
        import casadi

        x = casadi.SX.sym("k", self.n_variables)
        f = casadi.Function("G", [x], self._response_parts(x, self.shapes.index(shape), np.asarray(omega, dtype=float)))
        def evaluate(value: NDArray[np.float64]) -> NDArray[np.complex128]:
            nr, ni, dr, di = (np.asarray(v).reshape(-1) for v in f(value))
            return (nr + 1j * ni) / (dr + 1j * di)
        return evaluate

    def coefficient(self, shape: Platoon) -> Callable[[NDArray[np.float64]], float]:
        """``x -> c`` of one shape through the NLP's closed form (for checks)."""
        import casadi

        x = casadi.SX.sym("k", self.n_variables)
        f = casadi.Function("c", [x], [self._coefficient(x, self.shapes.index(shape))])
        return lambda value: float(f(value))

    def weight_vector(self, p: float) -> NDArray[np.float64]:
        """Per-vehicle weights ``[w_HDV, w_CAV, w_shape...]`` at penetration ``p``."""
        w = self.topology.weights(p)
        return np.array([w.hdv, w.cav] + [w.platoons[s] for s in self.shapes])

    def _step(self, p: float, x0: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64],
                                                                  NDArray[np.float64], NDArray[np.float64]]:
        """``(z0, lower, upper, parameters)`` of the solve at ``p`` from ``x0``: start, bounds on ``z = (x, t)``
        (trust region, gain bound, floor on t) and the NLP's parameters ``(weights, x0)``."""
        options = self.options
        x0 = np.clip(np.asarray(x0, dtype=float).reshape(-1), -options.gain_bound, options.gain_bound)
        weights = self.weight_vector(p)
        t0 = max(float(np.max(np.asarray(self.aggregate(x0, weights)))), -options.target)
        radius = options.trust_region * (1.0 + np.abs(x0))
        lower = np.concatenate([np.maximum(-options.gain_bound, x0 - radius), [-options.target]])
        upper = np.concatenate([np.minimum(options.gain_bound, x0 + radius), [np.inf]])
        return np.concatenate([x0, [t0]]), lower, upper, np.concatenate([weights, x0])

    def slsqp_arguments(self, p: float, x0: NDArray[np.float64]) -> dict[str, Any]:
        """Keyword arguments of :func:`scipy.optimize.minimize` for the NLP of :meth:`solve` by SLSQP.

        The variables are ``z = (x, t)``; the objective, its gradient, the constraints
        (``t - l(w) >= 0`` on the grid and at w -> 0, Routh column ``>= 0``) and their Jacobians
        are the compiled CasADi functions of the NLP (exact derivatives, no finite differences).
        Needs ``options.solver == "slsqp"``.

        Examples
        --------
        >>> import numpy as np, scipy.optimize
        >>> problem = CriterionProblem(Topology.msl(2), options=OptimizationOptions(solver="slsqp"))
        >>> arguments = problem.slsqp_arguments(0.2, problem.vector(problem.reference_gains()))
        >>> arguments["method"], arguments["x0"].size == problem.n_variables + 1
        ('SLSQP', True)
        >>> bool(scipy.optimize.minimize(**arguments).success)
        True
        """
        import scipy.optimize

        if self.options.solver != "slsqp":
            raise ParameterError(f"options.solver: expected 'slsqp' for the SLSQP arguments; got {self.options.solver!r}")
        z0, lower, upper, parameters = self._step(p, x0)
        weights = parameters[:-self.n_variables]

        def objective(z: NDArray[np.float64]) -> float:
            return float(self._objective(z, parameters))

        def gradient(z: NDArray[np.float64]) -> NDArray[np.float64]:
            return np.asarray(self._objective_gradient(z, parameters)).reshape(-1)

        def inequalities(z: NDArray[np.float64]) -> NDArray[np.float64]:
            return np.asarray(self._inequalities(z, weights)).reshape(-1)

        def jacobian(z: NDArray[np.float64]) -> NDArray[np.float64]:
            return np.asarray(self._inequalities_jacobian(z, weights))

        return {"fun": objective, "x0": z0, "jac": gradient, "method": "SLSQP",
                "bounds": scipy.optimize.Bounds(lower, upper),
                "constraints": [{"type": "ineq", "fun": inequalities, "jac": jacobian}],
                "options": {"maxiter": self.options.max_iter}}

    def solve(self, p: float, x0: NDArray[np.float64]) -> tuple[NDArray[np.float64], float, str]:
        """Minimise ``t + rho |x - x0|^2`` at penetration ``p``, in the trust region around ``x0``.

        ``t >= -options.target`` and ``|x_i - x0_i| <= options.trust_region (1 + |x0_i|)``
        (intersected with ``|x_i| <= options.gain_bound``): each solve is a local step from the
        best gains so far. Returns ``(x, t, status)``; ``t <= 0`` means the grid criterion holds.
        The solver is ``options.solver``; SLSQP's status is its message and exit mode.

        The solve runs with the BLAS pools pinned to one thread (:func:`single_threaded`). A
        successful solve is not yet an admissible gain: see :meth:`admissible`.

        Raises
        ------
        AnalysisError
            With the solver's status, unless it reports success (SLSQP: exit mode 0 and the
            Routh column held to ``-1e-9``).

        Examples
        --------
        >>> problem = CriterionProblem(Topology.msl(2))
        >>> x, t, status = problem.solve(0.2, problem.vector(problem.reference_gains()))
        >>> status, t <= 0
        ('Optimization terminated successfully (exit mode 0)', True)
        >>> problem = CriterionProblem(Topology.msl(2), options=OptimizationOptions(solver="ipopt"))
        >>> x, t, status = problem.solve(0.2, problem.vector(problem.reference_gains()))
        >>> status, t <= 0
        ('Solve_Succeeded', True)
        """
        with single_threaded():
            return self._solve(p, x0)

    def _solve(self, p: float, x0: NDArray[np.float64]) -> tuple[NDArray[np.float64], float, str]:
        if self.options.solver == "ipopt":
            z0, lower, upper, parameters = self._step(p, x0)
            n_routh = self.stability.size1_out(0)
            result = self.solver(x0=z0, p=parameters, lbx=lower, ubx=upper,
                                 lbg=[-np.inf] * self._n_criterion + [0.0] * n_routh,
                                 ubg=[0.0] * self._n_criterion + [np.inf] * n_routh)
            status = str(self.solver.stats()["return_status"])
            success = status in _SUCCESS
            z = np.asarray(result["x"]).reshape(-1)
        else:
            import scipy.optimize

            outcome = scipy.optimize.minimize(**self.slsqp_arguments(p, x0))
            z = outcome.x
            status = f"{outcome.message} (exit mode {outcome.status})"
            violation = -float(np.min(np.asarray(self.stability(z[:-1]))))
            if violation > _ROUTH_TOLERANCE:
                status += f", Routh column violated by {violation:.2g}"
            success = outcome.status == 0 and violation <= _ROUTH_TOLERANCE
        if not success:
            raise AnalysisError(f"{self.options.solver.upper()} failed for {self.topology.label} at p = {p:.4f}: "
                                f"status {status}")
        return z[:-1], float(z[-1]), status


@dataclass(frozen=True)
class OptimizedGains:
    """The result of :func:`optimize_gains`: gains, verified critical rates, solver facts.

    Attributes
    ----------
    topology : Topology
    shapes : tuple of Platoon
    gains : tuple of ndarray
        ``(1, 2m)`` per shape, ``u = -K x``.
    critical_penetration : float or None
        Verified by :meth:`~symplatoon.criterion.stability.StringStabilityAnalysis.critical_penetration`.
    start_critical_penetration, lqr_critical_penetration : float or None
        Of the starting design and of LQR (same check).
    spectral_abscissa : tuple of float
        Per shape, ``max Re eig(A - B K)``; every one is ``<= -options.margin`` (the gate).
    start : str
    structure : int or None
    solver_status : str
        The solver's status of the solve that produced :attr:`gains` (IPOPT's return status;
        SLSQP's message and exit mode; ``"start"`` if none improved it).
    trials : tuple of (float, str, bool)
        Every NLP solve of the searches, in order: trial rate, solver status (with the reason of
        a rejection by the eigenvalue gate), whether the gains were accepted there (admissible
        and verified string stable).
    searches : tuple of (float or None)
        The verified critical rate each search ended with (``options.starts`` of them; None: no
        admissible gains); :attr:`critical_penetration` is the lowest.
    seconds : float
    setup : TrafficSetup
    options : OptimizationOptions
        The settings of the search (``options.margin``: the stability margin every gain keeps).

    Examples
    --------
    >>> result = optimize_gains(Topology.msl(2), options=OptimizationOptions(resolution=0.02))
    >>> result.critical_penetration < result.lqr_critical_penetration
    True
    >>> sorted(result.to_dict()["gains"]), result.solver_status
    (['2'], 'Optimization terminated successfully (exit mode 0)')
    >>> len(result.searches), result.spread >= 0.0
    (3, True)
    """

    topology: Topology
    shapes: tuple[Platoon, ...]
    gains: tuple[NDArray[np.float64], ...] = field(repr=False)
    critical_penetration: float | None
    start_critical_penetration: float | None
    lqr_critical_penetration: float | None
    spectral_abscissa: tuple[float, ...]
    start: str
    structure: int | None
    solver_status: str
    trials: tuple[tuple[float, str, bool], ...]
    searches: tuple[float | None, ...]
    seconds: float
    setup: TrafficSetup = field(repr=False)
    options: OptimizationOptions = field(default_factory=OptimizationOptions, repr=False)

    @property
    def spread(self) -> float | None:
        """Highest minus lowest verified rate of the searches that found gains (None: none did)."""
        rates = [r for r in self.searches if r is not None]
        return max(rates) - min(rates) if rates else None

    def design(self) -> PrecomputedDesign:
        """The gains as a design for :class:`TrafficSetup` (``TrafficSetup(design=result.design())``)."""
        return PrecomputedDesign(tuple(self.setup.plant(s) for s in self.shapes), self.gains, self.seconds)

    def gain_map(self) -> dict[str, list[float]]:
        """``{m: gain row}`` (keys are the shapes' labels when sizes repeat, as in two-sided topologies)."""
        sizes = [s.size for s in self.shapes]
        unique = len(set(sizes)) == len(sizes)
        return {str(s.size) if unique else s.label: K.reshape(-1).tolist() for s, K in zip(self.shapes, self.gains)}

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: the topology keys, the rates, ``gains`` (m -> row), ``spectral_abscissa`` (m -> value),
        ``searches`` (each search's rate), ``spread``, ``margin``, ``solver``; ``seconds`` is the only timing."""
        keys = list(self.gain_map())
        return {**self.topology.to_dict(), "critical_penetration": self.critical_penetration,
                "start": self.start, "start_critical_penetration": self.start_critical_penetration,
                "lqr_critical_penetration": self.lqr_critical_penetration, "structure": self.structure,
                "gains": self.gain_map(), "spectral_abscissa": dict(zip(keys, self.spectral_abscissa)),
                "searches": list(self.searches), "spread": self.spread,
                "solver_status": self.solver_status, "solves": len(self.trials), "seconds": self.seconds,
                "margin": self.options.margin, "solver": self.options.solver, "hdv": self.setup.hdv.name,
                "v_eq": self.setup.v_eq}

    def save(self, path: str | Path) -> Path:
        """Write the gains file (:meth:`PrecomputedDesign.save`, with :meth:`to_dict` as metadata).

        The eigenvalues of every ``A - B K`` are checked first: gains with a spectral abscissa
        above ``-options.margin`` are refused (:class:`AnalysisError`, nothing written).
        """
        with single_threaded():
            abscissae = [spectral_abscissa(p.closed_loop_matrix(K)) for p, K in zip(self.design().plants, self.gains)]
        bad = [(s.label, a) for s, a in zip(self.shapes, abscissae) if a > -self.options.margin]
        if bad:
            raise AnalysisError(f"gains: expected spectral abscissa <= -{self.options.margin:g} for every platoon; got "
                                + ", ".join(f"{label} {a:.6g}" for label, a in bad) + f" (nothing written to {path})")
        return self.design().save(path, metadata=self.to_dict())


def _verified_critical(topology: Topology, setup: TrafficSetup, design: Any) -> float | None:
    from ..criterion.stability import StringStabilityAnalysis

    return StringStabilityAnalysis(topology, dataclasses.replace(setup, design=design)).critical_penetration().critical


def _start_gains(start: str, structure: int | None, setup: TrafficSetup, plants: Sequence[PlatoonPlant],
                 lqr: Sequence[NDArray[np.float64]]) -> list[NDArray[np.float64]]:
    """The starting gains: ``lqr`` (the problem's reference gains, masked to ``structure``) or the H-inf design's."""
    if start == "lqr":
        if structure is None:
            return list(lqr)
        masks = [StructuredHinfDesign(neighbours=structure).pattern(p) for p in plants]
        return [np.where(mask, K, 0.0) for K, mask in zip(lqr, masks)]
    design = HinfDesign() if structure is None else StructuredHinfDesign(neighbours=structure)
    designed = dataclasses.replace(setup, design=design)
    return [designed.gain(p) for p in plants]


def optimize_gains(topology: Topology, setup: TrafficSetup | None = None, *, start: str = "lqr",
                   structure: int | None = None, options: OptimizationOptions | None = None,
                   progress: bool = False) -> OptimizedGains:
    """Platoon gains of ``topology`` that minimise its verified critical penetration rate.

    Runs ``options.starts`` deterministic searches (module documentation) with the BLAS and
    OpenMP thread pools pinned to one thread (:func:`single_threaded`): the same input gives the
    same gains on any thread count. Every accepted candidate, and the result, passes the
    eigenvalue gate (spectral abscissa ``<= -options.margin`` for every platoon shape).

    Parameters
    ----------
    topology : Topology
    setup : TrafficSetup, optional
        Models and v* (its design is ignored: the LQR gain is the reference ``K0``).
    start : {"lqr", "hinf"}
        Starting gains: LQR (``Q = I``, ``R = 1``) or the H-infinity design (structured if
        ``structure`` is given).
    structure : int, optional
        Neighbours the CAV may use (the pattern of :class:`~symplatoon.design.lmi.StructuredHinfDesign`).
    options : OptimizationOptions, optional
    progress : bool
        Draw a progress bar of the NLP solves on stderr (``options.starts * options.max_solves``
        at most; a search that ends early skips its remaining ones).

    Raises
    ------
    AnalysisError
        If no solve succeeded, or neither the starting gains nor any search give gains that are
        string stable at some p <= 1 with the margin.

    Examples
    --------
    >>> result = optimize_gains(Topology.mpf(2), options=OptimizationOptions(resolution=0.02))
    >>> round(result.lqr_critical_penetration, 4), result.critical_penetration < 0.3
    (0.366, True)
    >>> max(result.spectral_abscissa) <= -result.options.margin
    True
    >>> result.critical_penetration == min(r for r in result.searches if r is not None)
    True
    """
    clock = time.perf_counter()
    if start not in STARTS:
        raise ParameterError(f"start must be one of {list(STARTS)}; got {start!r}")
    if not isinstance(progress, bool):
        raise ParameterError(f"progress must be True or False; got {progress!r}")
    with single_threaded():
        return _optimize(topology, setup, start, structure, options, progress, clock)


class _Search:
    """One step search on p: its trials, its (growing) NLP grid, the accepted gains."""

    def __init__(self, problem: CriterionProblem, verify: _Verifier, tick: Callable[[int], None]) -> None:
        self.problem, self.verify, self.tick = problem, verify, tick
        self.trials: list[tuple[float, str, bool]] = []
        self.solved = 0  # solves the solver reported as successful

    def record(self, p: float, status: str, accepted: bool) -> None:
        self.trials.append((p, status, accepted))
        self.tick(1)

    def attempt(self, p: float, x0: NDArray[np.float64]) -> NDArray[np.float64] | None:
        """Gains accepted at ``p`` (admissible and verified string stable), or None (a solver failure counts as
        not reached)."""
        options = self.problem.options
        for _ in range(options.exchange_rounds + 1):
            try:
                x, t, status = self.problem.solve(p, x0)
            except AnalysisError as exc:
                self.record(p, str(exc).partition(": status ")[2], False)
                return None
            self.solved += 1
            worst = max(self.problem.spectral_abscissae(x))
            if worst > -options.margin:  # the hard gate (:meth:`CriterionProblem.admissible`), whatever Routh said
                self.record(p, f"{status}; rejected: spectral abscissa {worst:.6g} > -{options.margin:g}", False)
                return None
            verdict = self.verify(self.problem.gains(x), p)
            reached = verdict is not None and verdict[0]
            if reached or verdict is None or t > 0.0 or verdict[1] <= 0.0 or len(self.trials) + 1 >= options.max_solves:
                self.record(p, status, reached)
                return x if reached else None
            self.record(p, status, False)  # the dense criterion found a peak between grid points: add it
            self.problem = CriterionProblem(self.problem.topology, self.problem.setup, options=options,
                                            structure=self.problem.structure,
                                            omega=np.append(self.problem.omega, verdict[1]))
            x0 = x
        return None

    def run(self, best: float, best_x: NDArray[np.float64], best_status: str,
            fraction: float) -> tuple[NDArray[np.float64], str]:
        """Step down from the gains ``best_x`` accepted at ``best``; the first step is ``fraction * best``."""
        options = self.problem.options
        step = best * fraction
        while step >= options.resolution and len(self.trials) < options.max_solves:
            p = best - step
            x = self.attempt(p, best_x)
            if x is None:
                step /= 2.0
            else:
                best, best_x, best_status = p, x, self.trials[-1][1]
                step = min(step * 1.5, best / 2.0)  # trial rates stay positive
        self.tick(options.max_solves - len(self.trials))  # the solves this search did not need
        return best_x, best_status


def _rate(value: float | None) -> float:
    return math.inf if value is None else value


def _optimize(topology: Topology, setup: TrafficSetup | None, start: str, structure: int | None,
              options: OptimizationOptions | None, progress: bool, clock: float) -> OptimizedGains:
    """:func:`optimize_gains` inside the thread limits."""
    setup = dataclasses.replace(TrafficSetup() if setup is None else setup, design=LQRDesign())
    base = CriterionProblem(topology, setup, options=options, structure=structure)
    options = base.options
    plants = base.plants
    lqr_gains = base.reference_gains()  # the setup's design here is LQR
    lqr = _verified_critical(topology, setup, PrecomputedDesign(plants, tuple(lqr_gains)))
    start_gains = [np.asarray(K, dtype=float).reshape(1, -1)
                   for K in _start_gains(start, base.structure, setup, plants, lqr_gains)]
    try:
        start_critical = _verified_critical(topology, setup, PrecomputedDesign(plants, tuple(start_gains)))
    except AnalysisError:  # a masked LQR gain that does not stabilise some platoon
        start_critical = None
    x_start = base.vector(start_gains)
    start_usable = start_critical is not None and base.admissible(x_start)  # a result only through the gate
    verify = _Verifier(topology, setup, plants)
    name = options.solver.upper()
    trials: list[tuple[float, str, bool]] = []
    solved = 0
    candidates: list[tuple[float | None, list[NDArray[np.float64]], str]] = []  # per search: rate, gains, status
    with progress_bar(options.starts * options.max_solves + (0 if start_usable else 1),
                      f"{topology.label}: NLP solves", enabled=progress, unit="solve") as tick:
        if start_usable:
            anchor: tuple[float, NDArray[np.float64], str] | None = (float(start_critical), x_start, "start")
            problem = base
        else:  # not string stable at any p <= 1, or not within the margin: first gains at p = 1, shared by all searches
            first = _Search(base, verify, tick)
            x = first.attempt(1.0, x_start)
            trials += first.trials
            solved += first.solved
            anchor = None if x is None else (1.0, x, first.trials[-1][1])
            problem = first.problem
        if anchor is not None:
            for fraction in options.first_steps():
                search = _Search(problem, verify, tick)
                x, status = search.run(*anchor, fraction)
                trials += search.trials
                solved += search.solved
                gains = problem.gains(x)
                critical = start_critical if status == "start" else _verified_critical(
                    topology, setup, PrecomputedDesign(plants, tuple(gains)))
                if status != "start" and start_usable and _rate(critical) > _rate(start_critical):
                    gains, status, critical = start_gains, "start", start_critical  # the start was better
                candidates.append((critical, gains, status))
    if not solved:
        raise AnalysisError(f"{name} did not succeed in any of {len(trials)} solves for {topology.label}: "
                            f"{_statuses(trials)}")
    if not candidates:
        raise AnalysisError(f"no gains found that make {topology.label} string stable even at p = 1 with spectral "
                            f"abscissa <= -{options.margin:g} ({name}: {_statuses(trials)})")
    critical, gains, status = min(candidates, key=lambda c: _rate(c[0]))  # ties: the earlier search
    abscissae = base.spectral_abscissae(base.vector(gains))
    if any(a > -options.margin for a in abscissae):  # cannot happen: every candidate passed the gate
        raise AnalysisError(f"gains of {topology.label}: expected spectral abscissae <= -{options.margin:g}; got "
                            f"{[round(a, 6) for a in abscissae]}")
    return OptimizedGains(topology=topology, shapes=base.shapes, gains=tuple(gains), critical_penetration=critical,
                          start_critical_penetration=start_critical, lqr_critical_penetration=lqr,
                          spectral_abscissa=abscissae, start=start, structure=base.structure,
                          solver_status=status, trials=tuple(trials), searches=tuple(c[0] for c in candidates),
                          seconds=time.perf_counter() - clock, setup=setup, options=options)


def _statuses(trials: Sequence[tuple[float, str, bool]]) -> str:
    """``"Solve_Succeeded x3, Maximum_Iterations_Exceeded x1"``."""
    return ", ".join(f"{status} x{n}" for status, n in Counter(status for _, status, _ in trials).items())


class _Verifier:
    """The ordinary criterion at one rate for candidate gains: ``(stable, peak frequency)`` or None if unstable."""

    def __init__(self, topology: Topology, setup: TrafficSetup, plants: Sequence[PlatoonPlant]) -> None:
        self.topology, self.setup, self.plants = topology, setup, tuple(plants)

    def __call__(self, gains: Sequence[NDArray[np.float64]], p: float) -> tuple[bool, float] | None:
        from ..criterion.stability import StringStabilityAnalysis

        if any(spectral_abscissa(plant.closed_loop_matrix(K)) >= 0.0 for plant, K in zip(self.plants, gains)):
            return None
        design = PrecomputedDesign(self.plants, tuple(gains))
        result = StringStabilityAnalysis(self.topology, dataclasses.replace(self.setup, design=design)).at(p)
        return result.stable, result.peak_frequency


def spacing_peak(plant: PlatoonPlant, K: NDArray[np.float64],
                 omega: Sequence[float] | None = None) -> tuple[float, float, int]:
    """The largest gap deviation of a closed-loop platoon per unit velocity deviation of the vehicle ahead.

    ``S_i(s) = e_i' (sI - A + B K)^-1 H`` maps the velocity of the vehicle ahead of the
    platoon to the gap ``s~_i`` of its ``i``-th vehicle (front to back); the result is
    ``max_i sup_w |S_i(jw)|`` in seconds (m of gap per m/s), with the frequency and the vehicle
    where it occurs. It is the physical price of a slow controller: the string-stability
    criterion bounds velocities only, while a sluggish CAV lets its gap drift.

    Parameters
    ----------
    plant : PlatoonPlant
    K : ndarray
        ``(1, 2m)``, ``u = -K x``; the closed loop must be internally stable.
    omega : sequence of float, optional
        Frequencies, rad/s (default: 0 and 2000 log-spaced points over 1e-4..100).

    Returns
    -------
    tuple of (float, float, int)
        Peak, its frequency (rad/s), its vehicle (0-based, front to back).

    Examples
    --------
    MPF, M = 2, under LQR: the front HDV's gap moves by the slope of its equilibrium spacing
    policy, ``(alpha2 - alpha3) / alpha1`` per m/s, at w = 0; the CAV's gap (vehicle 1) moves more:

    >>> from symplatoon.setup import TrafficSetup
    >>> setup = TrafficSetup()
    >>> plant = setup.plant(Topology.mpf(2))
    >>> peak, frequency, vehicle = spacing_peak(plant, setup.gain(plant))
    >>> round(peak, 4), frequency, vehicle
    (1.0847, 0.0, 1)
    >>> lin = setup.hdv_linearization
    >>> round((lin.alpha2 - lin.alpha3) / lin.alpha1, 4), round(peak, 4) > 0.6366
    (0.6366, True)
    """
    from ..linear.state_space import frequency_response, spectral_abscissa

    A = plant.closed_loop_matrix(np.asarray(K, dtype=float).reshape(1, -1))
    if spectral_abscissa(A) >= 0.0:
        raise AnalysisError(f"K: expected a gain that makes platoon {plant.platoon} internally stable; "
                            f"got spectral abscissa {spectral_abscissa(A):+.3g}")
    omega = np.concatenate(([0.0], np.logspace(-4, 2, 2000))) if omega is None else np.asarray(omega, dtype=float)
    magnitudes = np.array([np.abs(frequency_response(A, plant.H, np.eye(plant.n_states)[[2 * i]], omega))
                           for i in range(plant.m)])
    vehicle, index = np.unravel_index(int(np.argmax(magnitudes)), magnitudes.shape)
    return float(magnitudes[vehicle, index]), float(omega[index]), int(vehicle)


def plot_aggregate(result: OptimizedGains) -> Any:
    """Aggregate magnitude of the optimised gains against LQR at both critical rates (a matplotlib figure).

    Examples
    --------
    >>> import matplotlib
    >>> matplotlib.use("Agg")
    >>> result = optimize_gains(Topology.msl(2), options=OptimizationOptions(n_omega=16, max_solves=1))
    >>> figure = plot_aggregate(result)
    >>> [line.get_label() for line in figure.axes[0].get_lines()][:2]
    ['optimised gains', 'LQR']
    """
    import matplotlib.pyplot as plt

    from ..criterion.stability import StringStabilityAnalysis

    designs = {"optimised gains": result.design(), "LQR": LQRDesign()}
    rates = [p for p in (result.critical_penetration, result.lqr_critical_penetration) if p is not None]
    figure, axes = plt.subplots(1, len(rates), figsize=(5.5 * len(rates), 3.8), squeeze=False)
    for ax, p in zip(axes[0], rates):
        for label, design in designs.items():
            analysis = StringStabilityAnalysis(result.topology, dataclasses.replace(result.setup, design=design))
            at = analysis.at(p)
            ax.semilogx(at.omega, at.magnitude_db, label=label)
        ax.axhline(0.0, color="grey", lw=0.8)
        ax.set_title(f"{result.topology.label}, p = {p:.4f}")
        ax.set_xlabel("frequency, rad/s")
        ax.set_ylabel("aggregate magnitude, dB")
        ax.grid(alpha=0.3)
        ax.legend()
    figure.tight_layout()
    return figure
