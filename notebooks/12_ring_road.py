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
# # 12. The ring road: closed mixed traffic
#
# Half of the field studies a closed ring instead of an open string: $N$ vehicles on a loop of
# length $L$, vehicle $i$ following $i-1$ and vehicle 0 following $N-1$. Sugiyama et al. (2008) put
# 22 drivers on a 230 m circle and watched stop-and-go waves appear from nothing; Stern et al.
# (2018) dissipated them with one automated vehicle. `RingRoad` builds the ring from the same
# car-following models as the open road; its linear plant reuses the open chain's HDV blocks,
# closed by the wrap-around.
#
# One fact of the geometry comes first: $\frac{d}{dt}\sum_i \tilde s_i = \sum_i(\tilde v_{i-1}-\tilde v_i) = 0$.
# The total spacing is conserved whatever the laws and the control, so $A$ always has the
# eigenvalue 0 with left eigenvector $[1, 0, 1, 0, \dots]$, and no input reaches it. Every analysis
# below works on the ring reduced by that quantity (`RingPlant.reduced()`) and names the mode
# instead of calling it marginal stability.

# %%
import matplotlib.pyplot as plt
import numpy as np

from symplatoon import (
    FollowerStopper,
    PISaturation,
    RingGainController,
    RingRoad,
    SimulationConfig,
    fitted_growth_rate,
    idm,
    linear_ring_trajectories,
    mode_eigenvalues,
    ovm,
    plot_ring_spacetime,
    ring_controllability,
    ring_h2,
    ring_spectrum,
    ring_stability_chart,
    simulate_ring,
)

flow_idm = idm(v0=30.0, T=1.0, a=1.0, b=1.5, delta=4.0, s0=2.0)
flow = RingRoad(22, hdv=flow_idm, length=230.0)          # Flow's "stabilizing the ring" setting
mixed = ovm(s_min=5.0, s_max=35.0)                       # soc-ucsd/mixed-traffic: s_st = 5, s_go = 35

# %% [markdown]
# ## The linear ring, mode by mode
#
# For identical HDVs the ring is circulant: mode $k$ ($z = e^{i 2\pi k/N}$) obeys
# $\lambda^2 + (\alpha_2 - \alpha_3\bar z)\lambda + \alpha_1(1-\bar z) = 0$, an O(N) spectrum. It is
# checked against the dense eigenvalues of the reduced ring, and on Flow's ring it gives the
# published spectral abscissa +0.02346 1/s: the equilibrium at $v^* = 3.45$ m/s is unstable.

# %%
closed_form = ring_spectrum(flow)                        # a RingRoad of identical HDVs: the closed form
dense = ring_spectrum(flow.plant, method="dense")
gap = max(np.min(np.abs(dense.eigenvalues - z)) for z in closed_form.eigenvalues)
print(f"v* = {flow.equilibrium.v_eq:.4f} m/s, s* = {flow.equilibrium.s_eq:.4f} m")
print(f"{closed_form.method}: abscissa {closed_form.spectral_abscissa:+.5f} 1/s ({closed_form.verdict}); "
      f"dense: {dense.spectral_abscissa:+.5f}; largest distance between the two spectra {gap:.1e}")

lin = flow.linearizations[0]
modes = mode_eigenvalues(lin, 22)
fig, ax = plt.subplots(figsize=(5.5, 3.5), layout="constrained")
ax.scatter(modes.real.ravel(), modes.imag.ravel(), s=14, c=np.repeat(np.arange(22), 2), cmap="viridis")
ax.axvline(0.0, color="k", lw=0.6)
ax.set(xlabel="Re $\\lambda$ (1/s)", ylabel="Im $\\lambda$ (rad/s)", title="Flow's ring: the 2N modes, coloured by k")
plt.show()

# %% [markdown]
# The long-ring limit: the slowest mode tends to $-(2\pi/N)^2\,\alpha_1(\alpha_2^2-\alpha_3^2-2\alpha_1)/(2(\alpha_2-\alpha_3)^3)$,
# so the classical HDV condition $\alpha_2^2-\alpha_3^2-2\alpha_1 \ge 0$ is stability at every $N$.
# The paper's OVM at $v^* = 15$ m/s violates it: the ring is stable up to 11 vehicles only.

# %%
paper = ovm()
for n in (8, 11, 12, 40):
    spectrum = ring_spectrum(RingRoad(n, hdv=paper, v_eq=15.0))
    print(f"N = {n:3d}: abscissa {spectrum.spectral_abscissa:+.5f} 1/s  {spectrum.verdict}")

# %% [markdown]
# A stability chart over the OVM's $\alpha$ and $\beta$ for a 22-vehicle ring with a 0.3 s human
# reaction time (the quasi-polynomial roots, mode by mode): the delay shrinks the stable region.

# %%
from symplatoon import Delays  # noqa: E402

chart = ring_stability_chart(RingRoad(22, hdv=paper, v_eq=15.0), "alpha", np.linspace(0.2, 1.2, 11),
                             "beta", np.linspace(0.0, 1.5, 11), delays=Delays(hdv=0.3))
chart.plot()
plt.show()

# %% [markdown]
# ## Controllability: what one CAV can reach
#
# PBH at every eigenvalue: one CAV makes the ring controllable except the conserved total spacing
# (rank $[A, B] = 2N - 1$), hence stabilizable (Zheng, Wang et al. 2020), unless an HDV's zero
# cancels a pole ($\alpha_1 - \alpha_2\alpha_3 + \alpha_3^2 = 0$: for the OVM, $V'(s^*) = \beta$).

# %%
one_cav = RingRoad(8, (3,), hdv=mixed, s_eq=20.0)
control = ring_controllability(one_cav.plant)
print(f"rank [A, B] = {control.rank_at_zero} of {control.n_states}, stabilizable: {control.stabilizable}")
for mode in control.modes:
    print(f"  uncontrollable: {mode.name} (lambda = {mode.eigenvalue:.3g})")

# %% [markdown]
# ## The H2-optimal ring controller: SDP and reduced Riccati
#
# mixed-traffic's design: $\min \operatorname{tr}(QX) + \operatorname{tr}(RY)$ subject to
# $AX - BZ + (AX - BZ)' + B_1B_1' \preceq 0$, $X \succeq \epsilon I$, $[[Y, Z], [Z', X]] \succeq 0$,
# $K = ZX^{-1}$. The Riccati equation of the full ring fails on the uncontrollable zero mode; on the
# reduced ring it solves, and gives the same optimum (the SDP's $X \succeq 10^{-5} I$ lifts it by
# about $10^{-6}$). The published objectives: 0.434760 for two CAVs 4 apart, 0.451178 adjacent.

# %%
for cavs in ((3, 7), (6, 7)):
    plant = RingRoad(8, cavs, hdv=mixed, s_eq=20.0).plant
    riccati, sdp = ring_h2(plant), ring_h2(plant, method="sdp")
    print(f"CAVs {cavs}: Riccati {riccati.objective:.6f}, SDP optimum {sdp.sdp_objective:.6f} "
          f"(its gain's closed loop {sdp.objective:.6f}), closed-loop abscissa {riccati.closed_loop_spectral_abscissa:+.4f}")

# %% [markdown]
# ## Where to put the CAVs: the formation study
#
# For $k$ CAVs on a ring of $N$, the H2 objective of the uniform placement, the platoon (adjacent
# CAVs) and the best placement (exhaustive search modulo rotation). With mixed-traffic's default
# drivers the uniform formation wins; with very responsive drivers ($\alpha = \beta = 1.5$) the
# platoon does (their Fig. "optimal formation" regions, matched at all 1024 of their grid points in
# the test suite). A communication range restricts each CAV to the vehicles within $r$ positions
# (sparsity invariance: a sufficient method, so its objective sits above the optimum).

# %%
from symplatoon import formation_study, structured_ring_h2  # noqa: E402

for drivers in (mixed, ovm(alpha=1.5, beta=1.5, s_min=5.0, s_max=35.0)):
    study = formation_study(RingRoad(12, hdv=drivers, s_eq=20.0), 2)
    print(f"alpha = {drivers.values['alpha']}, beta = {drivers.values['beta']}:")
    print(study.table(), "\n")

from symplatoon import AnalysisError  # noqa: E402

plant = RingRoad(8, (3, 7), hdv=mixed, s_eq=20.0).plant
print(f"unstructured optimum {ring_h2(plant).objective:.6f}")
for r in (1, 2, 3, 4):
    try:
        structured = structured_ring_h2(plant, r)
    except AnalysisError:  # sparsity invariance is only sufficient: no certificate for this range
        print(f"communication range {r}: no block-diagonal certificate (the method is only sufficient)")
        continue
    print(f"communication range {r}: objective {structured.objective:.6f}, "
          f"nonzero gains {int((structured.K != 0).sum())} of {structured.K.size}")

# %% [markdown]
# ## Sugiyama's waves, and one CAV dissipating them
#
# Flow's ring from a 1 m/s kick on vehicle 0: the unstable equilibrium grows into stop-and-go
# waves (the velocity standard deviation saturates near 3 m/s). Then the same ring with vehicle 0
# automated from $t = 300$ s on: Stern et al.'s FollowerStopper (their published parameters, the
# command speed $U = 3$ m/s, below $v^*$) and the H2 gain under the additive law.

# %%
config = SimulationConfig(duration=600.0, dt=0.1, record=True, record_every=5)
humans = simulate_ring(flow, initial_perturbation=1.0, config=config)
cav_ring = RingRoad(22, (0,), hdv=flow_idm, length=230.0)
stopper = simulate_ring(cav_ring, FollowerStopper(desired_velocity=3.0, t_on=300.0),
                        initial_perturbation=1.0, config=config)
add_ring = RingRoad(22, (0,), hdv=flow_idm, length=230.0, cav_law="add")
gain = simulate_ring(add_ring, RingGainController(ring_h2(add_ring.plant).K, t_on=300.0),
                     initial_perturbation=1.0, config=config)
fig, axes = plt.subplots(1, 3, figsize=(13, 3.8), layout="constrained", sharey=True)
for ax, result, title in zip(axes, (humans, stopper, gain), ("22 humans", "FollowerStopper on at 300 s",
                                                               "H2 gain (add) on at 300 s")):
    plot_ring_spacetime(result, ax=ax, title=title, vmin=0.0, vmax=8.0)
plt.show()
print(f"velocity SD samples: {humans.sd.shape[1]} (every step of dt = {config.dt} s)")
for name, result in (("humans", humans), ("FollowerStopper", stopper), ("H2 gain", gain)):
    row = result.summary()
    print(f"{name:16s} SD at 300 s {result.sd[0, round(300.0 / config.dt)]:.3f} -> at 600 s {result.sd[0, -1]:.2e} m/s, "
          f"smallest gap {row['min_gap']:.2f} m, energy {row['energy_per_km']:.0f} J/(kg km), {row['status']}")

# %% [markdown]
# PI with saturation (Stern et al.'s second controller) works when it is switched on before the
# jam saturates; inside a saturated jam its CAV's gap stays under its 4 m safe gap and it copies its
# leader (the limitation is tested in the suite).

# %%
pi = simulate_ring(cav_ring, PISaturation(t_on=150.0), initial_perturbation=1.0, config=config)
print(f"PI on at 150 s: SD {pi.sd[0, round(150.0 / config.dt)]:.3f} -> {pi.sd[0, -1]:.2e} m/s, settled at "
      f"{pi.settling_time(0.1)[0]:.0f} s, smallest gap {pi.min_gap[0]:.2f} m")

# %% [markdown]
# ## Linear vs nonlinear
#
# A $10^{-4}$ m/s kick on Flow's ring grows at the rate of the linear spectral abscissa (RK4; the
# semi-implicit Euler of the default integrator grows at its own discrete rate, 3.5 % lower at
# dt = 0.1 s), and a small kick follows the linear ring step for step.

# %%
tiny = SimulationConfig(duration=400.0, dt=0.1, integrator="rk4", record=True, record_every=10)
kick = simulate_ring(flow, initial_perturbation=1e-4, config=tiny)
rate = fitted_growth_rate(kick.t, kick.deviations(), 200.0, 380.0)
print(f"nonlinear growth rate {rate:.5f} 1/s against the linear abscissa {closed_form.spectral_abscissa:.5f} 1/s")

small = SimulationConfig(duration=100.0, dt=0.1, record=True)
nonlinear = simulate_ring(RingRoad(8, hdv=mixed, s_eq=20.0), initial_perturbation=1e-5, config=small)
x0 = np.zeros(16)
x0[1] = 1e-5
linear = linear_ring_trajectories(RingRoad(8, hdv=mixed, s_eq=20.0), x0, 0.1, 1000)
velocity_error = np.abs(nonlinear.v[:, 0, :] - nonlinear.road.equilibrium.v_eq - linear[:, 1::2]).max()
print(f"largest velocity difference, nonlinear vs linear ring: {velocity_error / 1e-5:.1e} of the kick")
