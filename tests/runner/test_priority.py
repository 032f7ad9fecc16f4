"""The loop's real-time scheduling (hil_bench/runner/priority.py), in real child processes:
the policy the kernel reports for the process and for a thread it starts afterwards, and the
warning where the privilege is missing."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

CHILD = """
import json, os, sys, threading
from hil_bench.runner import priority
got = priority.apply(int(sys.argv[1]))
seen = {}
t = threading.Thread(target=lambda: seen.update(policy=os.sched_getscheduler(0)))
t.start(); t.join()
print(json.dumps({"described": got, "main": os.sched_getscheduler(0), "thread": seen["policy"]}))
"""


def _child(priority: int) -> tuple[dict, str]:
    done = subprocess.run(
        [sys.executable, "-c", CHILD, str(priority)], capture_output=True, text=True, timeout=60
    )
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout), done.stderr


def _fifo_permitted() -> bool:
    """Whether this machine lets a process take SCHED_FIFO (asked of the kernel in a child)."""
    probe = "import os; os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(1))"
    return subprocess.run([sys.executable, "-c", probe], capture_output=True).returncode == 0


@pytest.mark.skipif(os.sched_getscheduler(0) != os.SCHED_OTHER, reason="tests run under RT")
def test_priority_0_keeps_normal_scheduling():
    got, err = _child(0)
    assert got == {"described": "other", "main": os.SCHED_OTHER, "thread": os.SCHED_OTHER}
    assert err == ""


@pytest.mark.skipif(os.sched_getscheduler(0) != os.SCHED_OTHER, reason="tests run under RT")
def test_a_priority_is_taken_by_the_process_and_its_later_threads_or_refused_aloud():
    got, err = _child(37)
    if _fifo_permitted():
        assert got == {"described": "fifo 37", "main": os.SCHED_FIFO, "thread": os.SCHED_FIFO}
        assert err == ""
    else:
        assert got["described"] == "other" and got["thread"] == os.SCHED_OTHER
        assert "SCHED_FIFO 37 refused" in err and "transport.priority" in err


def test_a_priority_out_of_range_is_refused_with_exit_2(scenarios_dir, capsys):
    from hil_bench.cli.main import main

    scenario = str(scenarios_dir / "abs_dry_asphalt.yaml")
    assert main(["validate", scenario, "--set", "transport.priority=100"]) == 2
    assert "transport.priority" in capsys.readouterr().err
