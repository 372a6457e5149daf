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
# # 13. The same scenario in Eclipse SUMO
#
# Reviewers in this field trust a microscopic simulator they know, and that is SUMO. The
# sub-package `symplatoon.simulation.sumo` writes the paper's scenario as a SUMO folder (a
# one-lane road, one vType per model, the vehicles at their equilibrium, the head's profile as a
# variable speed sign, a `.sumocfg` that `sumo -c` runs as is) and runs it through libsumo with
# the CAVs driven, every step, by the toolkit's own controllers from the states SUMO reports.
#
# The HDVs are SUMO's IDM with our parameters (`stepping` = dt, `minGap` = $s_0$,
# `emergencyDecel` = our lower acceleration bound); SUMO's default position update
# $x_{k+1} = x_k + \Delta t\, v_{k+1}$ is our semi-implicit Euler step. Needs
# `pip install "symplatoon[sumo]"`.

# %%
import numpy as np
import pandas as pd

from symplatoon import SimulationConfig, Simulator, Topology, TrafficSetup, idm, random_placement
from symplatoon.simulation import EmergencyBraking
from symplatoon.simulation.sumo import SumoScenario, SumoSimulator, export_scenario

setup = TrafficSetup(hdv=idm())
config = SimulationConfig(duration=60.0, record=True)

# %% [markdown]
# ## A sweep rerun in SUMO
#
# A few points of the penetration sweep of notebook 5, for MSL and MPF (M = 4), 30 vehicles
# behind eq. 30's head: the SD and MAD of eq. 31-32 from both engines, and the largest velocity
# difference over every vehicle and step.

# %%
rows = []
for topology in (Topology.msl(4), Topology.mpf(4)):
    for p in (0.1, 0.3, 0.5):
        placement = random_placement(30, p, seed=3)
        ours = Simulator(topology, setup, config).run(placement)
        sumo = SumoSimulator(topology, setup, config).run(placement)
        rows.append({"topology": topology.label, "p": p, "SD symplatoon": ours.sd[0], "SD SUMO": sumo.sd[0],
                     "MAD symplatoon": ours.mad[0], "MAD SUMO": sumo.mad[0],
                     "max |dv| (m/s)": float(np.abs(sumo.v - ours.v).max())})
table = pd.DataFrame(rows)
table

# %%
assert (table["max |dv| (m/s)"] < 1e-9).all()

# %% [markdown]
# ## Where agreement ends
#
# Two departures of SUMO's IDM from ours, both tested in `tests/simulation/sumo/`:
#
# - SUMO floors the dynamic part of the desired gap at zero,
#   $s^* = s_0 + \max(0, vT + v\,\Delta v / 2\sqrt{ab})$: behind a leader faster by more than
#   $2\sqrt{ab}\,T$ (3.67 m/s here) the accelerations differ;
# - once a vehicle ahead stands still, SUMO's vehicles two and more behind it brake at
#   `emergencyDecel`. A head braking at 6 m/s$^2$ to a standstill shows it:

# %%
brake = EmergencyBraking(15.0)
short = SimulationConfig(duration=20.0, record=True)
ours = Simulator(Topology.cacc(), setup, short).run(np.zeros(5, bool), brake)
sumo = SumoSimulator(Topology.cacc(), setup, short).run(np.zeros(5, bool), brake)
stands = int(np.argmax(ours.v[:, 0, 0] == 0.0))
last = int(round(ours.stop_time[0] / short.dt))
print(f"head stands from t = {stands * short.dt:.1f} s; collision of vehicle {ours.stop_vehicle[0]} at "
      f"t = {ours.stop_time[0]:.1f} s (SUMO: vehicle {sumo.stop_vehicle[0]}, t = {sumo.stop_time[0]:.1f} s)")
print(f"max |dv| before the head stands: {np.abs(sumo.v[:stands + 1] - ours.v[:stands + 1]).max():.1e} m/s, "
      f"up to the collision: {np.nanmax(np.abs(sumo.v[:last + 1] - ours.v[:last + 1])):.2f} m/s")

# %% [markdown]
# ## The folder
#
# `export_scenario` (or `symplatoon export-sumo ... --out DIR`) writes the folder; `sumo -c
# DIR/scenario.sumocfg --fcd-output fcd.xml` runs it without the toolkit. Without TraCI the CAVs
# drive as IDM vehicles (SUMO cannot run our platoon feedback by itself), so a human-only
# string reproduces our simulator exactly there (the variable speed sign drives the head), and a
# mixed one does once `SumoSimulator` drives it.

# %%
import tempfile
from pathlib import Path

folder = Path(tempfile.mkdtemp()) / "msl_p03"
scenario = SumoScenario.build(Topology.msl(4), random_placement(30, 0.3, seed=3), setup, config)
cfg = export_scenario(scenario, folder)
sorted(path.name for path in folder.iterdir())

# %% [markdown]
# ## The ring road in SUMO
#
# The ring of notebook 12 (Flow's: 22 IDM drivers on 230 m, linearly unstable) as a SUMO loop:
# three straight one-lane edges of exactly $L/3$ without junction lanes (`netconvert
# --no-internal-links --precision 17`), every route the loop repeated (`repeat`), the vehicles
# departing at the ring's equilibrium plus the kick, to the last bit. SUMO's IDM drives the HDVs;
# `SumoRingSimulator` drives the CAV every step by the toolkit's ring controllers from the gaps
# read out of SUMO, and returns the same `RingSimulationResult` (`simulate --road ring --engine
# sumo` on the command line, `export-sumo --road ring` for the folder). Human first, each
# controller from 150 s on:

# %%
from symplatoon.ring.plant import RingRoad
from symplatoon.simulation.ring import RingSimulator
from symplatoon.simulation.ring_controllers import FollowerStopper, PISaturation, ring_h2_controller
from symplatoon.simulation.sumo import SumoRingSimulator

flow_idm = idm(v0=30, T=1, a=1, b=1.5, delta=4, s0=2)
ring_road = RingRoad(22, (0,), hdv=flow_idm, length=230.0)
ring_config = SimulationConfig(duration=300.0, record=True)
ring_rows = []
for name, controller in [("none (Sugiyama)", None), ("gain (H2)", ring_h2_controller(ring_road, t_on=150.0)),
                         ("FollowerStopper", FollowerStopper(t_on=150.0)), ("PI with saturation", PISaturation(t_on=150.0))]:
    ours = RingSimulator(ring_road, controller, ring_config).run(1.0)
    sumo = SumoRingSimulator(ring_road, controller, ring_config).run(1.0)
    ring_rows.append({"controller": name, "SD at 150 s": ours.sd[0, 1500], "SD at 300 s symplatoon": ours.sd[0, -1],
                      "SD at 300 s SUMO": sumo.sd[0, -1], "max |dv| (m/s)": float(np.abs(sumo.v - ours.v).max())})
ring_table = pd.DataFrame(ring_rows)
ring_table

# %% [markdown]
# The engines stay within rounding of each other (SUMO's gaps come from lane positions, ours
# from unwrapped positions): about 1e-11 m/s, up to 1e-9 where a wave amplifies the rounding
# (the FollowerStopper switched on inside the waves); the issue asks for 1e-6.

# %%
assert (ring_table["max |dv| (m/s)"] < 1e-6).all()

# %% [markdown]
# Where agreement ends on the loop: SUMO looks for a leader on the current and the next lane
# always, further only within its stopping distance. A leader more than one edge ($L/3$) and
# more than that distance ahead is not seen, and SUMO's IDM drives as on a free road. Two slow
# drivers on 400 m (gaps of 195 m, edges of 133 m) show it within a second:

# %%
sparse = RingRoad(2, hdv=idm(v0=5.0), length=400.0)
short_ring = SimulationConfig(duration=20.0, record=True)
ours = RingSimulator(sparse, None, short_ring).run(0.0)
sumo = SumoRingSimulator(sparse, None, short_ring).run(0.0)
apart = np.abs(sumo.v - ours.v)[:, 0].max(axis=1)
print(f"first step apart: t = {np.argmax(apart > 1e-9) * short_ring.dt:.1f} s; largest |dv| over 20 s: {apart.max():.1e} m/s")
