"""A starved monitor never holds up the run (DESIGN §10: observation drops under overload).

The monitor process is stopped (SIGSTOP) for the whole realtime stop, an extreme of a monitor
at normal priority on a loaded machine: its socket buffer fills and the kernel drops the rest,
the plant's FINALIZED heartbeats among them. Continued after the plant has ended, the monitor
must still write the complete run folder from the nodes' records and exit at once — not wait
for heartbeats that will never come (its silence timeout, 60 s, then a failed run).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytestmark = [pytest.mark.network, pytest.mark.multicast, pytest.mark.serial]

WAIT_S = 120.0  #: bound of every wait (node start-up on a crowded machine)


def _monitor_pid(out: Path) -> int | None:
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            argv = (entry / "cmdline").read_bytes().split(b"\0")
        except OSError:
            continue
        if b"monitor" in argv and str(out).encode() in argv:
            return int(entry.name)
    return None


def _wait_for(predicate, what: str) -> None:
    deadline = time.monotonic() + WAIT_S
    while not predicate():
        assert time.monotonic() < deadline, f"no {what}"
        time.sleep(0.01)


def test_a_monitor_starved_through_the_stop_still_writes_it_and_exits(tmp_path, scenarios_dir):
    out = tmp_path / "run"
    run = subprocess.Popen(
        [sys.executable, "-m", "hil_bench", "run", str(scenarios_dir / "abs_dry_asphalt.yaml"),
         "--transport", "can", "--mode", "realtime", "--out", str(out), "--isolate", "--quiet"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        # the stop is under way once the realtime plant has written its clock origin
        _wait_for(lambda: (out / "plant_clock_stats.json").exists(), "stop in progress")
        pid = _monitor_pid(out)
        assert pid is not None
        os.kill(pid, signal.SIGSTOP)
        try:
            _wait_for(lambda: (out / "plant_stats.json").exists(), "plant end")
        finally:
            os.kill(pid, signal.SIGCONT)
        _, stderr = run.communicate(timeout=WAIT_S)
    finally:
        if run.poll() is None:
            run.kill()
            run.wait()
    assert run.returncode in (0, 1), stderr  # 1: a check failed; never a node's error
    assert "monitor exited" not in stderr
    summary = json.loads((out / "summary.json").read_text())
    observation = summary["observation"]
    assert observation["live_truth_dropped"] > 0  # the starved live path did drop
    # every row from the records: each period the plant ran, each step the ECU ran
    assert observation["truth_rows"] == observation["periods"]
    assert observation["ecu_rows"] == summary["nodes"]["ecu"]["steps"]
    assert observation["rows_from_live"] == {"truth": 0, "ecu": 0}
    assert summary["stop"]["efficiency"] is not None
