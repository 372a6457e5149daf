"""Platoon closed loops as responses: ``u = -K x`` on a plant, with or without delays, and their symbolic form."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._lazy import sympy as sp
from ..errors import AnalysisError
from ..linear.delayed import DelayedStateSpace, _split_rows
from ..linear.state_space import StateSpaceResponse
from ..models.base import Linearization
from .delays import Delays
from .plant import assemble_symbolic, vehicle_chain
from .topology import Platoon, Topology

if TYPE_CHECKING:  # pragma: no cover

    from .plant import PlatoonPlant

__all__ = ['car_following_state_space', 'delayed_car_following', 'closed_loop', 'symbolic_closed_loop']


def closed_loop(plant: PlatoonPlant, K: ArrayLike) -> StateSpaceResponse:
    """The platoon under ``u = -K x``: ``G_m(s) = C (sI - (A - B K))^-1 H`` (eq. 29, sign fixed).

    The paper prints ``A + BK`` with ``K = R^-1 B'P``; with that K the stabilizing
    closed loop is ``A - BK``, which is what is used here and everywhere in the package.

    Raises
    ------
    AnalysisError
        If ``A - B K`` is not Hurwitz (spectral abscissa ``>= 0``, no margin): the frequency
        response of an unstable loop is not its response to a disturbance, and every analysis
        of the package would misread it. (To inspect such a loop anyway, build
        ``StateSpaceResponse(plant.closed_loop_matrix(K), plant.H, plant.C)`` yourself.)

    Examples
    --------
    >>> from symplatoon.models import ovm
    >>> from symplatoon.traffic.plant import assemble
    >>> from symplatoon.design.lqr import LQRDesign
    >>> from symplatoon.traffic.topology import Topology
    >>> plant = assemble(Topology.msl(3), ovm().linearize(15.0))
    >>> round(closed_loop(plant, LQRDesign()(plant)).dc_gain, 12)
    1.0
    >>> closed_loop(assemble(Topology.mpf(2), ovm().linearize(15.0)), [[0.0, 0.0, 0.0, 0.0]])
    Traceback (most recent call last):
    ...
    symplatoon.errors.AnalysisError: gain K does not stabilize the platoon 1C0 (size 2): A - B K has spectral abscissa +0 (must be < 0)
    """
    loop = StateSpaceResponse(A=plant.closed_loop_matrix(K), H=plant.H, C=plant.C)
    if not loop.is_internally_stable:
        raise AnalysisError(f"gain K does not stabilize the platoon {plant.platoon} (size {plant.m}): "
                            f"A - B K has spectral abscissa {loop.spectral_abscissa:+.3g} (must be < 0)")
    return loop


def car_following_state_space(linearization: Linearization) -> StateSpaceResponse:
    """One vehicle of linearized law (eq. 5) as a state space ``[s~, v~]``; its G is eq. 20 / eq. 23.

    Examples
    --------
    >>> from symplatoon.models import ovm
    >>> G = car_following_state_space(ovm().linearize(15.0))
    >>> np.round(G.A, 12).tolist(), round(G.dc_gain, 12)
    ([[0.0, -1.0], [0.942477796077, -1.5]], 1.0)
    """
    A, H, C = vehicle_chain(1, *linearization.alphas)
    return StateSpaceResponse(A=np.array(A, dtype=float), H=np.array(H, dtype=float).reshape(2, 1),
                              C=np.array(C, dtype=float).reshape(1, 2))


def symbolic_closed_loop(platoon: Platoon | Topology, simplify: bool = True) -> tuple[sp.Expr, tuple[sp.Symbol, ...]]:
    """``G(s)`` of a platoon shape with ``alpha1..3`` and the gain entries ``k_1..k_2m`` as sympy symbols.

    Returns the rational expression and the gain symbols. Practical for ``m <= 3``. With
    ``simplify=True`` numerator and denominator are expanded and their polynomial gcd is
    cancelled (``sympy.cancel``: deterministic, about 1 s for m = 3). ``sympy.factor`` is not
    applied: its multivariate factorization picks random evaluation points and was seen to take
    from 0.05 s to minutes on the same input; call it yourself if you want factors.

    Examples
    --------
    >>> G, k = symbolic_closed_loop(Topology.msl(2))
    >>> sp.simplify(G.subs(sp.Symbol("s"), 0))
    1
    """
    A, B, H, C = assemble_symbolic(platoon)
    m = A.shape[0] // 2
    s = sp.Symbol("s")
    gains = sp.symbols(f"k_1:{2 * m + 1}", real=True)
    K = sp.Matrix([list(gains)])
    pencil = s * sp.eye(2 * m) - (A - B * K)
    numerator = (C * pencil.adjugate() * H)[0, 0]
    denominator = pencil.det(method="berkowitz")
    G = numerator / denominator
    if simplify:
        G = sp.cancel(sp.expand(numerator) / sp.expand(denominator))
    return G, tuple(gains)


def feedback_delay(platoon: Platoon, state: int, delays: Delays) -> float:
    """The delay of a platoon CAV's feedback on state ``state``: ``actuation`` on its own two, ``sigma`` on the others.

    Examples
    --------
    >>> feedback_delay(Platoon(1, 1, "add"), 2, Delays(cav=0.2, actuation=0.05)), feedback_delay(Platoon(1, 1, "add"), 0, Delays(cav=0.2))
    (0.05, 0.2)
    """
    return delays.actuation if _own_states(platoon)[state] else delays.cav


def _own_states(platoon: Platoon) -> NDArray[np.bool_]:
    own = np.zeros(2 * platoon.size, dtype=bool)
    own[2 * platoon.cav_index:2 * platoon.cav_index + 2] = True
    return own


def delayed_closed_loop(plant: PlatoonPlant, K: ArrayLike, delays: Delays) -> DelayedStateSpace:
    """The closed loop of ``plant`` under ``u = -K x`` with ``delays`` (module docs), whatever ``K`` was designed on.

    The HDV law rows of ``plant.A`` (and the CAV's under ``"add"``) are delayed by ``tau``, the
    feedback ``-B K`` by :func:`feedback_delay` column by column.

    Examples
    --------
    >>> from symplatoon.models import ovm
    >>> from symplatoon.traffic.plant import assemble
    >>> plant = assemble(Platoon(1, 1, "add"), ovm().linearize(15.0))
    >>> K = np.array([[0.0, 0.0, 0.0, 0.5, 0.0, 0.0]])
    >>> model = delayed_closed_loop(plant, K, Delays(hdv=0.3, cav=0.1))
    >>> [delay for delay, _, _ in model.terms]
    [0.0, 0.1, 0.3]
    >>> bool(np.array_equal(model.delay_free.A, plant.closed_loop_matrix(K)))
    True
    """
    K = np.asarray(K, dtype=float).reshape(1, -1)
    terms = _split_rows(plant.A, plant.H, delays.hdv)
    feedback = -plant.B @ K  # only the CAV's velocity row
    own = _own_states(plant.platoon)
    zero_h = np.zeros((plant.n_states, 1))
    terms.append((delays.actuation, np.where(own[None, :], feedback, 0.0), zero_h))
    terms.append((delays.cav, np.where(own[None, :], 0.0, feedback), zero_h))
    return DelayedStateSpace(tuple(terms), plant.C)


def delayed_car_following(linearization: Linearization, delay: float) -> DelayedStateSpace:
    """One vehicle of linearized law (eq. 5) reacting after ``delay`` (HDV: tau, CACC: sigma).

    Examples
    --------
    >>> from symplatoon.models import ovm
    >>> G = delayed_car_following(ovm().linearize(15.0), 0.0)
    >>> bool(np.allclose(G.frequency_response([0.45]), G.delay_free.frequency_response([0.45]), atol=1e-14))
    True
    """
    A, H, C = vehicle_chain(1, *linearization.alphas)
    return DelayedStateSpace(_split_rows(np.array(A, dtype=float), np.array(H, dtype=float).reshape(-1, 1), delay),
                             np.array(C, dtype=float).reshape(1, -1))
