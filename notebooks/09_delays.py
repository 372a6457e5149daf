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
# # 9. Time delays: the delayed HDV, its roots, and the critical rate against the reaction time
#
# A driver reacts after $\tau \approx 0.5$-$1.5$ s. In Orosz's form an HDV's acceleration acts on
# its own spacing and velocity and on its predecessor's velocity, all $\tau$ seconds old, while
# the kinematics carry no delay:
#
# $$\dot{\tilde s}_i(t) = \tilde v_{i-1}(t) - \tilde v_i(t), \qquad
#   \dot{\tilde v}_i(t) = \alpha_1 \tilde s_i(t-\tau) - \alpha_2 \tilde v_i(t-\tau) + \alpha_3 \tilde v_{i-1}(t-\tau).$$
#
# This notebook derives the delayed transfer function from these equations, its magnitude and
# its low-frequency coefficient in closed form, reproduces Orosz and Molnar's range-policy
# number, checks the rightmost characteristic roots of the delayed HDV against the closed-form
# D-subdivision boundary, and draws the chart of the critical penetration rate against $\tau$
# for MPF, MSL and CACC at $M = 4, 6, 8$ (`symplatoon.criterion.delay_charts`).

# %%
# %matplotlib inline
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import sympy
from IPython.display import Math, display
from scipy.optimize import minimize_scalar

import symplatoon as sp
from symplatoon import characteristic_matrix, critical_rate_chart, delayed_car_following, winding_number

plt.rcParams["figure.dpi"] = 72  # keeps the committed notebook small

# %% [markdown]
# ## (a) The delayed transfer function, from the model equations
#
# With zero initial history the Laplace transform turns $x(t - \tau)$ into $e^{-s\tau} X(s)$.
# Solving the two transformed equations for $\tilde V_i / \tilde V_{i-1}$:

# %%
s, tau = sympy.symbols("s tau")
a1, a2, a3 = sympy.symbols("alpha1 alpha2 alpha3", positive=True)
S_i, V_i, V_p = sympy.symbols("S_i V_i V_p")
E = sympy.exp(-s * tau)
equations = [sympy.Eq(s * S_i, V_p - V_i),
             sympy.Eq(s * V_i, E * (a1 * S_i - a2 * V_i + a3 * V_p))]
solution = sympy.solve(equations, [S_i, V_i], dict=True)[0]
G = sympy.simplify(solution[V_i] / V_p)
orosz = (a3 * s + a1) * E / (s**2 + (a2 * s + a1) * E)
assert sympy.simplify(G - orosz) == 0
display(Math(r"G_{HDV}(s) = " + sympy.latex(orosz)))

# %% [markdown]
# At $\tau = 0$ it is the paper's eq. 20, $(\alpha_3 s + \alpha_1)/(s^2 + \alpha_2 s + \alpha_1)$;
# at $s = 0$ it is 1 whatever $\tau$ (DC gain 1). Multiplying by $e^{s\tau}$ gives the equivalent
# form $G = (\alpha_3 s + \alpha_1)/(s^2 e^{s\tau} + \alpha_2 s + \alpha_1)$.

# %%
assert sympy.simplify(orosz.subs(tau, 0) - (a3 * s + a1) / (s**2 + a2 * s + a1)) == 0
assert sympy.limit(orosz, s, 0) == 1

# %% [markdown]
# ## (b) $|G(j\omega)|$ and the low-frequency coefficient
#
# On $s = j\omega$ the numerator has $|\alpha_1 + j\alpha_3\omega|^2 = \alpha_1^2 + \alpha_3^2\omega^2$
# and the denominator, multiplied by the unimodular $e^{j\omega\tau}$,
# $|-\omega^2 e^{j\omega\tau} + \alpha_1 + j\alpha_2\omega|^2$:

# %%
w = sympy.symbols("omega", positive=True)
tau_r = sympy.symbols("tau", positive=True)  # a real delay, for the modulus
numerator2 = a1**2 + a3**2 * w**2
den = -w**2 * sympy.exp(sympy.I * w * tau_r) + a1 + sympy.I * a2 * w
den2 = sympy.simplify(sympy.expand(sympy.expand_complex(den * sympy.conjugate(den))))
magnitude2 = numerator2 / den2
check = sympy.lambdify((w, tau_r, a1, a2, a3), sympy.Abs(orosz.subs({s: sympy.I * w, tau: tau_r}))**2 - magnitude2)
assert abs(check(0.7, 0.6, 0.9, 1.5, 0.9)) < 1e-12
display(Math(r"|G(j\omega)|^2 = \frac{" + sympy.latex(numerator2) + "}{" + sympy.latex(den2) + "}"))

# %% [markdown]
# So $|G(j\omega)| \le 1$ iff
# $\omega^2 - 2\alpha_1\cos\omega\tau - 2\alpha_2\omega\sin\omega\tau + \alpha_2^2 - \alpha_3^2 \ge 0$:
# the delay enters only through the two trigonometric terms. Its Taylor series in $\omega$:

# %%
series = sympy.series(magnitude2, w, 0, 5).removeO()
c2 = sympy.factor(series.coeff(w, 2))
c4 = sympy.factor(series.coeff(w, 4))
display(Math(r"|G(j\omega)|^2 = 1 + " + sympy.latex(c2) + r"\,\omega^2 + c_4\,\omega^4 + O(\omega^6),"))
display(Math(r"c_4 = " + sympy.latex(c4)))
assert sympy.simplify(c2 - (a3**2 - a2**2 + 2 * a1) / a1**2) == 0
assert c2.free_symbols == {a1, a2, a3} and tau_r in c4.free_symbols

# %% [markdown]
# The low-frequency coefficient $c = (\alpha_3^2 - \alpha_2^2 + 2\alpha_1)/\alpha_1^2$ does not
# contain $\tau$: the reaction time never moves the criterion's low-frequency condition, only the
# peak at finite frequencies ($\tau$ first appears in $c_4$). The toolkit's delayed model
# (`DelayedStateSpace`: batched solves of $(j\omega I - \sum_k A_k e^{-j\omega\tau_k})$, no Pade)
# agrees with the closed form, and its Taylor coefficients at $s = 0$ give the same $c$:

# %%
lin = sp.ovm().linearize(15.0)
values = dict(zip((a1, a2, a3), lin.alphas))
omega = np.logspace(-3, 1, 400)
for delay in (0.3, 0.6, 1.0):
    model = delayed_car_following(lin, delay)
    closed = sympy.lambdify(w, sympy.sqrt(magnitude2.subs({**values, tau_r: delay})), "numpy")(omega)
    assert np.max(np.abs(np.abs(model.frequency_response(omega)) - closed)) < 1e-12
    assert abs(model.low_frequency_coefficient - float(c2.subs(values))) < 1e-12
print(f"OVM at v* = 15 m/s: c = {float(c2.subs(values)):+.6f} for every tau (positive: string unstable alone)")

# %% [markdown]
# ## (c) Orosz's range-policy HDV: peak 1.09506 at 0.4153 rad/s
#
# $\dot v = \alpha(V(h) - v) + \beta\,\Delta\dot s$ with $V(h) = \kappa(h - h_{st})$ in its linear
# part gives $\alpha_1 = \alpha\kappa$, $\alpha_2 = \alpha + \beta$, $\alpha_3 = \beta$. With
# $\kappa = 0.6$, $\alpha = 0.4$, $\beta = 0.25$ and $\tau = 0.6$ s (Orosz and Molnar's example):

# %%
policy = sp.models.range_policy(alpha=0.4, beta=0.25, kappa=0.6).linearize(15.0)
G_range = delayed_car_following(policy, 0.6)
grid = np.linspace(0.01, 3.0, 30000)
start = grid[np.argmax(np.abs(G_range.frequency_response(grid)))]
best = minimize_scalar(lambda x: -abs(G_range.frequency_response([x])[0]), bounds=(start - 1e-3, start + 1e-3),
                       method="bounded", options={"xatol": 1e-10})
peak, peak_frequency = -best.fun, best.x
print(f"alphas = {[round(a, 12) for a in policy.alphas]}; peak |G| = {peak:.6f} at {peak_frequency:.5f} rad/s; "
      f"internally stable: {G_range.is_internally_stable}")
assert round(peak, 5) == 1.09506 and round(peak_frequency, 4) == 0.4153
delay_free_peak = np.abs(G_range.delay_free.frequency_response(grid)).max()
print(f"the same HDV without the delay peaks at {delay_free_peak:.6f}")

fig, ax = plt.subplots(figsize=(6, 3.5), layout="constrained")
for delay in (0.0, 0.3, 0.6, 0.9):
    model = delayed_car_following(policy, delay) if delay else G_range.delay_free
    ax.semilogx(grid, 20 * np.log10(np.abs(model.frequency_response(grid))), label=f"tau = {delay} s")
ax.axhline(0.0, color="0.5", lw=0.8)
ax.plot(peak_frequency, 20 * np.log10(peak), "k.", ms=8)
ax.set(xlabel="omega, rad/s", ylabel="|G_HDV| (dB)", title="range-policy HDV (kappa 0.6, alpha 0.4, beta 0.25)",
       xlim=(0.01, 3.0), ylim=(-30, 6))
ax.grid(True, alpha=0.3)
ax.legend(fontsize=8);

# %% [markdown]
# ## (d) Rightmost roots of the delayed HDV and the D-subdivision boundary
#
# The characteristic quasi-polynomial is $p(s) = s^2 + (\alpha_2 s + \alpha_1)e^{-s\tau}$
# (the determinant of $sI - \sum_k A_k e^{-s\tau_k}$). Roots can only cross the imaginary axis
# at $s = j\omega$ with $(\alpha_1 + j\alpha_2\omega)e^{-j\omega\tau} = \omega^2$: the modulus gives
# $\omega^4 = \alpha_1^2 + \alpha_2^2\omega^2$, the phase $\omega\tau = \arg(\alpha_1 + j\alpha_2\omega) + 2\pi k$.
# For the OVM HDV (the paper's Table I at v* = 15 m/s) the first crossing, where it stops being
# internally stable, is at

# %%
A1, A2, _ = lin.alphas
omega_star = np.sqrt((A2**2 + np.sqrt(A2**4 + 4 * A1**2)) / 2)
tau_star = np.arctan2(A2 * omega_star, A1) / omega_star
print(f"omega* = {omega_star:.10f} rad/s, tau* = {tau_star:.10f} s")

root = delayed_car_following(lin, tau_star).rightmost_roots()[0]
print(f"rightmost root at tau*: {root.real:+.2e} + {root.imag:.10f} j")
assert abs(root.real) < 1e-8 and abs(root.imag - omega_star) < 1e-8

# %% [markdown]
# The toolkit finds the roots by a Chebyshev collocation of the delay system's infinitesimal
# generator, refined by Newton's method; at $\tau^*$ its rightmost pair sits on the boundary to
# 1e-8. Two more checks: the roots zero the characteristic function, and past $\tau^*$ the
# argument principle counts exactly one pair in the right half plane.

# %%
rows = []
for delay in (0.3, 0.6, tau_star - 0.01, tau_star + 0.01, 0.8, 1.2):
    model = delayed_car_following(lin, delay)
    terms = [(d, A) for d, A, _ in model.terms]
    r = model.rightmost_roots()[0]
    residual = abs(np.linalg.det(characteristic_matrix(terms, np.array([r]))[0]))
    right = winding_number(terms, real=(1e-9, 5.0), imag=(-60.0, 60.0))
    rows.append({"tau (s)": round(delay, 4), "rightmost root": f"{r.real:+.5f} {r.imag:+.5f}j",
                 "|p(root)|": f"{residual:.1e}", "roots with Re > 0 (argument principle)": right})
    assert residual < 1e-10 and right == (2 if delay > tau_star else 0)
display(pd.DataFrame(rows))

taus = np.linspace(0.0, 1.2, 61)
abscissa = [delayed_car_following(lin, t).spectral_abscissa for t in taus]
fig, ax = plt.subplots(figsize=(6, 3.2), layout="constrained")
ax.plot(taus, abscissa, "k.-", ms=3)
ax.axhline(0.0, color="0.5", lw=0.8)
ax.axvline(tau_star, color="tab:red", ls="--", label=f"tau* = {tau_star:.4f} s (D-subdivision)")
ax.set(xlabel="tau, s", ylabel="max Re(root)", title="OVM HDV (v* = 15 m/s): rightmost root against tau")
ax.grid(True, alpha=0.3)
ax.legend(fontsize=8);

# %% [markdown]
# Without delay the rightmost roots of $s^2 + 1.5 s + 0.3\pi$ are $-0.75 \pm 0.62j$; the delay
# first pushes them left, then right, across the axis at $\tau^* = 0.744$ s.

# %% [markdown]
# ## (e) The chart: critical penetration rate against the reaction time
#
# `critical_rate_chart` computes the strict critical rate of each topology at each $\tau$ (the
# paper's setup, LQR designed once on the delay-free model, $\sigma = 0$). At each $\tau$ the
# sub-system spectra are computed once for all topologies, and one analysis per family answers
# every $M$. Here on a 0.1 s grid with a 26-rate scan before each bisection (the README's figure
# uses 25 delays and the default 101-rate scan, 16 s on a quiet machine; the rates agree to the
# last digit at the common delays):

# %%
topologies = [sp.Topology.mpf(m) for m in (4, 6, 8)] + [sp.Topology.msl(m) for m in (4, 6, 8)] + [sp.Topology.cacc()]
chart = critical_rate_chart(topologies, [round(0.1 * k, 1) for k in range(13)], scan=26)
table = chart.to_frame().pivot(index="tau", columns="label", values="critical_penetration")
print(f"{len(topologies)} topologies x {len(chart.taus)} delays in {chart.seconds:.1f} s")
display(table[[t.label for t in topologies]].round(4))

# %%
fig, ax = plt.subplots(figsize=(7, 4.5), layout="constrained")
chart.plot(ax)
ax.axvline(tau_star, color="0.4", lw=0.8, ls="--")
ax.set_title("critical penetration rate against tau (OVM HDVs, LQR, N = 1000)", fontsize=10);

# %%
lost = {m: chart.advantage_lost_at(m) for m in (4, 6, 8)}
print("smallest tau on the grid where MSL(M) is no longer below MPF(M):", lost)
assert lost == {4: 0.5, 6: 0.4, 8: 0.4}
assert round(chart.rate(sp.Topology.msl(4), 0.0), 4) == 0.2254 and round(chart.rate(sp.Topology.mpf(4), 0.0), 4) == 0.3427
assert round(chart.rate(sp.Topology.msl(4), 0.4), 4) == 0.3266
assert all(chart.rate(t, 0.5) == chart.rate(t, 0.0) for t in topologies if t.name != "MSL")
hdv_unstable = [t for t, a in zip(chart.taus, chart.hdv_abscissa) if a >= 0.0]
assert min(hdv_unstable) == 0.8 and 0.7 < tau_star < 0.8
assert all(chart.rate(t, 0.8) == 1.0 for t in topologies)
print(chart.result(sp.Topology.mpf(4), 0.8).reason[:110], "...")

# %% [markdown]
# What the chart says (OVM HDVs, v* = 15 m/s, LQR with Q = I, R = 1):
#
# - **Small reaction times leave MSL ahead**: up to 0.3 s MSL's rate grows slowly (M = 4: 0.225 -> 0.260) and stays far below MPF's, which does not move at
#   all: MPF and CACC are bound by the low-frequency coefficient, which (b) showed to be
#   independent of $\tau$.
# - **MSL's advantage disappears** at 0.35-0.4 s for M = 6 and 8 and at 0.4-0.45 s for M = 4
#   (the README's 0.05 s grid; on this 0.1 s grid `advantage_lost_at` reads 0.4, 0.4 and 0.5).
#   The CAV of an MSL platoon keeps the human-like base law, delayed by $\tau$, and adds its
#   feedback to it; the larger M, the sooner the platoon's own peak outgrows what its CAV
#   removes. From 0.55 s the MSL platoons are not even internally stable, and only p = 1 (every
#   vehicle a CAV running CACC) is stable.
# - **Beyond $\tau^* = 0.7445$ s the HDV itself is not internally stable** (shaded): no flow with
#   independent HDVs is stable, and the criterion says so instead of reading magnitudes: the
#   critical rate is 1.0 for every topology, with a reason naming the independent HDV and the
#   platoons that contain it. Those 1.0 values mean "only without HDVs", not a rate.
