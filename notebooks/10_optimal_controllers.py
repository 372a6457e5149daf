# ---
# jupyter:
#   jupytext:
#     formats: ipynb,py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]

# %% [markdown]
# # 10. Criterion-optimal controllers: the lowest critical rate a topology can reach
#
# LQR and H-infinity optimize a proxy; here the platoon gains $K_m$ of every shape of a topology
# are chosen to make the mixed flow string stable at the lowest penetration rate
# (`symplatoon.optimal`: a CasADi NLP, solved by scipy's SLSQP with CasADi's exact derivatives, the
# default, or by IPOPT, `OptimizationOptions(solver="ipopt")`).
#
# **Formulation.** At a trial rate $p$ the mixture weights $w_k(p)$ are constants. Every
# $G_k(j\omega) \to 1$, so the per-vehicle aggregate $L(\omega) = \sum_k w_k \ln|G_k(j\omega)|$
# behaves as $\tfrac12 (\sum_k w_k c_k)\,\omega^2$ near 0; the NLP bounds the normalized aggregate
#
# $$\ell(\omega) = L(\omega)\,\frac{1+\omega^2}{\omega^2} \le t \ \text{(grid)}, \qquad
#   \tfrac12 \sum_k w_k c_k \le t \ (\omega \to 0),$$
#
# and minimizes $t + \rho\,\|x - x_0\|^2$ with $t \ge -0.01$, in a trust region around the best
# gains so far. $B$ has rank one, so with the LQR gain $K_0$ and $R_0 = (sI - A + BK_0)^{-1}$,
#
# $$G(s;K) = \frac{C R_0 H + \Delta K\,\alpha(s)}{1 + \Delta K\, R_0 B}, \qquad
#   \alpha = (C R_0 H)\, R_0 B - (C R_0 B)\, R_0 H, \quad \Delta K = K - K_0,$$
#
# which CasADi differentiates exactly. Internal stability with a margin $\varepsilon$
# (`OptimizationOptions(margin=...)`, `--margin`, default 0.1 s$^{-1}$): the NLP keeps the first Routh
# column of $\det(sI - A + BK)$ at $s = z - \varepsilon(1 + 10^{-3})$ (affine in $K$) positive, and a
# candidate is accepted only if the eigenvalues of $A - BK$ of every shape have real part
# $\le -\varepsilon$ (the hard gate: a degenerate Routh column can hide a pole to the right). The
# search steps $p$ down from the starting design's rate; each candidate is judged by the ordinary
# criterion, and the rate reported is `critical_penetration()` of the final gains, the lowest of
# `OptimizationOptions.starts` (default 3) deterministic searches with different first steps; the
# whole optimization runs with BLAS pinned to one thread, so the thread count changes nothing.

# %%
import dataclasses

import matplotlib.pyplot as plt
import numpy as np

import symplatoon as sp
from symplatoon import CriterionProblem, OptimizationOptions, closed_loop, optimize_gains, plot_aggregate, spacing_peak

# %% [markdown]
# The closed form against the state-space response of `sp.closed_loop`, at gains away from LQR:

# %%
problem = CriterionProblem(sp.Topology.mpf(4), options=OptimizationOptions(max_time_gap=None, max_acceleration_gain=None))
x = problem.vector(problem.reference_gains()) + 0.3
omega = np.logspace(-3, 1, 50)
worst = max(np.max(np.abs(problem.response(s, omega)(x) / closed_loop(pl, K).frequency_response(omega) - 1))
            for s, pl, K in zip(problem.shapes, problem.plants, problem.gains(x)))
print(f"largest relative difference: {worst:.1e}")

# %% [markdown]
# ## MPF and MSL at M = 4, from LQR, without a spacing policy
#
# First the unconstrained design (`max_time_gap=None, max_acceleration_gain=None`): the limit of what the criterion allows, and what it costs.

# %%
results = {}
for topology in (sp.Topology.mpf(4), sp.Topology.msl(4)):
    result = optimize_gains(topology, options=OptimizationOptions(resolution=0.004, max_time_gap=None,
                                                                  max_acceleration_gain=None))
    results[topology.name] = result
    print(f"{topology.label}: LQR {result.lqr_critical_penetration:.4f} -> {result.critical_penetration:.4f} "
          f"({result.solver_status}, {len(result.trials)} solves, {result.seconds:.1f} s); "
          f"spectral abscissae {np.round(result.spectral_abscissa, 4).tolist()}; "
          f"searches {[round(r, 4) for r in result.searches]}, spread {result.spread:.4f}")

# %% [markdown]
# The aggregate magnitude of the optimized gains against LQR, at the optimized and at the LQR
# critical rate: the optimized flow stays at or below 0 dB at a far lower penetration rate.

# %%
for result in results.values():
    plot_aggregate(result)
plt.show()

# %% [markdown]
# The binding constraint is the stability margin: the slowest closed-loop pole sits at
# $-0.1$ s$^{-1}$. A slow CAV filters the velocity wave of the HDVs ahead of it, which in
# the linear mean-field criterion is enough to absorb the amplification of many HDVs.
#
# ## The price: gap deviations
#
# The criterion bounds velocities only. A slow CAV lets its gap drift: `spacing_peak` is the
# largest gap deviation in a platoon per m/s of velocity deviation of the vehicle ahead,
# $\max_i \sup_\omega |S_i(j\omega)|$ with $S_i = e_{s_i}^\top (sI - A + BK)^{-1} H$, in seconds.
# At $\omega = 0$ it is the slope of the platoon's equilibrium spacing policy (an HDV's is
# $(\alpha_2 - \alpha_3)/\alpha_1 = 0.64$ s).

# %%
for result in results.values():
    for plant, K in zip(result.design().plants, result.gains):
        lqr_peak = spacing_peak(plant, sp.TrafficSetup().gain(plant))
        peak = spacing_peak(plant, K)
        print(f"{plant.platoon}: LQR {lqr_peak[0]:.2f} s (vehicle {lqr_peak[2]}, w = {lqr_peak[1]:.2f}), "
              f"optimized {peak[0]:.2f} s (vehicle {peak[2]}, w = {peak[1]:.2f})")

# %% [markdown]
# The margin sets the trade-off. MSL(4), optimized from LQR at four margins: a larger margin
# (faster platoons) costs a higher critical rate and buys smaller gap deviations. At margin 1 the
# search from LQR finds no feasible gains (SLSQP and IPOPT fail in every solve, although pole
# placement shows such gains exist); `python examples/optimal_rates.py --margins` adds MPF(4) and the
# simulator (see the README). One search per margin here (`starts=1`), to keep the notebook short.

# %%
print(" margin  critical  slowest pole  spacing peak")
for margin in (0.05, 0.1, 0.2, 0.5):
    swept = optimize_gains(sp.Topology.msl(4), options=OptimizationOptions(margin=margin, starts=1, max_time_gap=None,
                                                                                    max_acceleration_gain=None))
    worst = max(spacing_peak(plant, K)[0] for plant, K in zip(swept.design().plants, swept.gains))
    print(f"{margin:7.2f}  {swept.critical_penetration:8.4f}  {max(swept.spectral_abscissa):12.3f}  {worst:10.2f} s")

# %% [markdown]
# ## The nonlinear simulator at the paper's setup
#
# N = 100 vehicles, the head perturbation of eq. 30, at the LQR critical rate, five placements:
# SD and MAD (eq. 31-32) and the smallest gap of the optimized gains against LQR (equilibrium gap 17 m).

# %%
from symplatoon import simulate

for name, result in results.items():
    p = round(result.lqr_critical_penetration, 2)
    rows = {}
    for label, setup in (("LQR", sp.TrafficSetup()), ("optimized", dataclasses.replace(result.setup, design=result.design()))):
        run = simulate(result.topology, p, seed=0, n_runs=5, n_vehicles=100, setup=setup)
        rows[label] = (float(np.mean(run.sd)), float(np.mean(run.mad)), float(np.min(run.min_gap)),
                       int(np.sum(run.collision)))
    for label, (sd, mad, gap, collisions) in rows.items():
        print(f"{name} M = 4, p = {p:.2f}, {label:>9}: SD {sd:.4f}, MAD {mad:.4f}, minimum gap {gap:.1f} m, "
              f"collisions {collisions}/5")

# %% [markdown]
# ## A controller a practitioner could deploy: a spacing policy and robustness inside the optimization
#
# The rates above are bought with CAVs whose gaps drift by tens of metres per m/s, and they do not survive a
# human reaction delay: the shipped MPF(4) gains need 0.0102 at a 0.1 s delay and 0.0555 at 0.3 s. Two
# requirements go into the NLP:
#
# - **a spacing policy**, `max_time_gap=H` (default 2 s, a common ACC time-gap setting): every vehicle's gap
#   response $|S_i(j\omega)| \le H$ at $\omega = 0$ and on a grid, in the polynomial form
#   $|den|^2 - |num|^2/H^2 \ge 0$ of the same closed form; a candidate is accepted only if the exact peak (the
#   H-infinity norm of each $S_i$) is $\le H$;
# - **an uncertainty set**, `robust_delay=TAU` (every HDV reaction delay in $[0, \tau]$) and `robust_percent`
#   (the HDV parameter box of `critical --robust`): the NLP bounds the aggregate of sampled scenarios (the delays
#   enter the closed form as phase factors $e^{-j\omega d}$ of the same rank-one update), and the reported rate
#   is the worst case verified by the ordinary analyses (exact delayed responses and rightmost roots on delays
#   0, 0.05, ..., TAU; the robust box search). The spacing policy holds over the set too: in every scenario the
#   gaps the gain moves (the CAV's and those behind it) keep $|S_i| \le H$, with the delayed gap responses in the
#   same closed form. Without it a design string stable over the set may resonate inside it (an earlier MSL(4)
#   design reached a 5.9 s gap peak at 2 rad/s under a 0.3 s delay, and collided where LQR did not).
#
# The case: MPF(4) and MSL(4) at $H = 1.5$ s, robust to HDV delays up to 0.3 s. The gains are the shipped
# ones, made by `optimize_gains(topology, options=OptimizationOptions(max_time_gap=1.5, robust_delay=0.3))` (with
# the default effort bound, below; 1-3 min here; `python examples/practical_rates.py` made the whole table); their
# rates and gaps are verified again below by the ordinary analyses over the same set, from the saved gains alone.

# %%
from pathlib import Path

from symplatoon.optimal.uncertainty import WorstCase

GAINS = Path(sp.__file__).resolve().parents[1] / "docs" / "gains" / "practical"  # the repository's shipped gains


@dataclasses.dataclass(frozen=True)
class Practical:
    """A shipped practical design and its verified worst-case rate."""

    topology: sp.Topology
    saved: sp.PrecomputedDesign
    worst_case_critical_penetration: float

    @property
    def gains(self):
        return self.saved.gains

    def design(self):
        return self.saved


practical = {}
options = OptimizationOptions(max_time_gap=1.5, robust_delay=0.3)
for topology in (sp.Topology.mpf(4), sp.Topology.msl(4)):
    saved = sp.PrecomputedDesign.load(GAINS / f"{topology.name.lower()}4_h1.5_delay0.3.json")
    worst = WorstCase(topology, sp.TrafficSetup(), options, saved.plants)
    verified = worst.critical(saved.gains)
    lqr = worst.critical([sp.TrafficSetup().gain(plant) for plant in saved.plants])
    practical[topology.name] = Practical(topology, saved, verified.critical)
    by_delay = {row["hdv_delay"]: round(row["critical_penetration"], 4) for row in verified.by_delay}
    gaps = [round(gap, 3) for gap, _, _ in worst.time_gaps(saved.gains)]
    print(f"{topology.label}: worst case {verified.critical:.4f} (LQR {lqr.critical:.4f}); per HDV delay {by_delay}; "
          f"time gaps over the delays {gaps} s")

# %% [markdown]
# An independent look at the gap responses: one linear solve per frequency of the closed loop, for the
# unconstrained gains above and the practical ones, delay-free and with every HDV reacting after 0.3 s (the CAV's
# gap is the last vehicle of 3C0 in MPF, the first of 0C3+ in MSL; HDVs keep their own 0.64 s at $\omega = 0$ and
# 0.81 s at their peak; with the delay, the vehicles from the CAV back).

# %%
from symplatoon.traffic.responses import delayed_closed_loop

omega = np.logspace(-3, 1, 400)


def largest_gap(plant, K, tau):
    """max over the vehicles from the CAV back (all of them delay-free) of |S_i(jw)|, one solve per frequency."""
    terms = delayed_closed_loop(plant, K, sp.Delays(hdv=tau)).terms
    first = plant.platoon.cav_index if tau else 0
    rows = []
    for w in omega:
        delta = 1j * w * np.eye(plant.n_states) - sum(A * np.exp(-1j * w * d) for d, A, _ in terms)
        states = np.linalg.solve(delta, sum(H * np.exp(-1j * w * d) for d, _, H in terms))
        rows.append(np.abs(states[2 * first::2, 0]).max())
    return np.array(rows)


figure, axes = plt.subplots(1, 2, figsize=(11, 3.6))
for ax, name in zip(axes, ("MPF", "MSL")):
    for label, result, tau in (("unconstrained", results[name], 0.0),
                               ("H = 1.5 s, delays <= 0.3 s", practical[name], 0.0),
                               ("the same at a 0.3 s HDV delay", practical[name], 0.3)):
        plant, K = result.design().plants[-1], result.gains[-1]
        gaps = largest_gap(plant, K, tau)
        ax.loglog(omega, gaps, ls="--" if tau else "-", label=f"{label} (peak {gaps.max():.2f} s)")
    ax.axhline(1.5, color="gray", ls=":")
    ax.set_title(f"{name}(4), largest platoon: max_i |S_i(jw)|")
    ax.set_xlabel("frequency, rad/s")
    ax.set_ylabel("gap per m/s of lead speed, s")
    ax.legend(fontsize=8)
figure.tight_layout()
plt.show()

# %% [markdown]
# The nonlinear check at the reported (worst-case) rate: the paper's head dip, N = 100, five placements here
# (`python examples/practical_rates.py --nonlinear` runs 20), delay-free and with every HDV reacting after 0.3 s,
# against LQR at the same rate.

# %%
for name, result in practical.items():
    p = result.worst_case_critical_penetration
    for delay in (0.0, 0.3):
        for label, design in (("LQR", sp.LQRDesign()), ("practical", result.design())):
            setup = sp.TrafficSetup(design=design, delays=sp.Delays(hdv=delay))
            run = simulate(result.topology, p, seed=0, n_runs=5, n_vehicles=100, setup=setup)
            print(f"{name}(4), p = {p:.4f}, HDV delay {delay:.1f} s, {label:>9}: SD {np.mean(run.sd):.3f}, "
                  f"MAD {np.mean(run.mad):.1f}, smallest gap {np.min(run.min_gap):.1f} m, "
                  f"collisions {int(np.sum(run.collision))}/5")

# %% [markdown]
# Delay-free, neither design collides at the practical rate. With every HDV reacting after 0.3 s both collide, and
# no CAV controller could prevent it at such rates: a human string alone, the head's dip followed by $n$ HDVs,
# collides from some $n$ on, and at a few percent of CAVs every placement of 100 vehicles holds a longer stretch
# of HDVs (the mean-field criterion bounds the average over the whole flow, not the transient inside one stretch).

# %%
human = sp.Topology.mpf(4)  # no CAV: the topology does not matter
for tau in (0.0, 0.3):
    colliding = [n for n in range(5, 41) if simulate(human, 0.0, seed=0, n_vehicles=n,
                                                     setup=sp.TrafficSetup(delays=sp.Delays(hdv=tau))).collision[0]]
    verdict = f"collides from {colliding[0]} vehicles on" if colliding else "does not collide"
    print(f"HDV delay {tau:.1f} s: a human string {verdict} (5..40 vehicles tried)")
from symplatoon.traffic.composition import random_placement

for name, result in practical.items():
    placements = random_placement(100, result.worst_case_critical_penetration, seed=0, n_runs=5)
    stretches = [max(len(run) for run in "".join("C" if c else "H" for c in row).split("C")) for row in placements]
    print(f"{name}(4) at p = {result.worst_case_critical_penetration:.4f}: longest HDV stretch per placement "
          f"{stretches}")

# %% [markdown]
# Where the CAVs are frequent enough that no stretch collides by itself, the design decides. With every HDV at
# 0.3 s, 20 placements per rate, the practical gains against LQR:

# %%
for name, result in practical.items():
    for p in (0.2, 0.3, 0.4):
        counts = {label: int(simulate(result.topology, p, seed=0, n_runs=20, n_vehicles=100, setup=sp.TrafficSetup(
            design=design, delays=sp.Delays(hdv=0.3))).collision.sum())
            for label, design in (("practical", result.design()), ("LQR", sp.LQRDesign()))}
        print(f"{name}(4), p = {p:.1f}, HDV delay 0.3 s: collisions {counts}")

# %% [markdown]
# The platoons' own peaks $|G_k(j\omega)|$, delay-free and at 0.3 s. The criterion bounds the aggregate, not each
# platoon's gain: a platoon may amplify where the HDVs around it attenuate.

# %%
from symplatoon.traffic.responses import delayed_car_following

omega = np.logspace(-2, 1, 3000)
lin = sp.TrafficSetup().hdv_linearization
for tau in (0.0, 0.3):
    peak = np.abs(delayed_car_following(lin, tau).frequency_response(omega)).max()
    print(f"HDV, delay {tau:.1f} s: peak {peak:.4f}")
for name, result in practical.items():
    for plant, K in zip(result.design().plants, result.gains):
        peaks = [np.abs(delayed_closed_loop(plant, gain, sp.Delays(hdv=tau)).frequency_response(omega)).max()
                 for gain in (K, sp.TrafficSetup().gain(plant)) for tau in (0.0, 0.3)]
        print(f"{plant.platoon}: practical {peaks[0]:.3f} / {peaks[1]:.3f}, LQR {peaks[2]:.3f} / {peaks[3]:.3f}")

# %% [markdown]
# **The control effort.** What a real CAV cannot do is accelerate without bound: the simulator clips accelerations
# at $\pm 2$ m/s$^2$. The practical design therefore also bounds, by default, the acceleration of every platoon's
# CAV and of the vehicles behind it per m/s of the lead's velocity, $\sup_\omega |j\omega V_i(j\omega)| \le A =
# 2$ s$^{-1}$, nominally and in every scenario of the set (rows of the NLP in the same closed form, a gate by the
# exact peaks: `acceleration_peak`). Before that bound existed the same MSL(4) row asked its CAVs for up to 12
# m/s$^2$ per m/s under a 0.3 s delay and collided at $p$ = 0.2-0.4 where LQR did not (14 of 20 at 0.3; those
# gains are kept in `docs/gains/practical_unbounded/`, and `python examples/effort_bound.py` compares the three
# designs). An independent look: one solve per frequency of the delayed closed loop, the velocity rows from the
# CAV back times $j\omega$.

# %%
UNBOUNDED = GAINS.parent / "practical_unbounded"


def largest_acceleration(plant, K, tau):
    """max over the vehicles from the CAV back and over omega of |j w V_i(jw)|, one solve per frequency (batched)."""
    terms = delayed_closed_loop(plant, K, sp.Delays(hdv=tau)).terms
    w = np.linspace(0.01, 30.0, 6000)[:, None, None]
    delta = 1j * w * np.eye(plant.n_states) - sum(A * np.exp(-1j * w * d) for d, A, _ in terms)
    states = np.linalg.solve(delta, sum(H * np.exp(-1j * w * d) for d, _, H in terms))
    return float(np.abs(1j * w[:, :, 0] * states[:, 2 * plant.platoon.cav_index + 1::2, 0]).max())


for name, result in practical.items():
    before = sp.PrecomputedDesign.load(UNBOUNDED / f"{name.lower()}4_h1.5_delay0.3.json")
    for tau in (0.0, 0.3):
        rows = {label: [round(largest_acceleration(plant, design(plant) if label != "LQR" else
                                                   sp.TrafficSetup().gain(plant), tau), 2)
                        for plant in result.design().plants]
                for label, design in (("practical", result.design()), ("without the bound", before), ("LQR", None))}
        print(f"{name}(4), HDV delay {tau:.1f} s, acceleration per m/s by platoon: {rows}")
