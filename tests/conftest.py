"""Shared fixtures: the paper's linearization and setup, built once per session."""

from __future__ import annotations

import matplotlib
import pytest

matplotlib.use("Agg")

from symplatoon import TrafficSetup, ovm  # noqa: E402


@pytest.fixture(scope="session")
def paper_lin():
    """OVM at v* = 15 m/s with Table I parameters."""
    return ovm().linearize(15.0)


@pytest.fixture(scope="session")
def paper_setup():
    """The paper's setup (Table I, v* = 15 m/s, N = 1000, LQR with Q = I, R = 1)."""
    return TrafficSetup()
