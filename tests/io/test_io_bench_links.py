"""The link floor benchmark: two processes, every frame accounted, the bus-load table."""

from __future__ import annotations

import pytest
from io_peer import needs_multicast

from hil_bench.bench.links import bus_loads, format_result, run_links_bench


def _check_rows(rows, rate_hz, duration_s):
    """Every frame accounted for; how fast and how lossless raw UDP is are the bench's figures,
    not assertions (a shared machine may drop a datagram or fall behind)."""
    n = round(rate_hz * duration_s)
    for r in rows:
        assert r["sent"] == n and r["received"] + r["lost"] == n, r
        assert r["received"] > 0
        lat = r["latency_us"]
        assert 0 < lat["p50"] <= lat["p99"] <= lat["max"]
        assert r["throughput_hz"] > 0


def test_zenoh_paths_raw_and_link():
    result = run_links_bench(
        0.3, (500.0,), ("raw zenoh", "link zenoh"), rounds=1, round_trip_periods=0
    )
    rows = result["latency"]
    assert [r["path"] for r in rows] == ["raw zenoh", "link zenoh"]
    _check_rows(rows, 500.0, 0.3)
    assert rows[0]["link_stats"] is None
    (stats,) = rows[1]["link_stats"]  # the link's own E2E view of the same run
    assert stats["received"] >= 150 and stats["lost"] == stats["corrupt"] == 0
    assert "link zenoh" in format_result(result)


@needs_multicast
def test_udp_multicast_paths_raw_and_link():
    result = run_links_bench(0.4, (500.0,), ("raw can", "link can"), rounds=2, round_trip_periods=0)
    assert result["msgpack"] in ("C extension", "pure Python") and not result["skipped"]
    _check_rows(result["latency"], 500.0, 0.4)


def test_bus_load_of_the_classic_schedule_by_hand():
    # Davis et al. 2007: worst case 55 + 10 n bits per standard frame of n bytes
    bits = lambda n: 55 + 10 * n  # noqa: E731
    per_second = 3000 * bits(8) + 1000 * (4 * bits(8) + bits(6)) + 3 * 10 * bits(6)
    rows = {(r["schedule"], r["bitrate"]): r for r in bus_loads(3000.0, 1000.0)}
    assert rows[("classic, 1 edge/frame", 500_000)]["load_worst"] == pytest.approx(
        per_second / 500_000
    )
    assert rows[("classic, 1 edge/frame", 1_000_000)]["frames_per_s"] == 3000 + 5000 + 30
    fd = rows[("FD, edges batched", 1_000_000)]
    assert fd["frames_per_s"] == 1000 + 5000 + 30  # 3 edges per period: one 20-byte frame
    assert fd["load_worst"] < rows[("classic, 1 edge/frame", 1_000_000)]["load_worst"]
    with pytest.raises(ValueError):
        run_links_bench(0.1, (), ("raw zenoh",))
