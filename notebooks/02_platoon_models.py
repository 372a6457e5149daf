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
# # 2. Mixed-platoon models: MPF and MSL
#
# A mixed platoon of size $m$ holds one CAV and $m - 1$ HDVs. Its state stacks the per-vehicle
# errors $[\tilde s_i, \tilde v_i]$ front to back (eq. 8-9) and obeys
#
# $$\dot x = A x + B u + H \tilde v_p, \qquad y = C x,$$
#
# where $u$ is the CAV's control, $\tilde v_p$ the velocity of the vehicle ahead of the platoon
# and $y$ the velocity of its last vehicle (eq. 10-14).
#
# * **MPF** ("looking ahead"): the CAV is the *tail* and $\dot v = u$.
# * **MSL** ("looking behind"): the CAV is the *head* and keeps the HDV law plus $u$.
#
# In symplatoon both are `sp.Topology` objects: `sp.Topology.mpf(M)` lets the CAV monitor
# $M - 1$ HDVs ahead of it and replaces its law, `sp.Topology.msl(M)` lets it monitor $M - 1$
# HDVs behind it and adds to its law. This notebook writes out both for $m = 3$ with symbolic
# $\alpha$'s, shows what each CAV can control, and computes the LQR gains of the paper
# (eq. 24-28) under Bryson's rule.

# %%
import control
import numpy as np
import pandas as pd
import sympy
from IPython.display import Math, display

import symplatoon as sp
import synthesis

M = 3
mpf, msl = sp.Topology.mpf(M), sp.Topology.msl(M)  # the two paper topologies with platoons of three
lin = sp.ovm().linearize(15.0)  # Table I at v* = 15 m/s
states = [f"{q}~{i}" for i in range(1, M + 1) for q in ("s", "v")]


def show(lhs, expr):
    """Display ``lhs = expr`` as LaTeX."""
    display(Math(rf"{lhs} = {sympy.latex(expr)}"))


# %% [markdown]
# ## The block matrices of eq. 10-14
#
# `sp.assemble_symbolic(topology)` returns $A, B, H, C$ of the topology's full-size platoon
# (or of any `sp.Platoon` shape) as sympy matrices in $\alpha_1, \alpha_2, \alpha_3$ (the
# numeric `sp.assemble` uses the same block-pattern function). Every HDV row pair is
# $\dot{\tilde s}_i = \tilde v_{i-1} - \tilde v_i$,
# $\dot{\tilde v}_i = \alpha_1 \tilde s_i - \alpha_2 \tilde v_i + \alpha_3 \tilde v_{i-1}$.

# %%
A_mpf, B_mpf, H_mpf, C_mpf = sp.assemble_symbolic(mpf)
show(r"A_{MPF}", A_mpf)
show(r"\left[B_{MPF}\;H_{MPF}\right]", B_mpf.row_join(H_mpf))
show(r"C", C_mpf)

# %% [markdown]
# Under MPF the last block row is zero except for $B$: the tail CAV is a pure integrator driven by
# $u$, and nothing it does reaches the HDVs ahead of it. Under MSL the first block row keeps the
# HDV law and $u$ enters there, upstream of every HDV.

# %%
A_msl, B_msl, H_msl, C_msl = sp.assemble_symbolic(msl)
show(r"A_{MSL}", A_msl)
show(r"\left[B_{MSL}\;H_{MSL}\right]", B_msl.row_join(H_msl))

# %% [markdown]
# ## Controllability
#
# The controllability matrix $\mathcal C = [B, AB, \dots, A^{2m-1}B]$, symbolically. Under MPF
# $AB = -e_{2m-1}$ and $A^2B = 0$: only the CAV's own gap and speed are reachable, rank 2 of 6,
# for **any** $\alpha$'s.

# %%
def ctrb_symbolic(A, B):
    return sympy.Matrix.hstack(*[A**k * B for k in range(A.shape[0])])


W_mpf = ctrb_symbolic(A_mpf, B_mpf)
show(r"\mathcal C_{MPF}", W_mpf)
print("symbolic rank, MPF:", W_mpf.rank())

# %% [markdown]
# Under MSL the matrix has full rank for generic $\alpha$'s, and its determinant says exactly
# when controllability is lost:

# %%
W_msl = ctrb_symbolic(A_msl, B_msl)
det_msl = sympy.factor(W_msl.det(method="berkowitz"))
show(r"\det \mathcal C_{MSL}", det_msl)
print("a non-zero polynomial, so rank 6 for generic alphas:", det_msl != 0)

# %% [markdown]
# Either $\alpha_1 = 0$ (the HDVs ignore their gap) or $\alpha_1 - \alpha_2\alpha_3 + \alpha_3^2 = 0$.
# The second factor is the HDV transfer function $G(s) = (\alpha_3 s + \alpha_1)/(s^2 + \alpha_2 s + \alpha_1)$
# (notebook 03) with a pole cancelled by its zero $s = -\alpha_1/\alpha_3$: the denominator at
# the zero is that factor times $\alpha_1/\alpha_3^2$. At Table I it is far from zero.

# %%
a1, a2, a3 = sorted(A_msl.free_symbols, key=str)
s = sympy.Symbol("s")
show(r"\left.(s^2 + \alpha_2 s + \alpha_1)\right|_{s = -\alpha_1/\alpha_3}",
     sympy.factor((s**2 + a2 * s + a1).subs(s, -a1 / a3)))
print(f"alpha1 - alpha2 alpha3 + alpha3^2 at Table I: {lin.alpha1 - lin.alpha2 * lin.alpha3 + lin.alpha3**2:.4f}")

# %% [markdown]
# The same numerically, with `control.ctrb` at Table I:

# %%
plants = {topology: sp.assemble(topology, lin) for topology in (mpf, msl)}
for topology, plant in plants.items():
    rank = np.linalg.matrix_rank(control.ctrb(plant.A, plant.B))
    print(f"{topology.name} (platoon {plant.platoon}): rank ctrb(A, B) = {rank} of {plant.n_states}")

# %% [markdown]
# **PBH test.** A mode $\lambda$ of $A$ is uncontrollable iff $\operatorname{rank}[A - \lambda I,\ B] < n$.
# `synthesis.uncontrollable_unstable_modes` runs this test on the modes with
# $\operatorname{Re}\lambda \ge 0$ -- the ones that would make LQR impossible. For both
# topologies the list is empty: both plants are *stabilizable*, because the uncontrollable MPF
# modes are the HDVs' own, stable ones. Shifting $A$ by $\sigma I$ moves every eigenvalue into
# the right half-plane without changing which modes are controllable, so the same helper then
# lists *all* uncontrollable modes: under MPF the two HDVs' poles, roots of
# $s^2 + \alpha_2 s + \alpha_1$, each twice.

# %%
for topology, plant in plants.items():
    sigma = 1.0 + np.abs(np.linalg.eigvals(plant.A)).max()
    shifted = synthesis.uncontrollable_unstable_modes(plant.A + sigma * np.eye(plant.n_states), plant.B)
    unstable = synthesis.uncontrollable_unstable_modes(plant.A, plant.B)
    print(f"{topology.name}: uncontrollable unstable modes {unstable}, "
          f"all uncontrollable modes {np.round(np.array(shifted) - sigma, 4).tolist()}")
print("roots of s^2 + alpha2 s + alpha1:", np.round(np.roots([1.0, lin.alpha2, lin.alpha1]), 4).tolist())

# %% [markdown]
# Those repeated HDV eigenvalues are *defective* (one Jordan block per distinct root), which is
# why symplatoon never evaluates transfer functions through an eigendecomposition: note how the
# computed copies of $-0.75 \pm 0.616j$ already scatter around the true value in the
# open-loop MPF matrix.

# %%
print(np.sort_complex(np.linalg.eigvals(plants[mpf].A)))

# %% [markdown]
# ## LQR gains under Bryson's rule
#
# $u = -Kx$ minimizes $\int x^\top Q x + u^\top R u\, dt$. Bryson's rule normalizes each term by its
# largest acceptable value: $Q = \operatorname{diag}(1/x_{max}^2)$, $R = 1/u_{max}^2$. The paper's
# Table I ($Q = I$, $R = 1$) is `sp.LQRDesign()`; here we also allow 2 m of spacing error and
# 2 m/s² of control. `LQRDesign.weights` gives $(Q, R)$, the same as `synthesis.bryson`, and
# `synthesis.lqr` returns the gain with the Riccati solution and its verified residual.

# %%
design = sp.LQRDesign(spacing_max=2.0, velocity_max=1.0, u_max=2.0)
rows = {}
for topology, plant in plants.items():
    Q, R = design.weights(plant)
    Q_b, R_b = synthesis.bryson(np.tile([2.0, 1.0], M), 2.0)
    assert np.array_equal(Q, Q_b) and np.array_equal(R, R_b)
    result = synthesis.lqr(plant.A, plant.B, Q, R)
    assert np.allclose(result.K, design(plant))
    rows[f"{topology.name}, Table I (Q = I, R = 1)"] = sp.LQRDesign()(plant).ravel()
    rows[f"{topology.name}, Bryson (2 m, 1 m/s, 2 m/s²)"] = result.K.ravel()
    print(f"{topology.name}: Riccati residual {result.riccati_residual:.1e}, closed-loop poles "
          f"{np.round(np.sort_complex(result.closed_loop_poles), 3).tolist()}")
pd.DataFrame(rows, index=states).T.round(4)

# %% [markdown]
# Reading the table:
#
# * The MPF CAV (vehicle 3) still feeds back the states of the HDVs ahead, although it cannot
#   influence them: they are a disturbance it can anticipate. Its closed-loop poles keep the
#   HDVs' open-loop $-0.75 \pm 0.616j$ (twice) -- LQR only places the CAV's own two poles.
# * The MSL CAV (vehicle 1) moves all six poles; its gains on the followers are what
#   "looking behind" means.
# * Doubling both the spacing bound and the control bound keeps their ratio, so the CAV's gain on
#   its own gap is unchanged; the velocity errors now weigh four times more relative to the
#   control, so the velocity gains grow.
