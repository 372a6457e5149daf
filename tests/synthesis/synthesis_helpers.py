"""Plants shared by the synthesis tests: seeded random systems and the platoon plants (built by symplatoon)."""

from __future__ import annotations

import numpy as np

from synthesis import GeneralizedPlant

from symplatoon.design import LQRDesign
from symplatoon.platoon import assemble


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
    plant = assemble(topology, m, lin)
    Q, R = LQRDesign().weights(plant)
    return GeneralizedPlant.from_weights(A=plant.A, Bw=plant.H, Bu=plant.B, Q=Q, R=R)
