"""Charts of the critical penetration rate against a delay (symplatoon.criterion.delay_charts)."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from symplatoon import Topology
from symplatoon.criterion.delay_charts import CriticalRateChart, critical_rate_chart
from symplatoon.errors import ParameterError
from symplatoon.setup import TrafficSetup
from symplatoon.traffic.delays import Delays
from symplatoon.criterion.stability import StringStabilityAnalysis, critical_penetration

TOPOLOGIES = [Topology.mpf(4), Topology.mpf(6), Topology.msl(4), Topology.msl(6), Topology.cacc()]


@pytest.fixture(scope="module")
def chart():
    return critical_rate_chart(TOPOLOGIES, [0.0, 0.45])


@pytest.mark.slow
def test_zero_delay_reproduces_critical_penetration_exactly(chart):
    for topology in TOPOLOGIES:
        direct = critical_penetration(topology)
        charted = chart.result(topology, 0.0)
        assert charted.critical == direct.critical  # bit for bit
        assert charted == direct  # and every other field of the result
    assert round(chart.rate(Topology.msl(4), 0.0), 4) == 0.2254
    assert chart.hdv_abscissa[0] == pytest.approx(-0.75)


def test_a_delayed_value_equals_an_independent_direct_call(chart):
    # the chart answers MSL(4) from MSL(6)'s analysis with spectra shared by every family
    setup = TrafficSetup(delays=Delays(hdv=0.45))
    for topology in (Topology.msl(4), Topology.mpf(4), Topology.cacc()):
        direct = StringStabilityAnalysis(topology, setup).critical_penetration()
        assert chart.rate(topology, 0.45) == pytest.approx(direct.critical, abs=1e-12)
        assert chart.result(topology, 0.45).reason == direct.reason
    assert chart.rate(Topology.msl(4), 0.45) > chart.rate(Topology.mpf(4), 0.45)  # the advantage is gone


def test_the_communication_delay_and_the_other_delays_of_the_setup():
    setup = TrafficSetup(delays=Delays(hdv=0.2))
    chart = critical_rate_chart([Topology.mpf(4)], [0.3], setup, which="cav")
    direct = critical_penetration(Topology.mpf(4), TrafficSetup(delays=Delays(hdv=0.2, cav=0.3)))
    assert chart.rate(Topology.mpf(4), 0.3) == pytest.approx(direct.critical, abs=1e-12)
    assert chart.which == "cav"


@pytest.mark.slow
def test_advantage_lost_at(chart):
    assert chart.advantage_lost_at(4) == 0.45
    assert chart.advantage_lost_at(6) == 0.45
    assert critical_rate_chart([Topology.mpf(4), Topology.msl(4)], [0.0, 0.2]).advantage_lost_at(4) is None
    with pytest.raises(ParameterError, match="not in this chart"):
        chart.advantage_lost_at(8)


def test_an_unstable_hdv_is_reported_not_hidden():
    # past tau ~ 0.744 s the OVM HDV itself is not internally stable: only p = 1 is stable
    chart = critical_rate_chart([Topology.mpf(4)], [0.8])
    result = chart.result(Topology.mpf(4), 0.8)
    assert chart.hdv_abscissa[0] > 0.0
    assert result.critical == 1.0 and "hdv" in result.unstable_subsystems
    assert "the independent HDV is not internally stable" in result.reason


def test_result_types(chart):
    assert isinstance(chart, CriticalRateChart)
    with pytest.raises(dataclasses.FrozenInstanceError):
        chart.which = "cav"  # type: ignore[misc]
    assert chart.taus == (0.0, 0.45) and chart.topologies == tuple(TOPOLOGIES)
    assert len(chart.rates) == len(TOPOLOGIES) and all(len(row) == 2 for row in chart.rates)
    data = json.loads(json.dumps(chart.to_dict()))
    assert len(data["rows"]) == 10 and data["rows"][0]["critical_penetration"] == chart.rates[0][0]
    frame = chart.to_frame()
    assert frame.shape[0] == 10 and set(frame["tau"]) == {0.0, 0.45}
    assert frame.loc[frame["label"] == "MSL (M = 4)", "critical_penetration"].tolist() == list(chart.rates[2])


def test_the_grid_is_sorted_and_deduplicated():
    chart = critical_rate_chart([Topology.cacc(), Topology.cacc()], np.array([0.3, 0.0, 0.3]))
    assert chart.taus == (0.0, 0.3) and chart.topologies == (Topology.cacc(),)


def test_plot(chart):
    import matplotlib

    matplotlib.use("Agg")
    ax = chart.plot()
    assert [line.get_label() for line in ax.get_lines()] == [t.label for t in TOPOLOGIES]
    assert "tau" in ax.get_xlabel()
    matplotlib.pyplot.close(ax.figure)


@pytest.mark.parametrize("taus, match", [
    ([-0.1], "tau must be >= 0"),
    ([float("nan")], "tau must be finite"),
    ([float("inf")], "tau must be finite"),
    (["0.5"], "tau must be a real number"),
    ([True], "tau must be a real number"),
    ([], "at least one delay"),
    (0.5, "taus must be a sequence"),
    ("0.5", "taus must be a sequence"),
])
def test_bad_delays_are_refused(taus, match):
    with pytest.raises(ParameterError, match=match):
        critical_rate_chart([Topology.mpf(4)], taus)


@pytest.mark.parametrize("kwargs, match", [
    ({"topologies": []}, "non-empty sequence"),
    ({"topologies": Topology.mpf(4)}, "non-empty sequence"),
    ({"topologies": ["MPF"]}, "Topology objects"),
    ({"which": "driver"}, "which must be one of"),
    ({"setup": "paper"}, "setup must be a TrafficSetup"),
    ({"resolution": 0.0}, "resolution must be > 0"),
])
def test_bad_arguments_are_refused(kwargs, match):
    arguments = {"topologies": [Topology.mpf(4)], "taus": [0.0], **kwargs}
    with pytest.raises(ParameterError, match=match):
        critical_rate_chart(**arguments)


def test_lookups_off_the_chart_are_refused(chart):
    with pytest.raises(ParameterError, match="not on the chart's grid"):
        chart.rate(Topology.mpf(4), 0.3)
    with pytest.raises(ParameterError, match="tau must be >= 0"):
        chart.rate(Topology.mpf(4), -1.0)
    with pytest.raises(ParameterError, match="not in this chart"):
        chart.rate(Topology.mpf(8), 0.0)
