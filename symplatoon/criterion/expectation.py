"""Expected log-magnitude of a sub-system kind over its drivers' parameters.

With a :class:`~symplatoon.models.drivers.DriverPopulation` on the setup, the mean-field criterion
weighs ``E[ln|G_k(jw)|]`` instead of ``ln|G_k(jw)|`` (eq. 15 is linear in the log-magnitudes,
and the HDVs of a platoon are independent draws). :class:`ExpectedSubsystem` computes it:

- by **tensor quadrature** over the HDVs of the sub-system (one driver's nodes from
  :meth:`~symplatoon.models.drivers.DriverPopulation.driver_nodes`, to the power of the HDV count)
  while that product is at most ``max_nodes``; the result is then deterministic (standard
  error 0);
- by **Monte Carlo** otherwise: ``samples`` independent sets of drivers, seeded by the
  population's seed and the sub-system's name, with the standard error of the mean reported
  per frequency (and for the low-frequency coefficient).

The platoon CAV stays nominal (under the ``"add"`` law it keeps the nominal HDV law as its
base). Its gain is designed once on the nominal model (``setup.gain(setup.plant(key))``) and
applied to every realization of the HDVs, unless the population asks for
``gains="per-realization"``: then every node or sample gets its own design, run on the plant of
its drivers (the CAV knows its followers; one design per node, so a design other than LQR is
refused past :data:`MAX_DESIGNS` of them). The low-frequency side is the expectation of the
Taylor coefficient ``c_k``.

**Delays**: with delays on the setup, each node or sample is the delayed model of its drivers
(:func:`~symplatoon.criterion.subsystems.delayed_subsystem_model` with ``members``; the gains are designed
delay-free, as without drivers). **Internal stability**: the kind's spectral abscissa is the
largest over the nodes or samples (with delays, each from the rightmost roots of its
quasi-polynomial), so a kind with any internally unstable realization counts as unstable (the
flow then is not string stable); the weighted share of such realizations is
:attr:`ExpectedSubsystem.unstable_fraction`.

**Cost**: :meth:`ExpectedSubsystem.log_moments` evaluates every node's frequency response at
once, the nodes stacked in one :class:`~symplatoon.linear.chain.ChainBatch` (O(n) per node and
frequency, delays included). The previous route stays as the check (``method="dense"``):
delay-free, the Hessenberg sweep of :func:`~symplatoon.linear.state_space.frequency_response` on
all of them; with delays, one batched linear solve per block of nodes and frequencies. Each
node gets the arithmetic it would get alone, so the result is that of a loop over
``ExpectedSubsystem.responses``.
"""

from __future__ import annotations

import zlib
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..design.lqr import LQRDesign
from ..design.precomputed import PrecomputedDesign
from ..errors import ParameterError
from ..linear.chain import ChainBatch
from ..linear.delayed import DelayedStateSpace, _delayed_response
from ..linear.state_space import (
    StateSpaceResponse,
    _hessenberg_form,
    _hessenberg_response,
    check_omega,
)
from ..models.base import Linearization
from ..setup import TrafficSetup
from ..traffic.plant import assemble
from ..traffic.topology import Platoon, SubsystemKey
from .subsystems import delayed_subsystem_model

__all__ = ["ExpectedSubsystem", "member_response", "realization_gain", "MAX_DESIGNS", "STACK_METHODS"]

#: Most per-realization designs of one sub-system kind with a design other than
#: :class:`~symplatoon.design.lqr.LQRDesign` (the LMI and non-smooth ones take 0.1-10 s each).
MAX_DESIGNS = 32
#: Routes of :meth:`ExpectedSubsystem.log_moments`: the chain batch (``"auto"``, ``"chain"``) or the dense check.
STACK_METHODS = ("auto", "chain", "dense")


def member_response(setup: TrafficSetup, key: SubsystemKey, members: Sequence[Linearization],
                    gain: NDArray[np.float64] | None = None) -> StateSpaceResponse | DelayedStateSpace:
    """Closed-loop model of one sub-system whose HDVs have their own linearizations (front to back).

    ``"hdv"`` takes one linearization; a :class:`~symplatoon.traffic.topology.Platoon` takes
    ``size - 1`` and ``gain`` (default: the design on the nominal plant; see
    :func:`realization_gain`). With delays on the setup, the delayed model
    (:func:`~symplatoon.criterion.subsystems.delayed_subsystem_model`, whose internal stability is that of its
    quasi-polynomial). Unlike :func:`~symplatoon.traffic.responses.closed_loop`, an internally unstable
    result is returned, not refused: the caller judges it.

    Examples
    --------
    >>> from symplatoon.models import ovm
    >>> from symplatoon.traffic.delays import Delays
    >>> slow = ovm(alpha=0.5).linearize(15.0)
    >>> G = member_response(TrafficSetup(), Platoon(0, 2, "add"), [slow, slow])
    >>> G.A.shape, round(float(G.dc_gain), 12), G.is_internally_stable
    ((6, 6), 1.0, True)
    >>> late = member_response(TrafficSetup(delays=Delays(hdv=0.3)), "hdv", [slow])
    >>> type(late).__name__, late.is_internally_stable
    ('DelayedStateSpace', True)
    """
    if key != "hdv" and not isinstance(key, Platoon):
        raise ParameterError(f"sub-system with drivers must be 'hdv' or a Platoon; got {key!r}")
    return delayed_subsystem_model(setup, key, members=members, gain=gain)


def realization_gain(setup: TrafficSetup, key: Platoon, members: Sequence[Linearization] | None = None) -> NDArray[np.float64]:
    """The platoon CAV's gain: the setup's design on the nominal plant, or on the realization's own plant.

    With ``members`` (the HDVs' linearizations, front to back) the design runs on
    ``assemble(key, setup.hdv_linearization, members)``: the CAV knows its drivers
    (``DriverPopulation(gains="per-realization")``); without, on ``setup.plant(key)``.

    Raises
    ------
    ParameterError
        ``members`` with a :class:`~symplatoon.design.precomputed.PrecomputedDesign` (its gains are fixed).
    AnalysisError
        The design fails on, or does not stabilize, the plant.

    Examples
    --------
    >>> from symplatoon.models import ovm
    >>> slow = ovm(alpha=0.5).linearize(15.0)
    >>> nominal, own = realization_gain(TrafficSetup(), Platoon(0, 1, "add")), realization_gain(
    ...     TrafficSetup(), Platoon(0, 1, "add"), [slow])
    >>> own.shape, bool(np.abs(own - nominal).max() > 1e-3)
    ((1, 4), True)
    """
    if members is None:
        return setup.gain(setup.plant(key))
    if isinstance(setup.design, PrecomputedDesign):
        raise ParameterError("per-realization gains need a design that runs on every realization's plant; "
                             "got a PrecomputedDesign (its gains are fixed): pass the design itself")
    return setup.gain(assemble(key, setup.hdv_linearization, members))


class ExpectedSubsystem:
    """``E[ln|G_k(jw)|]`` of one sub-system kind over the drivers of ``setup.drivers``.

    Parameters
    ----------
    setup : TrafficSetup
        With a population (``setup.drivers``).
    key : "hdv" or Platoon

    Attributes
    ----------
    method : str
        ``"quadrature"`` or ``"monte carlo"``.
    weights : ndarray, shape (P,)
        Of the nodes or samples (sum 1).
    responses : list of StateSpaceResponse or DelayedStateSpace
        One closed loop per node or sample.
    abscissae, coefficients : ndarray, shape (P,)
        Spectral abscissa and low-frequency coefficient of each.

    Examples
    --------
    >>> from symplatoon.models.drivers import Uniform
    >>> setup = TrafficSetup().with_drivers({"alpha": Uniform(0.5, 0.7)})
    >>> hdv = ExpectedSubsystem(setup, "hdv")
    >>> hdv.method, hdv.weights.size, round(hdv.low_frequency_coefficient, 4)
    ('quadrature', 3, 0.5095)
    >>> mean, se = hdv.log_moments([0.1, 1.0])
    >>> mean.round(5).tolist(), se.tolist()
    ([0.00247, -0.14276], [0.0, 0.0])
    """

    def __init__(self, setup: TrafficSetup, key: SubsystemKey) -> None:
        population = setup.drivers
        if population is None:
            raise ParameterError("setup must carry drivers (TrafficSetup.with_drivers) for an expectation")
        self.key = key
        hdvs = 1 if key == "hdv" else getattr(key, "size", 0) - 1
        if hdvs < 1:
            raise ParameterError(f"sub-system with drivers must be 'hdv' or a Platoon; got {key!r}")
        values, weights = population.driver_nodes()
        if weights.size ** hdvs <= population.max_nodes:
            self.method = "quadrature"
            grids = np.meshgrid(*([np.arange(weights.size)] * hdvs), indexing="ij")
            index = np.stack([g.ravel() for g in grids], axis=1)  # (P, hdvs): one driver node per HDV
            members = {name: column[index] for name, column in values.items()}
            self.weights = np.prod(weights[index], axis=1)
        else:
            self.method = "monte carlo"
            rng = np.random.default_rng([population.seed, zlib.crc32(str(key).encode())])
            members = population.sample_drivers(rng, (population.samples, hdvs))
            self.weights = np.full(population.samples, 1.0 / population.samples)
        lins = population.linearize(setup.v_eq, members)
        per_realization = key != "hdv" and population.gains == "per-realization"
        if per_realization and not isinstance(setup.design, LQRDesign) and self.weights.size > MAX_DESIGNS:
            raise ParameterError(f"per-realization gains: {self.weights.size} designs of the platoon {key} with "
                                 f"{type(setup.design).__name__} (at most {MAX_DESIGNS} outside LQRDesign); "
                                 "use LQRDesign, fewer nodes or samples, or nominal gains")
        gain = None if key == "hdv" or per_realization else realization_gain(setup, key)
        self.responses = []
        for p in range(self.weights.size):
            realization = [lins.at((p, i)) for i in range(hdvs)]
            own = realization_gain(setup, key, realization) if per_realization else gain
            self.responses.append(member_response(setup, key, realization, own))
        self.abscissae = np.array([r.spectral_abscissa for r in self.responses])
        self.coefficients = np.array([r.low_frequency_coefficient for r in self.responses])
        self._stack = _Stack(self.responses)

    @property
    def spectral_abscissa(self) -> float:
        """The largest over the nodes or samples (the kind is internally stable iff it is < 0)."""
        return float(self.abscissae.max())

    @property
    def unstable_fraction(self) -> float:
        """Weighted share of the nodes or samples that are not internally stable."""
        return float(self.weights[self.abscissae >= 0.0].sum())

    def _mean_and_error(self, values: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        mean = np.tensordot(self.weights, values, axes=1)
        if self.method == "quadrature":
            return mean, np.zeros_like(mean)
        return mean, np.std(values, axis=0, ddof=1) / np.sqrt(self.weights.size)

    @property
    def low_frequency_coefficient(self) -> float:
        """``E[c_k]``."""
        return float(self._mean_and_error(self.coefficients)[0])

    @property
    def coefficient_se(self) -> float:
        """Standard error of :attr:`low_frequency_coefficient` (0 for quadrature)."""
        return float(self._mean_and_error(self.coefficients)[1])

    def log_moments(self, omega: ArrayLike, method: str = "auto") -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``E[ln|G(j omega)|]`` and its standard error (zeros for quadrature), shaped like ``omega``.

        ``method``: ``"auto"`` and ``"chain"`` evaluate every node in one chain batch
        (:mod:`symplatoon.linear.chain`), ``"dense"`` by the previous route (batched Hessenberg
        sweeps, or batched solves with delays), kept as the check.
        """
        flat = check_omega(np.asarray(omega, dtype=float).ravel())
        logs = np.log(np.abs(self._stack.frequency_responses(flat, method)))
        mean, se = self._mean_and_error(logs)
        return mean.reshape(np.shape(omega)), se.reshape(np.shape(omega))


class _Stack:
    """The nodes' or samples' models of one kind stacked, for frequency responses of all of them at once.

    When every model is a chain (:mod:`symplatoon.linear.chain`: every platoon and HDV, with
    or without delays), one :class:`~symplatoon.linear.chain.ChainBatch` of all of them, O(n)
    per node and frequency. The previous route stays as the check (``method="dense"``):
    delay-free, the Hessenberg forms ``(P, n, n)`` for one batched sweep
    (:func:`~symplatoon.linear.state_space.frequency_response`'s route); with delays, the terms
    ``(P, n, n)`` per delay for batched solves (:func:`~symplatoon.linear.delayed._delayed_response`).
    Either way every node gets the operations it gets alone, so the result equals the per-node loop.
    """

    def __init__(self, responses: Sequence[StateSpaceResponse | DelayedStateSpace]) -> None:
        self.responses = list(responses)
        forms = [getattr(r, "chain_form", None) for r in self.responses]
        self.chain = ChainBatch(forms) if all(f is not None for f in forms) else None

    def _dense(self) -> tuple:
        """The previous route's stacked forms, built on first use."""
        cached = self.__dict__.get("_dense_forms")
        if cached is not None:
            return cached
        responses = self.responses
        if isinstance(responses[0], DelayedStateSpace):
            terms = [{delay: (A, H) for delay, A, H in r.terms} for r in responses]  # type: ignore[union-attr]
            n = responses[0].C.shape[1]
            absent = (np.zeros((n, n)), np.zeros((n, 1)))
            cached = ("delayed", [(delay, np.stack([t.get(delay, absent)[0] for t in terms]),
                                   np.stack([t.get(delay, absent)[1] for t in terms]))
                                  for delay in sorted(set().union(*terms))],
                      np.stack([r.C.reshape(-1) for r in responses]))
        else:
            T, b0, c = zip(*(_hessenberg_form(r.A, r.H, r.C) for r in responses))  # type: ignore[union-attr]
            cached = ("hessenberg", np.stack(T), np.stack(b0), np.stack(c))
        self.__dict__["_dense_forms"] = cached
        return cached

    def frequency_responses(self, omega: NDArray[np.float64], method: str = "auto") -> NDArray[np.complex128]:
        """``G_p(j omega)`` of every node, shape ``(P, F)``, for a checked 1-D ``omega``.

        ``method``: ``"auto"`` (the chain batch when every node is a chain), ``"chain"`` or ``"dense"``.
        """
        if method not in STACK_METHODS:
            raise ParameterError(f"method must be one of {STACK_METHODS}; got {method!r}")
        if method == "chain" and self.chain is None:
            raise ParameterError("method 'chain': some node's model is not a chain of 2x2 blocks")
        if method != "dense" and self.chain is not None:
            return self.chain.frequency_response(omega)
        forms = self._dense()
        if forms[0] == "delayed":
            return _delayed_response(forms[1], forms[2], omega)
        return _hessenberg_response(*forms[1:], omega)
