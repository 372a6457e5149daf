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
# # 8. Leading cruise control: frequency responses and gain-region maps
#
# The leading-cruise-control (LCC) papers (Wang, Zheng, Li et al.) keep the CAV's car-following
# law and add a static feedback of chosen vehicles around it. This notebook rebuilds their
# figures for the sub-system of two HDVs ahead of the CAV and two behind: the head-to-tail
# frequency responses of a few gain settings, the four single-monitor gain-region maps, and the
# maps after adding a looking-behind feedback. Then it says where and why our maps differ from
# theirs: their maps decide each grid point with a local bounded search over frequency, which
# misses narrow peaks. Everything is decided here by `symplatoon.lcc.analysis.analyze_lcc` (one point)
# and `symplatoon.lcc.regions.region_map` (a whole grid, exactly, from the affine structure of the
# response in one vehicle's gains).
#
# The words are the package's: a gain setting is **magnitude bounded** when
# $\sup_\omega |\Gamma(j\omega)| \le 1$ (the LCC papers' "head-to-tail string stable"), **plant
# stable** when its closed loop is internally stable, and **string stable** when it is both.

# %%
# %matplotlib inline
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import scipy.optimize
from IPython.display import display

import symplatoon as sp
from symplatoon import AffineResponse, StaticGainDesign, analyze_lcc, grid_axis, region_map

plt.rcParams["figure.dpi"] = 72  # keeps the committed notebook small

# %% [markdown]
# ## (a) Setup: the OVM at $v^* = 15$ m/s and the sub-system 2C2
#
# The HDVs follow the optimal-velocity model with $s_{min} = 5$ m and $s_{max} = 35$ m; at
# $v^* = 15$ m/s its linearization is the LCC papers' $\alpha_1 = 0.3\pi$, $\alpha_2 = 1.5$,
# $\alpha_3 = 0.9$:
#
# $$\dot{\tilde v}_i = \alpha_1 \tilde s_i - \alpha_2 \tilde v_i + \alpha_3 \tilde v_{i-1}.$$
#
# The HDV condition $\alpha_2^2 - \alpha_3^2 - 2\alpha_1 \geq 0$ (notebook 03) fails, so each HDV
# amplifies low-frequency velocity disturbances. The analyses take this `TrafficSetup` (its HDV
# model at its velocity, and its delays: none here), like every analysis of the package.

# %%
setup = sp.TrafficSetup(hdv=sp.ovm(s_min=5, s_max=35), v_eq=15.0)
lin = setup.hdv_linearization
assert np.allclose(lin.alphas, (0.3 * np.pi, 1.5, 0.9), rtol=1e-12, atol=0)
print(f"alpha1 = {lin.alpha1:.6f} (0.3 pi = {0.3 * np.pi:.6f}), alpha2 = {lin.alpha2}, alpha3 = {lin.alpha3}; "
      f"s* = {lin.s_eq:.3f} m")
print(f"alpha2^2 - alpha3^2 - 2 alpha1 = {lin.alpha2**2 - lin.alpha3**2 - 2 * lin.alpha1:.4f} < 0: the HDV amplifies")

# %% [markdown]
# The sub-system is `sp.Platoon(2, 2, "add")`: vehicles are named by an id relative to the CAV,
# $-2, -1$ ahead of it ($-1$ right ahead), $0$ the CAV, $1, 2$ behind. Its input is *added* to
# the CAV's own OVM law, and in the LCC papers' convention it is
#
# $$u = \sum_{v} \left(\mu_v \tilde s_v + k_v \tilde v_v\right),$$
#
# a gain row $g$ with $u = g x$ over the state $x = (\tilde s_{-2}, \tilde v_{-2}, \ldots,
# \tilde s_2, \tilde v_2)$. Inside the package every controller is $u = -Kx$, so
# `StaticGainDesign` returns $K = -g$ and every closed-loop tool ($A - BK$) takes it unchanged.
# The head-to-tail transfer function $\Gamma(s)$ runs from the velocity of the vehicle ahead of
# the sub-system to the velocity of its last vehicle (id 2).

# %%
shape = sp.Platoon(2, 2, "add")
plant = sp.assemble(shape, lin)
design = StaticGainDesign({-2: (1.0, -1.0), 1: (-0.5, 2.0)})
K = design(plant)
row = design.row(shape)
print("state order: ", [f"{q}_{v}" for v in range(-2, 3) for q in ("s", "v")])
print("LCC row g:   ", row.tolist())
print("package K:   ", K.ravel().tolist())
assert np.array_equal(K.ravel(), -row)
assert np.allclose(plant.closed_loop_matrix(K), plant.A + np.outer(plant.B, row))  # A - B K = A + B g
assert plant.B.ravel().tolist() == [0, 0, 0, 0, 0, 1, 0, 0, 0, 0]  # u acts on the CAV's acceleration only

# %% [markdown]
# ## (b) Frequency responses of a few cases
#
# Five gain settings:
#
# 1. **no feedback**: the CAV drives like a sixth HDV, so $\Gamma = G_{HDV}^5$ (the vehicle ahead
#    of the sub-system is its input) and the peak is $|G_{HDV}|^5$;
# 2. **monitoring vehicle $-2$** with $\mu_{-2} = 1$, $k_{-2} = -1$: the peak falls but stays above 1;
# 3. **monitoring vehicle 1** with $\mu_1 = -1$, $k_1 = -1$;
# 4. **monitoring vehicle 2** with $\mu_2 = -1$, $k_2 = -1$;
# 5. **both** $-2$ at $(1, -1)$ and $1$ at $(-1, -1)$.
#
# Cases 3-5 were chosen string stable by the analysis (the table below: magnitude bounded, $c < 0$
# and the supremum is the $\omega \to 0$ limit 1, and plant stable). Each `analyze_lcc` peak is
# checked against an independent dense sweep of the closed loop's state space (`sp.closed_loop(plant, K)`,
# 200 001 log-spaced frequencies over $10^{-4}..10^2$ rad/s) to $10^{-5}$; for the string-stable
# cases the supremum is the limit $|\Gamma(0)| = 1$, which the sweep approaches from below.

# %%
cases = {"no feedback": {}, "-2: (1, -1)": {-2: (1.0, -1.0)}, "1: (-1, -1)": {1: (-1.0, -1.0)},
         "2: (-1, -1)": {2: (-1.0, -1.0)}, "-2: (1, -1) and 1: (-1, -1)": {-2: (1.0, -1.0), 1: (-1.0, -1.0)}}
dense = np.logspace(-4, 2, 200_001)
rows, responses = [], {}
for name, gains in cases.items():
    d = StaticGainDesign(gains)
    result = analyze_lcc(shape, setup, design=d)
    loop = sp.closed_loop(plant, d(plant))  # raises if the loop is not plant stable
    magnitude = np.abs(loop.frequency_response(dense))
    i = int(np.argmax(magnitude))
    sweep_peak = max(1.0, magnitude[i])  # the w -> 0 limit is |Gamma(0)| = 1
    assert abs(result.peak_magnitude - sweep_peak) < 1e-5, name
    if result.peak_frequency > 0:
        assert abs(result.peak_frequency - dense[i]) < 1e-3, name
    responses[name] = loop
    rows.append({"case": name, "peak |Gamma|": result.peak_magnitude, "at (rad/s)": result.peak_frequency,
                 "dense-sweep max": magnitude[i], "at": dense[i], "c": result.low_frequency_coefficient,
                 "magnitude bounded": result.magnitude_bounded, "plant stable": result.plant_stable,
                 "string stable": result.string_stable})
peaks = pd.DataFrame(rows).set_index("case")
peaks

# %% [markdown]
# The first two rows are the README's done-when figures, and the no-feedback peak is
# $|G_{HDV}(j\omega)|^5$ at the single-HDV peak frequency:

# %%
g_hdv = sp.car_following_transfer_function(lin)
hdv5 = np.abs(g_hdv.frequency_response(dense)) ** 5
free, monitored = peaks.loc["no feedback"], peaks.loc["-2: (1, -1)"]
assert round(free["peak |Gamma|"], 6) == 1.126883 and round(free["at (rad/s)"], 4) == 0.4512
assert abs(hdv5.max() - free["peak |Gamma|"]) < 1e-8 and abs(dense[hdv5.argmax()] - free["at (rad/s)"]) < 1e-4
assert round(monitored["peak |Gamma|"], 6) == 1.051334 and round(monitored["at (rad/s)"], 4) == 0.3764
assert not free["magnitude bounded"] and not monitored["magnitude bounded"]
assert (peaks["string stable"] == (peaks["magnitude bounded"] & peaks["plant stable"])).all()
assert peaks.iloc[2:]["string stable"].all() and peaks["plant stable"].all()
assert (peaks.iloc[2:]["at (rad/s)"] == 0).all() and (peaks.iloc[2:]["c"] < 0).all()
print(f"|G_HDV|^5 peak {hdv5.max():.6f} at {dense[hdv5.argmax()]:.4f} rad/s")

# %%
omega = np.logspace(-2, 1, 1500)
fig, ax = plt.subplots(figsize=(7.5, 4.2), layout="constrained")
for name, loop in responses.items():
    ax.semilogx(omega, np.abs(loop.frequency_response(omega)), label=name)
ax.axhline(1.0, color="0.5", lw=0.8, ls="--")
ax.set(xlabel=r"$\omega$ (rad/s)", ylabel=r"$|\Gamma(j\omega)|$",
       title="head-to-tail response of 2C2+ (OVM, v* = 15 m/s)")
ax.legend(fontsize=8, title="monitored vehicle: (mu, k)", title_fontsize=8)
ax.grid(True, which="both", alpha=0.3)
plt.show()

# %% [markdown]
# Monitoring a vehicle ahead only lowers the hump; monitoring a vehicle behind pushes the whole
# curve below 1 (a negative $k$ of a vehicle behind is a velocity feedback that damps the tail).
#
# ## (c) The four single-monitor maps
#
# For each monitored vehicle $v \in \{-2, -1, 1, 2\}$, its $(\mu_v, k_v)$ run over
# $[-10, 10]^2$ with step 0.05 ($401 \times 401$ points), every other gain zero. `RegionMap.plot`
# shades the magnitude-bounded region (the LCC papers' string-stable region) and hatches the
# plant-unstable one. (The magnitude bound is decided for every point, plant stable or not; only
# the points that are both, the string-stable ones, are usable.)

# %%
axis = grid_axis(-10.0, 10.0, 0.05)
maps = {v: region_map(shape, v, axis, axis, setup) for v in (-2, -1, 1, 2)}
fig, axes = plt.subplots(2, 2, figsize=(10, 9.6), layout="constrained")
for ax, region in zip(axes.flat, maps.values()):
    region.plot(ax)
plt.show()
fractions = pd.DataFrame({f"vehicle {v}": {"magnitude bounded": r.magnitude_bounded_fraction,
                                           "plant stable": r.plant_stable_fraction,
                                           "string stable (both)": r.string_stable_fraction,
                                           "seconds": r.seconds} for v, r in maps.items()}).T
fractions.round(4)

# %%
assert all(maps[v].points == 401 * 401 for v in maps)
assert maps[-2].plant_stable.all() and maps[-1].plant_stable.all()
assert not maps[1].plant_stable.all() and not maps[2].plant_stable.all()
assert max(maps[-2].string_stable_fraction, maps[-1].string_stable_fraction) < 0.06
assert 0.4 < maps[1].string_stable_fraction
assert min(maps[1].magnitude_bounded_fraction, maps[2].magnitude_bounded_fraction) > 0.55
assert all(np.array_equal(r.string_stable, r.magnitude_bounded & r.plant_stable) for r in maps.values())
assert not maps[-2].magnitude_bounded[np.searchsorted(axis, 0.0), np.searchsorted(axis, 0.0)]  # no feedback

# %% [markdown]
# **Why the vehicles ahead never destabilize the plant.** The vehicles ahead of the CAV are
# driven by the head of the sub-system only: their states do not react to the CAV, so in
# $A - BK$ their block stays as it is, and feeding $\tilde s_{-2}, \tilde v_{-2}$ (or vehicle
# $-1$) back into the CAV closes no loop -- it is a feedforward from the head, through the HDVs
# ahead, to the CAV. The closed-loop eigenvalues are those of the free sub-system for every
# $(\mu, k)$: the characteristic polynomial $p_0 + \mu p_1 + k p_2$
# (`AffineResponse.characteristic_parts`) has $p_1 = p_2 = 0$:

# %%
for v in (-2, -1):
    parts = AffineResponse.of(plant, v).characteristic_parts()
    assert np.abs(parts[1:]).max() < 1e-10 * np.abs(parts[0]).max()
    print(f"vehicle {v}: max |p1|, |p2| = {np.abs(parts[1:]).max():.1e} (p0 up to {np.abs(parts[0]).max():.1f})")
for v in (1, 2):
    parts = AffineResponse.of(plant, v).characteristic_parts()
    print(f"vehicle {v}: p1 = {np.round(parts[1], 3).tolist()}")

# %% [markdown]
# A feedforward can only reshape the numerator: the CAV must cancel, at every frequency, the
# amplification of four HDVs (two ahead, two behind) that it cannot touch, which leaves a thin
# sliver of gains (under 5 % of the square). **Monitoring a vehicle behind** closes a loop
# around the CAV and the HDVs behind it: the gains move the poles of the tail (the HDVs behind
# are controllable from the CAV), and the feedback acts on the very velocities whose
# amplification is measured, so most of the square is magnitude bounded (60-74 %); the price is
# that a loop can also be destabilized, and a large part of the square is plant unstable. (The
# hatched corners that are also shaded are magnitude bounded only formally: for an unstable plant
# $\Gamma(j\omega)$ is not a response to anything; the usable fraction is the string-stable one,
# both, 44 % and 19 % against under 5 % for the vehicles ahead.)
#
# ## (d) Adding a looking-behind feedback
#
# Two combinations: vehicle 1 fixed at the string-stabilizing $(\mu_1, k_1) = (-1, -1)$ of case 3
# while vehicle $-2$'s gains vary, and vehicle $-2$ fixed at the string-stabilizing
# $(\mu_{-2}, k_{-2}) = (3, -2.5)$ (a point of its own map) while vehicle 1's gains vary.

# %%
fixed_behind = StaticGainDesign({1: (-1.0, -1.0)})
fixed_ahead = StaticGainDesign({-2: (3.0, -2.5)})
assert analyze_lcc(shape, setup, design=fixed_ahead).string_stable
combined = {-2: region_map(shape, -2, axis, axis, setup, design=fixed_behind),
            1: region_map(shape, 1, axis, axis, setup, design=fixed_ahead)}
fig, axes = plt.subplots(2, 2, figsize=(10, 9.6), layout="constrained")
for (ax_alone, ax_with), v in zip(axes, (-2, 1)):
    maps[v].plot(ax_alone)
    combined[v].plot(ax_with)
    fixed = combined[v].gains[0]
    ax_with.set_title(ax_with.get_title() + f"\nwith vehicle {fixed[0]} at ({fixed[1]:g}, {fixed[2]:g})", fontsize=9)
plt.show()
growth = pd.DataFrame({
    f"vary {v}{suffix}": {"magnitude bounded": r.magnitude_bounded_fraction,
                          "plant stable": r.plant_stable_fraction, "string stable (both)": r.string_stable_fraction}
    for v in (-2, 1) for suffix, r in (("", maps[v]), (f", {combined[v].gains[0][0]} fixed", combined[v]))}).T
growth.round(4)

# %%
assert combined[-2].string_stable_fraction > 4 * maps[-2].string_stable_fraction
assert combined[-2].plant_stable.all()
assert combined[1].magnitude_bounded_fraction > maps[1].magnitude_bounded_fraction
assert combined[1].string_stable_fraction > maps[1].string_stable_fraction
assert np.array_equal(combined[1].plant_stable, maps[1].plant_stable)  # the fixed gain ahead is a feedforward

# %% [markdown]
# With vehicle 1 fixed, vehicle $-2$'s region grows from 4.6 % to about 21 % of the square and
# now contains the origin (vehicle 1's feedback alone is string stable); the plant stays stable
# everywhere, since vehicle $-2$'s gains still close no loop. Fixing vehicle $-2$ at a
# string-stabilizing gain widens vehicle 1's magnitude-bounded region (74 % to 81 %) and the
# usable, string-stable part (44 % to 46.5 %), while the plant-stable region is exactly the same as
# before: the gain ahead is a feedforward and moves no pole.
#
# ## (e) Where and why our maps differ from LCC's
#
# LCC's scripts decide each grid point by the peak of $|\Gamma(j\omega)|$ found by
# `scipy.optimize.fminbound` (Brent's bounded search, default tolerance) over
# $\omega \in [10^{-8}, 100]$ on a linear scale: their "string stable" is our magnitude bound.
# That is a *local* search. Reproduced here on
# 500 random points of the vehicle-2 map (the map with the most disagreements in
# `benchmarks/bench_region.py`), with $\Gamma$ in closed form (numerator and denominator
# polynomials of the closed loop, `StateSpaceResponse.transfer_function`) and the same tolerance
# as the map ($10^{-6}$ dB):

# %%
limit = 10.0 ** (1e-6 / 20.0)
vary, reference = 2, maps[2]


def loop_of(mu, k):
    """The closed loop of one grid point, plant stable or not (sp.closed_loop would refuse an unstable one)."""
    K = StaticGainDesign({vary: (mu, k)})(plant)
    return sp.StateSpaceResponse(plant.closed_loop_matrix(K), plant.H, plant.C)


def fminbound_peak(mu, k, trace=None):
    """LCC's verdict: the peak of |Gamma| by fminbound over [1e-8, 100]."""
    tf = loop_of(mu, k).transfer_function()

    def objective(w):
        value = abs(np.polyval(tf.num, 1j * w) / np.polyval(tf.den, 1j * w))
        if trace is not None:
            trace.append((w, value))
        return -value

    w = scipy.optimize.fminbound(objective, 1e-8, 100.0)
    return -objective(w), w


rng = np.random.default_rng(0)
picks = rng.choice(reference.points, size=500, replace=False)
disagree = []
for flat in picks:
    i, j = divmod(int(flat), axis.size)
    peak, w = fminbound_peak(axis[i], axis[j])
    if (peak <= limit) != reference.magnitude_bounded[i, j]:
        disagree.append((i, j, peak, w))
print(f"verdicts differ at {len(disagree)} of {picks.size} points")

# %% [markdown]
# Each disagreement is decided by a dense sweep (200 001 log-spaced frequencies over
# $10^{-4}..10^2$ rad/s of the state space) plus the analytic $\omega \to 0$ coefficient $c$ of
# $|\Gamma|^2 = 1 + c\,\omega^2 + \ldots$: magnitude bounded iff $c \le 0$ and the swept peak is
# within the tolerance.

# %%
rows = []
for i, j, peak, w in disagree:
    loop = loop_of(axis[i], axis[j])
    magnitude = np.abs(loop.frequency_response(dense))
    top = int(np.argmax(magnitude))
    truth = loop.low_frequency_coefficient <= 0 and magnitude[top] <= limit
    rows.append({"mu_2": axis[i], "k_2": axis[j],
                 "map": "bounded" if reference.magnitude_bounded[i, j] else "unbounded",
                 "fminbound": "bounded" if peak <= limit else "unbounded", "1 - fminbound peak": 1.0 - peak,
                 "at (rad/s)": w,
                 "dense peak": magnitude[top], "at": dense[top], "c": loop.low_frequency_coefficient,
                 "plant stable": loop.is_internally_stable,
                 "right": "map" if truth == reference.magnitude_bounded[i, j] else "fminbound"})
verdicts = pd.DataFrame(rows).sort_values("dense peak")
display(verdicts.round({"dense peak": 4, "at": 4, "c": 2}))

# %%
assert len(disagree) > 0
assert (verdicts["right"] == "map").all()
assert (verdicts["map"] == "unbounded").all() and (verdicts["c"] < 0).all()
assert (verdicts["at (rad/s)"] < 1e-4).all() and (verdicts["dense peak"] > limit).all()
assert verdicts["at"].between(1.0, 2.5).all()
print(f"map right at all {len(verdicts)}; fminbound settled at {verdicts['at (rad/s)'].min():.1e}.."
      f"{verdicts['at (rad/s)'].max():.1e} rad/s; the missed peaks are {verdicts['dense peak'].min():.3f}.."
      f"{verdicts['dense peak'].max():.1f} at {verdicts['at'].min():.2f}..{verdicts['at'].max():.2f} rad/s")

# %% [markdown]
# Every disagreement is a point that `fminbound` calls bounded (string stable, in LCC's words) and
# the map does not, and the dense sweep sides with the map each time. The search settled at $\omega$ of a few
# $10^{-6}$ rad/s, where $|\Gamma| = 1 - 10^{-9}$ (the DC gain is 1 and $c < 0$, so $|\Gamma|$
# approaches 1 from below): it took the low-frequency end for the maximum. The real peaks sit
# near 1.6-2 rad/s: resonances of a lightly damped (or already unstable) pole pair of the tail
# loop, only a few hundredths of a rad/s wide. Brent's search starts at $\omega \approx 38$ rad/s
# (the golden-section point of $[10^{-8}, 100]$), where $|\Gamma|$ is tiny; every step to the
# left finds a larger value, so it keeps stepping left by the golden ratio (38, 24, 15, 9, 5.6,
# 3.4, 2.1, 1.3, 0.8, ... rad/s) all the way to its lower bound. Two of its evaluations straddle
# the resonance, both below 1, and nothing makes it look between them. The trace of the
# median disagreement:

# %%
worst = verdicts.iloc[len(verdicts) // 2]
trace = []
fminbound_peak(worst["mu_2"], worst["k_2"], trace)
trace = np.array(trace)
loop = loop_of(worst["mu_2"], worst["k_2"])
sweep = np.logspace(-8, 2, 200_001)
fig, ax = plt.subplots(figsize=(7.5, 4.0), layout="constrained")
ax.semilogx(sweep, np.abs(loop.frequency_response(sweep)), label=r"$|\Gamma(j\omega)|$ (state space)")
ax.semilogx(trace[:, 0], trace[:, 1], "o", ms=4, color="C3", label=f"fminbound's {len(trace)} evaluations")
ax.axhline(1.0, color="0.5", lw=0.8, ls="--")
ax.set(xlabel=r"$\omega$ (rad/s)", ylabel=r"$|\Gamma|$", yscale="log",
       title=f"mu_2 = {worst['mu_2']:g}, k_2 = {worst['k_2']:g}: "
             f"peak {worst['dense peak']:.3f} at {worst['at']:.3f} rad/s")
ax.legend(fontsize=8)
ax.grid(True, which="both", alpha=0.3)
plt.show()
above = sweep[np.abs(loop.frequency_response(sweep)) > limit]
band = above[(above > 0.1) & (above < 10)]
left, right = trace[trace[:, 0] < band[0]][:, 0].max(), trace[trace[:, 0] > band[-1]][:, 0].min()
assert np.all(trace[:, 1] <= limit) and len(trace) < 50
print(f"|Gamma| > 1 only on {band[0]:.3f}..{band[-1]:.3f} rad/s; the nearest evaluations are "
      f"{left:.3f} and {right:.3f} rad/s, where |Gamma| = {np.abs(loop.frequency_response([left]))[0]:.3f} and "
      f"{np.abs(loop.frequency_response([right]))[0]:.3f}")

# %% [markdown]
# **What this means for LCC's published maps.** Their method can only err in one direction here:
# it reports a point bounded when the search misses a peak, never the opposite (the search
# always evaluates $|\Gamma| \approx 1$ near its left bound, so a point it calls unbounded has a
# witness above 1). Their (magnitude-bounded) string-stable regions for the vehicles behind are
# therefore too large, by points with a narrow resonance near 1.6-2 rad/s. On the vehicle-2 map (below) they all lie on
# the thin unshaded strip along the lower plant-stability boundary, where a pole pair near
# $\pm 1.6..2j$ is about to cross (or has just crossed) the imaginary axis. On this
# random subset that is about 3 % of the square for vehicle 2 (the README's benchmark finds 184 of
# 5000, 3.7 %; for vehicle 1, 2 of 5000; for vehicle $-2$, none: its responses have one broad hump
# around 0.4 rad/s that the search cannot miss). The map does not have this failure: it tests
# every point on a 251-point log grid, refines every interior local maximum, and decides the
# $\omega \to 0$ side analytically, so a resonance of width above its finest spacing
# ($8 \cdot 10^{-5}$ decades) cannot hide. Where the disagreements lie on the vehicle-2 map:

# %%
fig, ax = plt.subplots(figsize=(5.5, 5.2), layout="constrained")
reference.plot(ax)
ax.plot(verdicts["mu_2"], verdicts["k_2"], "x", color="C3", ms=7, mew=2, label="fminbound: bounded, map: unbounded")
ax.plot([axis[divmod(int(f), axis.size)[0]] for f in picks], [axis[divmod(int(f), axis.size)[1]] for f in picks],
        ".", color="0.4", ms=2, zorder=1)
marks = ax.get_lines()[0]
ax.legend(handles=[*ax.get_legend().legend_handles, marks], loc="upper center", bbox_to_anchor=(0.5, -0.11), ncol=2,
          fontsize=8, frameon=False)
plt.show()
