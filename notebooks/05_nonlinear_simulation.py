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
# # 5. Nonlinear simulation: Fig. 3, Fig. 4 and the small-perturbation check
#
# Notebook 04 decided string stability on the linearized, mean-field flow. Sec. IV of the paper
# checks the conclusions on the **nonlinear** models: $N = 100$ vehicles of length 5 m behind a
# head vehicle, HDVs driven by the full OVM law, independent CAVs by CACC, platoon CAVs by the LQR
# gain ($u = -Kx$, MPF: $a = u$, MSL: $a$ = HDV law $+\,u$), accelerations clipped to
# $\pm 2$ m/s$^2$, $\Delta t = 0.1$ s. At $t = 10$ s the head brakes at 1 m/s$^2$ for 3 s and
# accelerates back (eq. 30, a 3 m/s dip); the run lasts $T = 150$ s.
#
# `symplatoon.simulation` integrates a batch of random CAV placements at once, with the laws
# compiled from the same sympy expressions as the linear analysis. This notebook reproduces
# Fig. 3 and Fig. 4 (with **5 placements per point** instead of the 20 of `symplatoon reproduce`,
# to stay within a few seconds), checks the paper's qualitative findings, then checks the
# simulator against the linear prediction in the small-perturbation regime, and the two
# simulation backends against each other.

# %%
# %matplotlib inline
import importlib.util
import time

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

import symplatoon as sp
from symplatoon import (
    SimulationConfig,
    Simulator,
    Sinusoid,
    decompose,
    figure3,
    figure3_runs,
    figure4,
    figure4_runs,
    figure4_summary,
    harmonic_amplitude,
    predicted_amplification,
    random_placement,
    simulate,
    string_frequency_response,
    string_stability_of,
)

plt.rcParams["figure.dpi"] = 72  # keeps the committed notebook small
setup = sp.TrafficSetup()  # the paper's models at v* = 15 m/s; shared, so they are linearized once

# %% [markdown]
# ## One run
#
# `simulate(topology, p, seed=...)` draws a random placement of $\mathrm{round}(pN)$ CAVs and
# integrates it under the paper's perturbation, here with `sp.Topology.msl(6)`. The result holds
# the indexes of eq. 31-32 (SD and MAD, summed over all samples and vehicles as the paper prints
# them), the head-to-tail amplification of the peak velocity deviation, the smallest gap and the
# collision check.

# %%
run = simulate(sp.Topology.msl(6), 0.2, seed=0, n_vehicles=100, setup=setup, config=SimulationConfig(duration=150.0))
run.summary()

# %% [markdown]
# ## Fig. 3: velocity fields, $M = 6$
#
# `figure3_runs` simulates one placement of 100 vehicles at 10 % and 20 %, the **same placement**
# for CACC, MPF and MSL, and records the trajectories (a dict keyed by `(topology, p)`); `figure3`
# draws them on one color scale (head at the bottom, black triangles just right of each map: the
# CAVs).

# %%
runs3 = figure3_runs(setup=setup)
fig = figure3(runs3)
plt.show()

# %% [markdown]
# The paper reads Fig. 3 as: at 10 % none of the three topologies is string stable; at 20 % MSL
# is, MPF and CACC are not; and at either rate MPF and MSL damp the wave better than CACC, MSL
# most. A 100-vehicle string hit by one short dip does not show string (in)stability by itself
# (the dip is broadband and every topology shrinks its peak over 100 vehicles), so the table
# puts two numbers next to each panel: the SD of the simulated velocities, and the exact linear
# verdict of that very placement (`string_stability_of`: the product of its sub-systems'
# transfer functions, no mean-field approximation).

# %%
rows = []
for (topology, p), result in runs3.items():
    exact = string_stability_of(result.decompositions[0], setup)
    rows.append({"topology": topology.name, "p": p, "SD": result.sd[0], "MAD": result.mad[0],
                 "peak amplification": result.amplification[0], "collision": bool(result.collision[0]),
                 "linear peak (dB)": exact.peak_db, "linear verdict": "stable" if exact.string_stable else "unstable"})
table3 = pd.DataFrame(rows)
for p in (0.1, 0.2):
    sd = table3[table3["p"] == p].set_index("topology")["SD"]
    assert sd["MSL"] < sd["MPF"] < sd["CACC"]
verdicts = table3.set_index(["topology", "p"])["linear verdict"]
assert (verdicts == "stable").sum() == 1 and verdicts[("MSL", 0.2)] == "stable"
assert not table3["collision"].any()
table3

# %% [markdown]
# All three readings hold for this placement: only MSL at 20 % is string stable, and the SD
# ranks MSL < MPF < CACC at both rates.
#
# ## Fig. 4: SD and MAD against the penetration rate
#
# `figure4_runs` simulates every rate of 10 %..90 % with `placements` random placements (shared by
# the topologies), CACC once and MPF / MSL for $M = 4, 6, 8$, one row per run with the topology
# columns (`topology`, `ahead`, `behind`, `cav_law`, `mps`; CACC has `mps` 1); `figure4_summary`
# gives the mean, standard deviation and 10-90 % band per point. The numba backend (when
# installed) runs these batches; its first call compiles the loop.

# %%
PLACEMENTS = 5
runs4 = figure4_runs(placements=PLACEMENTS, seed=0, setup=setup)
summary = figure4_summary(runs4)
fig = figure4(summary)
plt.show()
label = [sp.Topology.from_dict(row).label for row in summary.to_dict("records")]  # "CACC", "MPF (M = 4)", ...
sd_table = summary.assign(curve=label).pivot(index="penetration", columns="curve", values="sd_mean")
mad_table = summary.assign(curve=label).pivot(index="penetration", columns="curve", values="mad_mean")
sd_table.round(2)

# %% [markdown]
# The paper's findings from Fig. 4, checked on these means:
#
# 1. SD and MAD decrease as the penetration rate grows (every curve);
# 2. MSL damps better than MPF, and both better than CACC (here at every $M$ and every rate up
#    to 80 %, in particular MSL < MPF < CACC at $p = 0.2$, $M = 6$; at 90 % nearly every CAV follows
#    a CAV, so the topologies hardly differ: MPF and MSL are within 0.5 % of each other, and on
#    MAD MPF is marginally lower);
# 3. a larger $M$ lowers SD and MAD, for MPF and MSL alike;
# 4. beyond $M = 6$ MPF gains little, less than MSL does.
#
# With only 5 placements per point the means are noisy: above 40 % successive rates differ by
# less than the spread between placements, so another `seed` can show a flat step or a tiny rise
# there (the 20-placement run of `symplatoon reproduce` is smoother). The other findings hold by
# wide margins.

# %%
for table in (sd_table, mad_table):
    assert (table.diff().iloc[1:] < 0).all().all(), "1. decreasing in p"
    msl, mpf, cacc = (table.filter(like=name).to_numpy() for name in ("MSL", "MPF", "CACC"))  # columns M = 4, 6, 8
    upto_80 = table.index <= 0.8
    assert ((msl < mpf) & (mpf < cacc))[upto_80].all(), "2. MSL < MPF < CACC up to 80 %"
    assert np.allclose(msl[~upto_80], mpf[~upto_80], rtol=5e-3), "2. ... and within 0.5 % at 90 %"
    assert (np.diff(mpf, axis=1) <= 1e-12).all() and (np.diff(msl, axis=1) <= 1e-12).all(), "3. larger M helps"
    assert mpf[0, 1] - mpf[0, 2] < msl[0, 1] - msl[0, 2], "4. at 10 %, MPF gains less than MSL from M = 6 to 8"
at_02 = pd.DataFrame({"SD": sd_table.loc[0.2, ["CACC", "MPF (M = 6)", "MSL (M = 6)"]],
                      "MAD": mad_table.loc[0.2, ["CACC", "MPF (M = 6)", "MSL (M = 6)"]]})
assert at_02["SD"].is_monotonic_decreasing and at_02["MAD"].is_monotonic_decreasing
assert summary["collisions"].sum() == 0
at_02

# %% [markdown]
# At high rates the $M = 6$ and $M = 8$ curves coincide: with 70 % CAVs or more there are hardly
# any runs of five HDVs or more, so no platoon reaches size 7.
#
# ## The small-perturbation check: simulated vs linear amplification
#
# For a small sinusoidal head velocity the nonlinear string behaves like its linearization, so
# the steady-state amplitude ratio tail / head at frequency $\omega$ must be the magnitude of the
# product of the realization's sub-system transfer functions,
# $|\prod_k G_k(j\omega)|$ (`string_frequency_response`, or `predicted_amplification(d, w)`).
# We drive one realization -- MSL, $M = 6$, 50 vehicles at 20 % -- and, for reference, a string
# of 50 HDVs in the same batch, with `Sinusoid` (amplitude 0.01 m/s, $\omega = 0.3$ rad/s) for
# 200 s, and read the $\omega$-harmonic of every velocity over the last four periods with
# `harmonic_amplitude`.

# %%
OMEGA, DURATION = 0.3, 200.0
msl6 = sp.Topology.msl(6)
strings = {"50 HDVs": decompose(np.zeros(50, bool), msl6),
           "MSL M=6, p=0.2": decompose(random_placement(50, 0.2, seed=3), msl6)}
head = Sinusoid(setup.v_eq, 0.01, OMEGA)


def simulated_amplification(**settings):
    """Steady-state |v~_N| / |v~_0| at OMEGA of every string, under SimulationConfig(**settings)."""
    config = SimulationConfig(duration=DURATION, record=True, **settings)
    result = Simulator(msl6, setup, config).run(list(strings.values()), head)
    amplitude = harmonic_amplitude(result.t, result.v - result.v_eq, OMEGA, t_start=DURATION - 4 * 2 * np.pi / OMEGA)
    return amplitude[:, -1] / amplitude[:, 0]


schemes = {"Euler, dt = 0.1 (default)": {"dt": 0.1}, "RK4, dt = 0.1": {"dt": 0.1, "integrator": "rk4"},
           "Euler, dt = 0.01": {"dt": 0.01, "record_every": 10}}
simulated = {name: simulated_amplification(**settings) for name, settings in schemes.items()}
rows = []
for i, (name, d) in enumerate(strings.items()):
    continuous = predicted_amplification(d, OMEGA, setup=setup)
    assert np.isclose(continuous, abs(string_frequency_response(d, [OMEGA], setup)[0]))
    row = {"string": name, "continuous |prod G_k|": continuous,
           "discrete, dt = 0.1": predicted_amplification(d, OMEGA, dt=0.1, setup=setup)}
    row.update({scheme: values[i] for scheme, values in simulated.items()})
    rows.append(row)
check = pd.DataFrame(rows).set_index("string")
check

# %% [markdown]
# The default scheme lands about 10 % **below** the continuous product. That is the integrator,
# not the model: near equilibrium semi-implicit Euler is itself a linear discrete-time system whose
# per-vehicle gain differs from the continuous one by $O(\omega\,\Delta t)$, and the difference
# compounds over 50 vehicles. `predicted_amplification(d, w, dt=0.1)` evaluates that discrete
# system (with $z = e^{j\omega\Delta t}$, see `docs/simulation.md`) and matches the simulation to
# better than $10^{-5}$. RK4 at the same step, or Euler at $\Delta t = 0.01$ s, match the continuous
# product instead:

# %%
relative = 100 * pd.DataFrame({
    "default vs continuous": check["Euler, dt = 0.1 (default)"] / check["continuous |prod G_k|"] - 1,
    "default vs discrete": check["Euler, dt = 0.1 (default)"] / check["discrete, dt = 0.1"] - 1,
    "RK4 vs continuous": check["RK4, dt = 0.1"] / check["continuous |prod G_k|"] - 1,
    "dt = 0.01 vs continuous": check["Euler, dt = 0.01"] / check["continuous |prod G_k|"] - 1})
assert relative["default vs continuous"].between(-13, -7).all()
assert relative["default vs discrete"].abs().max() < 0.1
assert relative["RK4 vs continuous"].abs().max() < 0.1
assert relative["dt = 0.01 vs continuous"].abs().max() < 2
relative.round(4)  # relative differences in %

# %% [markdown]
# So the paper's $\Delta t = 0.1$ s slightly under-states how much an unstable string amplifies
# (at this frequency); the conclusions of Fig. 3 and Fig. 4 compare topologies under the same
# scheme and are not affected, but a quantitative comparison with the linear criterion should
# use RK4 or a finer step.
#
# ## Two backends, one answer
#
# `SimulationConfig(backend=...)` selects the engine: `"numpy"` is the reference implementation,
# `"numba"` runs the same semi-implicit Euler scheme in one fused, jitted loop (`"auto"`, the
# default, takes numba when it is installed and nothing is recorded). On 20 placements of
# 100 vehicles the metrics and the stop status agree exactly on this machine (the test suite
# requires $10^{-9}$). Without numba installed (it is in the `fast` and `test` extras) the cell
# runs the numpy engine only.

# %%
placements = random_placement(100, 0.2, seed=7, n_runs=20)
backends = ("numpy", "numba") if importlib.util.find_spec("numba") else ("numpy",)  # numba: pip install ".[fast]"
results, seconds = {}, {}
for backend in backends:
    simulator = Simulator(sp.Topology.mpf(6), setup, SimulationConfig(backend=backend))
    start = time.perf_counter()
    results[backend] = simulator.run(placements)
    seconds[backend] = time.perf_counter() - start
    assert simulator.backend == backend
if "numba" in results:
    agreement = {name: float(np.max(np.abs(getattr(results["numba"], name) - getattr(results["numpy"], name))))
                 for name in ("sd", "mad", "amplification", "min_gap", "min_time_headway")}
    assert max(agreement[name] / np.abs(getattr(results["numpy"], name)).max() for name in agreement) < 1e-9
    assert np.array_equal(results["numba"].status, results["numpy"].status)
    print({name: f"{value:.1e}" for name, value in agreement.items()}, "(largest absolute difference)")
print({name: f"{value:.2f} s" for name, value in seconds.items()}, "(20 runs x 1500 steps)")
