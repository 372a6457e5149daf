"""Controller designs: callables from a platoon plant to a state-feedback gain ``K`` (``u = -K x``).

Any callable ``design(plant) -> K`` with ``K`` of shape ``(1, 2m)`` plugs into the
string-stability analysis; :class:`LQRDesign` is the paper's choice (eq. 24-28).
"""

from __future__ import annotations

import time
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

import synthesis

from ._validation import integer, real
from .errors import ParameterError
from .platoon import PlatoonPlant

#: The ``format`` key of a gains file (:meth:`PrecomputedDesign.save`).
_GAINS_FORMAT = "symplatoon-gains/1"

__all__ = ["Design", "H2Design", "HinfDesign", "LQRDesign", "PrecomputedDesign", "StructuredHinfDesign"]


@runtime_checkable
class Design(Protocol):
    """A controller design: ``K = design(plant)``, with ``u = -K x``.

    Examples
    --------
    Any callable from a :class:`~symplatoon.platoon.PlatoonPlant` to a ``(1, 2m)`` gain is a
    design; here an LQR with a cheaper control (``R = 0.1`` instead of 1), which lowers the
    critical penetration of MSL with M = 4 from 30 % to 20 % on the paper's grid:

    >>> import numpy as np
    >>> import synthesis
    >>> from symplatoon import Topology, TrafficSetup, critical_penetration
    >>> def cheap_control(plant):
    ...     return synthesis.lqr(plant.A, plant.B, np.eye(plant.n_states), 0.1).K
    >>> isinstance(cheap_control, Design), isinstance(LQRDesign(), Design)
    (True, True)
    >>> critical_penetration(Topology.msl(4), TrafficSetup(design=cheap_control)).grid_critical
    0.2
    """

    def __call__(self, plant: PlatoonPlant) -> NDArray[np.float64]: ...


@dataclass(frozen=True)
class LQRDesign:
    """LQR (eq. 24-28) with weights from Bryson's rule or given directly.

    By default ``Q = diag(1/spacing_max^2, 1/velocity_max^2, ...)`` and ``R = 1/u_max^2``
    (Bryson's rule: the largest acceptable spacing error, m, velocity error, m/s, and
    control, m/s^2). The paper's Table I (``Q_i = 1``, ``R = 1``) is the default, all bounds 1.
    ``state_weights=(q_s, q_v)`` and ``input_weight=r`` set the per-vehicle diagonal of Q
    and R directly instead. For a full (non-diagonal) Q, pass any callable ``plant -> K``
    built on :func:`synthesis.lqr` as the design.

    Parameters
    ----------
    spacing_max, velocity_max, u_max : float
        Bryson bounds (positive).
    state_weights : (float, float), optional
        ``(q_s, q_v) >= 0`` repeated for every vehicle; overrides the spacing / velocity bounds.
    input_weight : float, optional
        ``r > 0``; overrides ``u_max``.

    Examples
    --------
    >>> import numpy as np
    >>> from symplatoon.models import ovm
    >>> from symplatoon.platoon import assemble
    >>> from symplatoon.topology import Topology
    >>> plant = assemble(Topology.msl(2), ovm().linearize(15.0))
    >>> K = LQRDesign()(plant)
    >>> K.shape
    (1, 4)
    >>> Q, R = LQRDesign(spacing_max=2.0, u_max=0.5).weights(plant)
    >>> np.diag(Q).tolist(), R.tolist()
    ([0.25, 1.0, 0.25, 1.0], [[4.0]])
    >>> bool(np.allclose(LQRDesign(state_weights=(0.25, 1.0), input_weight=4.0)(plant),
    ...                  LQRDesign(spacing_max=2.0, u_max=0.5)(plant)))
    True
    """

    spacing_max: float = 1.0
    velocity_max: float = 1.0
    u_max: float = 1.0
    state_weights: tuple[float, float] | None = None
    input_weight: float | None = None
    name: str = "LQR"

    def __post_init__(self) -> None:
        for name in ("spacing_max", "velocity_max", "u_max"):
            object.__setattr__(self, name, real(name, getattr(self, name), low=0.0, low_open=True))
        if self.state_weights is not None:
            values = tuple(self.state_weights)
            if len(values) != 2:
                raise ParameterError(f"state_weights must be (q_spacing, q_velocity); got {self.state_weights!r}")
            object.__setattr__(self, "state_weights",
                               tuple(real(f"state_weights[{i}]", q, low=0.0) for i, q in enumerate(values)))
        if self.input_weight is not None:
            object.__setattr__(self, "input_weight", real("input_weight", self.input_weight, low=0.0, low_open=True))

    def weights(self, plant: PlatoonPlant) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``(Q, R)`` for ``plant``."""
        Q, R = synthesis.bryson(np.tile([self.spacing_max, self.velocity_max], plant.m), self.u_max)
        if self.state_weights is not None:
            Q = np.diag(np.tile(self.state_weights, plant.m))
        if self.input_weight is not None:
            R = np.array([[self.input_weight]])
        return Q, R

    def __call__(self, plant: PlatoonPlant) -> NDArray[np.float64]:
        Q, R = self.weights(plant)
        return synthesis.lqr(plant.A, plant.B, Q, R).K


@dataclass(frozen=True)
class _WeightedDesign:
    """Shared part of the LMI designs: the generalized plant on the LQR weights.

    The disturbance is the velocity of the vehicle ahead (``Bw = plant.H``), the control is the
    CAV's input (``Bu = plant.B``) and ``z = [Q^1/2 x; R^1/2 u]`` with the weights of
    :attr:`weights`, so every design is judged on the same performance output as the LQR.
    """

    weights: LQRDesign = field(default_factory=LQRDesign)
    solver: str | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.weights, LQRDesign):
            raise ParameterError(f"weights must be an LQRDesign; got {type(self.weights).__name__}")
        if self.solver is not None and not isinstance(self.solver, str):
            raise ParameterError(f"solver must be a solver name or None; got {self.solver!r}")

    def generalized_plant(self, plant: PlatoonPlant) -> synthesis.GeneralizedPlant:
        """``dx = A x + H v_p + B u``, ``z = [Q^1/2 x; R^1/2 u]``."""
        if not isinstance(plant, PlatoonPlant):
            raise ParameterError(f"plant must be a PlatoonPlant; got {type(plant).__name__}")
        Q, R = self.weights.weights(plant)
        return synthesis.GeneralizedPlant.from_weights(A=plant.A, Bw=plant.H, Bu=plant.B, Q=Q, R=R)


@dataclass(frozen=True)
class H2Design(_WeightedDesign):
    """H2-optimal state feedback by LMIs (:func:`synthesis.h2_synthesis`) on the LQR weights.

    The state-feedback H2 gain does not depend on the disturbance input, so this design
    reproduces :class:`LQRDesign` by an independent route (a cross-check, not a new controller).

    Examples
    --------
    >>> import numpy as np
    >>> from symplatoon.models import ovm
    >>> from symplatoon.platoon import assemble
    >>> from symplatoon.topology import Topology
    >>> plant = assemble(Topology.msl(2), ovm().linearize(15.0))
    >>> bool(np.allclose(H2Design()(plant), LQRDesign()(plant), rtol=1e-4, atol=1e-6))
    True
    """

    name: str = "H2"

    def synthesize(self, plant: PlatoonPlant) -> synthesis.H2Result:
        """The full :class:`synthesis.H2Result`."""
        return synthesis.h2_synthesis(self.generalized_plant(plant), solver=self.solver)

    def __call__(self, plant: PlatoonPlant) -> NDArray[np.float64]:
        return self.synthesize(plant).K


@dataclass(frozen=True)
class HinfDesign(_WeightedDesign):
    """H-infinity state feedback from the bounded real lemma (:func:`synthesis.hinf_synthesis`).

    Minimizes the worst-case gain from the velocity of the vehicle ahead to
    ``z = [Q^1/2 x; R^1/2 u]``. ``backoff`` (default 1 %) accepts a slightly larger level
    in exchange for moderate gains: on MSL platoons the optimal level is approached only by
    gains of order ``1 / margin`` (1e7 and more).

    Examples
    --------
    >>> from symplatoon.models import ovm
    >>> from symplatoon.platoon import assemble
    >>> from symplatoon.topology import Topology
    >>> HinfDesign()(assemble(Topology.mpf(2), ovm().linearize(15.0))).shape
    (1, 4)
    """

    backoff: float = 0.01
    name: str = "Hinf"

    def __post_init__(self) -> None:
        super().__post_init__()
        object.__setattr__(self, "backoff", real("backoff", self.backoff, low=0.0, high=1.0))

    def synthesize(self, plant: PlatoonPlant) -> synthesis.HinfResult:
        """The full :class:`synthesis.HinfResult`."""
        return synthesis.hinf_synthesis(self.generalized_plant(plant), solver=self.solver, backoff=self.backoff)

    def __call__(self, plant: PlatoonPlant) -> NDArray[np.float64]:
        return self.synthesize(plant).K


@dataclass(frozen=True)
class StructuredHinfDesign(_WeightedDesign):
    """Sparse H-infinity feedback: the CAV uses only its own states and those of its ``neighbours`` nearest vehicles.

    The CAV's ``k`` nearest vehicles are those at most ``k`` places ahead of or behind it in
    its platoon (the ``k`` adjacent ones when it sits at an end, as under MPF and MSL);
    ``neighbours >= m - 1`` gives the full pattern.

    Parameters
    ----------
    neighbours : int
        ``k >= 0``, vehicles whose ``[s~, v~]`` the CAV may feed back.
    method : str
        ``"block-lyapunov"`` (convex) or ``"nonsmooth"`` (local optimization of the true norm
        from the convex solution), see :func:`synthesis.structured_hinf_synthesis`.
    backoff : float
        Of the convex program.

    Examples
    --------
    >>> from symplatoon.models import ovm
    >>> from symplatoon.platoon import assemble
    >>> from symplatoon.topology import Topology
    >>> plant = assemble(Topology.mpf(4), ovm().linearize(15.0))
    >>> StructuredHinfDesign(neighbours=1).pattern(plant).astype(int).tolist()
    [[0, 0, 0, 0, 1, 1, 1, 1]]
    >>> K = StructuredHinfDesign(neighbours=1)(plant)
    >>> K[0, :4].tolist()
    [0.0, 0.0, 0.0, 0.0]
    """

    neighbours: int = 1
    method: str = "block-lyapunov"
    backoff: float = 0.01
    max_iter: int = 100
    name: str = "Hinf-struct"

    def __post_init__(self) -> None:
        super().__post_init__()
        object.__setattr__(self, "neighbours", integer("neighbours", self.neighbours, low=0))
        object.__setattr__(self, "max_iter", integer("max_iter", self.max_iter, low=1))
        object.__setattr__(self, "backoff", real("backoff", self.backoff, low=0.0, high=1.0))
        from synthesis.lmi import METHODS

        if self.method not in METHODS:
            raise ParameterError(f"method must be one of {list(METHODS)}; got {self.method!r}")

    def pattern(self, plant: PlatoonPlant) -> NDArray[np.bool_]:
        """Boolean ``(1, 2m)`` mask of the states the CAV may use."""
        cav = plant.platoon.cav_index
        vehicles = np.arange(plant.m)
        allowed = np.abs(vehicles - cav) <= self.neighbours
        return np.repeat(allowed, 2).reshape(1, -1)

    def synthesize(self, plant: PlatoonPlant) -> synthesis.StructuredHinfResult:
        """The full :class:`synthesis.StructuredHinfResult`."""
        return synthesis.structured_hinf_synthesis(
            self.generalized_plant(plant), self.pattern(plant), method=self.method, solver=self.solver,
            backoff=self.backoff, max_iter=self.max_iter)

    def __call__(self, plant: PlatoonPlant) -> NDArray[np.float64]:
        return self.synthesize(plant).K


def _nonfinite(K: NDArray[np.float64]) -> str:
    """``"K[0, 2] = nan, K[0, 3] = inf"`` for the entries of the gain row ``K`` that are not finite ("" if none)."""
    row = np.asarray(K, dtype=float).reshape(-1)
    return ", ".join(f"K[0, {j}] = {row[j]}" for j in np.flatnonzero(~np.isfinite(row)))


@dataclass(frozen=True, eq=False)
class PrecomputedDesign:
    """The gains of another design, computed once per platoon; ``K`` by look-up afterwards.

    The LMI designs take 0.1-2 s per platoon and the non-smooth one several seconds, and the
    analysis, the simulator and the comparison scripts each ask for ``m = 2..M``: compute the
    gains once with :meth:`of` (or :meth:`symplatoon.stability.TrafficSetup.precomputed`) and
    reuse them. A plant is found by its shape and matrices ``A``, ``B``; any other
    plant (e.g. from another equilibrium speed) is refused rather than given a wrong gain.

    Parameters
    ----------
    plants : tuple of PlatoonPlant
    gains : tuple of ndarray
        ``gains[i]`` is the ``(1, 2m)`` gain of ``plants[i]``.
    seconds : float
        Wall time the original design took for all plants.
    source : str
        Where the gains come from (named when a plant is refused; set by :meth:`load`).

    Examples
    --------
    >>> import numpy as np
    >>> from symplatoon.models import ovm
    >>> from symplatoon.platoon import assemble
    >>> from symplatoon.topology import Topology
    >>> plants = [assemble(Topology.msl(m), ovm().linearize(15.0)) for m in (2, 3)]
    >>> design = PrecomputedDesign.of(LQRDesign(), plants)
    >>> bool(np.array_equal(design(plants[1]), LQRDesign()(plants[1])))
    True
    >>> design(assemble(Topology.msl(3), ovm().linearize(20.0)))
    Traceback (most recent call last):
    ...
    symplatoon.errors.ParameterError: plant: expected one of the precomputed platoons (0C1+, 0C2+); got 0C2+ with other matrices
    """

    plants: tuple[PlatoonPlant, ...]
    gains: tuple[NDArray[np.float64], ...]
    seconds: float = 0.0
    source: str = ""

    def __post_init__(self) -> None:
        plants, gains = tuple(self.plants), tuple(np.array(K, dtype=float).reshape(1, -1) for K in self.gains)
        if len(plants) != len(gains):
            raise ParameterError(f"gains: expected one per plant ({len(plants)}); got {len(gains)}")
        for i, (plant, K) in enumerate(zip(plants, gains)):
            if not isinstance(plant, PlatoonPlant):
                raise ParameterError(f"plants[{i}]: expected a PlatoonPlant; got {type(plant).__name__}")
            if K.size != plant.n_states:
                raise ParameterError(f"gains[{i}]: expected {plant.n_states} entries; got {K.size}")
            bad = _nonfinite(K)
            if bad:
                raise ParameterError(f"gains[{i}] (platoon {plant.platoon}): expected finite entries; got {bad}")
            K.setflags(write=False)
        object.__setattr__(self, "plants", plants)
        object.__setattr__(self, "gains", gains)
        object.__setattr__(self, "seconds", real("seconds", self.seconds, low=0.0))
        if not isinstance(self.source, str):
            raise ParameterError(f"source must be a string; got {self.source!r}")

    @classmethod
    def of(cls, design: Design, plants: Iterable[PlatoonPlant]) -> PrecomputedDesign:
        """Run ``design`` on every plant once (timed)."""
        plants = tuple(plants)
        start = time.perf_counter()
        gains = tuple(np.asarray(design(plant), dtype=float) for plant in plants)
        return cls(plants, gains, time.perf_counter() - start)

    def __call__(self, plant: PlatoonPlant) -> NDArray[np.float64]:
        for known, K in zip(self.plants, self.gains):
            if known.platoon == plant.platoon and np.array_equal(known.A, plant.A) \
                    and np.array_equal(known.B, plant.B):
                return K.copy()
        names = ", ".join(str(known.platoon) for known in self.plants)
        same_shape = any(known.platoon == plant.platoon for known in self.plants)
        raise ParameterError(f"plant: expected one of the precomputed platoons ({names}); got "
                             f"{plant.platoon}{' with other matrices' if same_shape else ''}"
                             f"{f' ({self.source})' if self.source else ''}")

    def save(self, path: str | Path, metadata: Mapping[str, Any] | None = None) -> Path:
        """Write the gains, their plants (shape, HDV linearization, ``A``, ``B``) and ``metadata`` as JSON, atomically.

        Examples
        --------
        >>> import pathlib, tempfile
        >>> from symplatoon.models import ovm
        >>> from symplatoon.platoon import assemble
        >>> from symplatoon.topology import Topology
        >>> plants = [assemble(Topology.msl(m), ovm().linearize(15.0)) for m in (2, 3)]
        >>> path = PrecomputedDesign.of(LQRDesign(), plants).save(pathlib.Path(tempfile.mkdtemp()) / "gains.json")
        >>> loaded = PrecomputedDesign.load(path)
        >>> bool(np.array_equal(loaded(plants[1]), LQRDesign()(plants[1])))
        True
        >>> loaded(assemble(Topology.msl(3), ovm().linearize(20.0)))  # doctest: +ELLIPSIS
        Traceback (most recent call last):
        ...
        symplatoon.errors.ParameterError: plant: ... got 0C2+ with other matrices (the gains in ... were made for OVM HDVs at v* = 15 m/s ...)
        """
        import json

        from ._files import atomic_write_text

        rows = [{"shape": plant.platoon.label, "ahead": plant.platoon.ahead, "behind": plant.platoon.behind,
                 "cav_law": plant.platoon.cav_law, "gain": K.reshape(-1).tolist(),
                 "linearization": plant.linearization.to_dict(), "A": plant.A.tolist(),
                 "B": plant.B.reshape(-1).tolist()} for plant, K in zip(self.plants, self.gains)]
        payload = {"format": _GAINS_FORMAT, "seconds": self.seconds, "platoons": rows,
                   "metadata": dict(metadata or {})}
        return atomic_write_text(Path(path), json.dumps(payload, indent=1, allow_nan=False) + "\n")

    @classmethod
    def load(cls, path: str | Path) -> PrecomputedDesign:
        """The design saved by :meth:`save`; usable as ``TrafficSetup(design=...)``.

        The plants are rebuilt from their shapes and linearizations and must reproduce the saved
        ``A`` and ``B`` exactly; a setup with other models or another v* is then refused by the
        look-up, with a message naming what the gains were made for. See :meth:`save`.

        Examples
        --------
        >>> PrecomputedDesign.load("/nonexistent/gains.json")  # doctest: +ELLIPSIS
        Traceback (most recent call last):
        ...
        symplatoon.errors.ParameterError: gains file /nonexistent/gains.json: cannot read it (...)

        A gain entry that is not a finite number is named (Python's ``json`` reads ``NaN``):

        >>> import json, pathlib, tempfile
        >>> from symplatoon.models import ovm
        >>> from symplatoon.platoon import assemble
        >>> from symplatoon.topology import Topology
        >>> path = PrecomputedDesign.of(LQRDesign(), [assemble(Topology.msl(2), ovm().linearize(15.0))]).save(
        ...     pathlib.Path(tempfile.mkdtemp()) / "gains.json")
        >>> payload = json.loads(path.read_text())
        >>> payload["platoons"][0]["gain"][2] = float("nan")
        >>> _ = path.write_text(json.dumps(payload))
        >>> PrecomputedDesign.load(path)  # doctest: +ELLIPSIS
        Traceback (most recent call last):
        ...
        symplatoon.errors.ParameterError: gains file ...gains.json: platoon 0C1+'s gain: expected finite entries; got K[0, 2] = nan
        """
        import json

        from .models.base import Linearization
        from .platoon import assemble
        from .topology import Platoon

        where = f"gains file {path}"
        try:
            payload = json.loads(Path(path).read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError) as exc:
            raise ParameterError(f"{where}: cannot read it ({exc})") from None
        except json.JSONDecodeError as exc:
            raise ParameterError(f"{where}: expected JSON; got a parse error ({exc})") from None
        if not isinstance(payload, dict) or payload.get("format") != _GAINS_FORMAT:
            found = payload.get("format") if isinstance(payload, dict) else type(payload).__name__
            raise ParameterError(f"{where}: expected format {_GAINS_FORMAT!r}; got {found!r}")
        plants, gains = [], []
        try:
            for row in payload["platoons"]:
                lin = row["linearization"]
                linearization = Linearization(**{k: lin[k] for k in ("alpha1", "alpha2", "alpha3", "s_eq", "v_eq")},
                                              model=str(lin.get("model", "")))
                plant = assemble(Platoon(int(row["ahead"]), int(row["behind"]), str(row["cav_law"])), linearization)
                if not (np.array_equal(plant.A, np.array(row["A"], dtype=float))
                        and np.array_equal(plant.B.reshape(-1), np.array(row["B"], dtype=float))):
                    raise ParameterError(f"{where}: the platoon {plant.platoon}'s saved A, B differ from the ones "
                                         "its linearization gives")
                gain = np.array(row["gain"], dtype=float).reshape(-1)
                bad = _nonfinite(gain)
                if bad:
                    raise ParameterError(f"{where}: platoon {plant.platoon}'s gain: expected finite entries; got {bad}")
                plants.append(plant)
                gains.append(gain)
            seconds = float(payload.get("seconds", 0.0))
        except ParameterError:
            raise
        except (KeyError, TypeError, ValueError) as exc:
            raise ParameterError(f"{where}: expected platoons with shape, gain, linearization, A and B; got an "
                                 f"error reading them ({type(exc).__name__}: {exc})") from None
        made_for = ", ".join(dict.fromkeys(f"{p.linearization.model or 'unnamed'} HDVs at v* = {p.linearization.v_eq:g} "
                                           f"m/s (alphas {', '.join(f'{a:.6g}' for a in p.linearization.alphas)})"
                                           for p in plants))
        return cls(tuple(plants), tuple(gains), seconds, source=f"the gains in {path} were made for {made_for}")
