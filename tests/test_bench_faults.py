"""The fault bench (docs/results/faults.md): its measures on hand-computed series, and its code
path on one short run whose figures are recomputed from the run folder's CSV files."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest

from hil_bench.bench.faults import (
    RECONVERGE_FACTOR,
    first_difference_s,
    format_table,
    goals,
    moving_rms,
    reconvergence_s,
    run_faults_bench,
    unfinished_row,
)
from hil_bench.faults.flags import FaultFlag
from hil_bench.monitor.summary import SPEED_WARMUP_S

PERIOD_S = 1e-3
N_WINDOW = 50


def _series(spans: list[tuple[float, float, float]], t_end_s: float = 0.6):
    """t = 1, 2, … ms; err = 1 except value v on each [t0, t1)."""
    t = np.arange(1, round(t_end_s / PERIOD_S) + 1) * PERIOD_S
    err = np.ones_like(t)
    for t0, t1, v in spans:
        err[(t >= t0 - 1e-9) & (t < t1 - 1e-9)] = v
    return t, err


def test_moving_rms_matches_hand_values() -> None:
    _, err = _series([(0.100, 0.150, 10.0)])
    rms = moving_rms(err, N_WINDOW)
    i = round(0.190 / PERIOD_S) - 1  # window 0.141 … 0.190: nine samples of 10, 41 of 1
    assert rms[i] == pytest.approx(math.sqrt((9 * 100 + 41) / 50))
    assert rms[0] == pytest.approx(1.0)  # a short window at the start: its own mean
    err[5] = np.nan
    assert np.isinf(moving_rms(err, N_WINDOW)[5 : 5 + N_WINDOW]).all()
    assert moving_rms(err, N_WINDOW)[5 + N_WINDOW] == pytest.approx(1.0)
    huge = moving_rms(np.array([1.0, 1e200, 1.0]), 2)  # a diverged estimate stays finite
    assert np.isfinite(huge).all() and huge[1] > 1e100


def test_reconvergence_hand_cases() -> None:
    level = 1.0
    assert RECONVERGE_FACTOR * level < math.sqrt((100 + 49) / 50)  # so 0.198 s is still out
    # the error of 10 ends at 0.150 s; the first window free of it ends at 0.199 s
    t, err = _series([(0.100, 0.150, 10.0)])
    assert reconvergence_s(t, err, level, 0.150, 0.6, N_WINDOW) == pytest.approx(0.049)
    # no estimate on [0.150, 0.160): windows holding a NaN do not count
    t, err = _series([(0.150, 0.160, np.nan)])
    assert reconvergence_s(t, err, level, 0.150, 0.6, N_WINDOW) == pytest.approx(0.059)
    # inside the band at the end, but out again within the dwell (0.26–0.30 s): the return
    # counts from the first window clear of that relapse, 0.349 s
    t, err = _series([(0.260, 0.300, 10.0)])
    assert reconvergence_s(t, err, level, 0.200, 0.6, N_WINDOW) == pytest.approx(0.149)
    # never back before the stop ends
    t, err = _series([(0.100, 0.600, 10.0)])
    assert reconvergence_s(t, err, level, 0.150, 0.6, N_WINDOW) is None


def test_first_difference_of_edge_streams() -> None:
    ref = np.array([[0.1, 1], [0.2, 2], [0.3, 3], [0.4, 4]], dtype=float)
    missing = np.array([[0.1, 1], [0.2, 2], [0.4, 3]], dtype=float)  # 0.3 never came
    assert first_difference_s(missing, ref) == pytest.approx(0.3)
    assert first_difference_s(ref[:3], ref) == pytest.approx(0.4)  # a dropout at the end
    assert first_difference_s(ref, ref) is None


def _row(kind: str, **values: object) -> dict[str, object]:
    row: dict[str, object] = {
        "kind": kind, "start_s": 1.0, "end_s": 1.5, "detected_s": 1.01,
        "first_injected_s": 1.0, "wheel_lock_s": 0.0, "lock_onset": None, "efficiency": 0.8,
        "reconverge_omega_s": 0.05, "reconverge_alpha_s": 0.1, "reconverge_xbs_s": 0.2,
    }  # fmt: skip
    return row | values


def test_goals_name_the_rows_that_miss_them() -> None:
    rows = [
        {"kind": "none"},
        _row("frame_loss"),
        _row("bus_off", detected_s=1.3),
        _row("broken_tooth", detected_s=1.053, first_injected_s=1.05, revolution_s=0.04),
        _row("broken_tooth", detected_s=1.09, first_injected_s=1.088, revolution_s=0.12),
        _row(
            "sensor_drift",
            detected_s=None,
            efficiency=0.82,
            road="dry_asphalt",
            wheel_lock_s=0.1,
            lock_onset=(1.53, 12.9),
            reconverge_xbs_s=None,
        ),
    ]
    start, edge, lock, efficiency, reconverge, finished = goals(rows)
    assert "bus_off (300 ms)" in start["missed_by"]
    # a broken tooth shows once a revolution: 53 ms misses a 40 ms revolution, 90 ms of a
    # 120 ms revolution does not
    assert start["missed_by"].count("broken_tooth (53 ms)") == 1
    assert not any("90 ms" in m for m in start["missed_by"])
    assert not any("sensor_drift" in m for m in start["missed_by"])  # not in the 50 ms goal
    assert edge["met"]  # broken_tooth: detected 3 ms after the tooth first passed
    assert lock["missed_by"] == [
        "sensor_drift@dry_asphalt (0.100 s from 1.53 s at 12.9 m/s, +0.03 s after the fault's end)"
    ]
    # 0.82 meets the 0.80 goal, not the 0.85 of the shipped dry and wet roads
    assert efficiency["missed_by"] == ["sensor_drift@dry_asphalt (0.820)"]
    assert reconverge["missed_by"] == ["sensor_drift@dry_asphalt (ω̂ 50 ms, α 100 ms, XBS – ms)"]
    assert finished["met"]
    rows[1] |= {"reconverge_alpha_s": 0.31}  # the goal is 300 ms
    assert any(m.startswith("frame_loss") for m in goals(rows)[4]["missed_by"])
    rows[1] |= {"reconverge_alpha_s": 0.1, "reconverge_omega_s": 0.31}  # ω̂ counts too
    assert any(m.startswith("frame_loss") for m in goals(rows)[4]["missed_by"])
    # a run without a summary: named (with its mode) by the last goal, judged by no other
    rows.append(
        _row("bus_off", road="snow", mode="zenoh", finished=False, error="TimeoutError: x")
        | {"detected_s": None, "efficiency": None, "reconverge_xbs_s": None}
    )
    judged = goals(rows)
    assert judged[5]["missed_by"] == ["bus_off@snow (zenoh) (TimeoutError: x)"]
    assert not any("snow" in m for g in judged[:5] for m in g["missed_by"])


def _csv(path: Path) -> dict[str, np.ndarray]:
    with path.open() as f:
        rows = list(csv.DictReader(f))
    return {k: np.array([float(r[k]) for r in rows]) for k in rows[0]}


def test_bench_code_path_on_one_short_fault(tmp_path: Path) -> None:
    fault = {"kind": "encoder_dropout", "start_s": 1.0, "end_s": 1.1}
    rows = run_faults_bench(
        tmp_path, [fault], ["duration_s=1.4"], controls=(), roads=("dry_asphalt",)
    )
    base, row = rows
    assert row["mode"] == "fast" and row["finished"]
    summary = json.loads((tmp_path / "encoder_dropout" / "summary.json").read_text())
    ecu = _csv(tmp_path / "encoder_dropout" / "ecu.csv")
    truth = _csv(tmp_path / "encoder_dropout" / "truth.csv")
    base_edges = _csv(tmp_path / "none" / "edges.csv")

    # the no-fault stop raises no flag; its figures are the summary's
    assert base["flags"] == [] and base["response"] == "none"
    assert base["xbs_rmse"] == json.loads((tmp_path / "none" / "summary.json").read_text())[
        "estimation"]["xbs_rmse"]["switched_adaptive"]  # fmt: skip

    # detection: the first ECU step at or after the start with a detector flag
    flags = ecu["fault_flags"].astype(int)
    mask = int(FaultFlag.ENCODER_DROPOUT | FaultFlag.EDGE_GAP)
    hit = np.nonzero((ecu["t_s"] >= 1.0) & (flags & mask != 0))[0]
    assert row["detected"] and row["detected_s"] == summary["faults"][0]["detected_s"]
    assert row["detected_s"] == pytest.approx(ecu["t_s"][hit[0]])
    assert row["detect_s"] == pytest.approx(row["detected_s"] - 1.0)
    # the first changed edge is the first edge of the no-fault run inside the window
    assert row["first_injected_s"] == pytest.approx(base_edges["t_s"][base_edges["t_s"] >= 1.0][0])
    assert "ENCODER_DROPOUT" in row["flags"]

    # the response: fallback time = steps in phase 9; the wheel lock as the summary counts it
    assert row["fallback_s"] == pytest.approx(np.sum(ecu["abs_phase"] == 9) * 1e-3)
    assert row["fallback_s"] > 0 and "ABS fallback" in row["response"]
    assert row["wheel_lock_s"] == pytest.approx(summary["stop"]["wheel_lock_s"])
    assert row["efficiency"] is None  # the short run does not reach the stop speed

    # re-convergence, recomputed with plain loops from the CSV files
    e_alpha = ecu["alpha_radps2"] - truth["alpha_radps2"]
    t = ecu["t_s"]

    def windowed(i: int) -> float:
        sel = e_alpha[max(0, i - N_WINDOW + 1) : i + 1]
        return math.sqrt(sum(x * x for x in sel) / len(sel))

    band = RECONVERGE_FACTOR * row["alpha_level"]
    expected = None
    for i in range(len(t)):
        if t[i] < 1.1 - 1e-9:
            continue
        if all(windowed(j) <= band for j in range(i, len(t)) if t[j] <= t[i] + 0.1 + 1e-9):
            expected = t[i] - 1.1
            break
    assert expected is not None and row["reconverge_alpha_s"] == pytest.approx(expected)
    # the row's re-convergence is the latest of ω̂, α̂ and XBS (each measured the same way)
    parts = [row[f"reconverge_{e}_s"] for e in ("omega", "alpha", "xbs")]
    assert row["reconverge_s"] == (None if None in parts else max(parts))
    # the ω̂ level is the no-fault run's RMS error after the speed warm-up, until the stop
    ecu0, truth0 = _csv(tmp_path / "none" / "ecu.csv"), _csv(tmp_path / "none" / "truth.csv")
    e_omega = ecu0["omega_radps"] - truth0["omega_radps"]
    speed = (ecu0["t_s"] >= SPEED_WARMUP_S) & (ecu0["t_s"] < base["stop_end_s"])
    assert row["omega_level"] == pytest.approx(math.sqrt(np.mean(e_omega[speed] ** 2)))

    text = format_table(rows)
    assert "| `encoder_dropout` | " in text and "| yes |" in text
    assert sum(line.startswith("| ") for line in text.splitlines()) == 3  # header, two rows


def test_table_has_the_road_and_says_why_a_kind_was_not_detected() -> None:
    base = {"kind": "none", "road": "wet_asphalt", "params": "", "flags": [],
            "response": "none", "efficiency": 0.9, "xbs_rmse": 1.0, "xbs_abs_max": 2.0,
            "alpha_rmse": 5.0, "wheel_lock_s": 0.0, "lock_onset": None}  # fmt: skip
    row = base | _row("sensor_stuck", road="wet_asphalt", detected=False, detected_s=None)
    row |= {"params": "sensor=pressure", "detect_s": None, "flags": [], "response": "none"}
    gap = row | {"kind": "extra_edges"}
    text = format_table([base, row, gap])
    assert "| wet_asphalt | `sensor_stuck` | sensor=pressure |" in text
    assert "- `sensor_stuck` (sensor=pressure) on wet_asphalt: a value frozen while" in text
    assert "- `extra_edges` (sensor=pressure) on wet_asphalt: no reason known" in text


@pytest.mark.network
@pytest.mark.serial  # its Zenoh lockstep base run left no summary once beside other tests
@pytest.mark.parametrize("mode", ["zenoh", pytest.param("can", marks=pytest.mark.multicast)])
def test_lockstep_rows_match_fast_mode(tmp_path: Path, mode: str) -> None:
    """In lockstep the bench reads the run folder (three processes): truth, estimates and edges
    are those of fast mode (DESIGN §1), so every figure the row derives from them is too; what
    the ECU did inside its process is not observable there."""
    fault = {"kind": "encoder_dropout", "start_s": 1.0, "end_s": 1.1}
    rows = run_faults_bench(
        tmp_path, [fault], ["duration_s=1.4"], controls=(), roads=("dry_asphalt",),
        modes=("fast", mode),
    )  # fmt: skip
    _, fast, linked_base, linked = rows
    assert (linked_base["mode"], linked["mode"]) == (mode, mode) and linked["finished"]
    for name in ("truth.csv", "ecu.csv", "edges.csv"):
        assert (tmp_path / mode / "encoder_dropout" / name).read_bytes() == (
            tmp_path / "encoder_dropout" / name
        ).read_bytes()
    for key in (
        "detected_s", "first_injected_s", "flags", "wheel_lock_s", "fallback_s",
        "reconverge_omega_s", "reconverge_alpha_s", "reconverge_xbs_s", "xbs_rmse",
    ):  # fmt: skip
        assert linked[key] == fast[key], key
    assert linked["freeze_s"] is None and linked["response"].endswith("(internals n/a)")
    text = format_table(rows)
    assert f"| dry_asphalt ({mode}) | `encoder_dropout` |" in text


def test_a_run_without_a_summary_is_a_row_of_its_own() -> None:
    row = unfinished_row("snow", "can", {"kind": "bus_off", "start_s": 1.0, "end_s": 1.3}, "X")
    text = format_table([row])
    assert "| snow (can) | `bus_off` |" in text and "no summary: X" in text
    assert "- every run finishes with a summary, in every mode and link: NOT met: " in text
    assert "bus_off@snow (can) (X)" in text
    assert "not detected, and why" not in text  # not judged: it has no run
