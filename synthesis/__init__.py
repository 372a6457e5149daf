"""Generic LTI controller synthesis: LQR (Riccati), H2, H-infinity and structured designs (LMIs), norms.

This package knows nothing of vehicles and never imports :mod:`symplatoon`.
Convention everywhere: ``u = -K x``.
"""

from typing import TYPE_CHECKING, Any

from .errors import (
    ArgumentError,
    DimensionError,
    InaccurateError,
    InfeasibleError,
    NotDetectableError,
    NotStabilizableError,
    NotStableError,
    SolverError,
    SolverUnavailableError,
    SynthesisError,
    SynthesisWarning,
    UnboundedError,
)
from .lqr import LQRResult, bryson, lqr, uncontrollable_unstable_modes
from .norms import HinfNorm, h2_norm, hinf_norm, max_singular_value
from .plant import ClosedLoop, GeneralizedPlant, psd_sqrt

if TYPE_CHECKING:  # pragma: no cover
    from .lmi import (
        Certificate,
        H2Result,
        HinfResult,
        LMIBound,
        SolveInfo,
        StructuredHinfResult,
        h2_synthesis,
        hinf_lmi_bound,
        hinf_synthesis,
        structured_hinf_synthesis,
    )

#: The LMI routines, imported on first use (a user of the LQR and the norms does not load them).
_LMI_NAMES = ("Certificate", "H2Result", "HinfResult", "LMIBound", "SolveInfo", "StructuredHinfResult",
              "h2_synthesis", "hinf_lmi_bound", "hinf_synthesis", "structured_hinf_synthesis")


def __getattr__(name: str) -> Any:
    """Import :mod:`synthesis.lmi` when one of its names is first asked for."""
    if name in _LMI_NAMES:
        from . import lmi

        value = getattr(lmi, name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")

__all__ = [
    "ArgumentError",
    "Certificate",
    "ClosedLoop",
    "DimensionError",
    "GeneralizedPlant",
    "H2Result",
    "HinfNorm",
    "HinfResult",
    "InaccurateError",
    "InfeasibleError",
    "LMIBound",
    "LQRResult",
    "NotDetectableError",
    "NotStabilizableError",
    "NotStableError",
    "SolveInfo",
    "SolverError",
    "SolverUnavailableError",
    "StructuredHinfResult",
    "SynthesisError",
    "SynthesisWarning",
    "UnboundedError",
    "bryson",
    "h2_norm",
    "h2_synthesis",
    "hinf_lmi_bound",
    "hinf_norm",
    "hinf_synthesis",
    "lqr",
    "max_singular_value",
    "psd_sqrt",
    "structured_hinf_synthesis",
    "uncontrollable_unstable_modes",
]
