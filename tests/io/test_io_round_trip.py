"""The lockstep round trip and the hop trace: every period accounted, hops that add up."""

from __future__ import annotations

import numpy as np
import pytest
from io_peer import needs_multicast

from hil_bench.bench.round_trip import HOPS, format_round_trip, measure_round_trip
from hil_bench.runner.hop_trace import HOPS as PERIOD_HOPS
from hil_bench.runner.hop_trace import POINTS, HopTrace, hop_table


def _check(result, periods):
    assert result["periods"] == periods
    assert result["answered"] == periods  # the echo answers every period; none is lost
    rows = {r["hop"]: r for r in result["hops"]}
    assert list(rows) == [*HOPS, "round trip"]
    # the hops partition the round trip, period by period: their means add up to its mean
    total = sum(rows[h]["mean_us"] for h in HOPS)
    assert total == pytest.approx(rows["round trip"]["mean_us"], rel=1e-9)
    assert 0 < rows["round trip"]["p50_us"] <= rows["round trip"]["p99_us"]
    assert result["link"] in format_round_trip([result])


def test_lockstep_round_trip_over_zenoh():
    _check(measure_round_trip("zenoh", 200), 200)


@needs_multicast
def test_lockstep_round_trip_over_udp_multicast():
    _check(measure_round_trip("can", 200), 200)


def test_hop_table_joins_the_two_traces_by_period(tmp_path):
    """Instants made up by hand: period k starts at k ms, and its hop i (but the last, which
    ends at the next period's start) lasts (i + 1) * 10 + k µs."""
    traces = {"plant": HopTrace("plant"), "ecu": HopTrace("ecu")}
    for k in range(6):
        t = 1_000_000 * k
        for i, (node, name, _) in enumerate(POINTS):
            if k < 5 or i == 0:  # period 5 only starts (it closes period 4)
                traces[node].points[name][k] = t
            t += ((i + 1) * 10 + k) * 1000
    del traces["plant"].points["command_rx"][2]  # period 2 never got its command: left out
    for trace in traces.values():
        trace.save(tmp_path)
    rows = hop_table(tmp_path)
    assert rows is not None
    by_hop = {r["hop"]: r for r in rows}
    assert list(by_hop) == [*PERIOD_HOPS, "period"]
    assert by_hop["period"]["periods"] == 4
    kept = np.array([0, 1, 3, 4])
    for i, hop in enumerate(PERIOD_HOPS[:-1]):
        assert by_hop[hop]["mean_us"] == pytest.approx(((i + 1) * 10 + kept).mean())
    n = len(PERIOD_HOPS) - 1
    last = 1000 - sum((i + 1) * 10 for i in range(n)) - n * kept
    assert by_hop[PERIOD_HOPS[-1]]["mean_us"] == pytest.approx(last.mean())
    assert by_hop["period"]["p50_us"] == pytest.approx(1000.0)
    assert hop_table(tmp_path / "nothing") is None
