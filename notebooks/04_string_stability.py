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
# # 4. String stability of the mixed flow: Fig. 2 and the critical penetration rates
#
# A flow of $N = 1000$ vehicles behind a head vehicle is a cascade of sub-systems: independent
# HDVs, independent CACC CAVs and mixed platoons of size $m = 2..M$. In the mean-field mixture of
# eq. 15-16 each sub-system $k$ appears $N p_k$ times, so the aggregate magnitude is
#
# $$20\log_{10}|G_{flow}(j\omega)| = N \sum_k p_k\, 20 \log_{10}|G_k(j\omega)|,$$
#
# and the flow is string stable when it never exceeds 0 dB. This notebook reproduces the paper's
# Fig. 2 and the critical penetration rates read from it, then looks at what the tolerance and
# the low-frequency end of the frequency grid do to the verdict.

# %%
# %matplotlib inline
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

import symplatoon as sp
from symplatoon import SubsystemSpectra

plt.rcParams["figure.dpi"] = 72  # keeps the committed notebook small

# %% [markdown]
# ## Fig. 2
#
# A topology is an `sp.Topology`: `sp.Topology.cacc()` (no platoons), `sp.Topology.mpf(M)` and
# `sp.Topology.msl(M)`. `sp.StringStabilityAnalysis(sp.Topology.msl(8))` designs the LQR gain of
# every platoon the topology forms (sizes 2..8) and computes each sub-system's frequency response
# once; every $(p, M)$ afterwards is a weighted sum. A one-sided topology (MPF, MSL) covers every
# smaller $M$ too: `analysis.at(p, M)` with $M \le 8$. One panel per $M$; solid curves are string
# stable, dashed ones are not.

# %%
topologies = (sp.Topology.cacc(), sp.Topology.mpf(8), sp.Topology.msl(8))
analyses = [sp.StringStabilityAnalysis(topology) for topology in topologies]
for M in (4, 6, 8):
    fig = sp.fig2_panel(analyses, M)
    plt.show()

# %% [markdown]
# ## The critical penetration rates
#
# `analysis.critical_penetration(M)` scans the verdict on 101 rates (and reports whether it is
# monotone in $p$), bisects to $10^{-4}$ for the strict rate, and also gives the first stable rate
# on the paper's 10 % grid -- the number one reads off Fig. 2.

# %%
paper = {(4, "MSL"): 0.3, (4, "MPF"): 0.4, (4, "CACC"): 0.5, (6, "MSL"): 0.2, (8, "MSL"): 0.2}  # (M, topology)
rows = []
for M in (4, 6, 8):
    for analysis in analyses:
        crit = analysis.critical_penetration(M)  # crit.topology: MPF(M), MSL(M) or CACC
        rows.append({"M": M, "topology": crit.topology.name, "strict": crit.critical, "10% grid": crit.grid_critical,
                     "paper (Fig. 2)": paper.get((M, crit.topology.name)), "monotone": crit.monotone})
table = pd.DataFrame(rows)
assert all(row["10% grid"] == row["paper (Fig. 2)"] for row in rows if row["paper (Fig. 2)"] is not None)
table.pivot(index="M", columns="topology", values=["strict", "10% grid", "paper (Fig. 2)"])

# %% [markdown]
# Every reading of the paper is reproduced. The strict rates say more than the 10 % grid can:
# MSL keeps improving with $M$ (22.5 % -> 12.6 %), MPF barely does (34.3 % -> 31.5 %), and pure
# CACC does not depend on $M$ at all -- it forms no platoons.
#
# ## Where the instability sits
#
# Just below the critical rate the flow is unstable by a bump that shrinks and slides towards
# $\omega = 0$; at the critical rate it vanishes there. Every $G_k$ has DC gain 1
# (notebook 03), so the aggregate always starts at 0 dB, and the sign of the low-frequency
# coefficient $\sum_k p_k c_k$ (with $|G_k(j\omega)|^2 = 1 + c_k\omega^2 + \dots$) decides which way it
# leaves. MSL, $M = 4$:

# %%
msl = analyses[2]  # MSL, analyzed up to M = 8; used at M = 4 below
p_crit = msl.critical_penetration(4).critical
rates = [0.20, 0.22, 0.225, round(p_crit, 4), 0.25]
rows = []
fig, ax = plt.subplots(figsize=(6, 3.2))
for p in rates:
    result = msl.at(p, 4)
    rows.append({"p": p, "string stable": result.string_stable, "peak (dB)": result.peak_db,
                 "at (rad/s)": result.peak_frequency, "low-frequency coefficient": result.low_frequency_coefficient})
    ax.semilogx(result.omega, result.magnitude_db, label=f"p = {p:.4g}")
ax.axhline(0.0, color="k", lw=0.8)
ax.set(xlim=(1e-4, 1.0), ylim=(-0.5, 0.5), xlabel="frequency (rad/s)", ylabel="aggregate magnitude (dB)",
       title="MSL, M = 4, near the critical rate")
ax.legend(fontsize=8)
plt.show()
pd.DataFrame(rows)

# %% [markdown]
# At $p = 0.225$ the flow is unstable by a bump of a few $10^{-4}$ dB near 0.016 rad/s -- invisible in
# the figure, yet multiplied over a longer flow it grows without bound; the positive coefficient
# flags it whatever its size.
#
# ## What the tolerance and the grid's low end do
#
# Because the bump can be arbitrarily small and arbitrarily close to $\omega = 0$, a verdict taken
# from the grid alone ("peak $\le$ tolerance") depends on both numbers. symplatoon therefore
# decides the low-frequency side analytically (the sign of $\sum_k p_k c_k$) and uses the grid and
# `tolerance_db` (default $10^{-6}$ dB, a rounding allowance) only for interior peaks.
#
# Both are options of the criterion, not of the traffic: `sp.FrequencyGrid(tolerance_db=...,
# omega_min=...)`, passed to the analysis as `frequency_grid=`. First the library's verdict: the strict
# critical rate does **not** move when the tolerance is raised to 1 dB or the grid starts a
# thousand times higher.

# %%
rows = []
for tolerance_db in (0.0, 1e-6, 1.0):
    for omega_min in (1e-4, 1e-2, 1e-1):
        grid = sp.FrequencyGrid(tolerance_db=tolerance_db, omega_min=omega_min)
        crit = sp.StringStabilityAnalysis(sp.Topology.msl(4), frequency_grid=grid).critical_penetration()
        rows.append({"tolerance_db": tolerance_db, "omega_min": omega_min, "strict": crit.critical,
                     "10% grid": crit.grid_critical})
robust = pd.DataFrame(rows)
assert robust["strict"].nunique() == 1
robust.pivot(index="tolerance_db", columns="omega_min", values="strict")

# %% [markdown]
# Now the same question answered from the grid alone: the smallest $p$ (on a 0.001 scan) whose
# largest grid value, from `omega_min` upwards, is at most the tolerance. With the default grid
# and tolerance it agrees with the analytic rate to the scan's resolution; a grid starting at
# 0.1 rad/s misses the bumps that sit below it, and a generous tolerance accepts small bumps,
# so the critical rate is under-estimated -- by about two percentage points at 1 dB, enough to
# move a reading on the paper's 10 % grid when the strict rate lies just above a grid line.

# %%
scan = np.round(np.arange(0.15, 0.26, 0.001), 3)
results = [msl.at(p, 4) for p in scan]


def grid_only_critical(tolerance_db, omega_min):
    for p, result in zip(scan, results):
        if result.magnitude_db[result.omega >= omega_min].max() <= tolerance_db:
            return p
    return None


grid_only = pd.DataFrame(
    {f"omega_min = {omega_min:g}": {tol: grid_only_critical(tol, omega_min) for tol in (1e-6, 1e-2, 0.1, 1.0)}
     for omega_min in (1e-4, 1e-2, 1e-1)})
grid_only.index.name = "tolerance_db"
print(f"analytic (library) strict rate: {p_crit:.4f}")
grid_only

# %% [markdown]
# ## Beyond MPF and MSL
#
# MPF and MSL are the two extremes of one family. With leading cruise control a CAV may monitor
# $a$ HDVs ahead of it and $b$ behind it, with either law for its input ("replace":
# $\dot v = u$; "add": $\dot v = f_{HDV} + u$): `sp.Topology.lcc(a, b, law)`, maximum platoon
# size $M = a + b + 1$. MPF($M$) is $(M - 1, 0, \text{replace})$ and MSL($M$) is
# $(0, M - 1, \text{add})$. The topology decides which platoon shapes form and how often
# (`topology.weights(p)`, eq. 16 generalized); the LQR weights stay $Q = I$, $R = 1$.
#
# Every split $a + b = 3$ ($M = 4$) under both laws: eight topologies whose analyses share one
# `SubsystemSpectra`, built on the union of their sub-systems, so each platoon shape is designed
# once.

# %%
splits = [sp.Topology.lcc(a, 3 - a, law) for law in ("replace", "add") for a in (3, 2, 1, 0)]
spectra = SubsystemSpectra(sp.TrafficSetup(), [key for topology in splits for key in topology.subsystems()])
rows = []
for topology in splits:
    crit = sp.StringStabilityAnalysis(topology, spectra=spectra).critical_penetration()
    rows.append({"ahead": topology.ahead, "behind": topology.behind, "law": topology.cav_law,
                 "topology": topology.label, "strict": crit.critical, "10% grid": crit.grid_critical,
                 "monotone": crit.monotone})
lcc = pd.DataFrame(rows)
print(f"{len(spectra.keys) - 2} platoon shapes designed once for {len(splits)} topologies")
strict = lcc.set_index(["ahead", "behind", "law"])["strict"]
assert splits[0] == sp.Topology.mpf(4) and splits[-1] == sp.Topology.msl(4)
assert strict[(3, 0, "replace")] == table.set_index(["M", "topology"]).loc[(4, "MPF"), "strict"]
assert strict[(0, 3, "add")] == table.set_index(["M", "topology"]).loc[(4, "MSL"), "strict"]
assert lcc["monotone"].all()
lcc.pivot(index=["ahead", "behind"], columns="law", values="strict").sort_index(ascending=[False, True])[["replace", "add"]]

# %% [markdown]
# The two endpoints are the paper's topologies and give back their rates (MPF 34.3 %, MSL
# 22.5 %). In between, under either law the critical rate falls as the monitored HDVs move from
# ahead of the CAV to behind it, and at every split the replacing law needs fewer CAVs than the
# additive one -- so, on this linear mean-field criterion and with these LQR weights, a CAV at the
# head of its platoon that replaces its own law (0 ahead, 3 behind, "replace") needs only about
# 10 %, fewer than either paper topology.

# %%
for law in ("replace", "add"):
    by_behind = strict.xs(law, level="law").sort_index(level="behind")
    assert by_behind.is_monotonic_decreasing, law
assert all(strict[(a, 3 - a, "replace")] < strict[(a, 3 - a, "add")] for a in range(4))
assert strict.idxmin() == (0, 3, "replace") and strict.min() < min(strict[(3, 0, "replace")], strict[(0, 3, "add")])
