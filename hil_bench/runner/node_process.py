"""A node process's set-up for time-critical work: real-time scheduling, and no long
collector pauses.

**Scheduling** of the loop's processes, the plant and the ECU, in realtime mode.

At normal priority (Linux SCHED_OTHER) a node shares the cores with every other runnable
process, so the loop's timing is the machine's load: with four other sessions' tests running
on this 2-core VM (load average ≈ 5), the default ABS stop over CAN in realtime missed 2 047
deadlines (lateness p99 15.9 ms, command round trip p99 148 ms) and did not end in its
duration; with the plant and the ECU under SCHED_FIFO 50, in the same minute, it missed 1
(p99 0.09 ms, round trip p99 0.72 ms) and braked as in fast mode (efficiency 0.922).
HIL rigs run their loop at a real-time priority for this reason (PREEMPT_RT practice: a
SCHED_FIFO priority below the kernel's interrupt threads, 50). The monitor stays at normal
priority: observation yields to the loop (DESIGN §10). Linux throttles real-time tasks to 95 %
of each second (``/proc/sys/kernel/sched_rt_runtime_us``), so a runaway node cannot freeze
the host; at a real-time priority the plant sleeps to its deadlines without spinning
(:func:`spin_s`).

A thread inherits the policy of the thread that starts it: :func:`apply` runs before a node
opens its link, so the link's receive threads (python-can's, Zenoh's runtime) share it.
Without the privilege (CAP_SYS_NICE or an RLIMIT_RTPRIO, e.g. in an unprivileged container)
the node runs at normal priority and says so; its stats record what it ran at.

**Collector pauses.** CPython's full (generation 2) collection walks every tracked object, and
a node holds some 10⁶ of them once numpy, scipy, numba, cantools and Zenoh are imported: one
such pass stopped a realtime plant for 35–76 ms, the monitor for up to 162 ms (a 90 s Zenoh
soak, `gc.callbacks` timing every process), and a few a stop explain the stops of a 10-minute
soak whose lateness p99 was 100–144 ms while the others' was 0.01 ms. :func:`freeze_startup`
collects once and moves what start-up made into the permanent generation (``gc.freeze``,
meant for this): later full passes walk only what the run itself made. Nothing is disabled:
cycles made during a stop are still collected.
"""

from __future__ import annotations

import contextlib
import gc
import os
import sys
from collections.abc import Iterator
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from hil_bench.scenario.schema import Scenario


def apply(priority: int) -> str:
    """Run the calling process's main thread (and the threads it starts) under SCHED_FIFO at
    ``priority``; 0 keeps normal scheduling. Returns :func:`describe`, and warns on stderr when
    the priority is refused."""
    if priority > 0:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
        except OSError as exc:
            print(
                f"warning: SCHED_FIFO {priority} refused ({exc.strerror}): the loop runs at "
                "normal priority, its timing shares the machine's load (transport.priority, "
                "hil_bench/runner/node_process.py)",
                file=sys.stderr,
            )
    return describe()


def describe() -> str:
    """The calling thread's scheduling: ``fifo 50``, ``other``."""
    policy = os.sched_getscheduler(0)
    names = {os.SCHED_FIFO: "fifo", os.SCHED_RR: "rr"}
    if policy not in names:
        return "other"
    return f"{names[policy]} {os.sched_getparam(0).sched_priority}"


def for_loop_node(scenario: Scenario) -> str:
    """A plant or ECU process: the scenario's ``transport.priority`` in realtime mode; lockstep
    waits for every frame whatever the load, so it keeps normal scheduling."""
    transport = scenario.transport
    return apply(transport.priority if transport.mode == "realtime" else 0)


def spin_s() -> float:
    """How long the realtime plant spins before each deadline: none at a real-time priority
    (woken within ≈ 0.2 ms, p99 0.14–0.18 ms on this loaded VM, and spinning would take 0.17 of
    a core from the RT budget), :data:`~hil_bench.runner.pacing.SPIN_S` otherwise."""
    from hil_bench.runner.pacing import SPIN_S

    return 0.0 if describe() != "other" else SPIN_S


def freeze_startup() -> None:
    """Collect once, then leave everything made so far out of later collections (module
    docstring); call when the imports and the set-up are done, before the first stop."""
    gc.collect()
    gc.freeze()


#: ``transport.priority``'s default (hil_bench/scenario/schema.py)
LOOP_PRIORITY = 50


@contextlib.contextmanager
def realtime_thread(priority: int = LOOP_PRIORITY) -> Iterator[bool]:
    """The calling thread at SCHED_FIFO ``priority`` inside the block (whether granted), and
    back to its own scheduling after: for benchmarks that measure what a loop node gets."""
    policy, param = os.sched_getscheduler(0), os.sched_getparam(0)
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except OSError:
        yield False
        return
    try:
        yield True
    finally:
        os.sched_setscheduler(0, policy, param)
