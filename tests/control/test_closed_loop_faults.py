"""Closed loop under single encoder and sensor faults (issue 14), fast mode, one stop each.

Each stop is the shipped dry-asphalt stop (no-fault efficiency 0.922, no lock) with one fault
from 1.0 to 1.5 s (≈ 18 m/s). The bounds are the issue's goals — no lock above the stop speed,
efficiency ≥ 0.85 on the shipped dry road, detection within 50 ms of the first changed edge —
and the margins measured when they were written are given per case.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from hil_bench.bench.faults import first_difference_s, run_one
from hil_bench.scenario.load import load_scenario

REPO = Path(__file__).resolve().parents[2]
DRY = REPO / "scenarios" / "abs_dry_asphalt.yaml"

CASES = {
    # measured: efficiency 0.877, fallback while the jitter lasts (detected after 2 edges)
    "edge_jitter": {"kind": "edge_jitter", "start_s": 1.0, "end_s": 1.5, "std_s": 20e-6},
    # measured: 0.922, detected 12 ms after the start (the residual's trend, not its band)
    "pressure_drift": {
        "kind": "sensor_drift", "start_s": 1.0, "end_s": 1.5, "sensor": "pressure",
        "rate_per_s": 40.0,
    },
}  # fmt: skip


@pytest.mark.parametrize("name", sorted(CASES))
def test_single_fault_neither_locks_nor_costs_the_stop(name: str, tmp_path: Path) -> None:
    fault = CASES[name]
    faulted = run_one(load_scenario(DRY, [f"faults=[{json.dumps(fault)}]"]), tmp_path / "f")
    s = faulted.summary
    assert s["stop"]["wheel_lock_s"] == 0.0
    assert s["stop"]["efficiency"] >= 0.85
    detected = s["faults"][0]["detected_s"]
    assert detected is not None and detected - fault["start_s"] <= 0.05


def test_missed_edges_do_not_lock_the_wheel(tmp_path: Path) -> None:
    """The shipped missed-edges scenario (5 % of the edges for 0.5 s): with the model-aided
    default it locked the wheel for 1.27 s (an EKF restart at a pre-peak XBS after a 3-pitch
    gap pinned α̂ near 0); now no lock and efficiency 0.920 against the 0.85 goal. Detection is
    judged from the first missing edge (the fault's start is not a symptom)."""
    file = REPO / "scenarios" / "faults_encoder_missing_edges.yaml"
    faulted = run_one(load_scenario(file), tmp_path / "f")
    clean = run_one(load_scenario(file, ["faults=[]"]), tmp_path / "c")
    s = faulted.summary
    assert s["stop"]["wheel_lock_s"] == 0.0
    assert s["stop"]["efficiency"] >= 0.85
    first = first_difference_s(faulted.edges, clean.edges)
    assert first is not None and s["faults"][0]["detected_s"] - first <= 0.05
