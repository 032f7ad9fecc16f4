"""The ECU benchmark (hil_bench/bench/ecu.py): its recording is the inproc chain's run, its
replay reproduces the recorded commands (and notices when they differ), and its report has
every part. No timing is asserted (timing is the bench's output, not a test's)."""

from __future__ import annotations

import csv
import dataclasses

import pytest

from hil_bench.bench import ecu as bench
from hil_bench.messages import EncoderEdge, PeriodEnd
from hil_bench.runner.run import run_scenario
from hil_bench.scenario.load import load_scenario

SHORT = ["duration_s=0.4"]  # 0.2 s before and after the brake onset


def test_recording_is_the_inproc_run(tmp_path):
    rec = bench.record(bench.SCENARIO, SHORT)
    run_scenario(load_scenario(bench.SCENARIO, SHORT), tmp_path, show_progress=False)
    with open(tmp_path / "ecu.csv") as f:
        commands = [float(row["pressure_cmd_bar"]) for row in csv.DictReader(f)]
    assert len(rec.periods) == len(commands) == 400
    assert [p.command_bar for p in rec.periods] == commands
    assert max(commands) > 10.0  # the brake was applied: the replay covers regulation
    assert len(rec.plant_step_ns) == len(rec.periods)


def test_replay_reproduces_and_detects_a_difference():
    rec = bench.record(bench.SCENARIO, SHORT)
    wall, cpu_ns = bench._replay_clean(rec)
    assert len(wall) == len(rec.periods) and cpu_ns > 0
    totals, parts, calls = bench._replay_timed(rec)
    assert len(parts) == len(bench.PARTS) and all(len(p) == len(totals) for p in parts)
    # every wrapped part runs each period (the wheel speed twice: edges in, estimate out)
    assert calls == len(rec.periods) * sum(len(m) for _, _, m in bench.PARTS)
    assert all(total >= sum(p[k] for p in parts) for k, total in enumerate(totals))
    k = 300
    bad = dataclasses.replace(rec.periods[k], command_bar=rec.periods[k].command_bar + 0.01)
    tampered = dataclasses.replace(rec, periods=(*rec.periods[:k], bad, *rec.periods[k + 1 :]))
    with pytest.raises(RuntimeError, match="period 300"):
        bench._replay_clean(tampered)


def test_report_names_every_part():
    result = bench.run_ecu_bench(1, bench.SCENARIO, SHORT)
    us = result["us_per_period"]
    expected = {name for name, _, _ in bench.PARTS} | {"glue", "total", "total_timed"}
    assert expected | {"plant_step"} == set(us)
    assert all(s["p50"] <= s["p99"] for s in us.values())
    text = bench.format_result(result)
    assert all(name in text for name in us)
    with pytest.raises(ValueError):
        bench.run_ecu_bench(0)


def test_best_p50_is_the_median_of_each_periods_fastest_repeat():
    """Two repeats of three periods (ns): pooled p50 of all six samples, and the p50 over the
    per-period minima (2, 1, 3), which preemption in one repeat cannot inflate."""
    s = bench._stats_us([[5000, 1000, 9000], [2000, 8000, 3000]])
    assert s["p50"] == 5.0  # sorted 1 2 3 5 8 9 (µs), element n // 2
    assert s["p50_best"] == 2.0
    assert s["mean"] == pytest.approx(28.0 / 6)
    with pytest.raises(ValueError):  # repeats of different lengths are a bug, not a figure
        bench._stats_us([[1, 2], [3]])
    assert "best p50" in bench.format_result(bench.run_ecu_bench(1, bench.SCENARIO, SHORT))


def test_split_by_edges_pools_each_kind_of_period_alone():
    """Three periods, the middle one with an edge; two repeats (ns): the periods without
    edges pool 4 samples (p50 of 1 3 5 7 µs is the element n // 2 = 5), their best p50 is
    over the per-period minima (1, 3); the period with an edge has its own figures."""
    edge = (EncoderEdge(100, 1),)
    periods = tuple(
        bench.RecordedPeriod(e, None, None, PeriodEnd(k, 1000 * k), None, 0.0)
        for k, e in enumerate(((), edge, ()))
    )
    rec = bench.Recording(None, periods, (), 0)
    split = bench._split_by_edges(rec, [[1000, 9000, 7000], [5000, 8000, 3000]])
    assert split["periods_with_edges"] == 1
    assert split["without_edges"]["p50"] == 5.0
    assert split["without_edges"]["p50_best"] == 3.0  # minima 1, 3: element n // 2
    assert split["with_edges"]["p50"] == 9.0 and split["with_edges"]["p50_best"] == 8.0
    no_edges = bench.Recording(None, (periods[0],), (), 0)
    assert bench._split_by_edges(no_edges, [[1000]])["with_edges"] is None
