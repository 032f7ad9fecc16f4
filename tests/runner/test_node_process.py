"""A node process's set-up (hil_bench/runner/node_process.py), in real child processes: the
scheduling policy the kernel reports for the process and for a thread it starts afterwards, the
warning where the privilege is missing, and the collector's view after the start-up freeze."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

CHILD = """
import json, os, sys, threading
from hil_bench.runner import node_process
got = node_process.apply(int(sys.argv[1]))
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


FREEZE_CHILD = """
import gc, json
import hil_bench.runner.ecu_node  # a node's imports: numpy, scipy, numba, cantools, zenoh
from hil_bench.runner import node_process
tracked = len(gc.get_objects())
node_process.freeze_startup()
class Cycle:
    pass
a, b = Cycle(), Cycle()
a.other, b.other = b, a
del a, b
print(json.dumps({"tracked": tracked, "frozen": gc.get_freeze_count(),
                  "left": len(gc.get_objects()), "collected": gc.collect()}))
"""


def test_start_up_objects_leave_the_collector_and_later_cycles_are_still_collected():
    done = subprocess.run(
        [sys.executable, "-c", FREEZE_CHILD], capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 0, done.stderr
    got = json.loads(done.stdout)
    # what a full collection walks after start-up: a few objects, not the imports' ~10^5
    assert got["tracked"] > 50_000 and got["frozen"] > 0.9 * got["tracked"]
    assert got["left"] < 1_000
    assert got["collected"] >= 2  # the two objects of the cycle made after the freeze


def test_a_benchmark_thread_takes_the_loop_priority_and_gives_it_back():
    from hil_bench.runner import node_process

    before = (os.sched_getscheduler(0), os.sched_getparam(0).sched_priority)
    with node_process.realtime_thread() as granted:
        inside = os.sched_getscheduler(0)
        assert granted == _fifo_permitted()
        assert inside == (os.SCHED_FIFO if granted else before[0])
    assert (os.sched_getscheduler(0), os.sched_getparam(0).sched_priority) == before
