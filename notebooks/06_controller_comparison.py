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
# # 6. Controllers beyond LQR: H2, H-infinity and structured designs
#
# The paper gives every platoon CAV an LQR gain (Q = I, R = 1). In symplatoon a *design* is any
# callable `plant -> K` with `u = -K x`, and `sp.TrafficSetup(design=...)` hands it to the
# criterion and to the simulator alike. `symplatoon.design` ships four:
#
# | design | minimizes | route |
# |---|---|---|
# | `LQRDesign()` | $\int x'Qx + u'Ru$ | Riccati |
# | `H2Design()` | H2 norm from $v_p$ (velocity of the vehicle ahead) to $z = [Q^{1/2}x;\ R^{1/2}u]$ | LMI |
# | `HinfDesign()` | H-infinity norm from $v_p$ to the same $z$ | bounded real lemma LMI |
# | `StructuredHinfDesign(neighbors=k, method=...)` | the same, with the CAV feeding back only its own and its $k$ nearest vehicles' states | block-Lyapunov LMI, or a non-smooth local search on the true norm started from it |
#
# All share the LQR weights, so they are judged on one performance output. This notebook
# compares them on the string-stability criterion ($M = 4$ and $6$), explains why the platoon's
# H-infinity norm cannot separate them, and checks the ranking in the nonlinear simulation.

# %%
# %matplotlib inline
import dataclasses

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

import symplatoon as sp
import synthesis
from symplatoon import H2Design, HinfDesign, LQRDesign, Simulator, StructuredHinfDesign, random_placement

plt.rcParams["figure.dpi"] = 72  # keeps the committed notebook small
setup = sp.TrafficSetup()  # OVM HDVs at v* = 15 m/s, N = 1000
MAX_M = 6
mpf, msl = sp.Topology.mpf(MAX_M), sp.Topology.msl(MAX_M)  # their platoons: sizes m = 2..6

# %% [markdown]
# ## Designing the platoons once
#
# `TrafficSetup.gain` calls the design every time a platoon is needed, and both the analysis and
# the simulator ask for every size $m = 2..M$. The LMI designs take a fraction of a second per
# platoon, the non-smooth search a few seconds per topology, so each design is run once per
# platoon: `TrafficSetup.precomputed(topologies)` returns the setup with a `PrecomputedDesign`
# holding the gains of every platoon shape those topologies form (for `sp.Topology.mpf(6)`:
# the MPF platoons of sizes 2..6), which looks the gains up (and refuses a plant it was not
# computed for).
#
# The non-smooth structured design is run once, on MPF, where it matters (on MSL the LQR stays
# the best design, see `docs/controllers.md`).

# %%
def designed(design, topology):
    """``setup`` with ``design`` run once for every platoon of ``topology`` (m = 2..MAX_M)."""
    return dataclasses.replace(setup, design=design).precomputed([topology])


designs = {"LQR": LQRDesign(), "H2": H2Design(), "Hinf": HinfDesign(),
           "Hinf k=1 convex": StructuredHinfDesign(neighbors=1, method="block-lyapunov")}
cases = {(mpf, name): designed(design, mpf) for name, design in designs.items()}
cases[(mpf, "Hinf k=1 nonsmooth")] = designed(StructuredHinfDesign(neighbors=1, method="nonsmooth"), mpf)
cases.update({(msl, name): designed(design, msl) for name, design in designs.items()})


def gain(key, m):
    """The gain of case ``key`` for its topology's platoon of size ``m`` (a look-up)."""
    return cases[key].gain(setup.plant(key[0].resized(m)))


pd.Series({f"{t.name} {n}": case.design.seconds for (t, n), case in cases.items()}, name="design time m = 2..6 (s)").round(2)

# %% [markdown]
# The structured gains really are sparse: an MPF CAV with $k = 1$ uses only its own gap and
# velocity and those of the HDV directly ahead (the last four of the eight states at $m = 4$).
# And the H2 gain **is** the LQR gain (to the LMI solver's accuracy, $10^{-4}$ relative): the
# state-feedback H2 optimum does not depend on the disturbance input, so `H2Design` is an
# independent route to the same controller.

# %%
print(np.round(gain((mpf, "Hinf k=1 nonsmooth"), 4), 3))
for topology in (mpf, msl):
    for m in range(2, MAX_M + 1):
        K_h2, K_lqr = gain((topology, "H2"), m), gain((topology, "LQR"), m)
        assert np.linalg.norm(K_h2 - K_lqr) <= 1e-4 * np.linalg.norm(K_lqr)  # the LMI solver's accuracy

# %% [markdown]
# ## The criterion
#
# For every design: the platoon's H-infinity norm $\|G_M\|_\infty$ (`synthesis.hinf_norm`,
# Hamiltonian bisection, on `sp.closed_loop(plant, K)`) and where it peaks, the control effort
# (H2 norm from $v_p$ to $u = -Kx$), and the strict critical penetration rate of the mixed flow
# (`sp.StringStabilityAnalysis(topology, setup).critical_penetration(M)` with the topology of
# size 6 and the precomputed setup; the MPF and MSL analyses cover every $M \le 6$).

# %%
analyses = {key: sp.StringStabilityAnalysis(key[0], case) for key, case in cases.items()}
rows = []
for M in (4, 6):
    for (topology, name), case in cases.items():
        loop = case.closed_loop(topology.resized(M))
        norm = synthesis.hinf_norm(loop.A, loop.H, loop.C)
        rows.append({"M": M, "topology": topology.name, "design": name, "||G_M||inf": norm.norm,
                     "peak at (rad/s)": norm.peak_frequency, "G_M(0)": loop.dc_gain,
                     "effort (H2, v_p -> u)": synthesis.h2_norm(loop.A, loop.H, -gain((topology, name), M)),
                     "critical p": analyses[(topology, name)].critical_penetration(M).critical})
comparison = pd.DataFrame(rows).set_index(["M", "topology", "design"])
comparison.round(4)

# %% [markdown]
# Readings (they agree with the table of `docs/controllers.md`):
#
# - **MPF.** The sparse CAV that looks one vehicle ahead, tuned by the non-smooth search, cuts the
#   critical rate from about 0.32-0.34 (LQR) to about 0.09-0.10, at both $M$. The full
#   H-infinity design does as well at $M = 4$, but at $M = 6$ it *raises* the critical rate to 0.59:
#   its objective, the worst-case gain to $[x; u]$, is not string stability.
# - **MSL.** The LQR (= H2) is the best of these designs; every H-infinity variant needs a higher
#   penetration rate, and spends more control effort.
#
# (`symplatoon compare-controllers --mps 6` prints the same columns from the command line.)

# %%
crit = comparison["critical p"]
for M in (4, 6):
    assert crit[(M, "MPF", "Hinf k=1 nonsmooth")] < 0.12 < 0.3 < crit[(M, "MPF", "LQR")]
    assert crit[(M, "MSL", "LQR")] == crit[(M, "MSL")].min()
    assert crit[(M, "MSL", "H2")] == crit[(M, "MSL", "LQR")] and crit[(M, "MPF", "H2")] == crit[(M, "MPF", "LQR")]
assert crit[(6, "MPF", "Hinf")] > crit[(6, "MPF", "LQR")]
effort = comparison["effort (H2, v_p -> u)"]
assert all(effort[(M, "MSL", name)] > effort[(M, "MSL", "LQR")] for M in (4, 6) for name in ("Hinf", "Hinf k=1 convex"))

# %% [markdown]
# ## Why no design gets $\|G_m\|_\infty$ below 1
#
# The column $G_M(0)$ is 1 for every design. At DC, a constant velocity deviation $v_p$ of the vehicle
# ahead leads to a steady state with $\dot s_i = v_{i-1} - v_i = 0$ for every vehicle: all
# velocities equal $v_p$, and so does the platoon's tail, whatever the stabilizing gain (which
# only sets the steady spacings; notebook 03 derives it symbolically). Hence
#
# $$\|G_m\|_\infty = \sup_\omega |G_m(j\omega)| \ \ge\ |G_m(0)| = 1 \quad\text{for every controller,}$$
#
# and several designs above reach exactly 1, with the peak at $\omega = 0$. "Minimize
# $\|G_m\|_\infty$" therefore cannot tell designs apart, and a level $\gamma < 1$ on $G_m$ is
# infeasible. What decides string stability of the *flow* is how far below 1 a platoon goes in
# the band where the HDVs amplify, and its low-frequency coefficient $c_m$ in
# $|G_m(j\omega)|^2 = 1 + c_m\omega^2 + \dots$: near $\omega = 0$ the flow is stable only if
# $\sum_k p_k c_k \le 0$, and the HDVs' $c$ is positive. The single platoons, $m = 6$, next to one
# HDV:

# %%
omega = np.logspace(-3, 1, 400)
hdv = sp.car_following_transfer_function(setup.hdv_linearization)
fig, axes = plt.subplots(1, 2, figsize=(11, 3.6), sharey=True)
coefficients = {"one HDV": hdv.low_frequency_coefficient}
for ax, topology in zip(axes, (mpf, msl)):
    ax.semilogx(omega, hdv.magnitude_db(omega), "k--", label="one HDV")
    for (t, name), case in cases.items():
        if t == topology and name != "H2":  # H2 = LQR
            loop = case.closed_loop(topology)  # the full-size platoon, m = MAX_M
            assert abs(loop.dc_gain - 1.0) < 1e-9
            coefficients[f"{topology.name} {name}"] = loop.low_frequency_coefficient
            ax.semilogx(omega, loop.magnitude_db(omega), label=name)
    ax.axhline(0.0, color="k", lw=0.8)
    ax.set(title=f"{topology.name} platoon, m = {MAX_M}", xlabel="frequency (rad/s)", ylim=(-8, 2.5))
    ax.legend(fontsize=8)
axes[0].set_ylabel("|G(jw)| (dB)")
plt.show()
c_hdv = coefficients["one HDV"]
assert c_hdv > 0 and coefficients["MPF Hinf"] > MAX_M * c_hdv
assert min(coefficients, key=coefficients.get) == "MPF Hinf k=1 nonsmooth"
assert min((k for k in coefficients if k.startswith("MSL")), key=coefficients.get) == "MSL LQR"
pd.Series(coefficients, name="low-frequency coefficient c").round(3)

# %% [markdown]
# Every curve starts at 0 dB. One HDV amplifies below about 0.67 rad/s ($c = 0.50 > 0$). A platoon
# of six vehicles takes the place of six HDVs, so at the low-frequency end it helps when
# $c_6 < 6 \times 0.50$, and the more negative the better. The non-smooth MPF platoon has the most
# negative $c_6$ ($-9.2$) and stays below 0 dB; the full H-infinity MPF platoon overshoots to
# $\|G_6\|_\infty = 1.19$ (+1.5 dB) with $c_6 = 37$, worse than the six HDVs it replaces -- hence its
# critical rate of 0.59. On MSL the LQR platoon has the most negative $c_6$ of the MSL designs, and
# the H-infinity variants overshoot near 0.4 rad/s.
#
# ## The flow at $p = 0.2$, $M = 6$
#
# The aggregate magnitude $N\sum_k p_k\,20\log_{10}|G_k(j\omega)|$ of every design side by side
# (`analysis.at(p, M)`; solid: string stable, dashed: not). At this rate only two flows are
# stable: MSL with the LQR (= H2) gain, and MPF with the non-smooth structured gain.

# %%
P = 0.2
fig, axes = plt.subplots(1, 2, figsize=(11, 3.8), sharey=True)
verdict = {}
for ax, topology in zip(axes, (mpf, msl)):
    for (t, name), analysis in analyses.items():
        result = analysis.at(P, MAX_M)
        verdict[(t, name)] = result.string_stable
        if t == topology and name != "H2":  # H2 = LQR
            ax.semilogx(result.omega, result.magnitude_db, "-" if result.string_stable else "--",
                        label=f"{name} (peak {result.peak_db:.3g} dB)")
    ax.axhline(0.0, color="k", lw=0.8)
    ax.set(title=f"{topology.label}, p = {P}", xlabel="frequency (rad/s)", xlim=(1e-3, 10), ylim=(-400, 200))
    ax.legend(fontsize=8)
axes[0].set_ylabel("aggregate magnitude (dB)")
plt.show()
assert [key for key, stable in verdict.items() if stable] == [(mpf, "Hinf k=1 nonsmooth"), (msl, "LQR"), (msl, "H2")]

# %% [markdown]
# ## In simulation
#
# The nonlinear simulator takes the same setups: `Simulator(topology, setup=...)`.
# Five random placements of 100 vehicles at $p = 0.2$, shared by every design, under the paper's
# head perturbation (eq. 30); the mean SD and MAD (eq. 31-32), with pure CACC for reference.

# %%
placements = random_placement(100, P, seed=0, n_runs=5)
rows = []
for (topology, name), case in cases.items():
    result = Simulator(topology, setup=case).run(placements)
    assert not result.collision.any()
    rows.append({"topology": topology.name, "design": name, "SD": result.sd.mean(), "MAD": result.mad.mean(),
                 "critical p (M = 6)": crit[(MAX_M, topology.name, name)],
                 "stable at p = 0.2": verdict[(topology, name)]})
cacc = Simulator(sp.Topology.cacc(), setup=setup).run(placements)
rows.append({"topology": "CACC", "design": "-", "SD": cacc.sd.mean(), "MAD": cacc.mad.mean()})
simulated = pd.DataFrame(rows).set_index(["topology", "design"])
simulated.round(3)

# %% [markdown]
# The simulation ranks the designs exactly as the criterion does: within each topology, the
# lower the critical penetration rate, the lower SD and MAD (H2 duplicates LQR and is left out).
# The non-smooth MPF design beats even MSL with LQR, and the H-infinity designs that raise the
# critical rate also oscillate more than the LQR -- the convex $k = 1$ design on MSL even more
# than pure CACC.

# %%
for topology in (mpf, msl):
    block = simulated.loc[topology.name].drop(index="H2").sort_values("critical p (M = 6)")
    assert block["SD"].is_monotonic_increasing and block["MAD"].is_monotonic_increasing, topology.label
assert simulated["SD"].idxmin() == ("MPF", "Hinf k=1 nonsmooth")
assert simulated.loc[("MSL", "Hinf k=1 convex"), "SD"] > cacc.sd.mean()
