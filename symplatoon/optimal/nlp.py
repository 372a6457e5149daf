"""The NLP of the criterion-optimal design (:class:`CriterionProblem`): the normalized aggregate bound on a
frequency grid, the closed-form responses ``G(s; K)`` around a reference gain, the Routh column at the margin and the
eigenvalue gate, compiled as CasADi functions and solved by SLSQP or IPOPT.

The formulation is described in :mod:`symplatoon.optimal`.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._validation import integer
from ..criterion.subsystems import delayed_subsystem_model
from ..design.lmi import StructuredHinfDesign
from ..errors import AnalysisError, ParameterError
from ..linear.state_space import spectral_abscissa
from ..setup import TrafficSetup
from ..traffic.plant import PlatoonPlant, assemble
from ..traffic.topology import Platoon, Topology
from .closed_form import DelayedShape, DelayFreeShape, PadeRouth
from .options import OptimizationOptions, single_threaded
from ._row_pieces import RowPiece, assemble_rows, grown_pieces, new_frequencies, row_piece
from .uncertainty import Scenario

__all__ = ["CriterionProblem"]

#: IPOPT return statuses accepted as a solution.
_SUCCESS = ("Solve_Succeeded", "Solved_To_Acceptable_Level")
#: Largest Routh-column violation an SLSQP solution may keep (SLSQP holds constraints only to its tolerance);
#: a solver status only: the eigenvalue gate (:meth:`CriterionProblem.admissible`) decides acceptance.
_ROUTH_TOLERANCE = 1e-9


def _dense(function: Any) -> Callable[..., NDArray[np.float64]]:
    """``function``'s single output as a dense array: its nonzeros put in place by the sparsity pattern, found once.

    The same numbers as ``np.asarray(function(...))``, which copies every entry of a CasADi DM, zeros included,
    through a Python list: 8x slower for a 4000 x 70 Jacobian a seventh full, the SLSQP constraint Jacobian's shape
    at M = 7 (``benchmarks/bench_optimize.py``).

    Examples
    --------
    >>> import casadi
    >>> x = casadi.SX.sym("x", 2)
    >>> f = casadi.Function("f", [x], [casadi.jacobian(casadi.vertcat(x[0] ** 2, 3 * x[1], x[0] * x[1]), x)])
    >>> _dense(f)([2.0, 5.0]).tolist() == np.asarray(f([2.0, 5.0])).tolist() == [[4.0, 0.0], [0.0, 3.0], [5.0, 2.0]]
    True
    """
    sparsity = function.sparsity_out(0)
    rows, columns = (np.asarray(index, dtype=np.intp) for index in sparsity.get_triplet())
    shape, count = (sparsity.size1(), sparsity.size2()), sparsity.nnz()
    flat = rows * shape[1] + columns  # the nonzeros' places in the row-major array

    def dense(*arguments: Any) -> NDArray[np.float64]:
        out = np.zeros(shape[0] * shape[1])
        out[flat] = np.fromiter(function(*arguments).nonzeros(), dtype=float, count=count)
        return out.reshape(shape)

    return dense


def _frequencies(name: str, values: Sequence[float], given: object, zero: bool = False) -> NDArray[np.float64]:
    """Sorted positive (``zero``: non-negative) finite frequencies, or a :class:`ParameterError` naming ``given``."""
    omega = np.sort(np.asarray(values, dtype=float))
    positive = omega >= 0 if zero else omega > 0
    if omega.ndim != 1 or not omega.size or not np.all(np.isfinite(omega)) or not np.all(positive):
        raise ParameterError(f"{name}: expected {'non-negative' if zero else 'positive'} finite frequencies; "
                             f"got {given!r}")
    return omega


def _routh_column(q: Any) -> list[Any]:
    """First Routh column of the monic polynomial ``q`` (CasADi expressions), rows rescaled.

    Each new row is the division-free one, ``l0 u[i+1] - u0 l[i+1]`` (``u``, ``l`` the two rows
    above), divided by ``|u| |l|``: a positive factor, so the column is positive exactly when
    the true Routh column is (induction on the rows), and its entries stay bounded.
    """
    import casadi

    n = q.numel() - 1
    rows = [[q[i] for i in range(0, n + 1, 2)], [q[i] for i in range(1, n + 1, 2)]]
    column = []
    for _ in range(n):
        upper, lower = rows[-2], rows[-1]
        column.append(lower[0])
        width = len(upper) - 1
        new = [lower[0] * (upper[i + 1] if i + 1 < len(upper) else 0) - upper[0] * (lower[i + 1] if i + 1 < len(lower) else 0)
               for i in range(max(width, 1))]
        scale = casadi.sqrt((sum(v * v for v in upper) + 1e-300) * (sum(v * v for v in lower) + 1e-300))
        rows.append([v / scale for v in new])
    return column


class CriterionProblem:
    """The NLP of the package documentation (:mod:`symplatoon.optimal`) for one topology: decision variables,
    responses, constraints.

    Parameters
    ----------
    topology : Topology
        Its :attr:`~Topology.platoons` are designed together.
    setup : TrafficSetup, optional
        Models, v* and the CAV's delays (``delays.cav``, ``delays.actuation``; the HDV delay is the range of
        ``options.robust_delay``); its design gives the reference gains ``K0`` (LQR by default).
    options : OptimizationOptions, optional
    structure : int, optional
        Neighbors the CAV may feed back (the sparsity of
        :class:`~symplatoon.design.lmi.StructuredHinfDesign`); None: full rows.
    omega : sequence of float, optional
        The NLP grid (default: ``options.omega``).
    scenarios : sequence of Scenario, optional
        The points of the uncertainty set whose aggregate the NLP bounds (:mod:`symplatoon.optimal.uncertainty`;
        default: ``options.nlp_delays()`` at the nominal HDV parameters, i.e. the nominal flow alone without
        ``robust_delay``).
    spacing_omega : sequence of float, optional
        The spacing constraint's grid (default: w = 0 and ``options.spacing_grid``); used with
        ``options.max_time_gap``, for every vehicle of the nominal delay-free platoons and, in the other scenarios,
        for the CAV and the vehicles behind it; also the grid of ``options.max_acceleration_gain`` (the CAV and
        the vehicles behind it in every scenario).
    previous : CriterionProblem, optional
        A problem this one grows (the search adds a frequency or a scenario): with the same topology, the same setup
        and options objects, the same structure, grid and scenarios, its criterion and Routh rows and their Jacobian
        are taken as they are (only the spacing and effort rows are differentiated again); otherwise it is ignored.
        The result is the same to the bit as without it.

    Examples
    --------
    >>> import numpy as np
    >>> from symplatoon.linear.frequency import FrequencyGrid
    >>> grid = FrequencyGrid(omega_min=1e-3, omega_max=10.0, n_omega=20)
    >>> problem = CriterionProblem(Topology.mpf(3), options=OptimizationOptions(frequency_grid=grid))
    >>> problem.n_variables, [str(s) for s in problem.shapes]
    (10, ['1C0', '2C0'])
    >>> x = problem.vector(problem.reference_gains())
    >>> G = problem.response(Platoon(2, 0, "replace"), [0.5])(x)
    >>> from symplatoon.traffic.responses import closed_loop
    >>> plant = problem.plants[1]
    >>> bool(np.isclose(G, closed_loop(plant, problem.reference_gains()[1]).frequency_response([0.5])[0]))
    True
    >>> problem.spacing.size1_out(0)  # (2 + 3 vehicles) x (w = 0 and 40 frequencies)
    205
    >>> from symplatoon.models.drivers import Uniform
    >>> CriterionProblem(Topology.msl(2), TrafficSetup().with_drivers({"alpha": Uniform(0.5, 0.7)}))
    Traceback (most recent call last):
    ...
    symplatoon.errors.ParameterError: setup: the optimal design uses the nominal HDV model; got heterogeneous drivers {'alpha': Uniform(low=0.5, high=0.7)}
    """

    def __init__(self, topology: Topology, setup: TrafficSetup | None = None, *,
                 options: OptimizationOptions | None = None, structure: int | None = None,
                 omega: Sequence[float] | None = None, scenarios: Sequence[Scenario] | None = None,
                 spacing_omega: Sequence[float] | None = None, previous: CriterionProblem | None = None) -> None:
        with single_threaded():  # the problem data (solves, characteristic polynomials) on one BLAS thread
            self._setup(topology, setup, options, structure, omega, scenarios, spacing_omega, previous)

    def _setup(self, topology: Topology, setup: TrafficSetup | None, options: OptimizationOptions | None,
               structure: int | None, omega: Sequence[float] | None, scenarios: Sequence[Scenario] | None,
               spacing_omega: Sequence[float] | None, previous: CriterionProblem | None) -> None:
        if not isinstance(topology, Topology) or not topology.platoons:
            raise ParameterError(f"topology: expected a topology that forms platoons (MPF, MSL, LCC); got {topology!r}")
        self.topology = topology
        self.setup = TrafficSetup() if setup is None else setup
        if not isinstance(self.setup, TrafficSetup):
            raise ParameterError(f"setup must be a TrafficSetup; got {type(self.setup).__name__}")
        if self.setup.delays.hdv:
            raise ParameterError(f"setup: the HDV reaction delay of the optimal design is the range [0, "
                                 f"options.robust_delay]; got a fixed HDV delay {self.setup.delays.hdv:g} s")
        if self.setup.drivers is not None and not self.setup.drivers.nominal:
            raise ParameterError("setup: the optimal design uses the nominal HDV model; got heterogeneous drivers "
                                 f"{dict(self.setup.drivers.distributions)}")
        self.options = OptimizationOptions() if options is None else options
        if not isinstance(self.options, OptimizationOptions):
            raise ParameterError(f"options must be OptimizationOptions; got {type(self.options).__name__}")
        self.structure = None if structure is None else integer("structure", structure, low=0)
        self.omega = _frequencies("omega", self.options.omega if omega is None else omega, omega)
        self.scenarios: tuple[Scenario, ...] = tuple(
            Scenario(tau) for tau in self.options.nlp_delays()) if scenarios is None else tuple(scenarios)
        if not self.scenarios or not all(isinstance(s, Scenario) for s in self.scenarios):
            raise ParameterError(f"scenarios: expected one or more Scenario; got {scenarios!r}")
        default_spacing = np.concatenate(([0.0], self.options.spacing_grid.omega))
        self.spacing_omega = _frequencies("spacing_omega", default_spacing if spacing_omega is None else spacing_omega,
                                          spacing_omega, zero=True)
        self.shapes: tuple[Platoon, ...] = topology.platoons
        if self._same_scenarios(previous):  # the same plants and closed-form data: not one number depends on a grid
            for name in ("plants", "_shapes", "_slices", "n_variables", "_scenario_data", "_routh_shapes"):
                setattr(self, name, getattr(previous, name))
        else:
            self._shape_data()
        self._build(previous if self._same_criterion(previous) else None)

    def _shape_data(self) -> None:
        """The plants, the decision layout and every scenario's closed-form data and Routh shapes."""
        self.plants = tuple(self.setup.plant(shape) for shape in self.shapes)
        masks = [np.ones(p.n_states, dtype=bool) if self.structure is None
                 else StructuredHinfDesign(neighbors=self.structure).pattern(p).reshape(-1) for p in self.plants]
        references = [self.setup.gain(p).reshape(-1) for p in self.plants]
        shift = self.options.margin * (1.0 + self.options.routh_slack)
        self._shapes = [DelayFreeShape(p, K, mask, shift) for p, K, mask in zip(self.plants, references, masks)]
        self._slices = []
        start = 0
        for data in self._shapes:
            self._slices.append(slice(start, start + int(data.mask.sum())))
            start += int(data.mask.sum())
        self.n_variables = start
        self._scenario_data = [self._scenario(s, masks, references, shift) for s in self.scenarios]
        # the Routh column of every platoon, with the margin, in every scenario the NLP holds where the HDVs keep the
        # margin themselves (as the verification asks): at a box point delay-free, with delays that of its Pade
        # approximant where the gain enters affinely (PadeRouth)
        steered = dict.fromkeys(Scenario(0.0, s.parameters) for s in self.scenarios if s.parameters)
        steered.update(dict.fromkeys(s for s in self.scenarios if s.delays(self.setup.delays).any))
        self._routh_shapes: list[tuple[int, DelayFreeShape | PadeRouth]] = list(enumerate(self._shapes))
        for scenario in steered:
            delays = scenario.delays(self.setup.delays)
            members = [scenario.linearization(self.setup)] if scenario.parameters else None
            hdv = delayed_subsystem_model(dataclasses.replace(self.setup, delays=delays), "hdv", members=members)
            if hdv.spectral_abscissa > -self.options.margin:
                continue
            for index, (shape, K) in enumerate(zip(self.shapes, references)):
                plant = self._plant(shape, scenario)
                routh = DelayFreeShape(plant, K, masks[index], shift) if not delays.any \
                    else PadeRouth(plant, K, delays, shift)
                if not delays.any or routh.affine:
                    self._routh_shapes.append((index, routh))

    def _same_scenarios(self, other: CriterionProblem | None) -> bool:
        """Whether ``other`` has this problem's plants and closed-form data (the same topology, the same setup and
        options objects, the same structure and scenarios)."""
        return (isinstance(other, CriterionProblem) and other.topology == self.topology and other.setup is self.setup
                and other.options is self.options and other.structure == self.structure
                and other.scenarios == self.scenarios)

    def _same_criterion(self, other: CriterionProblem | None) -> bool:
        """Whether ``other`` has this problem's criterion and Routh rows (the same topology, the same setup and
        options objects, the same structure, grid and scenarios): the rows that do not depend on the spacing grid."""
        return self._same_scenarios(other) and np.array_equal(other.omega, self.omega)

    def _plant(self, shape: Platoon, scenario: Scenario) -> PlatoonPlant:
        """The platoon plant of a scenario: its HDVs are the box point's, its CAV nominal."""
        if not scenario.parameters:
            return self.plants[self.shapes.index(shape)]
        lin = scenario.linearization(self.setup)
        return assemble(shape, self.setup.hdv_linearization, [lin] * (shape.size - 1))

    def _scenario(self, scenario: Scenario, masks: Sequence[NDArray[np.bool_]],
                  references: Sequence[NDArray[np.float64]], shift: float) -> tuple[list[Any], list[Any]]:
        """The fixed sub-systems (independent HDV, independent CAV) and the platoons' closed-form data of a scenario."""
        from ..criterion.spectra import subsystem_model

        delays = scenario.delays(self.setup.delays)
        if not delays.any and not scenario.parameters:  # the nominal delay-free flow
            return [subsystem_model(self.setup, key) for key in ("hdv", "cav")], list(self._shapes)
        setup = dataclasses.replace(self.setup, delays=delays)
        members = [scenario.linearization(self.setup)] if scenario.parameters else None
        fixed = [delayed_subsystem_model(setup, "hdv", members=members), delayed_subsystem_model(setup, "cav")]
        plants = [self._plant(shape, scenario) for shape in self.shapes]
        if not delays.any:
            return fixed, [DelayFreeShape(p, K, m, shift) for p, K, m in zip(plants, references, masks)]
        return fixed, [DelayedShape(p, K, m, delays) for p, K, m in zip(plants, references, masks)]

    # -- layout ------------------------------------------------------------------------
    def reference_gains(self) -> list[NDArray[np.float64]]:
        """The reference gains ``K0`` (the setup's design), one ``(1, 2m)`` row per shape."""
        return [d.reference.reshape(1, -1).copy() for d in self._shapes]

    def vector(self, gains: Sequence[NDArray[np.float64]]) -> NDArray[np.float64]:
        """The decision vector of per-shape gain rows (entries outside the structure dropped)."""
        if len(gains) != len(self._shapes):
            raise ParameterError(f"gains: expected {len(self._shapes)} rows; got {len(gains)}")
        return np.concatenate([np.asarray(K, dtype=float).reshape(-1)[d.mask] for K, d in zip(gains, self._shapes)])

    def gains(self, x: NDArray[np.float64]) -> list[NDArray[np.float64]]:
        """Per-shape ``(1, 2m)`` gain rows of a decision vector (zeros outside the structure)."""
        x = np.asarray(x, dtype=float).reshape(-1)
        out = []
        for d, sl in zip(self._shapes, self._slices):
            K = np.zeros(d.n)
            K[d.mask] = x[sl]
            out.append(K.reshape(1, -1))
        return out

    def spectral_abscissae(self, x: NDArray[np.float64]) -> tuple[float, ...]:
        """``max Re eig(A - B K)`` per shape (numpy.linalg.eigvals) for the decision vector ``x``."""
        with single_threaded():
            return tuple(spectral_abscissa(plant.closed_loop_matrix(K)) for plant, K in zip(self.plants, self.gains(x)))

    def admissible(self, x: NDArray[np.float64]) -> bool:
        """The hard gate: every shape's spectral abscissa ``<= -options.margin`` by its eigenvalues.

        The Routh column of the NLP is not asked: at a degenerate column it can pass while a
        pole sits to the right of ``-margin``.

        Examples
        --------
        >>> from symplatoon.linear.frequency import FrequencyGrid
        >>> grid = FrequencyGrid(omega_min=1e-3, omega_max=10.0, n_omega=16)
        >>> problem = CriterionProblem(Topology.msl(2), options=OptimizationOptions(margin=0.5, frequency_grid=grid))
        >>> lqr = problem.vector(problem.reference_gains())
        >>> [round(a, 3) for a in problem.spectral_abscissae(lqr)], problem.admissible(lqr)
        ([-0.705], True)
        >>> from symplatoon.linear.frequency import FrequencyGrid
        >>> grid = FrequencyGrid(omega_min=1e-3, omega_max=10.0, n_omega=16)
        >>> problem = CriterionProblem(Topology.msl(2), options=OptimizationOptions(margin=0.75, frequency_grid=grid))
        >>> problem.admissible(lqr)
        False
        """
        return all(a <= -self.options.margin for a in self.spectral_abscissae(x))

    def _delta(self, x: Any, index: int) -> Any:
        """``dK = K - K0`` of shape ``index`` as a CasADi row (zeros outside the structure)."""
        import casadi

        d = self._shapes[index]
        entries, k = [], self._slices[index].start
        for j in range(d.n):
            if d.mask[j]:
                entries.append(x[k] - d.reference[j])
                k += 1
            else:
                entries.append(casadi.DM(-d.reference[j]))
        return casadi.horzcat(*entries)

    # -- expressions -------------------------------------------------------------------
    def _parts(self, x: Any, index: int, data: NDArray[np.complex128]) -> list[Any]:
        """Real and imaginary parts of ``[1, dK] num`` and ``[1, dK] den`` (four 1 x F CasADi rows) for the
        numerator and denominator rows ``data`` (2, n + 1, F) of shape ``index``."""
        import casadi

        dK = casadi.horzcat(1, self._delta(x, index))
        return [casadi.mtimes(dK, casadi.DM(part)) for part in (data[0].real, data[0].imag, data[1].real, data[1].imag)]

    def _response_parts(self, x: Any, index: int, omega: NDArray[np.float64], shape: Any = None) -> list[Any]:
        """The parts of ``G(jw; K)`` of shape ``index`` (its nominal delay-free data unless ``shape`` is given)."""
        return self._parts(x, index, (self._shapes[index] if shape is None else shape).response_data(omega))

    @staticmethod
    def _log_ratio(parts: list[Any]) -> Any:
        """``ln|num / den|`` from the four parts."""
        import casadi

        return 0.5 * (casadi.log(parts[0] ** 2 + parts[1] ** 2) - casadi.log(parts[2] ** 2 + parts[3] ** 2))

    def _log_magnitude(self, x: Any, index: int, omega: NDArray[np.float64], shape: Any = None) -> Any:
        """``ln|G(jw; K)|`` for the grid ``omega`` (1 x F CasADi row)."""
        return self._log_ratio(self._response_parts(x, index, omega, shape))

    def _coefficient(self, x: Any, index: int, shape: Any = None) -> Any:
        """``c`` of ``|G(jw)|^2 = 1 + c w^2 + ...`` (exact, from the Taylor coefficients)."""
        import casadi

        d = self._shapes[index] if shape is None else shape
        dK = casadi.horzcat(1, self._delta(x, index))
        N = [casadi.mtimes(dK, casadi.DM(v)) for v in d.taylor_num]
        D = [casadi.mtimes(dK, casadi.DM(v)) for v in d.taylor_den]
        g0 = N[0] / D[0]
        g1 = (N[1] - g0 * D[1]) / D[0]
        g2 = (N[2] - g0 * D[2] - g1 * D[1]) / D[0]
        return g1 * g1 - 2.0 * g0 * g2

    def _routh(self, x: Any, index: int, shape: DelayFreeShape | PadeRouth) -> Any:
        import casadi

        q = casadi.mtimes(casadi.horzcat(1, self._delta(x, index)), casadi.DM(shape.charpoly))
        return casadi.vertcat(*_routh_column(q.T))

    def _spacing_rows(self, x: Any, omega: NDArray[np.float64] | None = None) -> list[Any]:
        """``|den|^2 - |num|^2 / (H (1 - slack))^2`` (``>= 0`` iff ``|S_i(jw; K)| <= H (1 - slack)``) for every
        vehicle of every shape on ``omega`` (default :attr:`spacing_omega`): one column per vehicle.

        Polynomial in the gains (no logarithm, no division): IPOPT, which steps through gains where a closed-loop
        pole crosses the imaginary axis (``den = 0``), fails on the logarithmic form ``ln H - ln|S|`` of the same
        bound in most solves. ``den = 1`` at the reference gain, so the rows are of order one.
        """
        return self._bound_rows(x, "spacing_data", self.options.max_time_gap, False, omega)

    def _effort_rows(self, x: Any, omega: NDArray[np.float64] | None = None) -> list[Any]:
        """The same rows for ``|j w V_i(jw; K)| <= A (1 - slack)``, ``A = options.max_acceleration_gain``: the CAV and
        the vehicles behind it, in every shape the spacing rows hold, on ``omega`` (default :attr:`spacing_omega`)."""
        return self._bound_rows(x, "acceleration_data", self.options.max_acceleration_gain, True, omega)

    def _bound_rows(self, x: Any, data: str, limit: float, nominal_first: bool,
                    omega: NDArray[np.float64] | None) -> list[Any]:
        """``|den|^2 - |num|^2 / (limit (1 - slack))^2`` for the vehicles' rows of ``shape.<data>`` (the nominal
        shapes from the CAV back when ``nominal_first``, else every vehicle; the other scenarios from the CAV back),
        one column per vehicle over ``omega``."""
        bound = (limit * (1.0 - self.options.time_gap_slack)) ** 2
        omega = self.spacing_omega if omega is None else omega
        rows = []
        for index, shape in self._spacing_shapes():
            nominal = shape is self._shapes[index]
            first = 0 if nominal and not nominal_first else self.shapes[index].cav_index
            for data_rows in getattr(shape, data)(omega)[first:]:
                nr, ni, dr, di = self._parts(x, index, data_rows)
                rows.append((dr**2 + di**2 - (nr**2 + ni**2) / bound).T)
        return rows

    def _spacing_shapes(self) -> list[tuple[int, DelayFreeShape | DelayedShape]]:
        """The platoons whose gaps the spacing rows bound: the nominal delay-free ones (every vehicle) and those of
        every other scenario the NLP holds (from the CAV back: the policy over the uncertainty set,
        :meth:`WorstCase.time_gaps <symplatoon.optimal.uncertainty.WorstCase.time_gaps>`)."""
        out: list[tuple[int, DelayFreeShape | DelayedShape]] = list(enumerate(self._shapes))
        for _, shapes in self._scenario_data:
            out += [(index, shape) for index, shape in enumerate(shapes) if shape is not self._shapes[index]]
        return out

    def _build(self, previous: CriterionProblem | None = None) -> None:
        import casadi

        x = casadi.SX.sym("k", self.n_variables)
        weights = casadi.SX.sym("w", 2 + len(self._shapes))  # hdv, cav, platoons (per vehicle)
        if previous is not None:  # the same criterion and Routh rows (see previous)
            self.aggregate, self.stability = previous.aggregate, previous.stability
            self._n_criterion = previous._n_criterion
            normalized = None
        else:
            normalized = self._criterion_rows(x, weights)
            self.aggregate = casadi.Function("aggregate", [x, weights], [normalized], ["k", "w"], ["l"])
            self.stability = casadi.Function("routh", [x], [casadi.vertcat(*[
                self._routh(x, index, shape) for index, shape in self._routh_shapes])])
            self._n_criterion = normalized.numel()
        t = casadi.SX.sym("t")
        anchor = casadi.SX.sym("x0", self.n_variables)
        z, parameters = casadi.vertcat(x, t), casadi.vertcat(weights, anchor)
        objective = t + self.options.regularization * casadi.sumsqr(x - anchor)
        bounds = [(rows, limit) for rows, limit in ((self._spacing_rows, self.options.max_time_gap),
                                                     (self._effort_rows, self.options.max_acceleration_gain))]
        if self.options.solver == "ipopt":
            extra = [casadi.vertcat(*rows(x)) if limit is not None else casadi.SX(0, 1) for rows, limit in bounds]
            self.spacing, self.effort = (casadi.Function(name, [x], [block]) for name, block in zip(
                ("spacing", "effort"), extra))
            normalized = self.aggregate(x, weights) if normalized is None else normalized
            nlp = {"x": z, "p": parameters, "f": objective, "g": casadi.vertcat(
                normalized - t, self.stability(x), *[block for block in extra if block.numel()])}
            self.solver = casadi.nlpsol("criterion", "ipopt", nlp, {
                "ipopt.print_level": 0, "print_time": False, "ipopt.max_iter": self.options.max_iter,
                "ipopt.sb": "yes"})
            return
        # SLSQP: the same objective and constraints as "value >= 0" rows, with CasADi's exact derivatives; the
        # Jacobian block by block (criterion and Routh rows, spacing rows, effort rows, each in forward mode as the
        # whole's, symplatoon.optimal._row_pieces): the same entries to the bit, in half the time from M = 6 on;
        # a grown problem takes the criterion block of the problem it grows and, when only spacing frequencies
        # joined, its spacing and effort rows of the other frequencies
        added = None if previous is None else new_frequencies(previous.spacing_omega, self.spacing_omega)
        pieces: list[tuple[RowPiece, ...]] = []
        for i, (rows, limit) in enumerate(bounds):
            def build(omega: NDArray[np.float64], rows: Callable[..., list[Any]] = rows) -> RowPiece:
                return row_piece(omega, lambda w: rows(x, w), x, z)
            if limit is None:
                pieces.append(())
            elif added is None:  # a fresh build (previous has the same options, so the same bounds)
                pieces.append((build(self.spacing_omega),))
            else:  # the other frequencies' rows as the problem it grows compiled them
                pieces.append(grown_pieces(previous._row_pieces[i], added, build) if added.size
                              else previous._row_pieces[i])
        self._row_pieces = tuple(pieces)
        assembled = [assemble_rows(pieces, self.spacing_omega, self.n_variables, self.n_variables + 1) if pieces else
                     (casadi.Function("rows", [x], [casadi.SX(0, 1)]), None) for pieces in self._row_pieces]
        self.spacing, self.effort = (values for values, _ in assembled)
        if previous is not None:
            self._objective, self._objective_gradient = previous._objective, previous._objective_gradient
            self._criterion, self._criterion_jacobian = previous._criterion, previous._criterion_jacobian
        else:
            self._objective = casadi.Function("objective", [z, parameters], [objective])
            self._objective_gradient = casadi.Function("objective_gradient", [z, parameters],
                                                       [casadi.gradient(objective, z)])
            criterion = casadi.vertcat(t - normalized, self.stability(x))
            self._criterion = casadi.Function("criterion", [z, weights], [criterion])
            self._criterion_jacobian = casadi.Function("criterion_jacobian", [z, weights],
                                                       [casadi.jacobian(criterion, z)])
        zm, wm = casadi.MX.sym("z", self.n_variables + 1), casadi.MX.sym("w", 2 + len(self._shapes))
        xm = zm[:self.n_variables]
        used = [(values, jacobian) for (values, jacobian), pieces in zip(assembled, self._row_pieces) if pieces]
        self._inequalities = casadi.Function("inequalities", [zm, wm], [casadi.vertcat(
            self._criterion(zm, wm), *[values(xm) for values, _ in used])])
        self._inequalities_jacobian = casadi.Function("inequalities_jacobian", [zm, wm], [casadi.vertcat(
            self._criterion_jacobian(zm, wm), *[jacobian(zm) for _, jacobian in used])])
        self._dense_jacobian = _dense(self._inequalities_jacobian)

    def _criterion_rows(self, x: Any, weights: Any) -> Any:
        """Every scenario's aggregate on the grid (times ``(1 + w^2) / w^2``) and half its low-frequency coefficient."""
        import casadi

        scale = (1.0 + self.omega**2) / self.omega**2
        blocks = []
        for fixed, shapes in self._scenario_data:
            aggregate = sum(weights[i] * casadi.DM(np.log(np.abs(model.frequency_response(self.omega)))).T
                            for i, model in enumerate(fixed))
            coefficient = sum(weights[i] * model.low_frequency_coefficient for i, model in enumerate(fixed))
            for index, shape in enumerate(shapes):
                aggregate = aggregate + weights[2 + index] * self._log_magnitude(x, index, self.omega, shape)
                coefficient = coefficient + weights[2 + index] * self._coefficient(x, index, shape)
            blocks.append(casadi.vertcat(aggregate.T * casadi.DM(scale), 0.5 * coefficient))
        return blocks[0] if len(blocks) == 1 else casadi.vertcat(*blocks)

    def _scenario_shape(self, shape: Platoon, scenario: Scenario | None) -> tuple[int, Any]:
        index = self.shapes.index(shape)
        if scenario is None:
            return index, None
        return index, self._scenario_data[self.scenarios.index(scenario)][1][index]

    def response(self, shape: Platoon, omega: Sequence[float], scenario: Scenario | None = None,
                 ) -> Callable[[NDArray[np.float64]], NDArray[np.complex128]]:
        """``x -> G(j omega; K)`` of one shape through the NLP's closed form (for checks; ``scenario``: one the NLP
        holds, default the nominal delay-free platoon)."""
        import casadi

        x = casadi.SX.sym("k", self.n_variables)
        index, data = self._scenario_shape(shape, scenario)
        f = casadi.Function("G", [x], self._response_parts(x, index, np.asarray(omega, dtype=float), data))

        def evaluate(value: NDArray[np.float64]) -> NDArray[np.complex128]:
            nr, ni, dr, di = (np.asarray(v).reshape(-1) for v in f(value))
            return (nr + 1j * ni) / (dr + 1j * di)
        return evaluate

    def coefficient(self, shape: Platoon, scenario: Scenario | None = None) -> Callable[[NDArray[np.float64]], float]:
        """``x -> c`` of one shape through the NLP's closed form (for checks; ``scenario`` as in :meth:`response`)."""
        import casadi

        x = casadi.SX.sym("k", self.n_variables)
        index, data = self._scenario_shape(shape, scenario)
        f = casadi.Function("c", [x], [self._coefficient(x, index, data)])
        return lambda value: float(f(value))

    def gap_response(self, shape: Platoon, vehicle: int, omega: Sequence[float],
                     ) -> Callable[[NDArray[np.float64]], NDArray[np.complex128]]:
        """``x -> S_vehicle(j omega; K)`` (the gap of one vehicle of a nominal shape) through the spacing
        constraint's closed form (for checks)."""
        import casadi

        x = casadi.SX.sym("k", self.n_variables)
        index = self.shapes.index(shape)
        data = self._shapes[index].spacing_data(np.asarray(omega, dtype=float))[vehicle]
        f = casadi.Function("S", [x], self._parts(x, index, data))

        def evaluate(value: NDArray[np.float64]) -> NDArray[np.complex128]:
            nr, ni, dr, di = (np.asarray(v).reshape(-1) for v in f(value))
            return (nr + 1j * ni) / (dr + 1j * di)
        return evaluate

    def weight_vector(self, p: float) -> NDArray[np.float64]:
        """Per-vehicle weights ``[w_HDV, w_CAV, w_shape...]`` at penetration ``p``."""
        w = self.topology.weights(p)
        return np.array([w.hdv, w.cav] + [w.platoons[s] for s in self.shapes])

    def _step(self, p: float, x0: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64],
                                                                  NDArray[np.float64], NDArray[np.float64]]:
        """``(z0, lower, upper, parameters)`` of the solve at ``p`` from ``x0``: start, bounds on ``z = (x, t)``
        (trust region, gain bound, floor on t) and the NLP's parameters ``(weights, x0)``."""
        options = self.options
        x0 = np.clip(np.asarray(x0, dtype=float).reshape(-1), -options.gain_bound, options.gain_bound)
        weights = self.weight_vector(p)
        t0 = max(float(np.max(np.asarray(self.aggregate(x0, weights)))), -options.target)
        radius = options.trust_region * (1.0 + np.abs(x0))
        lower = np.concatenate([np.maximum(-options.gain_bound, x0 - radius), [-options.target]])
        upper = np.concatenate([np.minimum(options.gain_bound, x0 + radius), [np.inf]])
        return np.concatenate([x0, [t0]]), lower, upper, np.concatenate([weights, x0])

    def slsqp_arguments(self, p: float, x0: NDArray[np.float64]) -> dict[str, Any]:
        """Keyword arguments of :func:`scipy.optimize.minimize` for the NLP of :meth:`solve` by SLSQP.

        The variables are ``z = (x, t)``; the objective, its gradient, the constraints
        (``t - l(w) >= 0`` on the grid and at w -> 0, Routh column ``>= 0``) and their Jacobians
        are the compiled CasADi functions of the NLP (exact derivatives, no finite differences).
        Needs ``options.solver == "slsqp"``.

        Examples
        --------
        >>> import numpy as np, scipy.optimize
        >>> problem = CriterionProblem(Topology.msl(2), options=OptimizationOptions(solver="slsqp"))
        >>> arguments = problem.slsqp_arguments(0.2, problem.vector(problem.reference_gains()))
        >>> arguments["method"], arguments["x0"].size == problem.n_variables + 1
        ('SLSQP', True)
        >>> bool(scipy.optimize.minimize(**arguments).success)
        True
        """
        import scipy.optimize

        if self.options.solver != "slsqp":
            raise ParameterError(f"options.solver: expected 'slsqp' for the SLSQP arguments; got {self.options.solver!r}")
        z0, lower, upper, parameters = self._step(p, x0)
        weights = parameters[:-self.n_variables]

        def objective(z: NDArray[np.float64]) -> float:
            return float(self._objective(z, parameters))

        def gradient(z: NDArray[np.float64]) -> NDArray[np.float64]:
            return np.asarray(self._objective_gradient(z, parameters)).reshape(-1)

        def inequalities(z: NDArray[np.float64]) -> NDArray[np.float64]:
            return np.asarray(self._inequalities(z, weights)).reshape(-1)

        def jacobian(z: NDArray[np.float64]) -> NDArray[np.float64]:
            return self._dense_jacobian(z, weights)

        return {"fun": objective, "x0": z0, "jac": gradient, "method": "SLSQP",
                "bounds": scipy.optimize.Bounds(lower, upper),
                "constraints": [{"type": "ineq", "fun": inequalities, "jac": jacobian}],
                "options": {"maxiter": self.options.max_iter}}

    def solve(self, p: float, x0: NDArray[np.float64]) -> tuple[NDArray[np.float64], float, str]:
        """Minimize ``t + rho |x - x0|^2`` at penetration ``p``, in the trust region around ``x0``.

        ``t >= -options.target`` and ``|x_i - x0_i| <= options.trust_region (1 + |x0_i|)``
        (intersected with ``|x_i| <= options.gain_bound``): each solve is a local step from the
        best gains so far. Returns ``(x, t, status)``; ``t <= 0`` means the grid criterion holds.
        The solver is ``options.solver``; SLSQP's status is its message and exit mode.

        The solve runs with the BLAS pools pinned to one thread
        (:func:`~symplatoon.optimal.options.single_threaded`). A successful solve is not yet an
        admissible gain: see :meth:`admissible`.

        Raises
        ------
        AnalysisError
            With the solver's status, unless it reports success (SLSQP: exit mode 0 and the
            Routh column held to ``-1e-9``).

        Examples
        --------
        >>> problem = CriterionProblem(Topology.msl(2))
        >>> x, t, status = problem.solve(0.2, problem.vector(problem.reference_gains()))
        >>> status, t <= 0
        ('Optimization terminated successfully (exit mode 0)', True)
        >>> problem = CriterionProblem(Topology.msl(2), options=OptimizationOptions(solver="ipopt"))
        >>> x, t, status = problem.solve(0.2, problem.vector(problem.reference_gains()))
        >>> status, t <= 0
        ('Solve_Succeeded', True)
        """
        with single_threaded():
            return self._solve(p, x0)

    def _solve(self, p: float, x0: NDArray[np.float64]) -> tuple[NDArray[np.float64], float, str]:
        if self.options.solver == "ipopt":
            z0, lower, upper, parameters = self._step(p, x0)
            n_lower = self.stability.size1_out(0) + self.spacing.size1_out(0) + self.effort.size1_out(0)  # all >= 0
            result = self.solver(x0=z0, p=parameters, lbx=lower, ubx=upper,
                                 lbg=[-np.inf] * self._n_criterion + [0.0] * n_lower,
                                 ubg=[0.0] * self._n_criterion + [np.inf] * n_lower)
            status = str(self.solver.stats()["return_status"])
            success = status in _SUCCESS
            z = np.asarray(result["x"]).reshape(-1)
        else:
            import scipy.optimize

            outcome = scipy.optimize.minimize(**self.slsqp_arguments(p, x0))
            z = outcome.x
            status = f"{outcome.message} (exit mode {outcome.status})"
            violation = -float(np.min(np.asarray(self.stability(z[:-1]))))
            if violation > _ROUTH_TOLERANCE:
                status += f", Routh column violated by {violation:.2g}"
            success = outcome.status == 0 and violation <= _ROUTH_TOLERANCE
        if not success:
            raise AnalysisError(f"{self.options.solver.upper()} failed for {self.topology.label} at p = {p:.4f}: "
                                f"status {status}")
        return z[:-1], float(z[-1]), status
