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
# # 1. Car-following models: equilibrium and linearization
#
# A human-driven vehicle (HDV) follows an acceleration law $\dot v = f(s, \Delta s, v)$ in its
# gap $s$, the velocity difference $\Delta s = v_{i-1} - v_i$ and its own velocity $v$.
# Around an equilibrium $(s^*, 0, v^*)$ the paper (eq. 4-5) linearizes it as
#
# $$\dot{\tilde v}_i = \alpha_1 \tilde s_i - \alpha_2 \tilde v_i + \alpha_3 \tilde v_{i-1},
# \qquad \alpha_1 = f_s,\quad \alpha_2 = f_{\Delta s} - f_v,\quad \alpha_3 = f_{\Delta s}.$$
#
# In symplatoon a model is declared once, as a sympy expression; everything below is derived
# from that one expression. This notebook derives $s^*$ and $\alpha_1..\alpha_3$ in closed form
# for OVM and IDM, checks them against CasADi's automatic differentiation, and declares a model
# the toolkit does not ship.

# %%
import math

import sympy
from IPython.display import Math, display

import symplatoon as sp
from symplatoon import DS, S, V

v_star = sympy.Symbol("v^*", positive=True)  # the equilibrium velocity, symbolic


def show(lhs, expr):
    """Display ``lhs = expr`` as LaTeX."""
    display(Math(rf"{lhs} = {sympy.latex(expr)}"))


def numbers(model, v=None):
    """Substitution dict: the model's parameter symbols (and ``v*``) -> values, as exact rationals."""
    table = {model.symbols[name]: sympy.nsimplify(value) for name, value in model.values.items()}
    if v is not None:
        table[v_star] = v
    return table


# %% [markdown]
# ## Optimal velocity model (OVM, paper eq. 17-19)
#
# `sp.ovm()` holds the acceleration as a sympy expression with the Table I values attached.
# The optimal velocity function is a `Piecewise`: zero below $s_{min}$, a cosine in between,
# $v_{max}$ above $s_{max}$.

# %%
ovm = sp.ovm()
show(r"\dot v", ovm.acceleration)
ovm.values

# %% [markdown]
# **Equilibrium.** At $\Delta s = 0$ and $\dot v = 0$ the gap solves $V(s^*) = v^*$. Only the
# cosine branch can hold an equilibrium with $0 < v^* < v_{max}$; sympy solves it.

# %%
p = ovm.symbols
at_rest = sympy.piecewise_fold(ovm.acceleration.subs({DS: 0, V: v_star}))
cosine_branch = at_rest.args[1]  # (expression, condition) for s_min < s < s_max
show(r"\dot v|_{\Delta s = 0,\ s_{min} < s < s_{max}}", cosine_branch.expr)
s_star = [sol for sol in sympy.solve(cosine_branch.expr, S)
          if sympy.N(sol.subs(numbers(ovm, 15.0))) < ovm.values["s_max"]][0]
show("s^*", s_star)
show(r"s^*(15\,\mathrm{m/s})", s_star.subs(numbers(ovm, 15)))

# %% [markdown]
# **Coefficients.** `symbolic_alphas()` differentiates the expression and sets $\Delta s = 0$;
# `partial_derivatives()` gives the raw $(f_s, f_{\Delta s}, f_v)$. Substituting $s^*$ gives
# $\alpha_1$ as a function of the equilibrium velocity alone.

# %%
f_s, f_ds, f_v = ovm.partial_derivatives()
alpha1, alpha2, alpha3 = ovm.symbolic_alphas()
show(r"\alpha_1(s)", alpha1)
show(r"\alpha_2", alpha2)
show(r"\alpha_3", alpha3)
alpha1_at_eq = sympy.powdenest(sympy.simplify(alpha1.args[1].expr.subs(S, s_star)), force=True)  # all positive
show(r"\alpha_1(v^*)", alpha1_at_eq)

# %% [markdown]
# At the paper's $v^* = 15$ m/s this is $\alpha_1 = 0.3\pi$, $\alpha_2 = 1.5$, $\alpha_3 = 0.9$:

# %%
show(r"\alpha_1(15\,\mathrm{m/s})", sympy.simplify(alpha1_at_eq.subs(numbers(ovm, 15))))
lin = ovm.linearize(15.0)
lin

# %% [markdown]
# ## Intelligent driver model (IDM)
#
# The IDM's desired gap $s^\dagger = s_0 + vT - v\,\Delta s / (2\sqrt{ab})$ depends on $\Delta s$,
# so $\alpha_3 \neq 0$ comes from the desired gap, not from an explicit velocity-difference term.

# %%
idm = sp.idm()
show(r"\dot v", idm.acceleration)
s_star_idm = [sol for sol in sympy.solve(idm.acceleration.subs({DS: 0, V: v_star}), S)
              if sympy.N(sol.subs(numbers(idm, 15.0))) > 0][0]
show("s^*", s_star_idm)
for name, expr in zip((r"\alpha_1", r"\alpha_2", r"\alpha_3"), idm.symbolic_alphas()):
    show(name, expr)

# %% [markdown]
# ## Two independent routes to the same numbers
#
# `linearize(v, backend="sympy")` evaluates the exact symbolic derivatives;
# `backend="casadi"` translates the same expression into a CasADi graph and differentiates it
# by automatic differentiation. They agree to rounding, for OVM (through its `Piecewise`) and IDM,
# at several speeds, and both agree with the closed forms derived above.

# %%
rows = []
for model, closed_form_s in ((ovm, s_star), (idm, s_star_idm)):
    for v in (5.0, 15.0, 25.0):
        exact = model.linearize(v, backend="sympy")
        ad = model.linearize(v, backend="casadi")
        s_closed = float(closed_form_s.subs(numbers(model, v)))
        rows.append((model.name, v, exact.s_eq, abs(exact.s_eq - s_closed),
                     max(abs(x - y) for x, y in zip(exact.alphas, ad.alphas))))
print(f"{'model':>5} {'v*':>5} {'s*':>9} {'|s* - closed form|':>19} {'max |sympy - casadi|':>21}")
for name, v, s_eq, ds_closed, d_alpha in rows:
    print(f"{name:>5} {v:5.1f} {s_eq:9.4f} {ds_closed:19.1e} {d_alpha:21.1e}")
assert max(r[3] for r in rows) < 1e-9 and max(r[4] for r in rows) < 1e-10

# %% [markdown]
# The OVM at Table I is *not* string stable on its own: the closed-form HDV criterion
# $\alpha_2^2 - \alpha_3^2 - 2\alpha_1 \ge 0$ (derived in notebook 03) fails, which is why CAVs
# are needed at all.

# %%
print(f"OVM: alpha2^2 - alpha3^2 - 2 alpha1 = {lin.hdv_stability_margin:.4f}  (stable: {lin.is_string_stable})")
print(f"IDM: alpha2^2 - alpha3^2 - 2 alpha1 = {idm.linearize(15.0).hdv_stability_margin:.4f}")

# %% [markdown]
# ## A model the toolkit does not ship: full velocity difference (FVD)
#
# Jiang, Wu and Zhu's FVD model, $\dot v = \kappa\,(V(s) - v) + \lambda\,\Delta s$, here with
# the optimal velocity $V(s) = \tfrac{v_{max}}{2}(\tanh(s/b - s_c) + \tanh s_c)$ ($V(0) = 0$),
# in three lines: symbols, model, linearization.

# %%
kappa, lam, v_max, b, s_c = sympy.symbols("kappa lambda v_max b s_c")
fvd = sp.CarFollowingModel("FVD", kappa * (v_max / 2 * (sympy.tanh(S / b - s_c) + sympy.tanh(s_c)) - V) + lam * DS,
                           {"kappa": 0.41, "lambda": 0.5, "v_max": 30.0, "b": 8.0, "s_c": 2.0})
fvd_lin = fvd.linearize(15.0)
fvd_lin

# %% [markdown]
# The symbolic coefficients and the CasADi cross-check come for free, as does the rest of the
# toolkit (platoon matrices, LQR, the string-stability criterion) with
# `sp.TrafficSetup(hdv=fvd, v_eq=15.0)`.

# %%
for name, expr in zip((r"\alpha_1", r"\alpha_2", r"\alpha_3"), fvd.symbolic_alphas()):
    show(name, expr)
fvd_ad = fvd.linearize(15.0, backend="casadi")
print("max |sympy - casadi| =", max(abs(x - y) for x, y in zip(fvd_lin.alphas, fvd_ad.alphas)))
print(f"equilibrium found in {fvd_lin.equilibrium_method}; HDV margin {fvd_lin.hdv_stability_margin:.4f}")
assert math.isclose(fvd_lin.alpha3, 0.5) and math.isclose(fvd_lin.alpha2, 0.91)
