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
# # 7. Information-flow topologies: where the CAV looks, and what its input does
#
# The paper compares two ways for a CAV to use the HDVs around it. Both are special cases of one
# **topology**: a CAV monitors up to $a$ HDVs ahead of it and up to $b$ behind it, so a mixed
# platoon holds at most $M = a + b + 1$ vehicles, and its input $u = -Kx$ (an LQR gain) enters
# its dynamics in one of two ways:
#
# - `"replace"`: the input *is* the CAV's acceleration, $\dot v = u$ (eq. 6);
# - `"add"`: the input is added to the HDV law, $\dot v = f_{HDV}(s, \dot s, v) + u$ (eq. 7).
#
# | topology | $a$ | $b$ | law | `sp.Topology` |
# |---|---|---|---|---|
# | MPF($M$), multi-predecessor following | $M - 1$ | 0 | replace | `sp.Topology.mpf(M)` |
# | MSL($M$), multi-successor leading | 0 | $M - 1$ | add | `sp.Topology.msl(M)` |
# | CACC (every CAV independent) | 0 | 0 | -- | `sp.Topology.cacc()` |
# | LCC, leading cruise control (anything else) | $a$ | $b$ | either | `sp.Topology.lcc(a, b, law)` |
#
# A topology decides three things: which vehicles of a string form which sub-systems (the
# **decomposition rule**), how often each sub-system kind occurs at penetration $p$ (the
# **mixture weights** of the mean-field criterion), and through both the critical penetration
# rate. This notebook shows the rule on a hand-written string, derives the weights and checks
# them on a long random string, then compares every split $a + b = M - 1$ under both laws.

# %%
# %matplotlib inline
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from IPython.display import display

import symplatoon as sp
from symplatoon import decompose, plot_splits, random_placement, simulate, split_study

plt.rcParams["figure.dpi"] = 72  # keeps the committed notebook small

# %% [markdown]
# ## (a) The decomposition rule
#
# Vehicles $1..N$ follow a head vehicle 0. Between two consecutive CAVs the **front** CAV first
# claims up to $b$ HDVs right behind it, then the **rear** CAV claims up to $a$ of the HDVs left
# right ahead of it; whatever is left are independent HDVs. HDVs between the head and the first
# CAV can only be "ahead" HDVs of that CAV, HDVs after the last CAV only its "behind" HDVs. A CAV
# that claims nobody is an independent CAV and runs CACC.
#
# `decompose(placement, topology).describe()` writes one character per vehicle:
#
# | char | vehicle |
# |---|---|
# | `h` | independent HDV (eq. 20) |
# | `p` | HDV inside a mixed platoon |
# | `C` | independent CAV, CACC (eq. 22) |
# | `P` | the CAV of a mixed platoon ($u = -Kx$) |
#
# A hand-written string of 13 vehicles with CAVs at 3, 6, 11 and 12, decomposed with $M = 4$ by
# MPF, MSL and the split $a = 1$, $b = 2$:

# %%
string = "..C..C....CC."  # vehicles 1..13 behind the head; C = CAV
placement = [c == "C" for c in string]
topologies = {"MPF (3, 0, replace)": sp.Topology.mpf(4), "MSL (0, 3, add)": sp.Topology.msl(4),
              "LCC (1, 2, replace)": sp.Topology.lcc(1, 2)}
decompositions = {name: decompose(placement, topology) for name, topology in topologies.items()}
print(f"{'vehicle':>20}  " + "".join(str(i % 10) for i in range(1, len(string) + 1)))
print(f"{'placement':>20}  " + string)
for name, d in decompositions.items():
    print(f"{name:>20}  {d.describe()}")
assert [d.describe() for d in decompositions.values()] == ["ppPppPhpppPCh", "hhPppPppphCPp", "hpPppPpphpPPp"]

# %% [markdown]
# - **MPF** looks ahead only: the first CAV takes vehicles 1-2, the second 4-5; the third can
#   take three of the four HDVs ahead of it (8-10), so vehicle 7 stays independent; the fourth CAV
#   has no HDV ahead of it and runs CACC; vehicle 13 is an independent HDV.
# - **MSL** looks behind only: vehicles 1-2 are independent; the third CAV (vehicle 11) has a CAV
#   right behind it and none ahead it may take, so it is independent.
# - **LCC (1, 2)**: the CAV at 6 claims 7-8 behind it *first*, then the CAV at 11 takes one of
#   the two HDVs left ahead of it (10); vehicle 9 is left over. Between the CAVs at 3 and 6 the
#   front CAV claims both HDVs, so the CAV at 6 has none ahead. The CAVs at 11 and 12 each form
#   a platoon of two: 10-11, with its HDV ahead (`1C0`), and 12-13, with its HDV behind (`0C1`).
#
# The sub-systems partition the string into consecutive blocks, each driven only by the velocity
# of the vehicle ahead of it, so the head-to-tail transfer function of a string is the product of
# its blocks' transfer functions. A platoon shape is written `iCj` ($i$ HDVs ahead, $j$ behind;
# `+` for the additive law):

# %%
lcc = decompositions["LCC (1, 2, replace)"]
print("blocks (first vehicle, kind):", [(first, str(key)) for first, key in lcc.subsystems()])
print("counts:", {str(key): n for key, n in lcc.counts().items() if n})
print("MSL counts:", {str(key): n for key, n in decompositions["MSL (0, 3, add)"].counts().items() if n})

# %% [markdown]
# ## (b) The mixture weights in closed form
#
# The mean-field criterion (notebook 04) weighs every sub-system kind $k$ by its expected number
# per vehicle, $p_k$. With every vehicle a CAV independently with probability $p$ ($q = 1 - p$),
# the HDV gaps ahead of and behind a CAV are independent geometric variables,
# $P(G = g) = q^g p$. The rule above makes the CAV claim $j = \min(G_{behind}, b)$ HDVs behind
# it and $i = \min(a, \max(G_{ahead} - b, 0))$ ahead of it (the front CAV of its gap took up to
# $b$ first), so per vehicle position (the module docstring of `symplatoon.traffic.topology`)
#
# $$w(i, j) = p\, P_{ahead}(i)\, P_{behind}(j),$$
#
# $$P_{behind}(j) = \begin{cases} q^j p & j < b \\ q^b & j = b \end{cases} \qquad
#   P_{ahead}(i) = \begin{cases} 1 - q^{b+1} & i = 0 \quad (1 \text{ if } a = 0) \\
#   q^{b+i} p & 0 < i < a \\ q^{a+b} & i = a > 0 \end{cases}$$
#
# $w(0, 0)$ is the independent CAV and the independent HDVs are what is left,
# $w_{HDV} = q - p\,(E[i] + E[j])$. For MPF and MSL this is the paper's eq. 16
# ($p_M = p q^{M-1}$, $p_m = p^2 q^{m-1}$, $p_{CAV} = p^2$, $p_{HDV} = q^M$).
#
# The formula written out by hand, checked against `Topology.weights(p)`:

# %%
def closed_form(topology, p):
    """The weights of the formula above: {"hdv": .., "cav": .., Platoon: ..}."""
    q, a, b = 1.0 - p, topology.ahead, topology.behind
    behind = [q**j * p for j in range(b)] + [q**b]
    ahead = [1.0 - q ** (b + 1)] + [q ** (b + i) * p for i in range(1, a)] + [q ** (a + b)] if a else [1.0]
    expected_claims = sum(i * w for i, w in enumerate(ahead)) + sum(j * w for j, w in enumerate(behind))
    weights = {"hdv": q - p * expected_claims, "cav": p * ahead[0] * behind[0]}
    weights.update({shape: p * ahead[shape.ahead] * behind[shape.behind] for shape in topology.platoons})
    return weights


p = 0.3
for topology in (sp.Topology.mpf(4), sp.Topology.msl(4), sp.Topology.lcc(1, 2), sp.Topology.lcc(2, 3, "add")):
    w = topology.weights(p)
    library = {"hdv": w.hdv, "cav": w.cav, **w.platoons}
    assert library.keys() == closed_form(topology, p).keys()
    assert all(np.isclose(library[k], v, rtol=1e-12, atol=0) for k, v in closed_form(topology, p).items())
    assert np.isclose(w.expected_vehicles, 1.0) and np.isclose(w.expected_cavs, p)

# eq. 16 for MPF(4) and MSL(4)
q = 1 - p
for w in (sp.Topology.mpf(4).weights(p), sp.Topology.msl(4).weights(p)):
    by_size = {shape.size: v for shape, v in w.platoons.items()}
    assert np.isclose(w.hdv, q**4) and np.isclose(w.cav, p**2)
    assert np.allclose([by_size[m] for m in (2, 3, 4)], [p**2 * q, p**2 * q**2, p * q**3])
print("closed form == Topology.weights; eq. 16 recovered for MPF(4) and MSL(4)")

# %% [markdown]
# Every vehicle position is covered once: $w_{HDV} + w_{CAV} + \sum_k m_k\, w_k = 1$
# (`expected_vehicles`), and the CAVs per position add up to $p$ (`expected_cavs`).
#
# Now the empirical side: one long string of $N = 10^6$ vehicles, each a CAV independently with
# probability $p$ (`method="bernoulli"`, the model behind the weights; the default `"count"`
# places exactly $\mathrm{round}(pN)$ CAVs), decomposed, and its sub-systems counted per vehicle
# (`.frequencies()`). The split $a = 1$, $b = 2$ at $p = 0.3$:

# %%
N = 1_000_000
topology = sp.Topology.lcc(1, 2)
freq = decompose(random_placement(N, p, seed=7, method="bernoulli"), topology).frequencies()
w = topology.weights(p)
closed = {"hdv": w.hdv, "cav": w.cav, **w.platoons}
check = pd.DataFrame({"closed form": {str(k): v for k, v in closed.items()},
                      "empirical (N = 1e6)": {str(k): v for k, v in freq.items()}})
check["difference"] = check["empirical (N = 1e6)"] - check["closed form"]
check.index.name = "kind"
check

# %% [markdown]
# The differences are sampling noise, a few $10^{-4}$. (The independent-HDV frequency is the
# noisiest: one long gap between two CAVs contributes many independent HDVs at once.) The same
# check for MPF, MSL and two LCC splits at three rates, each on its own string of $5 \cdot 10^5$
# vehicles:

# %%
rows = []
for seed, topology in enumerate((sp.Topology.mpf(6), sp.Topology.msl(6), sp.Topology.lcc(2, 3, "add"),
                                 sp.Topology.lcc(0, 5))):
    for rate in (0.1, 0.3, 0.6):
        w = topology.weights(rate)
        closed = {"hdv": w.hdv, "cav": w.cav, **w.platoons}
        freq = decompose(random_placement(N // 2, rate, seed=100 + seed, method="bernoulli"), topology).frequencies()
        rows.append({"topology": topology.label, "p": rate,
                     "largest |empirical - closed form|": max(abs(freq[k] - v) for k, v in closed.items())})
agreement = pd.DataFrame(rows)
assert agreement["largest |empirical - closed form|"].max() < 6e-3
agreement.pivot(index="topology", columns="p", values="largest |empirical - closed form|")

# %% [markdown]
# ## (c) The split study: where should the CAV look?
#
# For a maximum platoon size $M$, `split_study(M)` computes the strict (bisection to $10^{-4}$)
# and 10 %-grid critical penetration rates of all $2M$ topologies with $a + b = M - 1$: both
# laws, from all-ahead ($a = M - 1$) to all-behind ($a = 0$). All of them use the same design,
# an LQR gain with $Q = I$, $R = 1$, and share one set of sub-system spectra (each platoon shape
# is designed and evaluated once). The endpoints are the paper's MPF ($a = M - 1$, replace) and
# MSL ($a = 0$, add). Studies for $M = 2..10$ (about half a minute):

# %%
studies = {m: split_study(m) for m in range(2, 11)}
columns = ["topology", "ahead", "behind", "cav_law", "critical_penetration", "grid_critical_penetration", "best"]
for m in (4, 6, 8):
    print(f"M = {m}: best split {studies[m].best.topology.label}, strict critical rate {studies[m].best.critical:.4f}")
    display(studies[m].to_frame()[columns])

# %% [markdown]
# The endpoints are the paper's topologies and give back the critical rates of notebook 04 (the
# one-shot `sp.critical_penetration` builds its own analysis, so this also checks the shared
# spectra):

# %%
for m in (4, 6, 8):
    rate = {(row.topology.ahead, row.topology.cav_law): row.critical for row in studies[m].rows}
    assert rate[(m - 1, "replace")] == sp.critical_penetration(sp.Topology.mpf(m)).critical
    assert rate[(0, "add")] == sp.critical_penetration(sp.Topology.msl(m)).critical

fig = plot_splits(list(studies.values()))
plt.show()

# %% [markdown]
# What the numbers show, for every $M = 2..10$ (asserted below):
#
# 1. **Under either law the critical rate falls as the monitored HDVs move from ahead of the CAV
#    to behind it** (strictly decreasing as $a$ goes from $M - 1$ to 0).
# 2. **"replace" beats "add" at every split**: the same monitored HDVs need fewer CAVs when the
#    input is the CAV's acceleration than when it corrects the HDV law. At $a = M - 1$ the gap is
#    largest: MPF needs 31-37 %, the same CAV with the additive law 52-54 % -- more than
#    pure CACC (47.4 %).
# 3. **The best split is $(0, M - 1, \text{replace})$**: a CAV at the head of its platoon that
#    looks behind, as in MSL, but whose acceleration is its input, as in MPF. It is below both of
#    the paper's topologies: at $M = 4$, 10.3 % against MPF 34.3 % and MSL 22.5 %; at $M = 6$,
#    7.0 % against 32.1 % and 16.2 %; at $M = 8$, 5.3 % against 31.5 % and 12.6 %.
#
# Every scan was monotone (a single switch from unstable to stable).

# %%
rows = []
for m, study in studies.items():
    rate = {(row.topology.ahead, row.topology.cav_law): row.critical for row in study.rows}
    assert all(row.monotone and row.critical is not None for row in study.rows)
    for law in ("replace", "add"):
        along = [rate[(a, law)] for a in range(m - 1, -1, -1)]  # a = M-1 (all ahead) -> 0 (all behind)
        assert all(x > y for x, y in zip(along, along[1:])), (m, law)
    assert all(rate[(a, "replace")] < rate[(a, "add")] for a in range(m))
    assert study.best.topology == sp.Topology.lcc(0, m - 1, "replace")
    assert study.best.critical < min(rate[(m - 1, "replace")], rate[(0, "add")])
    rows.append({"M": m, "MPF": rate[(m - 1, "replace")], "MSL": rate[(0, "add")],
                 "(M-1, 0, add)": rate[(m - 1, "add")], "best: (0, M-1, replace)": study.best.critical})
cacc = sp.critical_penetration(sp.Topology.cacc()).critical
summary = pd.DataFrame(rows).set_index("M")
assert (summary["(M-1, 0, add)"] > cacc).all()
print(f"CACC: {cacc:.4f}")
summary.round(4)

# %% [markdown]
# ## (d) Caveat: what this comparison does and does not say
#
# These rankings come from the **linear mean-field criterion** (an infinite flow, sub-systems
# weighted by their expected frequencies, every model linearized at $v^* = 15$ m/s) with **one
# LQR weighting**, $Q = I$, $R = 1$, for every topology. The same weights do not mean the same
# thing under the two laws: with "replace", $R$ penalizes the CAV's whole acceleration; with
# "add", it penalizes only the correction on top of a car-following law that the CAV keeps
# whether or not it helps. In particular, the "replace" law at the head of the platoon gives the
# CAV **full authority over its own acceleration**, while the "add" CAV starts from the HDV
# behavior -- so the comparison of laws is also a comparison of control authority, not only of
# where the CAV looks. A fair comparison of the laws would match effort (or retune $R$ per law),
# and the criterion says nothing about comfort, gaps or actuator limits.
#
# One of these can be checked in the nonlinear simulator (notebook 05: full OVM, accelerations
# clipped to $\pm 2$ m/s$^2$, the paper's 3 m/s dip of the head). At $p = 0.2$, $N = 100$ and
# 5 placements, MSL(6) against the best split of the same size, LCC(0, 5, replace); with the
# same seed both topologies run on the *same* placements. MPF(6) and CACC are added for
# reference.

# %%
compared = {"CACC": sp.Topology.cacc(), "MPF(6)": sp.Topology.mpf(6), "MSL(6)": sp.Topology.msl(6),
            "LCC(0, 5, replace)": sp.Topology.lcc(0, 5, "replace")}
runs = {name: simulate(topology, 0.2, seed=0, n_vehicles=100, n_runs=5) for name, topology in compared.items()}
msl6, best6 = runs["MSL(6)"], runs["LCC(0, 5, replace)"]
assert all((a.cav == b.cav).all() for a, b in zip(msl6.decompositions, best6.decompositions))
assert not any(run.failed.any() for run in runs.values())
rate6 = {row.topology: row.critical for row in studies[6].rows} | {sp.Topology.cacc(): cacc}
sim = pd.DataFrame({name: {"linear critical rate": rate6[topology], "mean SD": runs[name].sd.mean(),
                           "mean MAD": runs[name].mad.mean(), "mean smallest gap (m)": runs[name].min_gap.mean()}
                    for name, topology in compared.items()}).T
print("SD per placement, MSL(6):            ", np.round(msl6.sd, 2))
print("SD per placement, LCC(0, 5, replace):", np.round(best6.sd, 2))
sim.round(3)

# %% [markdown]
# The nonlinear simulation agrees with the linear ranking here: LCC(0, 5, replace) has a lower SD
# than MSL(6) on **every one** of the five placements (mean about 6.1 against 7.6), and the mean
# SD follows the order of the critical rates, LCC(0, 5, replace) < MSL(6) < MPF(6) < CACC. (The
# same held for every seed tried while writing this notebook; only the orderings are asserted.)
# It is not free: the replacing head CAV lets the smallest gap of the string shrink by about 2 m
# more than MSL does -- its authority is used, and the criterion does not see it.

# %%
assert (best6.sd < msl6.sd).all()
assert best6.min_gap.mean() < msl6.min_gap.mean()
mean_sd = sim["mean SD"]
assert mean_sd["LCC(0, 5, replace)"] < mean_sd["MSL(6)"] < mean_sd["MPF(6)"] < mean_sd["CACC"]
