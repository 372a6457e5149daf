"""Fixtures of the synthesis tests."""

from __future__ import annotations

import pytest
from .synthesis_helpers import platoon_generalized


@pytest.fixture(scope="session")
def platoon_plant(paper_lin):
    """Factory ``(topology, m) -> GeneralizedPlant``."""
    return lambda topology, m: platoon_generalized(topology, m, paper_lin)
