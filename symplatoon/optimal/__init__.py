"""Criterion-optimal platoon gains: the lowest critical penetration rate a topology can reach.

The existing designs (LQR, H2, H-infinity) optimize a proxy and only then ask whether the
mixed flow is string stable. Here the gains ``K_m`` of every platoon shape of a topology are
the decision variables of a nonlinear program (CasADi; solved by IPOPT or by scipy's SLSQP, both
with CasADi's exact derivatives) built on the criterion itself.

**Formulation.** At a fixed penetration rate ``p`` the mixture weights ``w_k(p)`` are
constants and the per-vehicle aggregate ``L(w) = sum_k w_k ln|G_k(jw)|`` must stay ``<= 0``.
Every ``G_k(jw) -> 1`` as ``w -> 0``, so ``L(w) ~ (sum_k w_k c_k / 2) w^2`` there; the NLP
therefore bounds the *normalized* aggregate

    l(w) = L(w) (1 + w^2) / w^2 <= t   on a frequency grid,   sum_k w_k c_k / 2 <= t   (its w -> 0 limit),

and minimizes ``t`` (``t < 0``: string stable with room to spare). ``c_k`` is the exact
second-order coefficient of ``|G_k(jw)|^2 = 1 + c_k w^2 + ...`` (the criterion's analytic
low-frequency side), so no grid has to reach w = 0.

**Closed-form responses.** ``B`` has rank one, so with a reference gain ``K0`` (the LQR gain,
which always stabilizes) and ``R0(s) = (sI - A + B K0)^-1`` the Sherman-Morrison formula gives

    G(s; K) = (C R0 H + dK alpha(s)) / (1 + dK R0 B),  alpha = (C R0 H) R0 B - (C R0 B) R0 H,  dK = K - K0,

a ratio of two affine functions of the gain: ``R0`` is solved once per frequency (numpy),
and CasADi differentiates the rest exactly. The Taylor coefficients of ``G`` at ``s = 0``
(hence ``c_k``) follow the same way from ``R0(s) = -(X + s X^2 + s^2 X^3 + ...)``,
``X = (A - B K0)^-1``.

**Internal stability with a margin.** The closed-loop characteristic polynomial
``det(sI - A + B K)`` is affine in ``K`` (rank-one update). Shifted to
``z = s + margin (1 + routh_slack)``, it is Hurwitz iff the first column of its Routh array is
positive; the NLP bounds that column (rows rescaled to unit norm, which keeps the signs and the
magnitudes finite) below by 0. The Routh column only steers the solver: near a degenerate
column (a leading entry at 0) a sign flip hides in a rescaled entry of size 1e-13, so no
tolerance on it means anything. The **hard gate** is the eigenvalues: a candidate is accepted
only if ``max Re eig(A - B K) <= -margin`` (numpy.linalg.eigvals, no tolerance) for every
platoon shape; the slack (relative 1e-3 by default) keeps the solutions off that boundary, so
rounding in the eigenvalues cannot decide it. The starting gains are a result only if they pass
the same gate.

**A spacing policy.** The criterion bounds velocities only, and the search buys low rates with slow CAVs whose
gaps drift (:func:`~symplatoon.optimal.spacing.spacing_peak` of tens of seconds without a bound). With ``options.max_time_gap = H`` (default
2 s, a common ACC time-gap setting; None: no bound) the NLP also bounds every vehicle's gap response
``S_i(jw; K) = e_i' (jwI - A + BK)^-1 H`` of every platoon shape, nominal and delay-free:
``|S_i| <= H (1 - time_gap_slack)`` at w = 0 and on ``options.spacing_grid``, in the polynomial form
``|den|^2 - |num|^2 / H^2 >= 0`` of the same Sherman-Morrison closed form. A candidate is accepted only if the
exact peak (:func:`~symplatoon.optimal.spacing.spacing_peak`, the H-infinity norm of each ``S_i``) is ``<= H``; a
peak between the grid's frequencies joins the grid. The reported ``time_gaps`` are those exact peaks.

**An uncertainty set.** With ``options.robust_delay = TAU`` the rate must hold for every HDV reaction delay in
``[0, TAU]`` (the CAV's delays, ``setup.delays.cav`` / ``actuation``, given), with ``options.robust_percent`` over
the box of HDV parameters of :class:`~symplatoon.criterion.robust.RobustAnalysis`. The NLP bounds the normalized
aggregate of each scenario it holds (delays enter the closed form as phase factors of the same rank-one update:
:mod:`symplatoon.optimal.closed_form`), starting with three delays of ``[0, TAU]`` and adding every scenario where a
candidate fails; acceptance and the reported worst case are the ordinary analyses
(:mod:`symplatoon.optimal.uncertainty`): exact delayed responses and rightmost roots on a grid of delays of step
<= 0.05 s, the box's vertices at each trial rate, and the robust box search for the reported rate. The spacing
policy holds over the set as well: in every scenario the gaps the gain moves (the CAV's and those behind it) keep
``|S_i| <= H`` (rows of the NLP for the scenarios it holds, the delayed gap responses in the same closed form; the
gate by :meth:`WorstCase.time_gaps <symplatoon.optimal.uncertainty.WorstCase.time_gaps>`, a failing scenario joining
the NLP), reported as ``worst_case_time_gaps``: a design string stable over the set may otherwise resonate inside it.

**First gains.** When the starting design does not pass the gates (LQR breaks a tight spacing policy, or is not
string stable at any p <= 1), the search first asks for gains at p = 1: one trial with ``options.exchange_rounds``
exchanges, then (with an uncertainty set) again from the nominal flow alone, and, only if both find none, once more
on the grown problem with as many exchanges as ``options.max_solves`` allows. A spacing policy at the edge of what a
shape can keep (LCC at H = 1 s) has its peaks between grid points by 0.3-0.9 %, more than the NLP's slack, one shape
after the other; two exchanges had left the table's LCC(6) H = 1 s row without gains, found after a few more. The
last resort runs only where no gains were found before it, so every result found without it is unchanged.

**Search over p.** A step search down from the starting design's critical rate (first step a
quarter of it; the step halves after a trial that fails and grows by half after one that
succeeds, until it is below ``options.resolution``): at each trial ``p``
the NLP is solved (warm start from the best gains so far) and the gains are judged by the gates and the
ordinary criterion (:class:`~symplatoon.criterion.stability.StringStabilityAnalysis`, dense grid,
refinement, analytic low-frequency side). If the dense criterion finds a peak the NLP's grid
missed, that frequency joins the grid and the NLP is solved again. The reported rate is the
verified one: :meth:`~symplatoon.criterion.stability.StringStabilityAnalysis.critical_penetration` of the final
gains (with an uncertainty set, the verified worst case, minimized by the searches, beside the nominal rate).

**Several searches.** The search is local, and its last accepted trial decides the rate: a
search that lands one trial lower or higher gives a rate 25-50 % apart. ``options.starts``
searches run from the same starting gains with first steps ``1 - 0.75 * 2^(-i / starts)`` of the
starting rate (i = 0, 1, ...), so that their halving sequences of trial rates interleave over an
octave; the lowest verified rate is reported (ties: the earlier search), with every search's rate
and their spread.

**Determinism.** The same input gives the same gains, bit for bit, on any BLAS thread count:
everything of :func:`~symplatoon.optimal.search.optimize_gains` (the problem data, numpy's solves and eigenvalues,
SLSQP's LAPACK calls in scipy, IPOPT's MUMPS/BLAS in CasADi, the criterion checks) runs with the BLAS and
OpenMP pools pinned to one thread (``threadpoolctl.threadpool_limits(1)``, restored afterwards);
CasADi's own function evaluations use no BLAS. The searches are deterministic by design (fixed
starts, no random numbers). Another CPU kernel (OpenBLAS picks one per processor) can still round
differently; the acceptance decisions keep their distance from rounding (the margin slack, the
criterion's own tolerances), and the spread of the searches says how much a different landing
moves the rate.

**Modules.** :mod:`~symplatoon.optimal.options` (:class:`~symplatoon.optimal.options.OptimizationOptions`, the
one-thread context :func:`~symplatoon.optimal.options.single_threaded`), :mod:`~symplatoon.optimal.nlp` (the NLP:
:class:`~symplatoon.optimal.nlp.CriterionProblem`), :mod:`~symplatoon.optimal.search` (the search on p and its result:
:func:`~symplatoon.optimal.search.optimize_gains`, :class:`~symplatoon.optimal.search.OptimizedGains`),
:mod:`~symplatoon.optimal.closed_form` (the closed-form responses, delay-free and delayed),
:mod:`~symplatoon.optimal.uncertainty` (:class:`~symplatoon.optimal.uncertainty.Scenario`, the verification and the
worst case: :class:`~symplatoon.optimal.uncertainty.WorstCase`),
:mod:`~symplatoon.optimal.spacing` (the gap deviation the gains cost: :func:`~symplatoon.optimal.spacing.spacing_peak`,
:func:`~symplatoon.optimal.spacing.time_gaps`) and :mod:`~symplatoon.optimal.plots`
(:func:`~symplatoon.optimal.plots.plot_aggregate`).
"""
