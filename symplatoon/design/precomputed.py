"""Gains computed elsewhere (a file, an optimization): a design that returns them per platoon shape."""

from __future__ import annotations

import time
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._validation import real
from ..errors import ParameterError
from ..traffic.plant import PlatoonPlant
from .lqr import Design

__all__ = ['PrecomputedDesign']

#: Relative tolerance, entry by entry, of a plant matching a precomputed one (zeros stay exact): the same model
#: linearized at the same v* by another version may differ in the last bits (the compiled laws of the built-in
#: models changed them once), while another model or v* differs far more.
PLANT_RTOL = 1e-12


#: The ``format`` key of a gains file (:meth:`PrecomputedDesign.save`).
_GAINS_FORMAT = "symplatoon-gains/1"


def _nonfinite(K: NDArray[np.float64]) -> str:
    """``"K[0, 2] = nan, K[0, 3] = inf"`` for the entries of the gain row ``K`` that are not finite ("" if none)."""
    row = np.asarray(K, dtype=float).reshape(-1)
    return ", ".join(f"K[0, {j}] = {row[j]}" for j in np.flatnonzero(~np.isfinite(row)))


@dataclass(frozen=True, eq=False)
class PrecomputedDesign:
    """The gains of another design, computed once per platoon; ``K`` by look-up afterwards.

    The LMI designs take 0.1-2 s per platoon and the non-smooth one several seconds, and the
    analysis, the simulator and the comparison scripts each ask for ``m = 2..M``: compute the
    gains once with :meth:`of` (or :meth:`symplatoon.criterion.stability.TrafficSetup.precomputed`) and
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
    >>> from symplatoon.design.lqr import LQRDesign
    >>> from symplatoon.traffic.plant import assemble
    >>> from symplatoon.traffic.topology import Topology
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
            if known.platoon == plant.platoon and known.A.shape == plant.A.shape and known.B.shape == plant.B.shape \
                    and np.allclose(known.A, plant.A, rtol=PLANT_RTOL, atol=0.0) \
                    and np.allclose(known.B, plant.B, rtol=PLANT_RTOL, atol=0.0):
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
        >>> from symplatoon.design.lqr import LQRDesign
        >>> from symplatoon.traffic.plant import assemble
        >>> from symplatoon.traffic.topology import Topology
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

        from .._files import atomic_write_text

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
        >>> from symplatoon.design.lqr import LQRDesign
        >>> from symplatoon.traffic.plant import assemble
        >>> from symplatoon.traffic.topology import Topology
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

        from ..models.base import Linearization
        from ..traffic.plant import assemble
        from ..traffic.topology import Platoon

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
