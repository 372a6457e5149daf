"""The evaluation's fast paths (one row, the guessed second zoom, the kept refinement rows, the verdict-only
refinement) against the zoom written out from its definition and against the general loop over many rows."""

from __future__ import annotations

import numpy as np
import pytest

from symplatoon import StringStabilityAnalysis, Topology, TrafficSetup
from symplatoon.criterion.spectra import DB_PER_NEPER, SubsystemSpectra
from symplatoon.errors import ParameterError
from symplatoon.models import CarFollowingModel, S, V

RATES = np.linspace(0.05, 0.95, 19)
TOPOLOGIES = [Topology.msl(8), Topology.mpf(8), Topology.lcc(1, 2, "add"), Topology.cacc()]


def _rows(analysis, mps):
    n = analysis.setup.n_vehicles
    return analysis.spectra.weight_matrix([analysis.weights(p, mps).table(n) for p in RATES])


def _zoom_by_definition(spectra: SubsystemSpectra, row: np.ndarray):
    """The two zooms of FrequencyGrid (16, 2) around the grid peak, every point evaluated afresh."""
    magnitude = DB_PER_NEPER * row @ spectra.logs
    i = int(np.argmax(magnitude))
    logw = np.log10(spectra.omega)
    low, high = logw[i - 1], logw[i + 1]
    points, values = [], []
    for _ in range(2):
        w = 10.0 ** (low + (high - low) * np.linspace(0.0, 1.0, 33))
        v = DB_PER_NEPER * row @ spectra.log_magnitudes(w)
        points.append(w)
        values.append(v)
        best, step = np.log10(w[np.argmax(v)]), (high - low) / 32
        low, high = best - step, best + step
    return np.concatenate(points), np.concatenate(values)


@pytest.mark.parametrize("topology", TOPOLOGIES, ids=lambda t: t.label)
def test_one_row_matches_the_zoom_by_definition_and_the_loop_over_rows(topology):
    analysis = StringStabilityAnalysis(topology)
    refined = 0
    for mps in ([4, None] if topology.name in ("MSL", "MPF") else [None]):
        rows = _rows(analysis, mps)
        together = analysis.spectra.evaluate(rows)  # the general loop over all rows
        for r, row in enumerate(rows):
            alone = analysis.spectra.evaluate(row[None])
            for name in ("peak_db", "peak_frequency", "low_frequency_coefficient"):
                assert getattr(alone, name)[0] == pytest.approx(getattr(together, name)[r], rel=1e-12, abs=1e-12)
            assert alone.string_stable[0] == together.string_stable[r]
            assert np.allclose(alone.local_db[0], together.local_db[r], rtol=0, atol=1e-9, equal_nan=True)
            if not np.isnan(alone.local_omega[0]).all():
                refined += 1
                points, values = _zoom_by_definition(analysis.spectra, row)
                assert np.allclose(alone.local_omega[0], points, rtol=1e-14, atol=0)
                assert np.allclose(alone.local_db[0], values, rtol=0, atol=1e-9)
                grid_peak = float((DB_PER_NEPER * row @ analysis.spectra.logs).max())
                expected = max(grid_peak, float(values.max()))
                assert alone.peak_db[0] == pytest.approx(expected if expected >= 0.0 else 0.0, abs=1e-9)
            again = analysis.spectra.evaluate(row[None])  # its refinement rows kept: the same numbers
            assert np.array_equal(again.local_db, alone.local_db, equal_nan=True)
    assert refined >= 3  # the zoom ran on several of these flows


@pytest.mark.parametrize("topology", TOPOLOGIES, ids=lambda t: t.label)
def test_verdict_only_refinement_gives_the_full_verdicts(topology):
    spectra = StringStabilityAnalysis(topology).spectra
    rows = _rows(StringStabilityAnalysis(topology, spectra=spectra), None)
    full, fast = spectra.evaluate(rows), spectra.evaluate(rows, refine="undecided")
    assert fast.string_stable.tolist() == full.string_stable.tolist()
    assert np.all(fast.peak_db <= full.peak_db + 1e-12)
    assert np.all(fast.peak_db >= spectra.evaluate(rows, refine=False).peak_db - 1e-12)


def test_one_row_with_an_unstable_kind_matches_the_loop():
    setup = TrafficSetup(hdv=CarFollowingModel("repelled", 1 / S - V / 10, {}))
    spectra = SubsystemSpectra(setup, ["hdv", "cav"])
    rows = np.array([[300.0, 100.0], [0.0, 250.0]])
    together = spectra.evaluate(rows)
    for r, row in enumerate(rows):
        alone = spectra.evaluate(row[None])
        assert alone.string_stable[0] == together.string_stable[r]
        assert alone.unstable_subsystems[0] == together.unstable_subsystems[r]
        assert np.array_equal(np.isnan(alone.magnitude_db[0]), np.isnan(together.magnitude_db[r]))
        assert alone.peak_db[0] == pytest.approx(together.peak_db[r], abs=1e-12, nan_ok=True)


def test_unknown_refinement_is_refused():
    spectra = SubsystemSpectra(TrafficSetup(), ["hdv"])
    with pytest.raises(ParameterError, match="refine must be"):
        spectra.evaluate(np.ones((1, 1)), refine="all")
