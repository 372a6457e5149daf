"""State-feedback synthesis by linear matrix inequalities (cvxpy; Clarabel by default, SCS as fallback).

Convention: ``u = -K x``; ``K = Z X^-1`` from the Lyapunov-type variable ``X`` and ``Z = K X``.

- :func:`h2_synthesis` -- H2-optimal gain (equals the LQR gain when ``z`` comes from ``(Q, R)``);
- :func:`hinf_synthesis` -- H-infinity gain from the bounded real lemma, minimizing ``gamma^2``;

  both take ``method="auto" | "riccati" | "lmi"``: by default the Riccati route (CARE for H2,
  bisection on the H-infinity Riccati equation) answers when it applies and the LMI otherwise or
  as the fallback (with a :class:`~synthesis.errors.SynthesisWarning`); the result's ``method``
  says which. Either way the answer carries the same eigenvalue-checked LMI certificate. The
  LMIs are solved on a balanced plant (:mod:`synthesis._scaling`) and certified unscaled
  (H-infinity: or in the balanced coordinates, when rounding makes that level tighter; a
  level below the closed loop's computed norm is refuted and never taken);
- :func:`structured_hinf_synthesis` -- gain restricted to a sparsity pattern, by a convex inner
  approximation or a non-smooth local optimization of the true norm;
- :func:`hinf_lmi_bound` -- certified H-infinity bound of a fixed system.

Strict inequalities carry an explicit margin (``X >= margin I``, ``LMI <= -margin I``); every
result is checked by the eigenvalues of its LMI blocks recomputed at the returned gain before
it is returned. Failures raise distinct errors: :class:`~synthesis.errors.InfeasibleError`,
:class:`~synthesis.errors.UnboundedError`, :class:`~synthesis.errors.InaccurateError`,
:class:`~synthesis.errors.SolverUnavailableError` (all :class:`~synthesis.errors.SolverError`).
cvxpy is imported only when a program is built.
"""

from ._h2 import H2Result, h2_synthesis
from ._hinf import HinfResult, LMIBound, hinf_lmi_bound, hinf_synthesis
from ._solve import DEFAULT_SOLVERS, Certificate, SolveInfo, solve_program
from ._structured import METHODS, StructuredHinfResult, hinf_gradient, structured_hinf_synthesis

__all__ = [
    "Certificate",
    "DEFAULT_SOLVERS",
    "H2Result",
    "HinfResult",
    "LMIBound",
    "METHODS",
    "SolveInfo",
    "StructuredHinfResult",
    "h2_synthesis",
    "hinf_gradient",
    "hinf_lmi_bound",
    "hinf_synthesis",
    "solve_program",
    "structured_hinf_synthesis",
]
