"""Scaling a generalized plant before synthesis, and mapping the answer back.

A synthesis problem is unchanged (up to known factors) by

- a state-coordinate change ``x = T x~`` (``T`` diagonal here, so gain patterns and
  block-diagonal Lyapunov matrices keep their structure),
- an input scaling ``u = Su u~`` (``Su`` diagonal),
- scalar scalings of the disturbance, ``w = sw w~``, and of the output, ``z~ = z / sz``, which
  multiply every closed-loop norm by ``sw / sz``.

:func:`balance` picks ``T`` by a symplectic diagonal balancing of the H2 Hamiltonian
(LAPACK ``gebal`` on ``[[A, -Bu R^-1 Bu'], [-Cz'Cz, -A']]``, then ``t = sqrt(d1 / d2)`` so that
``diag(T^-1, T)`` acts on it as a state-coordinate change), ``Su`` from the diagonal of
``Dzu'Dzu``, and ``sw``, ``sz`` to give the scaled disturbance and output matrices unit norm.
All factors are powers of two, so scaling and unscaling are exact in floating point.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg
from numpy.typing import NDArray

from .plant import GeneralizedPlant

__all__ = ["Scaling", "balance", "lmi_scaling", "riccati_balance"]


def _power_of_two(values: NDArray[np.float64]) -> NDArray[np.float64]:
    return np.exp2(np.round(np.log2(values)))


@dataclass(frozen=True, eq=False)
class Scaling:
    """``x = diag(t) x~``, ``u = diag(su) u~``, ``w = sw w~``, ``z~ = z / sz``.

    Examples
    --------
    >>> import numpy as np
    >>> from synthesis import GeneralizedPlant
    >>> plant = GeneralizedPlant.from_weights(A=[[0.0, 1e3], [0.0, 0.0]], Bw=[[0.0], [1.0]],
    ...                                       Bu=[[0.0], [1.0]], Q=np.eye(2), R=1.0)
    >>> scaling = balance(plant)
    >>> scaled = scaling.plant(plant)
    >>> bool(np.abs(scaled.A).max() < np.abs(plant.A).max())
    True
    >>> K = np.array([[1.0, 2.0]])
    >>> bool(np.allclose(scaling.gain(scaling.scaled_gain(K)), K))
    True
    """

    T: NDArray[np.float64]
    T_inv: NDArray[np.float64]
    su: NDArray[np.float64]
    sw: float
    sz: float

    def plant(self, plant: GeneralizedPlant) -> GeneralizedPlant:
        """The scaled plant ``(T^-1 A T, T^-1 Bw sw, T^-1 Bu Su, Cz T / sz, Dzu Su / sz)``."""
        T, Ti, su = self.T, self.T_inv, self.su
        return GeneralizedPlant(A=Ti @ plant.A @ T, Bw=Ti @ plant.Bw * self.sw, Bu=Ti @ plant.Bu * su[None, :],
                                Cz=plant.Cz @ T / self.sz, Dzu=plant.Dzu * su[None, :] / self.sz)

    def gain(self, K_scaled: NDArray[np.float64]) -> NDArray[np.float64]:
        """Original-coordinate gain ``K = Su K~ T^-1`` (``u = -K x``)."""
        return self.su[:, None] * K_scaled @ self.T_inv

    def scaled_gain(self, K: NDArray[np.float64]) -> NDArray[np.float64]:
        """``K~ = Su^-1 K T``."""
        return K @ self.T / self.su[:, None]

    def lyapunov(self, X_scaled: NDArray[np.float64]) -> NDArray[np.float64]:
        """Original-coordinate Lyapunov matrix of ``A X + X A' + Bw Bw' < 0``: ``X = T X~ T' / sw^2``."""
        X = self.T @ X_scaled @ self.T.T / self.sw**2
        return (X + X.T) / 2


    def level(self, value: float) -> float:
        """Original norm (H2 or H-infinity) of a scaled norm: ``value * sz / sw``."""
        return float(value) * self.sz / self.sw


def balance(plant: GeneralizedPlant) -> Scaling:
    """The :class:`Scaling` described in the module documentation.

    Examples
    --------
    >>> import numpy as np
    >>> from synthesis import GeneralizedPlant
    >>> d = np.array([1e-3, 1.0, 1e3])
    >>> A = d[:, None] * np.array([[-1.0, 1.0, 0.0], [0.0, -1.0, 1.0], [1.0, 0.0, -1.0]]) / d[None, :]
    >>> plant = GeneralizedPlant.from_weights(A=A, Bw=np.eye(3), Bu=np.ones((3, 1)), Q=np.eye(3), R=1.0)
    >>> scaling = balance(plant)
    >>> float(np.abs(scaling.plant(plant).A).max()) < 1e-3 * float(np.abs(A).max())
    True
    """
    n = plant.n_states
    R = plant.Dzu.T @ plant.Dzu
    diagonal = np.diag(R).copy()
    su = _power_of_two(1.0 / np.sqrt(np.where(diagonal > 0.0, diagonal, 1.0)))
    Bu = plant.Bu * su[None, :]
    Rs = R * su[:, None] * su[None, :]
    G = Bu @ np.linalg.pinv(Rs) @ Bu.T
    H = np.block([[plant.A, -G], [-(plant.Cz.T @ plant.Cz), -plant.A.T]])
    if np.any(H):
        _, (scale, _) = scipy.linalg.matrix_balance(H, permute=False, separate=True)
        t = _power_of_two(np.sqrt(scale[:n] / scale[n:]))
    else:
        t = np.ones(n)
    Bw = plant.Bw / t[:, None]
    norm_w = float(np.linalg.norm(Bw, 2)) if Bw.size else 0.0
    sw = float(_power_of_two(np.array(1.0 / norm_w))) if norm_w > 0.0 else 1.0
    output = np.hstack([plant.Cz * t[None, :], plant.Dzu * su[None, :]])
    norm_z = float(np.linalg.norm(output, 2))
    sz = float(_power_of_two(np.array(norm_z))) if norm_z > 0.0 else 1.0
    return Scaling(T=np.diag(t), T_inv=np.diag(1.0 / t), su=su, sw=sw, sz=sz)


def riccati_balance(scaling: Scaling, P: NDArray[np.float64], Y: NDArray[np.float64]) -> Scaling:
    """``scaling`` followed by the state change that makes the scaled ``P`` and ``Y`` equal and diagonal.

    ``P`` (a Riccati solution) and ``Y`` (a closed-loop Gramian), both positive definite and in
    the coordinates of ``scaling``, become ``T'PT = T^-1 Y T^-T = Sigma`` (a balanced
    realization): the LMI variable, which lies between a Gramian and an inverse Riccati
    solution, is then as well conditioned as the problem allows. Returns ``scaling`` unchanged
    when either matrix is not numerically positive definite.

    Examples
    --------
    >>> import numpy as np
    >>> from synthesis import GeneralizedPlant
    >>> plant = GeneralizedPlant.from_weights(A=-1.0, Bw=1.0, Bu=1.0, Q=1.0, R=1.0)
    >>> balanced = riccati_balance(balance(plant), np.array([[4.0]]), np.array([[0.25]]))
    >>> float(balanced.T[0, 0] * balance(plant).T_inv[0, 0])
    0.5
    """
    try:
        LP = np.linalg.cholesky((P + P.T) / 2)
        LY = np.linalg.cholesky((Y + Y.T) / 2)
    except np.linalg.LinAlgError:
        return scaling
    U, sigma, Vt = np.linalg.svd(LP.T @ LY)
    if not (sigma.size and sigma[-1] > 0.0 and np.all(np.isfinite(sigma))):
        return scaling
    root = np.sqrt(sigma)
    T = (LY @ Vt.T) / root[None, :]
    T_inv = (U.T @ LP.T) / root[:, None]
    return Scaling(T=scaling.T @ T, T_inv=T_inv @ scaling.T_inv, su=scaling.su, sw=scaling.sw, sz=scaling.sz)


def lmi_scaling(plant: GeneralizedPlant, hinf_step: float | None = None) -> tuple[Scaling, float | None]:
    """:func:`balance`, then :func:`riccati_balance` on a Riccati solution and a closed-loop Gramian.

    For the H2 LMI (``hinf_step=None``): the H2 Riccati solution ``P`` and the regularized
    Gramian of the H2 closed loop. For the H-infinity LMI: the H-infinity Riccati solution
    ``P`` at ``(1 + hinf_step) gamma_opt`` and ``Y = gamma^2 P^-1`` (the bounded-real-lemma
    variable of the central gain there). The second step needs the Riccati route (``Dzu`` of
    full column rank, stabilizing solutions); without it the diagonal :func:`balance` is returned.

    Returns
    -------
    scaling : Scaling
    optimum : float or None
        The bisected optimal H-infinity level of the scaled plant (``hinf_step`` given and the
        Riccati route available), else None.
    """
    from ._riccati import h2_riccati, hinf_level, hinf_riccati, regular
    from .errors import SynthesisError

    scaling = balance(plant)
    scaled = scaling.plant(plant)
    try:
        data = regular(scaled)
        if hinf_step is not None:
            optimum = hinf_level(data, rtol=1e-8)[1]
            level = optimum * (1.0 + hinf_step)
            P = hinf_riccati(data, level)
            if P is None:
                return scaling, optimum
            return riccati_balance(scaling, P, level**2 * np.linalg.inv(P)), optimum
        P = h2_riccati(data)
        Acl = scaled.A - scaled.Bu @ data.gain(P)
        rho = 1e-2 * max(float(np.linalg.norm(scaled.Bw, 2)) ** 2, 1e-300)
        W = scaled.Bw @ scaled.Bw.T + rho * np.eye(scaled.n_states)
        Y = scipy.linalg.solve_continuous_lyapunov(Acl, -W)
    except (SynthesisError, np.linalg.LinAlgError, ValueError):
        return scaling, None
    return riccati_balance(scaling, P, Y), None
