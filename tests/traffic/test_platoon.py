"""Platoon matrices against the paper's block pattern (eq. 10-14), written out independently here."""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

from symplatoon import ParameterError, Platoon, Topology, assemble, assemble_symbolic


def paper_blocks(topology, m, a1, a2, a3):
    """Eq. 11-14 literally: block lower-bidiagonal A, stacked B, H and C."""
    A1 = np.array([[0, -1], [a1, -a2]])
    A2 = np.array([[0, 1], [0, a3]])
    A3 = np.array([[0, -1], [0, 0]])
    A4 = np.array([[0, 1], [0, 0]])
    B1, B2 = np.zeros((2, 1)), np.array([[0], [1]])
    H1, H2 = np.array([[1], [a3]]), np.zeros((2, 1))
    C1, C2 = np.zeros((1, 2)), np.array([[0, 1]])
    Z = np.zeros((2, 2))
    rows = []
    for i in range(m):
        row = [Z] * m
        row[i] = A1
        if i > 0:
            row[i - 1] = A2
        rows.append(row)
    if topology is TAIL:
        rows[-1][-1], rows[-1][-2] = A3, A4
        B = np.vstack([B1] * (m - 1) + [B2])
    else:
        B = np.vstack([B2] + [B1] * (m - 1))
    H = np.vstack([H1] + [H2] * (m - 1))
    C = np.hstack([C1] * (m - 1) + [C2])
    return np.block(rows), B, H, C


TAIL, HEAD = "tail CAV (eq. 6)", "head CAV (eq. 7)"


@pytest.mark.parametrize(("family", "topology"), [(Topology.mpf, TAIL), (Topology.msl, HEAD)])
@pytest.mark.parametrize("m", range(2, 9))
def test_blocks_match_paper(family, topology, m, paper_lin):
    plant = assemble(family(m), paper_lin)
    A, B, H, C = paper_blocks(topology, m, *paper_lin.alphas)
    np.testing.assert_array_equal(plant.A, A)
    np.testing.assert_array_equal(plant.B, B)
    np.testing.assert_array_equal(plant.H, H)
    np.testing.assert_array_equal(plant.C, C)
    assert plant.A.shape == (2 * m, 2 * m) and plant.n_states == 2 * m


def by_equations(ahead, behind, law):
    """A, B, H, C of a platoon (i HDVs, the CAV, j HDVs) as the Jacobian of its written-out equations.

    Vehicle k follows k - 1 (vehicle -1 is the one ahead of the platoon, velocity v_p):
    ds_k/dt = v_{k-1} - v_k; an HDV's dv_k/dt = a1 s_k - a2 v_k + a3 v_{k-1} (eq. 5); the CAV's
    is u ("replace") or that HDV law + u ("add"). Nothing here uses the package's block pattern.
    """
    a1, a2, a3, u, vp = sp.symbols("alpha_1 alpha_2 alpha_3 u v_p", real=True)
    m = ahead + behind + 1
    s, v = sp.symbols(f"s0:{m}", real=True), sp.symbols(f"v0:{m}", real=True)
    rhs = []
    for k in range(m):
        front = vp if k == 0 else v[k - 1]
        hdv = a1 * s[k] - a2 * v[k] + a3 * front
        accel = hdv if k != ahead else (u if law == "replace" else hdv + u)
        rhs += [front - v[k], accel]
    state = [x for pair in zip(s, v) for x in pair]
    F = sp.Matrix(rhs)
    return F.jacobian(state), F.jacobian([u]), F.jacobian([vp]), sp.Matrix([[0] * (2 * m - 1) + [1]])


@pytest.mark.parametrize("law", ["replace", "add"])
@pytest.mark.parametrize(("ahead", "behind"), [(1, 0), (0, 1), (2, 1), (1, 2), (0, 3), (3, 0), (2, 2)])
def test_every_shape_matches_its_equations(ahead, behind, law, paper_lin):
    a1, a2, a3 = sp.symbols("alpha_1 alpha_2 alpha_3", real=True)
    values = dict(zip((a1, a2, a3), paper_lin.alphas))
    plant = assemble(Platoon(ahead, behind, law), paper_lin)
    for sym, num in zip(by_equations(ahead, behind, law), (plant.A, plant.B, plant.H, plant.C)):
        np.testing.assert_allclose(np.array(sym.subs(values), dtype=float), num, rtol=0, atol=1e-15)
    assert [x for x in by_equations(ahead, behind, law)] == list(assemble_symbolic(Platoon(ahead, behind, law)))


@pytest.mark.parametrize("family", [Topology.mpf, Topology.msl])
@pytest.mark.parametrize("m", [2, 3, 5])
def test_symbolic_matrices_match_numeric(family, m, paper_lin):
    A, B, H, C = assemble_symbolic(family(m))
    a1, a2, a3 = sp.symbols("alpha_1 alpha_2 alpha_3", real=True)
    values = dict(zip((a1, a2, a3), paper_lin.alphas))
    plant = assemble(family(m), paper_lin)
    for sym, num in ((A, plant.A), (B, plant.B), (H, plant.H), (C, plant.C)):
        np.testing.assert_allclose(np.array(sym.subs(values), dtype=float), num, rtol=0, atol=1e-15)


def test_mpf_hdvs_are_uncontrollable(paper_lin):
    import control

    plant = assemble(Topology.mpf(4), paper_lin)
    assert np.linalg.matrix_rank(control.ctrb(plant.A, plant.B)) == 2  # only the CAV's own block
    msl = assemble(Topology.msl(4), paper_lin)
    assert np.linalg.matrix_rank(control.ctrb(msl.A, msl.B)) == 8


def test_export_to_python_control(paper_lin):
    plant = assemble(Topology.msl(3), paper_lin)
    sys = plant.to_control()
    np.testing.assert_array_equal(sys.A, plant.A)
    np.testing.assert_array_equal(sys.B, np.hstack([plant.B, plant.H]))
    K = np.ones((1, 6))
    closed = plant.to_control(K)
    np.testing.assert_array_equal(closed.A, plant.A - plant.B @ K)


def test_bad_arguments(paper_lin):
    with pytest.raises(ParameterError, match="M must be >= 2; got 1"):
        assemble(Topology.mpf(1), paper_lin)
    with pytest.raises(ParameterError, match="Platoon or a Topology"):
        assemble("MPF", paper_lin)
    with pytest.raises(ParameterError, match="forms no mixed platoon"):
        assemble(Topology.cacc(), paper_lin)
    with pytest.raises(ParameterError, match="cav_law"):
        assemble(Platoon(1, 0, "mix"), paper_lin)
    with pytest.raises(ParameterError, match="Linearization"):
        assemble(Topology.mpf(3), (1.0, 2.0, 3.0))
    with pytest.raises(ParameterError, match=r"shape \(1, 6\)"):
        assemble(Topology.mpf(3), paper_lin).closed_loop_matrix(np.ones(4))
