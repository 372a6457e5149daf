"""The shipped closed-form equilibria: in sync with sympy, equal to solving the numeric law, unused for new laws."""

import math

import numpy as np
import pytest
import sympy as sp

from symplatoon.models import cacc, idm, ovm, range_policy
from symplatoon.models._equilibria import branch_key, shipped_solutions, symbolic_branches
from symplatoon.models._equilibria_build import build_table
from symplatoon.models._equilibrium_table import TABLE
from symplatoon.models.base import DS, S, V


@pytest.mark.slow
def test_table_is_what_sympy_solves_today():
    assert build_table() == TABLE


@pytest.mark.parametrize("model, velocities", [
    (ovm(), (0.5, 7.0, 15.0, 29.0)), (ovm(alpha=0.4, s_min=5.0, s_max=35.0, v_max=25.0), (3.0, 20.0)),
    (idm(), (1.0, 15.0, 29.0)), (idm(T=1.0, s0=2.0, delta=4.0), (3.4541, 20.0)),
    (cacc(), (5.0, 15.0)), (range_policy(), (5.0, 15.0)),
])
def test_shipped_solutions_give_the_equilibrium_of_the_numeric_law(model, velocities):
    branches = symbolic_branches(model.acceleration, DS, S)
    assert all(shipped_solutions(b) is not None for b in branches)
    for v in velocities:
        s_eq = model.equilibrium_spacing(v)
        # independent: sympy solves the law with the parameter values substituted, as without the table
        candidates = [complex(sol.subs(V, v)) for b in symbolic_branches(model.numeric_acceleration, DS, S)
                      for sol in sp.solve(b, S)]
        low, high = model.spacing_interval
        real = [c.real for c in candidates if abs(c.imag) < 1e-9 and low < c.real < high
                and abs(float(model._numpy_acceleration(c.real, 0.0, v))) < 1e-8]
        assert len(real) >= 1 and any(math.isclose(s_eq, r, rel_tol=1e-12) for r in real)
        assert abs(float(model._numpy_acceleration(s_eq, 0.0, v))) < 1e-9


def test_a_law_not_in_the_table_is_solved_as_before():
    from symplatoon.models import CarFollowingModel

    fvd = CarFollowingModel("FVD", "k*(v0*(tanh(s/b - sc) + tanh(sc))/2 - v) + lam*ds",
                            {"k": 0.41, "lam": 0.5, "v0": 16.8, "b": 1.0, "sc": 2.0})
    (branch,) = symbolic_branches(fvd.acceleration, DS, S)
    assert branch_key(branch) not in TABLE and shipped_solutions(branch) is None
    s_eq = fvd.equilibrium_spacing(10.0)
    assert float(np.tanh(s_eq - 2.0) + np.tanh(2.0)) == pytest.approx(2 * 10.0 / 16.8, rel=1e-12)
