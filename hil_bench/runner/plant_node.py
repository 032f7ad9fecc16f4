"""The plant process: the rig behind a link (``hil-bench plant``).

Lifecycle per stop (ros2_control-like, carried in the heartbeat with the stop index in
``step``): INACTIVE while it announces the stop and waits for the nodes it needs; ACTIVE
while it runs (repeated every ``BEACON_PERIODS`` periods, so a restarted ECU can join);
FINALIZED when the stop is over. After the last stop of its plan: UNCONFIGURED.

- ``lockstep``: each period the plant publishes its sensor frame and truth, then waits for
  the ECU's answer to that period. When its own link faults kept the period marker from the
  ECU, it announces the period instead (``PERIOD_WITHHELD`` heartbeat, exempt from link faults:
  the ECU runs the period on its clock, ``hil_bench.runner.lockstep``). The answer is the
  command, or the ECU's announcement that its link faults withheld the command
  (``COMMAND_WITHHELD`` heartbeat), or, in a run without command faults, a frame rejected by
  the E2E check. The wait is bounded by ``LOCKSTEP_TIMEOUT_S`` as a last resort; a missing
  command counts as a stale command, the plant's watchdog logic applies, and the run goes on
  deterministically.
- ``realtime``: periods start on wall-clock deadlines; whatever command arrived by then
  applies. Lateness, misses and the command round trip are measured.
"""

from __future__ import annotations

import time
from typing import Any

from hil_bench.io.frame_log import FrameLog
from hil_bench.io.heartbeat import Heartbeat, NodeState
from hil_bench.messages import BrakeCommand
from hil_bench.runner import node_process
from hil_bench.runner.hop_trace import HopTrace
from hil_bench.runner.link_setup import (
    HEARTBEAT_PERIOD_S,
    link_delta,
    link_fault_filter,
    open_node_link,
    send_heartbeat,
    write_clock,
    write_frame_log,
    write_node_stats,
)
from hil_bench.runner.lockstep import PERIOD_WITHHELD, MarkerShadow
from hil_bench.runner.pacing import PeriodClock, percentiles_ms
from hil_bench.runner.plan import Plan
from hil_bench.runner.plant_parts import PlantParts

#: Longest wall time the lockstep plant waits for one period's command.
LOCKSTEP_TIMEOUT_S = 2.0
#: Receive slice of the lockstep wait, s (how soon a rejected command is noticed).
REJECT_POLL_S = 0.01
#: Longest wall time the plant waits at start-up for the nodes it needs.
STARTUP_TIMEOUT_S = 30.0
#: Periods between the ACTIVE beacons of a running stop.
BEACON_PERIODS = 100


class PlantNode:
    def __init__(
        self,
        plan: Plan,
        wait_for: tuple[str, ...],
        first_stop: int = 0,
        key: bytes | None = None,
    ) -> None:
        self.plan = plan
        self.wait_for = wait_for
        self.first_stop = first_stop
        self.key = key  #: the rig key when authenticating (docs/security.md)
        self.security: Any | None = None

    def run(self) -> list[dict[str, Any]]:
        """Run every stop of the plan; returns each stop's stats."""
        first = self.plan.scenario(self.first_stop)
        from hil_bench.runner.endpoints import check_no_other_plant

        check_no_other_plant(first)  # a second bench on these endpoints: exit 2, not mixed in
        results = []
        t0 = time.monotonic()
        with open_node_link(first, "plant") as link:
            self.link = link
            if self.key is not None:
                from hil_bench.security.node_link import PlantSecurity

                self.security = PlantSecurity(self.key)
                self.security.install(link)
            i = self.first_stop
            while self.plan.more(i, time.monotonic() - t0):
                results.append(self._stop(i, first if i == self.first_stop else None))
                i += 1
            for _ in range(3):  # a heartbeat may be dropped by a link fault: repeat it
                send_heartbeat(link, "plant", NodeState.UNCONFIGURED, i)
                time.sleep(HEARTBEAT_PERIOD_S)
        return results

    def _stop(self, i: int, scenario: Any | None) -> dict[str, Any]:
        scenario = scenario or self.plan.scenario(i)
        run_dir = self.plan.run_dir(i)
        run_dir.mkdir(parents=True, exist_ok=True)
        stop = _Stop(scenario, self.link, i, self.security)
        self.link.tx_filter = stop.fault_filter
        if self.security is not None:
            self.security.begin_stop(i)
            self.link.tx_filter = self.security.tx(stop.fault_filter)
        before = self.link.stats.as_dict()
        self._await_nodes(i)
        if self.security is not None:
            self.security.start_periods()
        record = FrameLog()  # the stop's lossless record of what the plant sent
        self.link.recorder = record
        stats = stop.run(run_dir)
        self.link.flush()  # the last observation batch
        self.link.recorder = None
        write_frame_log(run_dir, "plant", record)
        if stop.trace is not None:
            stop.trace.save(run_dir)
        for _ in range(3):
            send_heartbeat(self.link, "plant", NodeState.FINALIZED, i)
            time.sleep(HEARTBEAT_PERIOD_S)
        stats["link"] = link_delta(self.link.stats.as_dict(), before)
        write_node_stats(run_dir, "plant", stats)
        return stats

    def _await_nodes(self, i: int) -> None:
        ready: set[str] = set()
        deadline = time.monotonic() + STARTUP_TIMEOUT_S
        while not set(self.wait_for) <= ready:
            if time.monotonic() > deadline:
                raise TimeoutError(f"plant: no heartbeat from {sorted(set(self.wait_for) - ready)}")
            send_heartbeat(self.link, "plant", NodeState.INACTIVE, i)
            end = time.monotonic() + HEARTBEAT_PERIOD_S
            while (left := end - time.monotonic()) > 0:
                msg = self.link.recv(left)
                if isinstance(msg, Heartbeat) and msg.state == NodeState.ACTIVE and msg.step == i:
                    ready.add(msg.node)
        send_heartbeat(self.link, "plant", NodeState.ACTIVE, i)


class _Stop:
    """One stop: the plant's periods, paced or in lockstep, with their timing."""

    def __init__(self, scenario: Any, link: Any, index: int, security: Any = None) -> None:
        self.index = index
        self.security = security  #: PlantSecurity when authenticating
        self.link = link
        self.assembly = PlantParts.from_scenario(scenario)
        self.mode = scenario.transport.mode
        self.period_s = 1.0 / scenario.controller.rate_hz
        self.fault_filter = link_fault_filter(scenario, "sensors")
        #: with command faults the ECU announces withheld commands; else a rejected frame is one
        self._corrupt_means_lost = link_fault_filter(scenario, "commands") is None
        self.lockstep_skipped = 0  #: periods whose command did not come (withheld, rejected)
        self.markers_withheld = 0  #: periods announced to the ECU: their marker did not reach it
        self._markers: MarkerShadow | None = None
        if self.fault_filter is not None and self.mode != "realtime":
            self._markers = MarkerShadow()
            self.fault_filter.wire_sink = []
        self._command: float | None = None
        self._sent_ns: dict[int, int] = {}
        self.round_trip_ns: list[int] = []
        self.lockstep_timeouts = 0
        self.watchdog_periods = 0
        #: lockstep: the instants of each period's hops (hil_bench.runner.hop_trace)
        self.trace = HopTrace("plant") if self.mode != "realtime" else None
        points = self.trace.points if self.trace is not None else None
        self._stamps = None if points is None else (points["step"], points["send"], points["sent"])

    def run(self, run_dir: Any) -> dict[str, Any]:
        wall0 = time.perf_counter()
        cpu0 = time.process_time()
        clock = None
        if self.mode == "realtime":
            clock = PeriodClock(self.period_s, spin_s=node_process.spin_s())
        if clock is not None:
            write_clock(run_dir, clock.t0_ns)
        steps = self._loop(clock)
        wall = time.perf_counter() - wall0
        stats = self._stats(steps, wall, clock)
        stats["cpu_cores"] = (time.process_time() - cpu0) / wall if wall > 0 else None
        if self.fault_filter is not None:
            stats["injected"] = dict(self.fault_filter.injector.counts)
        if self.security is not None:
            self.security.end_stop()
            stats["security"] = self.security.report()
        return stats

    def _take(self, msg: Any, rx_ns: int) -> None:
        if isinstance(msg, BrakeCommand):
            self._command = msg.pressure_cmd_bar
            sent = self._sent_ns.pop(msg.step, None)
            if sent is not None:
                self.round_trip_ns.append(rx_ns - sent)

    def _drain(self) -> None:
        recv = self.link.recv_timed
        while (got := recv(0.0)) is not None:
            self._take(*got)

    def _poll(self, timeout_s: float) -> None:
        got = self.link.recv_timed(timeout_s)
        if got is not None:
            self._take(*got)

    def _loop(self, clock: PeriodClock | None) -> int:
        a = self.assembly
        plant, faults, link = a.plant, a.sensor_faults, self.link
        security = self.security
        stamps = self._stamps
        now_ns = time.monotonic_ns
        steps = 0
        for k in range(a.n_steps):
            if security is not None:
                security.expect_period(k)
            if clock is not None:
                clock.wait_until(k + 1, self._poll)
                self._drain()  # a late period waits for nothing: take what has arrived
            if stamps is not None:
                stamps[0][k] = now_ns()
            command, self._command = self._command, None
            frame, truth = plant.step(command)
            frame = faults.apply(frame, truth.t_s)
            if security is not None:
                security.t_s = truth.t_s  # rejections are dated on plant time
            self.watchdog_periods += frame.period_end.watchdog
            self._sent_ns[k] = sent_ns = now_ns()
            if self.fault_filter is not None:
                self.fault_filter.t_s = truth.t_s
            link.send_many((frame, truth))
            if stamps is not None:
                stamps[1][k] = sent_ns
                stamps[2][k] = now_ns()
            if k % BEACON_PERIODS == BEACON_PERIODS - 1:
                send_heartbeat(link, "plant", NodeState.ACTIVE, self.index)
            steps = k + 1
            if clock is None:
                if self._markers is not None and not self._marker_delivered(k):
                    self.markers_withheld += 1  # the ECU runs this period on its clock
                    send_heartbeat(link, "plant", PERIOD_WITHHELD, k)
                self._await_command(k)
            if a.finished(truth):
                break
        return steps

    def _marker_delivered(self, k: int) -> bool:
        """Whether the frames this period put on the wire give the ECU period k's marker."""
        sink = self.fault_filter.wire_sink  # type: ignore[union-attr]
        delivered = self._markers.delivered(sink)  # type: ignore[union-attr]
        sink.clear()  # type: ignore[union-attr]
        return k in delivered

    def _await_command(self, k: int) -> None:
        deadline = time.monotonic() + LOCKSTEP_TIMEOUT_S
        stats = self.link.stats
        corrupt = stats.corrupt + self._rejected()
        while (left := deadline - time.monotonic()) > 0:
            # short slices: a frame the E2E check rejects ends no receive call by itself
            got = self.link.recv_timed(min(left, REJECT_POLL_S))
            if got is None:
                if self._corrupt_means_lost and stats.corrupt + self._rejected() > corrupt:
                    self.lockstep_skipped += 1
                    return
                continue
            msg, rx_ns = got
            self._take(msg, rx_ns)
            if isinstance(msg, BrakeCommand) and msg.step == k:
                if self.trace is not None:
                    self.trace.points["command_taken"][k] = time.monotonic_ns()
                    self.trace.points["command_rx"][k] = rx_ns
                return
            if (
                isinstance(msg, Heartbeat)
                and msg.state == NodeState.COMMAND_WITHHELD
                and msg.step == k
            ):
                self.lockstep_skipped += 1
                return
            if self._corrupt_means_lost and stats.corrupt + self._rejected() > corrupt:
                # rejected by the E2E or the SecOC check: nothing else will come
                self.lockstep_skipped += 1
                return
        self.lockstep_timeouts += 1

    def _rejected(self) -> int:
        """Frames the SecOC check rejected so far (0 when not authenticating)."""
        return 0 if self.security is None else sum(self.security.counts())

    def _stats(self, steps: int, wall_s: float, clock: PeriodClock | None) -> dict[str, Any]:
        sim_s = steps * self.period_s
        return {
            "stop": self.index,
            "steps": steps,
            "wall_s": wall_s,
            "realtime_factor": sim_s / wall_s if wall_s > 0 else None,
            "loop_lateness_ms": percentiles_ms(clock.lateness_ns if clock else []),
            "deadline_misses": clock.misses() if clock else None,
            "scheduler": node_process.describe(),
            "command_round_trip_ms": percentiles_ms(self.round_trip_ns),
            "lockstep_timeouts": self.lockstep_timeouts,
            "lockstep_skipped": self.lockstep_skipped,
            "markers_withheld": self.markers_withheld,
            "rejected_commands": self.assembly.plant.rejected_commands,
            "watchdog_periods": self.watchdog_periods,
            "t0_monotonic_ns": clock.t0_ns if clock else None,
        }
