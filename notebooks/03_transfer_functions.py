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
# # 3. Transfer functions of the traffic sub-systems
#
# The string-stability criterion of notebook 04 is built from one transfer function per
# sub-system, from the velocity of the vehicle ahead to the velocity of the sub-system's last
# vehicle:
#
# * an HDV (eq. 20) or a CACC CAV (eq. 23): $G(s) = \dfrac{\alpha_3 s + \alpha_1}{s^2 + \alpha_2 s + \alpha_1}$;
# * a mixed platoon under $u = -Kx$ (eq. 29): $G_m(s) = C\,(sI - (A - BK))^{-1} H$.
#
# This notebook writes them in closed form with symbolic $\alpha$'s and gains, derives the HDV
# string-stability condition, shows why every one of them has DC gain 1, and computes the
# low-frequency coefficient that decides the criterion near $\omega = 0$.

# %%
import numpy as np
import pandas as pd
import sympy
import sympy.core.random
from IPython.display import Math, display

import symplatoon as sp
# sympy.factor (Wang's algorithm) draws random evaluation points from sympy's own generator: the
# factors are unique, the run time is not (seconds to minutes). A fixed seed makes every run alike.
sympy.core.random.seed(0)

s = sympy.Symbol("s")
w = sympy.Symbol("omega", positive=True)
a1, a2, a3 = sympy.symbols("alpha_1 alpha_2 alpha_3", positive=True)
alpha = sympy.symbols("alpha_1 alpha_2 alpha_3", real=True)  # the symbols of sp.symbolic_closed_loop
HDV = s**2 + alpha[1] * s + alpha[0]  # the HDV's characteristic polynomial


def show(lhs, expr):
    """Display ``lhs = expr`` as LaTeX."""
    display(Math(rf"{lhs} = {sympy.latex(expr)}"))


def closed_form(topology):
    """``G_m(s)`` of the topology's full-size platoon: numerator factored, HDV factors
    ``s^2 + alpha2 s + alpha1`` divided out of the denominator."""
    # simplify=False: the raw adjugate / determinant ratio; the default cancels its gcd, which
    # we do not need since we factor the numerator and divide out the HDV factors ourselves
    # (factoring the whole ratio with sympy.factor is avoided: see the notebooks README).
    G, gains = sp.symbolic_closed_loop(topology, simplify=False)
    num, den = (sympy.expand(p) for p in sympy.fraction(G))
    power = 0
    while (division := sympy.div(den, HDV, s))[1] == 0:
        den, power = sympy.expand(division[0]), power + 1
    return sympy.factor(num) / (HDV**power * sympy.collect(den, s)), gains


# %% [markdown]
# ## Mixed platoons in closed form
#
# `sp.symbolic_closed_loop(topology)` builds $C\,\mathrm{adj}(sI - A + BK)\,H / \det(sI - A + BK)$
# for the topology's full-size platoon (or for any `sp.Platoon` shape), with $\alpha_1..\alpha_3$
# and $k_1..k_{2m}$ as symbols (practical for $m \le 3$). For $m = 2$, i.e. `sp.Topology.mpf(2)`
# and `sp.Topology.msl(2)`:

# %%
G2 = {topology: closed_form(topology) for topology in (sp.Topology.mpf(2), sp.Topology.msl(2))}
for topology, (G, gains) in G2.items():
    show(rf"G_{{{topology.name},2}}(s)", G)

# %% [markdown]
# For MPF and $m = 3$ the denominator contains $(s^2 + \alpha_2 s + \alpha_1)^2$ whatever the
# gains: the poles of the two HDVs ahead of the CAV are uncontrollable (notebook 02) and stay in
# the closed loop. Only the CAV's own factor depends on $K$ -- and only on its own two gains.

# %%
G3 = {topology.resized(3): closed_form(topology.resized(3)) for topology in G2}
G_msl3 = G3[sp.Topology.msl(3)][0]
show(r"G_{MPF,3}(s)", G3[sp.Topology.mpf(3)][0])
print("MSL, m = 3: numerator degree", sympy.degree(sympy.fraction(G_msl3)[0], s),
      "/ denominator degree", sympy.degree(sympy.expand(sympy.fraction(G_msl3)[1]), s))

# %% [markdown]
# The symbolic form agrees with the numeric state space (`sp.closed_loop`, evaluated by a
# Hessenberg solve per frequency) at Table I with the paper's LQR gains:

# %%
lin = sp.ovm().linearize(15.0)
omega = np.array([0.05, 0.3, 1.0, 4.0])
for topology, (G, gains) in G3.items():
    plant = sp.assemble(topology, lin)
    K = sp.LQRDesign()(plant)
    values = dict(zip(gains, K.ravel()))
    values.update(dict(zip(alpha, lin.alphas)))
    G_num = sympy.lambdify(s, G.subs(values), "numpy")
    error = np.abs(G_num(1j * omega) - sp.closed_loop(plant, K).frequency_response(omega)).max()
    print(f"{topology.name}, m = 3: max |symbolic - state space| = {error:.1e}")
    assert error < 1e-10

# %% [markdown]
# ## The HDV string-stability condition
#
# A string of identical HDVs is string stable iff $|G(j\omega)| \le 1$ for every $\omega$, i.e.
# $|D(j\omega)|^2 - |N(j\omega)|^2 \ge 0$ with $N = \alpha_3 s + \alpha_1$, $D = s^2 + \alpha_2 s + \alpha_1$:

# %%
N = a3 * s + a1
D = s**2 + a2 * s + a1
G_hdv = N / D


def squared_magnitude(p):
    value = p.subs(s, sympy.I * w)
    return sympy.expand(value * sympy.conjugate(value))


difference = sympy.collect(sympy.expand(squared_magnitude(D) - squared_magnitude(N)), w)
show(r"|D(j\omega)|^2 - |N(j\omega)|^2", difference)

# %% [markdown]
# The $\omega^4$ term always wins at high frequency, so the sign for all $\omega$ is decided by the
# $\omega^2$ coefficient: **string stable iff $\alpha_2^2 - \alpha_3^2 - 2\alpha_1 \ge 0$**. This is
# `Linearization.hdv_stability_margin`; the OVM at Table I fails it, the paper's CACC passes.

# %%
margin = difference.coeff(w, 2)
show(r"\text{margin}", margin)
for model in (sp.ovm(), sp.cacc()):
    l = model.linearize(15.0)
    by_hand = float(margin.subs({a1: l.alpha1, a2: l.alpha2, a3: l.alpha3}))
    print(f"{model.name}: margin {l.hdv_stability_margin:+.4f} (symbolic formula {by_hand:+.4f}), "
          f"string stable: {l.is_string_stable}")

# %% [markdown]
# ## Why every sub-system has DC gain 1
#
# Symbolically, $G(0) = 1$ for the HDV and for every mixed platoon, **for any gains** (wherever
# $A - BK$ is invertible):

# %%
show("G_{HDV}(0)", G_hdv.subs(s, 0))
for topology, (G, gains) in {**G2, **G3}.items():
    show(rf"G_{{{topology.name},{topology.mps}}}(0)", sympy.cancel(G.subs(s, 0)))

# %% [markdown]
# The physical reason: at a steady state every derivative vanishes, and
# $\dot{\tilde s}_i = \tilde v_{i-1} - \tilde v_i = 0$ forces every vehicle to drive at the speed
# of the one ahead -- a constant speed change of the vehicle ahead of the platoon reaches its
# tail unchanged. The controller only decides which *gaps* the vehicles settle at. Solving
# $(A - BK)\,x + H\,\tilde v_p = 0$ for an MSL platoon of two shows exactly that:

# %%
A, B, H, C = sp.assemble_symbolic(sp.Topology.msl(2))
K = sympy.Matrix([G2[sp.Topology.msl(2)][1]])
steady = sympy.simplify((A - B * K).LUsolve(-H))
show(r"x_{ss} / \tilde v_p = [\tilde s_1, \tilde v_1, \tilde s_2, \tilde v_2]^\top", steady.T)

# %% [markdown]
# ## The low-frequency coefficient
#
# Because $G(0) = 1$, $|G(j\omega)|^2 = 1 + c\,\omega^2 + O(\omega^4)$: the sign of $c$ says
# whether $|G|$ leaves 1 upwards (a string-unstable bump, however small) or downwards. With the
# Taylor coefficients $G(s) = g_0 + g_1 s + g_2 s^2 + \dots$ one gets $c = g_1^2 - 2 g_0 g_2$.
# For the HDV it is minus the margin over $\alpha_1^2$:

# %%
series = sympy.series(sympy.cancel(squared_magnitude(N) / squared_magnitude(D)), w, 0, 4).removeO()
show(r"|G_{HDV}(j\omega)|^2", sympy.collect(sympy.simplify(series), w))
taylor = sympy.series(G_hdv, s, 0, 3).removeO()
g1, g2 = taylor.coeff(s, 1), taylor.coeff(s, 2)
assert sympy.simplify(g1**2 - 2 * g2 - series.coeff(w, 2)) == 0
show("c_{HDV}", sympy.factor(series.coeff(w, 2)))

# %% [markdown]
# Numerically, `sp.closed_loop(plant, K)` gives $g_k = -C A_{cl}^{-(k+1)} H$ (`.taylor()`) and
# `.low_frequency_coefficient`; the rational form (`.transfer_function()`) and a direct evaluation of
# $(|G(j\omega)|^2 - 1)/\omega^2$ at $\omega = 10^{-3}$ agree. The OVM HDV leaves 1 upwards ($c > 0$),
# CACC and the MSL platoons leave it downwards, more so the larger the platoon; an MPF platoon
# does so only while it is short -- at $m = 4$ the chain of three uncontrolled HDVs ahead of the
# CAV already wins. Notebook 04 weighs these coefficients against each other.

# %%
rows = []
subsystems = [("HDV", lin.transfer_function()), ("CACC", sp.cacc().linearize(15.0).transfer_function())]
for topology in (sp.Topology.mpf(4), sp.Topology.msl(4)):
    for shape in topology.platoons:  # the platoon shapes of sizes m = 2, 3, 4
        plant = sp.assemble(shape, lin)
        loop = sp.closed_loop(plant, sp.LQRDesign()(plant))
        subsystems.append((f"{topology.name}, m = {shape.size} ({shape})", loop))
for label, G in subsystems:
    g = G.taylor()
    rational = G.transfer_function() if hasattr(G, "transfer_function") else G
    near_zero = (abs(complex(G.frequency_response([1e-3])[0])) ** 2 - 1.0) / 1e-6
    rows.append({"sub-system": label, "g0": g[0], "g1": g[1], "g2": g[2], "c": G.low_frequency_coefficient,
                 "c (rational form)": rational.low_frequency_coefficient, "(|G|^2 - 1)/w^2 at 1e-3": near_zero})
pd.DataFrame(rows).set_index("sub-system").round(5)
