"""A node that dies is named at once, with its own error, and takes no other node with it.

Two real failures of real node processes under ``hil-bench run``: the monitor failing at
start-up the way it did on a fresh machine (a dependency that moved: ``TimePanel`` lost
``play_state`` in rerun-sdk 0.40), reproduced by putting a ``rerun`` package that raises that
TypeError first on the path; and the ECU killed in the middle of a stop. Each must end the run
with exit 1 long before any node's own 30 s wait would, name the node, quote its error, and
leave no process of the run behind.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytestmark = pytest.mark.network

#: Far below the 30 s heartbeat wait that used to surface such failures, far above 1 s.
PROMPT_S = 15.0

BROKEN_RERUN = """
class _TimePanel:
    def __init__(self, **kwargs):
        if "play_state" in kwargs:
            raise TypeError("TimePanel.__init__() got an unexpected keyword argument 'play_state'")

_TimePanel(play_state="following")
"""


def _run_cmd(scenario: Path, out: Path, *extra: str) -> list[str]:
    return [sys.executable, "-m", "hil_bench", "run", str(scenario), "--out", str(out), "--isolate",
            *extra]  # fmt: skip


def _processes_of(out: Path) -> list[int]:
    """PIDs of live processes whose command line names the run folder ``out``."""
    pids = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit() or int(entry.name) == os.getpid():
            continue
        try:
            cmdline = (entry / "cmdline").read_bytes().replace(b"\0", b" ").decode()
            state = (entry / "stat").read_text().split(") ")[1][0]
        except OSError:
            continue
        if str(out) in cmdline and state != "Z":
            pids.append(int(entry.name))
    return pids


def test_monitor_failing_at_start_up_is_named_with_its_error(tmp_path, scenarios_dir):
    shim = tmp_path / "shim" / "rerun"
    shim.mkdir(parents=True)
    (shim / "__init__.py").write_text(BROKEN_RERUN)
    out = tmp_path / "run"
    env = os.environ | {"PYTHONPATH": str(shim.parent)}
    t0 = time.monotonic()
    proc = subprocess.run(
        _run_cmd(
            scenarios_dir / "abs_dry_asphalt.yaml",
            out,
            *("--transport", "zenoh", "--mode", "lockstep", "--rerun", "save", "--quiet"),
        ),
        capture_output=True,
        text=True,
        env=env,
        timeout=60,
    )
    elapsed = time.monotonic() - t0
    assert proc.returncode == 1, proc.stderr
    first = proc.stderr.splitlines()[0]
    assert "monitor exited with code 1" in first
    assert "TypeError: TimePanel.__init__() got an unexpected keyword argument" in first
    assert "rerun/__init__.py" in first  # where: the innermost frame of the traceback
    assert str(out / "monitor.stderr") in proc.stderr
    assert "no heartbeat" not in proc.stderr  # not the symptom in another node
    assert elapsed < PROMPT_S
    assert not (out / "summary.json").exists()
    assert _processes_of(out) == []


@pytest.mark.serial
def test_ecu_dying_mid_stop_stops_the_run_at_once(tmp_path, scenarios_dir):
    out = tmp_path / "run"
    run = subprocess.Popen(
        _run_cmd(
            scenarios_dir / "abs_dry_asphalt.yaml",
            out,
            *("--transport", "zenoh", "--mode", "realtime", "--quiet"),
            *("--set", "duration_s=30", "--set", "braking.start_s=20"),
        ),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        # the realtime plant writes its clock origin as the stop starts (the run folder is
        # assembled only after the stop, so nothing else shows a stop in progress)
        deadline = time.monotonic() + 60
        while not (out / "plant_clock_stats.json").exists():
            assert run.poll() is None, run.stderr.read() if run.stderr else ""
            assert time.monotonic() < deadline, "the stop did not get going"
            time.sleep(0.05)
        time.sleep(1.0)  # well inside the 30 s stop
        ecu = [
            pid
            for pid in _processes_of(out)
            if " ecu " in (Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode())
        ]
        assert len(ecu) == 1
        t_kill = time.monotonic()
        os.kill(ecu[0], signal.SIGKILL)
        _, stderr = run.communicate(timeout=30)
        elapsed = time.monotonic() - t_kill
    finally:
        if run.poll() is None:
            run.kill()
            run.wait()
    assert run.returncode == 1
    assert stderr.splitlines()[0].startswith("hil-bench run: ecu was killed by SIGKILL")
    assert elapsed < PROMPT_S
    assert _processes_of(out) == []
