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
# # 11. Heterogeneous and uncertain human drivers
#
# Real drivers differ. With a `DriverPopulation` on the setup, the mean-field criterion weighs
# every sub-system's **expected** log-magnitude over its drivers' OVM parameters (the HDVs of a
# platoon are independent draws; the platoon gains stay designed on the nominal model):
#
# $$20\log_{10}|G_\mathrm{flow}(j\omega)| = N \sum_k p_k\, \mathbb{E}_\theta\big[20\log_{10}|G_k(j\omega;\theta)|\big].$$
#
# Small sub-systems use tensor Gauss quadrature, larger ones Monte Carlo with a standard error,
# which gives a confidence band on the critical rate. Then the robust view (a $\pm 10\,\%$ box,
# every HDV the same worst driver) and the exact realization with the DeeP-LCC eight drivers.

# %%
import numpy as np

from symplatoon import (
    Delays,
    StringStabilityAnalysis,
    Topology,
    TrafficSetup,
    Uniform,
    decompose,
    ovm,
    robust_critical_penetration,
    string_stability_of,
)

# nominal = the center of the soc-ucsd box (s_go is the OVM's s_max)
nominal = TrafficSetup(hdv=ovm(alpha=0.6, beta=0.9, s_max=35.0))
box = {"alpha": Uniform(0.5, 0.7), "beta": Uniform(0.8, 1.0), "s_max": Uniform(30.0, 40.0)}
population = nominal.with_drivers(box, samples=64, seed=0)
topologies = [Topology.mpf(4), Topology.msl(4), Topology.lcc(0, 3, "replace")]

# %% [markdown]
# ## Critical rates: homogeneous, expected over the box (with the Monte Carlo band)

# %%
rows = []
for topology in topologies:
    homogeneous = StringStabilityAnalysis(topology, nominal).critical_penetration(resolution=1e-3).critical
    analysis = StringStabilityAnalysis(topology, population)
    expected = analysis.critical_penetration(resolution=1e-3).critical
    low, high = analysis.critical_band(resolution=1e-3)
    methods = sorted({m.method for m in analysis.spectra.models.values() if hasattr(m, "method")})
    rows.append((topology.label, homogeneous, expected, low, high))
    print(f"{topology.label:28s} homogeneous {homogeneous:.3f}   expected {expected:.3f}  "
          f"band [{low:.3f}, {high:.3f}]  ({', '.join(methods)})")

# %% [markdown]
# ## With a reaction time
#
# MSL (M = 4) on the same box with a human reaction time $\tau$: every quadrature node or Monte
# Carlo sample is then the delayed model of its drivers (its internal stability from its own
# quasi-polynomial). The platoon gains are either designed on the nominal model or per
# realization (`gains="per-realization"`: each node's CAV gets an LQR design on the plant of its
# own drivers). To keep the notebook fast (every delayed node has its own quasi-polynomial), a
# small population: 2 quadrature nodes per parameter (8 per driver) for the kinds with one HDV,
# 24 Monte Carlo samples for the others. Its band is about $\pm 0.007$ wide, too wide to
# resolve the gains' effect, and its expected rates sit 0.005-0.007 below the README's. The
# README's table uses the default population (quadrature up to 729 nodes, 256 samples):
# expected rates 0.1344 / 0.1338 at
# $\tau = 0$ and 0.1505 / 0.1498 at $\tau = 0.3$ s (nominal / per-realization gains), bands about
# $\pm 0.0025$; the reaction time raises every rate by about 0.016 either way.

# %%
for tau in (0.0, 0.3):
    delayed = TrafficSetup(hdv=nominal.hdv, delays=Delays(hdv=tau))
    homogeneous = StringStabilityAnalysis(Topology.msl(4), delayed).critical_penetration().critical
    line = f"tau = {tau:.1f} s: homogeneous {homogeneous:.4f}"
    for gains in ("nominal", "per-realization"):
        drivers = delayed.with_drivers(box, nodes=2, max_nodes=8, samples=24, seed=0, gains=gains)
        analysis = StringStabilityAnalysis(Topology.msl(4), drivers)
        low, high = analysis.critical_band()
        line += f"   {gains} gains {analysis.critical_penetration().critical:.4f} [{low:.4f}, {high:.4f}]"
    print(line)

# %% [markdown]
# ## A zero-width box is the homogeneous flow, bit for bit

# %%
zero = nominal.with_drivers({"alpha": Uniform(0.6, 0.6)})
a = StringStabilityAnalysis(Topology.msl(4), nominal).at(0.2)
b = StringStabilityAnalysis(Topology.msl(4), zero).at(0.2)
print(np.array_equal(a.magnitude_db, b.magnitude_db), a.peak_db == b.peak_db)

# %% [markdown]
# ## Robust: the worst vertex of a $\pm 10\,\%$ box on $\alpha, \beta, s_\mathrm{go}$
# (every HDV the same parameters; vertices only here, `search=True` adds a local search)

# %%
for topology in topologies[:2]:
    robust = robust_critical_penetration(topology, nominal, percent=10, parameters=["alpha", "beta", "s_max"],
                                         search=False)
    print(f"{topology.label:14s} nominal {robust.nominal_critical:.3f}  robust {robust.critical:.3f}  "
          f"worst {robust.worst_parameters}")

# %% [markdown]
# ## The DeeP-LCC eight drivers in one exact realization
#
# Ten vehicles behind the head, CAVs at positions 3 and 7 (MSL, M = 4): each HDV has its own
# $(\alpha, \beta, s_\mathrm{go})$; the string's response is the exact product of its
# sub-systems with their own drivers.

# %%
deep = {"alpha": [0.45, 0.75, 0.60, 0.70, 0.50, 0.60, 0.40, 0.80],
        "beta": [0.60, 0.95, 0.90, 0.95, 0.75, 0.90, 0.80, 1.00],
        "s_max": [38, 31, 35, 33, 37, 35, 39, 34]}
cav = np.zeros(10, bool)
cav[[2, 6]] = True
per_vehicle = {}
for name, values in deep.items():
    column = np.full(10, nominal.hdv.values[name])
    column[~cav] = values
    per_vehicle[name] = column
d = decompose(cav, Topology.msl(4))
mixed = string_stability_of(d, nominal, hdv_parameters=per_vehicle)
uniform = string_stability_of(d, nominal)
print(d.describe(), {str(k): v for k, v in mixed.counts.items() if v})
print(f"DeeP-LCC drivers: peak {mixed.peak_db:.4f} dB at {mixed.peak_frequency:.3f} rad/s; "
      f"nominal drivers: peak {uniform.peak_db:.4f} dB at {uniform.peak_frequency:.3f} rad/s")
