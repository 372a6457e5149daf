"""Plants shared by the synthesis tests: seeded random systems and the platoon plants (built by symplatoon)."""

from __future__ import annotations

import numpy as np

from synthesis import GeneralizedPlant

from symplatoon.design.lqr import LQRDesign
from symplatoon.traffic.plant import assemble
from symplatoon.traffic.topology import Topology


def random_stable(rng: np.random.Generator, n: int, inputs: int, outputs: int,
                  feedthrough: bool) -> tuple[np.ndarray, ...]:
    """A random stable system; about a third get a lightly damped spectrum."""
    M = rng.standard_normal((n, n))
    shift = np.linalg.eigvals(M).real.max() + (rng.uniform(0.01, 0.1) if rng.random() < 0.3 else rng.uniform(0.1, 2.0))
    A = M - shift * np.eye(n)
    B = rng.standard_normal((n, inputs))
    C = rng.standard_normal((outputs, n))
    D = rng.standard_normal((outputs, inputs)) if feedthrough else np.zeros((outputs, inputs))
    return A, B, C, D


def platoon_generalized(topology: str, m: int, lin) -> GeneralizedPlant:
    """Disturbance H (velocity ahead), control B, z = [x; u] with the paper's Q = I, R = 1."""
    plant = assemble(Topology.parse(topology, m), lin)
    Q, R = LQRDesign().weights(plant)
    return GeneralizedPlant.from_weights(A=plant.A, Bw=plant.H, Bu=plant.B, Q=Q, R=R)


def conditioned_plant(seed: int) -> tuple[GeneralizedPlant, str]:
    """A seeded random stabilizable plant, n = 2..6; three in four are badly conditioned.

    ``seed % 4`` picks the kind: ``"plain"``; ``"scaled"`` (state coordinates scaled by
    ``10^U(-3, 3)`` while the weights stay ``Q = I``, so the scaling changes the problem, not
    only its coordinates); ``"weak"`` (a mode, unstable half of the time, that ``Bu`` reaches
    only through a factor ``10^U(-4, -2)``); ``"both"``. The weak mode keeps the plant
    stabilizable, but drives ``||K_LQR||`` and ``cond(P)`` up to 1e4 and 1e10.
    """
    rng = np.random.default_rng(seed)
    kind = ("plain", "scaled", "weak", "both")[seed % 4]
    n, nu, nw = int(rng.integers(2, 7)), int(rng.integers(1, 3)), int(rng.integers(1, 3))
    M = rng.standard_normal((n, n))
    A = M - (np.linalg.eigvals(M).real.max() - rng.uniform(-1.0, 0.5)) * np.eye(n)
    Bu = rng.standard_normal((n, nu))
    if kind in ("weak", "both"):
        # block triangular [[A11, a], [0, lam]] in random coordinates; lam reached through eps only
        lam = rng.uniform(0.05, 1.0) if rng.random() < 0.5 else -rng.uniform(0.05, 1.0)
        A[-1, :-1] = 0.0
        A[-1, -1] = lam
        Bu[-1] *= 10.0 ** rng.uniform(-4.0, -2.0)
        V = rng.standard_normal((n, n)) + 2.0 * np.eye(n)
        A, Bu = V @ A @ np.linalg.inv(V), V @ Bu
    if kind in ("scaled", "both"):
        d = 10.0 ** rng.uniform(-3.0, 3.0, n)
        A, Bu = (d[:, None] * A) / d[None, :], d[:, None] * Bu
    Bw = rng.standard_normal((n, nw)) * (10.0 ** rng.uniform(-1.0, 1.0))
    L = rng.standard_normal((n, n))
    Q = np.eye(n) if kind in ("scaled", "both") else L @ L.T + 0.1 * np.eye(n)
    R = np.diag(rng.uniform(0.5, 2.0, nu))
    return GeneralizedPlant.from_weights(A=A, Bw=Bw, Bu=Bu, Q=Q, R=R), kind
