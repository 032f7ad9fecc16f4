"""Links that survive faults (issue 14): real plant, ECU and monitor processes over Zenoh and CAN.

Before: in lockstep a 150 ms bus-off killed the ECU or stalled the plant in 2 s timeouts and was
seen only at its end (the ECU stepped only on period markers), a 4 ms frame delay never
finished, and a reorder was never seen. Now the ECU runs every period on its clock (lockstep:
the plant announces a marker its link faults withheld), so each run finishes with its summary,
detects the fault within 50 ms from what the ECU received, and repeats the fast inproc run to the
last bit (the reference: the same scenario in one process, no processes or sockets).
Run inside ``scripts/isolated``.
"""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.network

#: the shipped frame-loss scenario, its fault replaced by the one under test
SCENARIO = "faults_link_frame_loss.yaml"
SHORT = ["--set", "duration_s=0.7", "--quiet"]
#: a hung run fails the test instead of stalling the suite (the old lockstep took minutes)
RUN_TIMEOUT_S = 240
DETECT_S = 0.05

BUS_OFF = "[{kind: bus_off, start_s: 0.4, end_s: 0.55}]"
DELAY = "[{kind: frame_delay, start_s: 0.4, end_s: 0.6, delay_s: 0.004, jitter_s: 0.001}]"
REORDER = "[{kind: frame_reorder, start_s: 0.4, end_s: 0.6, probability: 0.05}]"
#: one frame in ten lost: the period markers (two frames of about five) among them
MARKER_LOSS = "[{kind: frame_loss, start_s: 0.4, end_s: 0.6, probability: 0.1}]"

CAN = pytest.param("can", marks=pytest.mark.multicast)


def _run(scenarios_dir: Path, out: Path, faults: str, *args: str) -> dict:
    """``hil-bench run`` in its own process group, killed whole if it hangs."""
    cmd = [sys.executable, "-m", "hil_bench", "run", str(scenarios_dir / SCENARIO),
           "--out", str(out), "--set", f"faults={faults}", *SHORT, *args]  # fmt: skip
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            start_new_session=True)  # fmt: skip
    try:
        output, _ = proc.communicate(timeout=RUN_TIMEOUT_S)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.communicate()
        pytest.fail(f"run did not finish within {RUN_TIMEOUT_S} s: {' '.join(args)}")
    assert proc.returncode in (0, 1), output.decode()  # 1: a check failed, still a summary
    return json.loads((out / "summary.json").read_text())


def _estimates(out: Path) -> list[dict]:
    # the monitor's own view of the pressure sensor differs between inproc and the links
    rows = csv.DictReader((out / "ecu.csv").open())
    return [{k: v for k, v in r.items() if k != "pressure_meas_bar"} for r in rows]


@pytest.fixture(scope="module")
def fast_runs(tmp_path_factory, scenarios_dir):
    """The fast inproc run of each fault, made once for the module (the reference)."""
    cache: dict[str, Path] = {}

    def get(faults: str) -> Path:
        if faults not in cache:
            cache[faults] = out = tmp_path_factory.mktemp("fast")
            _run(scenarios_dir, out, faults)
        return cache[faults]

    return get


def _same_as_fast(fast_runs, faults: str, out: Path) -> None:
    ref = fast_runs(faults)
    assert (out / "truth.csv").read_bytes() == (ref / "truth.csv").read_bytes()
    assert _estimates(out) == _estimates(ref)


def _detected_within(summary: dict, limit_s: float) -> dict:
    (fault,) = summary["faults"]
    assert fault["detected_s"] is not None, fault
    assert 0.0 <= fault["detected_s"] - fault["start_s"] <= limit_s, fault
    return fault


@pytest.mark.parametrize("transport", ["zenoh", CAN])
def test_bus_off_in_lockstep_finishes_detected_and_deterministic(
    transport, scenarios_dir, tmp_path, fast_runs
):
    out = tmp_path / transport
    summary = _run(scenarios_dir, out, BUS_OFF, "--transport", transport, "--mode", "lockstep")
    _detected_within(summary, DETECT_S)
    plant = summary["nodes"]["plant"]
    assert plant["lockstep_timeouts"] == 0
    assert plant["markers_withheld"] == 150  # every period of the 150 ms bus-off
    assert plant["watchdog_periods"] > 100  # no command for 150 ms: the plant's watchdog
    ecu = json.loads((out / "ecu_stats.json").read_text())
    assert ecu["clock_steps"] == 150  # the ECU ran them on its clock
    _same_as_fast(fast_runs, BUS_OFF, out)


def test_frame_delay_in_lockstep_finishes_detected_and_deterministic(
    scenarios_dir, tmp_path, fast_runs
):
    out = tmp_path / "zenoh"
    summary = _run(scenarios_dir, out, DELAY, "--transport", "zenoh", "--mode", "lockstep")
    _detected_within(summary, DETECT_S)
    assert summary["nodes"]["plant"]["lockstep_timeouts"] == 0
    ecu = json.loads((out / "ecu_stats.json").read_text())
    assert ecu["late_markers"] > 100  # delayed markers reach the ECU after their period ran
    _same_as_fast(fast_runs, DELAY, out)


@pytest.mark.parametrize("transport", ["zenoh", CAN])
def test_frame_reorder_in_lockstep_is_detected_and_deterministic(
    transport, scenarios_dir, tmp_path, fast_runs
):
    out = tmp_path / transport
    summary = _run(scenarios_dir, out, REORDER, "--transport", transport, "--mode", "lockstep")
    _detected_within(summary, DETECT_S)
    assert summary["nodes"]["plant"]["lockstep_timeouts"] == 0
    ecu = json.loads((out / "ecu_stats.json").read_text())
    assert ecu["reordered_arrivals"] > 0  # seen in the order of arrival across frame types
    _same_as_fast(fast_runs, REORDER, out)


@pytest.mark.multicast
def test_lost_period_markers_in_can_lockstep_never_wait(scenarios_dir, tmp_path, fast_runs):
    out = tmp_path / "can"
    summary = _run(scenarios_dir, out, MARKER_LOSS, "--transport", "can", "--mode", "lockstep")
    _detected_within(summary, DETECT_S)
    plant = summary["nodes"]["plant"]
    assert plant["lockstep_timeouts"] == 0 and plant["markers_withheld"] > 0
    _same_as_fast(fast_runs, MARKER_LOSS, out)


@pytest.mark.serial
@pytest.mark.multicast
def test_bus_off_in_realtime_is_detected_on_the_ecu_clock(scenarios_dir, tmp_path):
    out = tmp_path / "can_rt"
    summary = _run(scenarios_dir, out, BUS_OFF, "--transport", "can", "--mode", "realtime")
    _detected_within(summary, DETECT_S)
    ecu = json.loads((out / "ecu_stats.json").read_text())
    assert ecu["clock_steps"] >= 100  # most of the 150 silent periods ran on the ECU's clock
