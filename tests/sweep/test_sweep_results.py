"""results.csv cells: full-precision figures, fault slots, empty where the summary has null."""

from __future__ import annotations

import csv
from pathlib import Path

from hil_bench.sweep.results import PointResult, write_results
from hil_bench.sweep.spec import Point


def _summary(efficiency, faults):
    return {
        "passed": efficiency is not None,
        "stop": {"efficiency": efficiency, "wheel_lock_s": 0.0},
        "estimation": {
            "omega_rmse_raw": 0.25,
            "omega_rmse": 0.1,
            "alpha_rmse_raw": 30.0,
            "alpha_rmse": 20.0,
            "xbs_rmse": {"switched_adaptive": 1.0 / 3.0, "augmented_state": 2.0},
        },
        "faults": faults,
    }


def test_rows_have_fault_slots_and_full_precision(tmp_path: Path):
    fault = {"kind": "missing_edges", "start_s": 0.5, "detected_s": 0.5195}
    results = [
        PointResult(Point(1, (("seed", "2"),)), _summary(None, []), None, "RuntimeError: x"),
        PointResult(Point(0, (("seed", "1"),)), _summary(0.1 + 0.2, [fault]), 3.5),
    ]
    write_results(tmp_path / "results.csv", ["seed"], results)
    with (tmp_path / "results.csv").open(newline="") as f:
        rows = list(csv.DictReader(f))
        header = rows[0].keys()
    assert list(header) == [
        "seed",
        "efficiency",
        "wheel_lock_s",
        "omega_rmse_raw",
        "omega_rmse",
        "alpha_rmse_raw",
        "alpha_rmse",
        "xbs_rmse_switched_adaptive",
        "xbs_rmse_augmented_state",
        "fault0_kind",
        "fault0_start_s",
        "fault0_detected_s",
        "passed",
        "point",
        "wall_s",
        "error",
    ]
    first, second = rows  # in point order
    assert first["point"] == "0" and second["point"] == "1"
    assert float(first["efficiency"]) == 0.1 + 0.2  # repr: every bit
    assert float(first["xbs_rmse_switched_adaptive"]) == 1.0 / 3.0
    assert (first["fault0_kind"], first["fault0_detected_s"]) == ("missing_edges", "0.5195")
    assert (first["passed"], second["passed"]) == ("true", "false")
    assert second["efficiency"] == second["fault0_kind"] == second["wall_s"] == ""
    assert second["error"] == "RuntimeError: x"
