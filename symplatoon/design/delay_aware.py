"""A delay-aware design: the static LQR gain of the Pade-approximated delayed platoon.

The delayed platoon (:mod:`symplatoon.traffic.delays`) is ``dx/dt = A_0 x(t) + A_tau x(t - tau) + B u``
with ``A_tau`` the HDV-law rows (every HDV's velocity row, and the CAV's under the ``"add"``
law), and ``u(t) = -(K E_own x)(t - actuation) - (K E_other x)(t - sigma)``, where ``E_own``
keeps the CAV's own two states. :class:`DelayAwareLQRDesign` keeps exactly that controller
structure, a **static gain ``K`` on the platoon's physical states**, so the exact delayed
analysis and the simulator evaluate the designed controller itself, not an approximation of it.
Only the *design* approximates: every delayed channel passes through the order-``n`` diagonal
Pade approximant of ``e^{-s delay}``,

- the HDV-law rows: ``w = A_tau x`` (one scalar per delayed row) is filtered, ``dx/dt = A_0 x + P_tau(w) + B u``;
- the control: ``u = P_act(-K E_own x) + P_sigma(-K E_other x)`` (one filter per distinct
  positive delay; a zero delay is a direct path),

which gives a finite-dimensional closed loop ``dz/dt = A_cl(K) z`` on ``z = [x; filter states]``.
``K`` minimizes the LQR cost of that closed loop, ``J(K) = E int (x'Qx + u_c'R u_c) dt`` with
``u_c = -K x`` the commanded control, for a random initial ``x(0)`` of covariance ``I`` and zero
filter states (no past excitation): ``J = trace(P X_0)`` with
``A_cl' P + P A_cl + C_x'(Q + K'RK) C_x = 0``, ``X_0 = C_x' C_x``, the Levine-Athans
static-output-feedback LQR. Its gradient is ``dJ/dK = 2 (R K C_x L C_x' - sum_j G_j' P L M_j')``
with ``A_cl L + L A_cl' + X_0 = 0`` (``A_cl = A_open - sum_j G_j K M_j``, one term per
control channel). BFGS with a backtracking line search that refuses non-Hurwitz ``A_cl``
minimizes it, starting from the delay-free LQR gain; where that gain does not stabilize the
approximated loop, the delays are scaled up from zero (continuation), each step warm-started.

Why this formulation: an LQR on the augmented state would feed back the Pade states, which do
not exist in the vehicle (and a predictor needs the delay model inside the controller); the
brief of the analysis is a static gain on ``x``, so the gain is optimized over exactly the
controllers the analysis evaluates. With every delay zero no filter exists, ``A_cl = A - B K``
and the minimizer is the Riccati gain (:class:`~symplatoon.design.lqr.LQRDesign`): the iteration
is then an independent route to it (tested to 1e-8 from another start).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg
from numpy.typing import NDArray
from scipy.linalg.lapack import dtrsyl as _trsyl

from .._validation import integer, real
from ..errors import AnalysisError, ParameterError
from ..linear.delayed import pade_realization
from ..traffic.delays import Delays, as_delays
from ..traffic.plant import PlatoonPlant
from ..traffic.responses import _own_states
from .lqr import LQRDesign

__all__ = ["DelayAwareLQRDesign", "AugmentedPlatoon"]

#: Largest Pade order accepted (higher orders add states and nothing visible at these delays).
MAX_ORDER = 8
#: BFGS iterations without halving the gradient norm after which the minimum counts as reached.
_STALL = 50


@dataclass(frozen=True, eq=False)
class AugmentedPlatoon:
    """The Pade-approximated delayed platoon as ``dz/dt = (A_open - sum_j G_j K M_j) z``.

    Attributes
    ----------
    A_open : ndarray, shape (N, N)
        ``z = [x; HDV-law filter states; control filter states]``, no feedback.
    G : tuple of ndarray, shape (N, 1)
        Where each control channel enters (``B d_j`` on ``x``, ``b_j`` on its filter).
    M : tuple of ndarray, shape (2m, N)
        What each channel's gain sees: ``E_j C_x`` (``E_j`` masks the states it is delayed by).
    n_x : int
        Physical states ``2m`` (the first ones of ``z``).

    Examples
    --------
    An MSL platoon of two with tau = 0.5 s (two HDV-law rows, each through a Pade filter of
    order 2) and sigma = actuation = 0.2 s (one control filter):

    >>> from symplatoon.models import ovm
    >>> from symplatoon.traffic.plant import assemble
    >>> from symplatoon.traffic.topology import Topology
    >>> plant = assemble(Topology.msl(2), ovm().linearize(15.0))
    >>> loop = AugmentedPlatoon.of(plant, Delays(hdv=0.5, cav=0.2, actuation=0.2), order=2)
    >>> loop.A_open.shape, len(loop.G)
    ((10, 10), 1)
    >>> K = LQRDesign()(plant)
    >>> bool(np.linalg.eigvals(loop.closed_loop_matrix(K)).real.max() < 0)
    True
    """

    A_open: NDArray[np.float64]
    G: tuple[NDArray[np.float64], ...]
    M: tuple[NDArray[np.float64], ...]
    n_x: int

    @classmethod
    def of(cls, plant: PlatoonPlant, delays: Delays, order: int) -> AugmentedPlatoon:
        """Build the approximation of ``plant`` with ``delays`` (module docs)."""
        if not isinstance(plant, PlatoonPlant):
            raise ParameterError(f"plant must be a PlatoonPlant; got {type(plant).__name__}")
        n_x = plant.n_states
        law_rows = [r for r in range(1, n_x, 2) if np.any(plant.A[r] != 0.0)]
        blocks: list[tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]] = []
        A_x = plant.A.copy()
        if delays.hdv and law_rows:
            a, b, c, d = pade_realization(delays.hdv, order)
            for r in law_rows:  # dx_r/dt = P_tau(A[r] x): output c xi + d A[r] x, input A[r] x
                row = plant.A[r].copy()
                A_x[r] = d * row
                into_x = np.zeros((n_x, order))
                into_x[r] = c[0]
                blocks.append((a, b @ row.reshape(1, -1), into_x))
        own = _own_states(plant.platoon)
        channels: dict[float, NDArray[np.bool_]] = {}
        for delay, mask in ((delays.actuation, own), (delays.cav, ~own)):
            channels[delay] = channels.get(delay, np.zeros(n_x, dtype=bool)) | mask
        size = n_x + sum(a.shape[0] for a, _, _ in blocks) + order * sum(1 for d in channels if d)
        A_open = np.zeros((size, size))
        A_open[:n_x, :n_x] = A_x
        start = n_x
        for a, from_x, into_x in blocks:
            k = a.shape[0]
            A_open[start:start + k, start:start + k] = a
            A_open[start:start + k, :n_x] = from_x
            A_open[:n_x, start:start + k] = into_x
            start += k
        G, M = [], []
        for delay, mask in channels.items():
            g = np.zeros((size, 1))
            if delay:
                a, b, c, d = pade_realization(delay, order)
                A_open[start:start + order, start:start + order] = a
                A_open[:n_x, start:start + order] = plant.B @ c
                g[:n_x] = d * plant.B
                g[start:start + order] = b
                start += order
            else:
                g[:n_x] = plant.B
            selector = np.zeros((n_x, size))
            selector[np.flatnonzero(mask), np.flatnonzero(mask)] = 1.0
            G.append(g)
            M.append(selector)
        return cls(A_open, tuple(G), tuple(M), n_x)

    @property
    def n_states(self) -> int:
        """Dimension of ``z``."""
        return self.A_open.shape[0]

    def closed_loop_matrix(self, K: NDArray[np.float64]) -> NDArray[np.float64]:
        """``A_cl(K) = A_open - sum_j G_j K M_j``."""
        K = np.asarray(K, dtype=float).reshape(1, -1)
        return self.A_open - sum((g @ K @ m for g, m in zip(self.G, self.M)), np.zeros_like(self.A_open))

    def cost(self, K: NDArray[np.float64], Q: NDArray[np.float64],
             R: NDArray[np.float64]) -> tuple[float, NDArray[np.float64]]:
        """``(J, dJ/dK)`` (module docs); ``(inf, 0)`` where ``A_cl(K)`` is not Hurwitz."""
        K = np.asarray(K, dtype=float).reshape(1, -1)
        T, U = scipy.linalg.schur(self.closed_loop_matrix(K))  # one real Schur form serves both equations
        if np.diag(T).max() >= 0.0:  # standardized 2 x 2 blocks: the diagonal holds the real parts
            return math.inf, np.zeros_like(K)
        n = self.n_x
        Ux = U[:n]
        P = Ux.T @ (Q + K.T @ R @ K) @ Ux  # A' P + P A = -C_x'(Q + K'RK)C_x, in Schur coordinates
        P, scale_p, info_p = _trsyl(T, T, -P, trana="T")
        L, scale_l, info_l = _trsyl(T, T, -Ux.T @ Ux, tranb="T")  # A L + L A' = -X_0
        if info_p < 0 or info_l < 0:  # pragma: no cover - argument errors only
            raise AnalysisError("LAPACK trsyl refused its arguments")
        P, L = U @ (P / scale_p) @ U.T, U @ (L / scale_l) @ U.T
        gradient = 2.0 * R @ K @ L[:n, :n]
        for g, m in zip(self.G, self.M):
            gradient = gradient - 2.0 * g.T @ P @ L @ m.T
        return float(np.trace(P[:n, :n])), gradient


def _minimize(loop: AugmentedPlatoon, K: NDArray[np.float64], Q: NDArray[np.float64], R: NDArray[np.float64],
              tolerance: float, max_iter: int) -> tuple[NDArray[np.float64], float, int]:
    """BFGS from the stabilizing ``K``; the line search backtracks out of non-Hurwitz gains."""
    k = K.ravel().astype(float)
    J, g = loop.cost(k, Q, R)
    g = g.ravel()
    H = np.eye(k.size)
    rounding = 64.0 * np.finfo(float).eps
    best, since = np.inf, 0
    for iteration in range(1, max_iter + 1):
        norm = np.linalg.norm(g)
        if norm <= tolerance * max(1.0, abs(J)):
            return k.reshape(1, -1), J, iteration - 1
        best, since = (norm, 0) if norm < 0.5 * best else (best, since + 1)
        if since > _STALL:  # the gradient's rounding floor is above the tolerance
            return k.reshape(1, -1), J, iteration - 1
        step = -H @ g
        if step @ g >= 0.0:  # not a descent direction: restart from steepest descent
            H = np.eye(k.size)
            step = -g
        t = 1.0
        while True:
            J_new, g_new = loop.cost(k + t * step, Q, R)
            if J_new <= J + 1e-4 * t * (step @ g):
                break
            # Within rounding of J (|dK| ~ sqrt(eps)) the gradient, accurate to ~1e-14, decides.
            if J_new <= J + rounding * abs(J) and np.linalg.norm(g_new) < np.linalg.norm(g):
                break
            t *= 0.5
            if t < 1e-12:  # no decrease left to find: converged to rounding
                return k.reshape(1, -1), J, iteration
        s, g_new = t * step, g_new.ravel()
        y = g_new - g
        if s @ y > 1e-16 * np.linalg.norm(s) * np.linalg.norm(y):
            rho = 1.0 / (s @ y)
            if iteration == 1:
                H = (s @ y) / (y @ y) * np.eye(k.size)
            V = np.eye(k.size) - rho * np.outer(s, y)
            H = V @ H @ V.T + rho * np.outer(s, s)
        k, J, g = k + s, J_new, g_new
    return k.reshape(1, -1), J, max_iter


@dataclass(frozen=True)
class DelayAwareLQRDesign:
    """Static LQR gain designed on the Pade-approximated delayed platoon (module docs).

    Parameters
    ----------
    delays : Delays
        The delays the design assumes; usually the setup's, but they may differ (robustness).
    order : int
        Pade order of every delayed channel, ``1 <= order <= 8``.
    weights : LQRDesign
        ``Q`` and ``R`` (the paper's ``Q = I``, ``R = 1`` by default).
    tolerance : float
        Stop when ``||dJ/dK|| <= tolerance * max(1, J)``, or when 50 iterations have not halved
        ``||dJ/dK||`` (its rounding floor, about 1e-9 J with long delays).
    max_iter : int
        BFGS iterations per continuation step.

    Examples
    --------
    MSL with M = 4 and a 0.6 s reaction time: the delay-free LQR gain leaves the exact delayed
    platoon unstable, the delay-aware gain does not.

    >>> import dataclasses
    >>> from symplatoon import Topology, TrafficSetup
    >>> from symplatoon.criterion.subsystems import delayed_subsystem_model
    >>> delays = Delays(hdv=0.6)
    >>> lqr = TrafficSetup(delays=delays)
    >>> aware = dataclasses.replace(lqr, design=DelayAwareLQRDesign(delays))
    >>> platoon = Topology.msl(4).platoons[-1]
    >>> [bool(delayed_subsystem_model(s, platoon).spectral_abscissa < 0) for s in (lqr, aware)]
    [False, True]
    >>> bool(np.allclose(DelayAwareLQRDesign()(lqr.plant(platoon)), LQRDesign()(lqr.plant(platoon)), atol=1e-8))
    True
    """

    delays: Delays = field(default_factory=Delays)
    order: int = 3
    weights: LQRDesign = field(default_factory=LQRDesign)
    tolerance: float = 1e-9
    max_iter: int = 1000
    name: str = "delay-LQR"

    def __post_init__(self) -> None:
        as_delays(self.delays)
        if not isinstance(self.weights, LQRDesign):
            raise ParameterError(f"weights must be an LQRDesign; got {type(self.weights).__name__}")
        object.__setattr__(self, "order", integer("order", self.order, low=1, high=MAX_ORDER))
        object.__setattr__(self, "tolerance", real("tolerance", self.tolerance, low=0.0, low_open=True))
        object.__setattr__(self, "max_iter", integer("max_iter", self.max_iter, low=1))

    def approximation(self, plant: PlatoonPlant, scale: float = 1.0) -> AugmentedPlatoon:
        """The Pade-approximated platoon with the design's delays times ``scale``."""
        d = self.delays
        return AugmentedPlatoon.of(plant, Delays(d.hdv * scale, d.cav * scale, d.actuation * scale), self.order)

    def __call__(self, plant: PlatoonPlant) -> NDArray[np.float64]:
        if not isinstance(plant, PlatoonPlant):
            raise ParameterError(f"plant must be a PlatoonPlant; got {type(plant).__name__}")
        Q, R = self.weights.weights(plant)
        K = self.weights(plant)
        done, step = 0.0, 1.0
        while done < 1.0:
            scale = min(1.0, done + step)
            loop = self.approximation(plant, scale)
            if math.isfinite(loop.cost(K, Q, R)[0]):
                tight = scale == 1.0
                K, _, _ = _minimize(loop, K, Q, R, self.tolerance if tight else 1e-4, self.max_iter)
                done, step = scale, 2.0 * step
                continue
            step /= 2.0
            if step < 1e-3:
                raise AnalysisError(
                    f"{self.name}: no static gain found that stabilizes the Pade-approximated platoon "
                    f"{plant.platoon} with delays {self.delays.to_dict()} (continuation stalled at "
                    f"{done:.3g} of them)")
        return K
