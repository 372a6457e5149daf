"""Information-flow topologies of a mixed platoon: where the CAV looks, and what its law is.

A **topology** says how many HDVs a CAV may monitor ahead of it (``ahead = a >= 0``) and
behind it (``behind = b >= 0``), and how its input enters (``cav_law``):

- ``"replace"``: the CAV's acceleration is the input, ``dv/dt = u`` (eq. 6);
- ``"add"``: the input is added to the HDV law, ``dv/dt = f_HDV + u`` (eq. 7).

The paper's two strategies are the extremes, ``MPF(M) = (M-1, 0, "replace")`` (looking
ahead) and ``MSL(M) = (0, M-1, "add")`` (looking behind); leading cruise control puts the
CAV anywhere in between; ``CACC = (0, 0)``: a CAV that claims no HDV runs CACC, so with no
slots every CAV is independent. The maximum platoon size is ``M = a + b + 1``.

A topology owns every fact that depends on it: the sub-system shapes it forms
(:class:`Platoon`), the CAV's place in a sub-system, the **decomposition rule** that assigns
the HDVs of a string to CAVs (:meth:`Topology.claims`) and the **mixture weights** of the
mean-field criterion (:meth:`Topology.weights`). Nothing else in the package compares
topology names.

**Decomposition rule.** Between two consecutive CAVs, the front CAV first claims up to ``b``
HDVs right behind it, then the rear CAV claims up to ``a`` of the HDVs left right ahead of it;
the rest are independent HDVs. HDVs between the head of the string and the first CAV can
only be claimed as "ahead" HDVs of that CAV, HDVs after the last CAV only as its "behind"
HDVs. The sub-systems then partition the string into consecutive blocks, each driven only
by the vehicle ahead of it, so a string's head-to-tail transfer function is their product.

**Mixture weights.** With every vehicle a CAV independently with probability ``p``
(``q = 1 - p``), the HDV gaps ahead of and behind a CAV are independent geometric
variables, ``P(G = g) = q^g p``. The CAV claims ``j = min(G_behind, b)`` HDVs behind it and
``i = min(a, max(G_ahead - b, 0))`` ahead of it, so per vehicle position

    w(i, j) = p P_ahead(i) P_behind(j),
    P_behind(j) = q^j p (j < b),  q^b (j = b),
    P_ahead(0) = 1 - q^(b+1) (1 if a = 0),  P_ahead(i) = q^(b+i) p (0 < i < a),  q^(a+b) (i = a > 0),

``w(0, 0)`` is the independent CAV, and the independent HDVs are what is left,
``w_HDV = q - p (E[i] + E[j])``. For MPF and MSL this is the paper's eq. 16
(``p_M = p q^(M-1)``, ``p_m = p^2 q^(m-1)``, ``p_CAV = p^2``, ``p_HDV = q^M``).

Examples
--------
>>> mpf = Topology.mpf(4)
>>> mpf, mpf.name, mpf.mps
(Topology(ahead=3, behind=0, cav_law='replace'), 'MPF', 4)
>>> Topology.lcc(1, 2, "add").platoons[:3]
(Platoon(ahead=0, behind=1, cav_law='add'), Platoon(ahead=0, behind=2, cav_law='add'), Platoon(ahead=1, behind=0, cav_law='add'))
>>> w = Topology.msl(3).weights(0.5)
>>> w.hdv, w.cav, [round(v, 4) for v in w.platoons.values()]
(0.125, 0.25, [0.125, 0.125])
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from functools import lru_cache
from typing import TYPE_CHECKING, Any, Literal, NamedTuple, Union

from .._validation import integer, max_platoon_size, penetration
from ..errors import ParameterError

if TYPE_CHECKING:  # pragma: no cover
    import numpy as np
    from numpy.typing import NDArray

__all__ = ["CAV_LAWS", "CavLaw", "Platoon", "SubsystemKey", "Topology", "MixtureWeights", "TOPOLOGY_COLUMNS",
           "TOPOLOGY_NAMES"]

#: How the CAV's input enters its dynamics.
CavLaw = Literal["replace", "add"]
CAV_LAWS: tuple[str, ...] = ("replace", "add")
#: The keys that name a topology in every JSON object and CSV table (:meth:`Topology.to_dict`).
TOPOLOGY_COLUMNS: tuple[str, ...] = ("topology", "ahead", "behind", "cav_law", "mps")
#: Names accepted by :meth:`Topology.parse`.
TOPOLOGY_NAMES: tuple[str, ...] = ("CACC", "MPF", "MSL", "LCC")


class _PlatoonFields(NamedTuple):
    ahead: int
    behind: int
    cav_law: str


class Platoon(_PlatoonFields):
    """The shape of one mixed-platoon sub-system: ``ahead`` HDVs, the CAV, ``behind`` HDVs.

    Its state runs front to back, ``[s~, v~]`` per vehicle; its input is the velocity of the
    vehicle ahead of it, its output the velocity of its last vehicle. A named tuple, checked
    when built: ``ahead, behind >= 0`` integers with ``ahead + behind >= 1`` (a mixed platoon
    holds at least one HDV; a CAV alone is the independent CAV) and ``cav_law`` one of
    :data:`CAV_LAWS`.

    Examples
    --------
    >>> shape = Platoon(2, 1, "add")
    >>> shape.size, shape.cav_index, shape.label
    (4, 2, '2C1+')
    >>> Platoon(-1, 2, "add")
    Traceback (most recent call last):
    ...
    symplatoon.errors.ParameterError: Platoon ahead must be >= 0; got -1
    """

    __slots__ = ()

    def __new__(cls, ahead: int, behind: int, cav_law: str) -> Platoon:
        ahead = integer("Platoon ahead", ahead, low=0)
        behind = integer("Platoon behind", behind, low=0)
        if cav_law not in CAV_LAWS:
            raise ParameterError(f"Platoon cav_law must be one of {list(CAV_LAWS)}; got {cav_law!r}")
        if ahead + behind < 1:
            raise ParameterError(f"Platoon must hold at least one HDV (ahead + behind >= 1); got ahead={ahead}, "
                                 f"behind={behind}")
        return super().__new__(cls, ahead, behind, cav_law)

    @classmethod
    def _make(cls, iterable: Iterable[Any]) -> Platoon:
        """A platoon from a sequence of three values, checked like the constructor."""
        return cls(*iterable)

    @property
    def size(self) -> int:
        """Vehicles in the sub-system, ``ahead + behind + 1``."""
        return self.ahead + self.behind + 1

    @property
    def cav_index(self) -> int:
        """Position of the CAV among the sub-system's vehicles (0 = front)."""
        return self.ahead

    @property
    def label(self) -> str:
        """Compact name: HDVs ahead, ``C``, HDVs behind, ``+`` for the additive law (``"3C0"``, ``"0C3+"``)."""
        return f"{self.ahead}C{self.behind}{'+' if self.cav_law == 'add' else ''}"

    def __str__(self) -> str:
        return self.label


#: A sub-system kind: ``"hdv"`` (independent HDV), ``"cav"`` (independent CAV) or a :class:`Platoon`.
SubsystemKey = Union[str, Platoon]


@dataclass(frozen=True)
class Topology:
    """Where a CAV looks (``ahead``, ``behind`` HDV slots) and how its input enters (``cav_law``).

    Parameters
    ----------
    ahead, behind : int
        HDV slots ``a, b >= 0`` ahead of and behind the CAV; ``M = a + b + 1``.
    cav_law : {"replace", "add"}
        ``dv/dt = u`` or ``dv/dt = f_HDV + u``; irrelevant (and set to ``"replace"``) when
        ``a = b = 0`` (pure CACC).

    Examples
    --------
    >>> Topology.parse("MSL", mps=4)
    Topology(ahead=0, behind=3, cav_law='add')
    >>> Topology(3, 0).to_dict()
    {'topology': 'MPF', 'ahead': 3, 'behind': 0, 'cav_law': 'replace', 'mps': 4}
    >>> Topology(1, 1, "add").name, Topology(0, 3, "replace").name, Topology.cacc().name
    ('LCC', 'LCC', 'CACC')
    """

    ahead: int
    behind: int
    cav_law: CavLaw = "replace"

    def __post_init__(self) -> None:
        object.__setattr__(self, "ahead", integer("ahead", self.ahead, low=0))
        object.__setattr__(self, "behind", integer("behind", self.behind, low=0))
        if self.cav_law not in CAV_LAWS:
            raise ParameterError(f"cav_law must be one of {list(CAV_LAWS)}; got {self.cav_law!r}")
        if self.ahead == self.behind == 0:
            object.__setattr__(self, "cav_law", "replace")
        else:
            max_platoon_size(self.mps, "ahead + behind + 1")

    # -- construction ------------------------------------------------------------------
    @classmethod
    def mpf(cls, mps: int) -> Topology:
        """Multi-predecessor following: the CAV at the tail looks at the ``M - 1`` HDVs ahead.

        Examples
        --------
        >>> Topology.mpf(6)
        Topology(ahead=5, behind=0, cav_law='replace')
        """
        return cls(_mps(mps) - 1, 0, "replace")

    @classmethod
    def msl(cls, mps: int) -> Topology:
        """Multi-successor leading: the CAV at the head looks at the ``M - 1`` HDVs behind.

        Examples
        --------
        >>> Topology.msl(6)
        Topology(ahead=0, behind=5, cav_law='add')
        """
        return cls(0, _mps(mps) - 1, "add")

    @classmethod
    def lcc(cls, ahead: int, behind: int, cav_law: CavLaw = "replace") -> Topology:
        """Leading cruise control: ``ahead`` HDVs monitored ahead, ``behind`` behind (``a + b >= 1``).

        Examples
        --------
        >>> Topology.lcc(2, 1).mps
        4
        """
        topology = cls(ahead, behind, cav_law)
        if topology.mps < 2:
            raise ParameterError(f"an LCC topology needs ahead + behind >= 1; got ahead={ahead}, behind={behind}")
        return topology

    @classmethod
    def cacc(cls) -> Topology:
        """Pure CACC: no HDV slots, every CAV is independent.

        Examples
        --------
        >>> Topology.cacc().platoons
        ()
        """
        return cls(0, 0)

    @classmethod
    def parse(cls, value: object, mps: int | None = None, *, ahead: int | None = None,
              behind: int | None = None, cav_law: str | None = None) -> Topology:
        """A topology from a :class:`Topology` or a name (``CACC``, ``MPF``, ``MSL``, ``LCC``, any case).

        ``MPF`` and ``MSL`` need ``mps``; ``LCC`` needs ``ahead`` and ``behind`` (``cav_law``
        defaults to ``"replace"``; ``mps``, if given, must equal ``ahead + behind + 1``);
        ``CACC`` ignores ``mps``. A :class:`Topology` is returned as it is (``mps``, if
        given, must match its size unless it is CACC).

        Examples
        --------
        >>> Topology.parse("lcc", ahead=2, behind=1, cav_law="add")
        Topology(ahead=2, behind=1, cav_law='add')
        >>> Topology.parse("cacc", mps=8)
        Topology(ahead=0, behind=0, cav_law='replace')
        >>> Topology.parse("LCC", mps=5, ahead=2, behind=1)
        Traceback (most recent call last):
        ...
        symplatoon.errors.ParameterError: mps must equal ahead + behind + 1 = 4 for LCC; got 5
        """
        if isinstance(value, Topology):
            topology = value
        else:
            name = str(getattr(value, "value", value)).upper()
            if name not in TOPOLOGY_NAMES:
                raise ParameterError(f"topology must be one of {list(TOPOLOGY_NAMES)}; got {value!r}")
            if name != "LCC" and (ahead is not None or behind is not None or cav_law is not None):
                raise ParameterError(f"ahead, behind and cav_law are for the LCC topology only; got topology {name}")
            if name == "CACC":
                return cls.cacc()
            if name in ("MPF", "MSL"):
                if mps is None:
                    raise ParameterError(f"topology {name} needs the maximum platoon size mps; got None")
                return cls.mpf(mps) if name == "MPF" else cls.msl(mps)
            if ahead is None or behind is None:
                raise ParameterError(f"topology LCC needs ahead and behind; got ahead={ahead!r}, behind={behind!r}")
            topology = cls.lcc(ahead, behind, "replace" if cav_law is None else cav_law)  # type: ignore[arg-type]
        if mps is not None and topology.platoons and _mps(mps) != topology.mps:
            raise ParameterError(f"mps must equal ahead + behind + 1 = {topology.mps} for "
                                 f"{topology.name}; got {mps}")
        return topology

    @classmethod
    def named(cls, name: object, mps: Iterable[int], *, ahead: int | None = None, behind: int | None = None,
              cav_law: str | None = None) -> list[Topology]:
        """Every topology a name stands for: MPF and MSL at each of ``mps``, CACC once, LCC from its slots.

        Examples
        --------
        >>> [t.label for t in Topology.named("MSL", [4, 6])], Topology.named("CACC", [4, 6])
        (['MSL (M = 4)', 'MSL (M = 6)'], [Topology(ahead=0, behind=0, cav_law='replace')])
        >>> Topology.named("LCC", [4, 6], ahead=1, behind=1)
        [Topology(ahead=1, behind=1, cav_law='replace')]
        """
        if str(getattr(name, "value", name)).upper() == "LCC":
            return [cls.parse(name, ahead=ahead, behind=behind, cav_law=cav_law)]
        return list(dict.fromkeys(cls.parse(name, value) for value in mps))

    # -- facts -------------------------------------------------------------------------
    @property
    def mps(self) -> int:
        """Maximum platoon size ``M = ahead + behind + 1`` (1 for CACC)."""
        return self.ahead + self.behind + 1

    @property
    def name(self) -> str:
        """``"CACC"``, ``"MPF"``, ``"MSL"`` (the paper's extremes) or ``"LCC"`` (anything else)."""
        if self.mps == 1:
            return "CACC"
        if self.behind == 0 and self.cav_law == "replace":
            return "MPF"
        if self.ahead == 0 and self.cav_law == "add":
            return "MSL"
        return "LCC"

    @property
    def label(self) -> str:
        """Human-readable: ``"MPF (M = 4)"``, ``"CACC"``, ``"LCC (1 ahead, 2 behind, add)"``.

        Examples
        --------
        >>> Topology.msl(6).label, Topology.lcc(1, 2, "add").label
        ('MSL (M = 6)', 'LCC (1 ahead, 2 behind, add)')
        """
        if self.name == "CACC":
            return "CACC"
        if self.name == "LCC":
            return f"LCC ({self.ahead} ahead, {self.behind} behind, {self.cav_law})"
        return f"{self.name} (M = {self.mps})"

    @property
    def additive(self) -> bool:
        """Whether the CAV's input adds to the HDV law (``cav_law == "add"``)."""
        return self.cav_law == "add"

    @property
    def platoons(self) -> tuple[Platoon, ...]:
        """Every mixed-platoon shape this topology forms: ``i <= a``, ``j <= b``, ``i + j >= 1``."""
        return _platoons(self.ahead, self.behind, self.cav_law)

    def subsystems(self) -> tuple[SubsystemKey, ...]:
        """``"hdv"``, ``"cav"`` and :attr:`platoons`: every sub-system kind of a flow.

        Examples
        --------
        >>> Topology.mpf(3).subsystems()
        ('hdv', 'cav', Platoon(ahead=1, behind=0, cav_law='replace'), Platoon(ahead=2, behind=0, cav_law='replace'))
        """
        return ("hdv", "cav") + self.platoons

    def to_dict(self) -> dict[str, Any]:
        """The JSON / CSV naming used by every command: ``topology``, ``ahead``, ``behind``, ``cav_law``, ``mps``."""
        return {"topology": self.name, "ahead": self.ahead, "behind": self.behind, "cav_law": self.cav_law,
                "mps": self.mps}

    def resized(self, mps: int) -> Topology:
        """The same kind of topology at maximum platoon size ``mps``.

        A one-sided topology grows or shrinks its one side (MPF and MSL families); CACC has no
        size; a two-sided one only has its own size.

        Examples
        --------
        >>> Topology.mpf(6).resized(3), Topology.cacc().resized(5) == Topology.cacc()
        (Topology(ahead=2, behind=0, cav_law='replace'), True)
        """
        if mps.__class__ is int:
            return _resized(self, mps)
        return self._resized(mps)

    def _resized(self, mps: object) -> Topology:
        """:meth:`resized` itself (:func:`_resized` keeps its answers for integer sizes)."""
        mps = _mps(mps)
        if self.mps == 1 or mps == self.mps:
            return self
        if self.behind == 0:
            return Topology(mps - 1, 0, self.cav_law)
        if self.ahead == 0:
            return Topology(0, mps - 1, self.cav_law)
        raise ParameterError(f"mps: a two-sided topology ({self.label}) has only its own size {self.mps}; got {mps}")

    @classmethod
    def from_dict(cls, row: Mapping[str, Any]) -> Topology:
        """The inverse of :meth:`to_dict` (extra keys ignored; name and size must agree).

        Examples
        --------
        >>> Topology.from_dict({"topology": "LCC", "ahead": 1, "behind": 2, "cav_law": "add", "mps": 4})
        Topology(ahead=1, behind=2, cav_law='add')
        """
        try:
            topology = cls(int(row["ahead"]), int(row["behind"]), str(row["cav_law"]))
        except (KeyError, TypeError, ValueError) as exc:
            raise ParameterError(f"row: expected the keys {list(TOPOLOGY_COLUMNS)}; got {dict(row)!r}") from exc
        if (row.get("topology", topology.name), int(row.get("mps", topology.mps))) != (topology.name, topology.mps):
            raise ParameterError(f"row: topology {row.get('topology')!r} with mps {row.get('mps')!r} does not match "
                                 f"ahead={topology.ahead}, behind={topology.behind}, cav_law={topology.cav_law!r}")
        return topology

    def splits(self) -> Iterator[Topology]:
        """Every topology of the same size and law, from all-ahead to all-behind.

        Examples
        --------
        >>> [t.name for t in Topology.mpf(3).splits()]
        ['MPF', 'LCC', 'LCC']
        """
        for ahead in range(self.mps - 1, -1, -1):
            yield Topology(ahead, self.mps - 1 - ahead, self.cav_law)

    # -- the decomposition rule ----------------------------------------------------------
    def claims(self, positions: NDArray[np.int64], n_vehicles: int) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
        """HDVs claimed ahead of and behind every CAV of a string (the rule in the module docs).

        Parameters
        ----------
        positions : ndarray of int, increasing
            The CAVs' vehicle indices ``1..N`` (vehicle 0 is the head, never a CAV).
        n_vehicles : int
            N.

        Returns
        -------
        ahead, behind : ndarray of int
            Per CAV; a CAV with ``ahead + behind = 0`` is independent.

        Examples
        --------
        Vehicles 1..9 with CAVs at 3, 5 and 6, one slot ahead and one behind:

        >>> import numpy as np
        >>> ahead, behind = Topology(1, 1).claims(np.array([3, 5, 6]), 9)
        >>> ahead.tolist(), behind.tolist()
        ([1, 0, 0], [1, 0, 1])
        """
        import numpy as np  # the rest of the module is plain Python (the command line imports it)

        positions = np.asarray(positions, dtype=np.int64)
        gaps_ahead = positions - np.concatenate(([0], positions[:-1])) - 1
        gaps_behind = np.concatenate((positions[1:], [n_vehicles + 1])) - positions - 1
        behind = np.minimum(gaps_behind, self.behind)
        left = gaps_ahead.copy()
        left[1:] -= behind[:-1]  # the front CAV of a gap claims first; the head gap has no front CAV
        ahead = np.minimum(left, self.ahead)
        return ahead.astype(np.int64), behind.astype(np.int64)

    # -- the mixture weights -------------------------------------------------------------
    def weights(self, p: float) -> MixtureWeights:
        """Per-vehicle probabilities of every sub-system kind at penetration ``p`` (module docs).

        Examples
        --------
        >>> w = Topology.lcc(1, 1).weights(0.5)
        >>> w.hdv, w.cav, {k.label: v for k, v in w.platoons.items()}
        (0.125, 0.1875, {'0C1': 0.1875, '1C0': 0.0625, '1C1': 0.0625})
        >>> w.expected_vehicles, w.expected_cavs
        (1.0, 0.5)
        """
        p = penetration(p)
        q = 1.0 - p
        a, b = self.ahead, self.behind
        behind = [q**j * p for j in range(b)] + [q**b]
        ahead = [1.0 - q ** (b + 1)] + [q ** (b + i) * p for i in range(1, a)] + [q ** (a + b)] if a else [1.0]
        platoons = {shape: p * ahead[shape.ahead] * behind[shape.behind] for shape in self.platoons}
        claimed = sum(i * w for i, w in enumerate(ahead)) + sum(j * w for j, w in enumerate(behind))
        return MixtureWeights(p=p, topology=self, hdv=max(q - p * claimed, 0.0), cav=p * ahead[0] * behind[0],
                              platoons=platoons)


@dataclass(frozen=True)
class MixtureWeights:
    """Per-vehicle probabilities of each sub-system kind (eq. 16, generalized in :mod:`symplatoon.traffic.topology`).

    ``platoons[shape]`` is the probability that a given vehicle position is the CAV of a mixed
    platoon of that shape; a platoon holds ``shape.size`` vehicles, so
    :attr:`expected_vehicles` is 1.

    Examples
    --------
    >>> w = Topology.mpf(4).weights(0.3)
    >>> round(w.expected_vehicles, 12), w.mps
    (1.0, 4)
    >>> {k.size: round(v, 4) for k, v in w.by_size().items()}
    {2: 0.063, 3: 0.0441, 4: 0.1029}
    """

    p: float
    topology: Topology
    hdv: float
    cav: float
    platoons: dict[Platoon, float] = field(default_factory=dict)

    @property
    def mps(self) -> int:
        """The topology's maximum platoon size."""
        return self.topology.mps

    @property
    def expected_vehicles(self) -> float:
        """``p_HDV + p_CAV + sum_k size_k p_k``: vehicles covered per position (1 when consistent)."""
        return self.hdv + self.cav + sum(shape.size * w for shape, w in self.platoons.items())

    @property
    def expected_cavs(self) -> float:
        """CAVs per position (equals ``p``)."""
        return self.cav + sum(self.platoons.values())

    def by_size(self) -> dict[Platoon, float]:
        """The platoon weights ordered by size (ties by HDVs ahead)."""
        return dict(sorted(self.platoons.items(), key=lambda item: (item[0].size, item[0].ahead)))

    def table(self, n_vehicles: int) -> dict[SubsystemKey, float]:
        """Eq. 15's exponents ``N p_k`` by sub-system kind."""
        table: dict[SubsystemKey, float] = {"hdv": n_vehicles * self.hdv, "cav": n_vehicles * self.cav}
        table.update({shape: n_vehicles * w for shape, w in self.platoons.items()})
        return table


def _mps(mps: object) -> int:
    return max_platoon_size(mps)


@lru_cache(maxsize=256)
def _platoons(ahead: int, behind: int, cav_law: str) -> tuple[Platoon, ...]:
    """:attr:`Topology.platoons`, built once per shape (an analysis asks for them at every rate)."""
    return tuple(Platoon(i, j, cav_law) for i in range(ahead + 1) for j in range(behind + 1) if i + j >= 1)


@lru_cache(maxsize=256)
def _resized(topology: Topology, mps: int) -> Topology:
    """:meth:`Topology.resized` at an integer size, once per (topology, size)."""
    return topology._resized(mps)
