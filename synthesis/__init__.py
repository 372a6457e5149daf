"""Generic LTI controller synthesis: LQR (Riccati), and later H2, H-infinity and structured designs.

This package knows nothing of vehicles and never imports :mod:`symplatoon`.
Convention everywhere: ``u = -K x``.
"""

from .errors import (
    DimensionError,
    NotDetectableError,
    NotStabilizableError,
    NotStableError,
    SolverError,
    SynthesisError,
)
from .lqr import LQRResult, bryson, lqr, uncontrollable_unstable_modes

__all__ = [
    "DimensionError",
    "LQRResult",
    "NotDetectableError",
    "NotStabilizableError",
    "NotStableError",
    "SolverError",
    "SynthesisError",
    "bryson",
    "lqr",
    "uncontrollable_unstable_modes",
]
