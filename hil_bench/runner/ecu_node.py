"""The ECU process: the device under test behind a link (``hil-bench ecu``).

It buffers the sensor frames of a period and computes one step per control period on its own
clock (``hil_bench.ecu.inbox``): when the period's marker (:class:`PeriodEnd`) arrives, or
without it when the clock says the period is over — in lockstep when the plant announces that
the marker was withheld (the period index is the ECU's time there, so lockstep over a link is
the inproc run), in realtime when the ECU's monotonic clock passes the period's end plus
``MARKER_GRACE_S``. So a bus-off, a lost marker or a burst of lost frames never stops the ECU:
its inputs go stale on its clock and the diagnostics see it within ``stale_after_s``.
For each stop of its plan it builds a fresh ECU when the plant announces the stop (or, after
a restart, when it hears the beacon of the stop in progress and joins it there).
Measured: event age (arrival of the period marker against the plant clock, realtime) and
the compute time per step; in realtime a marker older than the diagnostics' delay limit
counts as a late frame (LINK_DELAY).
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

from hil_bench.ecu.inbox import Period, PeriodInbox
from hil_bench.io.frame_log import FrameLog
from hil_bench.io.heartbeat import Heartbeat, NodeState
from hil_bench.messages import PeriodEnd, Truth
from hil_bench.runner import node_process
from hil_bench.runner.assemble import build_ecu
from hil_bench.runner.hop_trace import HopTrace
from hil_bench.runner.link_setup import (
    HEARTBEAT_PERIOD_S,
    LinkEvents,
    link_delta,
    link_fault_filter,
    open_node_link,
    read_clock,
    send_heartbeat,
    write_frame_log,
    write_node_stats,
)
from hil_bench.runner.lockstep import PERIOD_WITHHELD
from hil_bench.runner.pacing import StepClock, percentiles_ms
from hil_bench.runner.plan import Plan
from hil_bench.runner.plant_parts import needs_truth

#: The ECU gives up when nothing arrives from the plant for this long.
SILENCE_TIMEOUT_S = 30.0
#: Realtime: how long after a period's end the ECU waits for its marker before it runs the
#: period on its own clock (two periods at 1 kHz: the link's latency is ≈ 0.1–1 ms here,
#: docs/results/links.md; a VM pause of a few ms makes the ECU run without the marker, as a
#: real ECU's timer task would).
MARKER_GRACE_S = 0.002
#: Realtime: periods the ECU may fall behind its clock while frames are still queued.
BACKLOG_PERIODS = 5


class _EcuStop:
    """The ECU of one stop and its measurements."""

    def __init__(self, plan: Plan, index: int, link: Any, security: Any = None) -> None:
        scenario = plan.scenario(index)
        self.security = security  #: EcuSecurity when authenticating
        self.index = index
        self.run_dir: Path = plan.run_dir(index)
        self.realtime = scenario.transport.mode == "realtime"
        self.ecu = build_ecu(scenario)
        period_s = 1.0 / scenario.controller.rate_hz
        self.inbox = PeriodInbox(
            needs_truth(scenario),
            control_period_s=period_s,
            timer_tick_s=self.ecu.setup.timer_tick_s,
        )
        self.period_ns = round(1e9 / scenario.controller.rate_hz)
        self.clock = StepClock(period_s, MARKER_GRACE_S) if self.realtime else None
        cfg = self.ecu.diagnostics.cfg
        self._late_ns = round(cfg.delay_limit_periods * period_s * 1e9)
        self._late = 0  # realtime: markers older than the delay limit, since the last step
        self.fault_filter = link_fault_filter(scenario, "commands")
        link.tx_filter = self.fault_filter
        if security is not None:
            security.enter_stop(index)
            link.tx_filter = security.tx(self.fault_filter)
        self.link_events = LinkEvents(link)
        self.link_before = link.stats.as_dict()
        self.record = FrameLog()  # the stop's lossless record of what the ECU sent
        link.recorder = self.record
        self.compute_ns: list[int] = []
        #: lockstep: the instants of each period's hops (hil_bench.runner.hop_trace)
        self.trace = None if self.realtime else HopTrace("ecu")
        self.event_age_ns: list[int] = []
        self.steps = 0
        self._t0_ns: int | None = None
        self._wall0 = time.perf_counter()
        self._cpu0 = time.process_time()

    def take(self, msg: Any, rx_ns: int, link: Any) -> None:
        if self.trace is not None and isinstance(msg, PeriodEnd):
            self.trace.points["marker_taken"][msg.step] = time.monotonic_ns()
            self.trace.points["marker_rx"][msg.step] = rx_ns
        if isinstance(msg, PeriodEnd) and self.realtime:
            if self.inbox.is_restart(msg.step):
                self._t0_ns = None  # a restarted plant has a new time origin
            if self._t0_ns is None:
                self._t0_ns = read_clock(self.run_dir)
                if self.clock is not None:
                    self.clock.t0_ns = self._t0_ns
            if self._t0_ns is not None:
                age = rx_ns - (self._t0_ns + (msg.step + 1) * self.period_ns)
                self.event_age_ns.append(age)
                self._late += age > self._late_ns
        for period in self.inbox.push(msg):
            self._compute(period, link)

    def tick(self, step: int, link: Any) -> None:
        """The ECU's clock says period ``step`` is over (lockstep: the plant announced it)."""
        for period in self.inbox.tick(step):
            self._compute(period, link)

    def clock_tick(self, link: Any, idle: bool) -> None:
        """Realtime: run the newest period whose marker is overdue on the ECU's own clock.

        Only while the link is ``idle`` (nothing waiting to be read: the marker may be in the
        queue), or once the ECU is ``BACKLOG_PERIODS`` behind — so that an overloaded ECU
        drains its queue instead of spending its time on steps the queued markers would run.
        """
        if self.clock is not None:
            step = self.clock.overdue(time.monotonic_ns())
            last = self.inbox.last_step
            if step is not None and step > last and (idle or step - last > BACKLOG_PERIODS):
                self.tick(step, link)

    def wait_s(self) -> float:
        """Realtime: time until the next period's marker is overdue (inf elsewhere)."""
        if self.clock is None:
            return float("inf")
        return self.clock.wait_s(time.monotonic_ns(), self.inbox.last_step)

    def _compute(self, period: Period, link: Any) -> None:
        t_start = time.perf_counter_ns()
        trace = self.trace
        if trace is not None:
            trace.points["compute"][period.end.step] = time.monotonic_ns()
        events = self.link_events()
        # reorders across frame types show in the order of arrival, not in the alive counters
        events["reordered"] += period.reordered
        if self._late:
            events["late"], self._late = self._late, 0
        security = self.security
        if security is not None:
            security.step = period.end.step  # the freshness of what is sent for this step
            events["security_rejected"] = security.new_rejections()  # the plant's report
        self.ecu.link_events = events
        if self.fault_filter is not None:
            self.fault_filter.t_s = (period.end.step + 1) * self.ecu.setup.control_period_s
        command, estimates = self.ecu.step(
            period.edges, period.pressure, period.drum_speed, period.end, period.truth
        )
        if trace is not None:
            trace.points["computed"][period.end.step] = time.monotonic_ns()
        link.send_many((command, estimates))
        if trace is not None:
            trace.points["answered"][period.end.step] = time.monotonic_ns()
        if (
            not self.realtime
            and self.fault_filter is not None
            and self.fault_filter.withheld(("BrakeCommand", "BrakeCommandMac"))
        ):
            send_heartbeat(link, "ecu", NodeState.COMMAND_WITHHELD, period.end.step)
        self.compute_ns.append(time.perf_counter_ns() - t_start)
        self.steps += 1

    def stats(self, link: Any) -> dict[str, Any]:
        stats = {
            "stop": self.index,
            "steps": self.steps,
            "compute_ms": percentiles_ms(self.compute_ns),
            "event_latency_ms": percentiles_ms(self.event_age_ns),
            "cpu_cores": (time.process_time() - self._cpu0)
            / max(time.perf_counter() - self._wall0, 1e-9),
            "scheduler": node_process.describe(),
            "link": link_delta(link.stats.as_dict(), self.link_before),
            # steps run on the ECU's clock without their marker; markers of steps already run
            "clock_steps": self.inbox.ticks,
            "late_markers": self.inbox.late_markers,
            "reordered_arrivals": self.inbox.reordered,
        }
        if self.fault_filter is not None:
            stats["injected"] = dict(self.fault_filter.injector.counts)
        if self.security is not None:
            stats["security"] = self.security.report()
        return stats


class EcuNode:
    def __init__(self, plan: Plan, key: bytes | None = None) -> None:
        self.plan = plan
        self.stops: list[dict[str, Any]] = []
        self.security: Any | None = None
        if key is not None:  # authenticating (docs/security.md)
            from hil_bench.security.node_link import EcuSecurity

            self.security = EcuSecurity(key)

    def run(self) -> list[dict[str, Any]]:
        first = self.plan.scenario(0)
        subscribe = (Truth,) if needs_truth(first) else ()
        with open_node_link(first, "ecu", subscribe=subscribe) as link:
            if self.security is not None:
                self.security.install(link)
            self._serve(link)
        return self.stops

    def _serve(self, link: Any) -> None:
        stop: _EcuStop | None = None
        announced: int | None = None  # stop index the plant is waiting for us on
        next_beat = 0.0
        last_rx = time.monotonic()
        while True:
            now = time.monotonic()
            # authenticating, the ECU speaks when the plant has announced a stop: every
            # heartbeat it signs then carries that stop's freshness (docs/security.md)
            quiet = self.security is not None and announced is None
            if now >= next_beat and (stop is None or stop.steps == 0) and not quiet:
                state = NodeState.INACTIVE if announced is None else NodeState.ACTIVE
                send_heartbeat(link, "ecu", state, announced or 0)
                next_beat = now + HEARTBEAT_PERIOD_S
            got = link.recv_timed(min(HEARTBEAT_PERIOD_S, stop.wait_s() if stop else 1.0))
            if stop is not None:
                stop.clock_tick(link, idle=got is None)
            if got is None:
                if time.monotonic() - last_rx > SILENCE_TIMEOUT_S:
                    raise TimeoutError("ecu: no frame from the plant")
                continue
            msg, rx_ns = got
            last_rx = time.monotonic()
            if isinstance(msg, Heartbeat) and msg.node == "plant":
                if msg.state in (NodeState.INACTIVE, NodeState.ACTIVE):
                    if stop is None or stop.index != msg.step:
                        self._finish(stop, link)
                        stop = _EcuStop(self.plan, msg.step, link, self.security)
                    if msg.state == NodeState.INACTIVE:
                        announced = msg.step
                        send_heartbeat(link, "ecu", NodeState.ACTIVE, msg.step)
                elif (
                    msg.state == NodeState.FINALIZED and stop is not None and stop.index == msg.step
                ):
                    self._finish(stop, link)
                    stop, announced = None, None
                elif msg.state == NodeState.UNCONFIGURED:
                    self._finish(stop, link)
                    return
                elif msg.state == PERIOD_WITHHELD and stop is not None and not stop.realtime:
                    stop.tick(msg.step, link)
                continue
            if stop is not None:
                stop.take(msg, rx_ns, link)

    def _finish(self, stop: _EcuStop | None, link: Any) -> None:
        if stop is None:
            return
        link.flush()  # the last observation batch
        link.recorder = None
        send_heartbeat(link, "ecu", NodeState.FINALIZED, stop.index)
        stats = stop.stats(link)
        write_frame_log(stop.run_dir, "ecu", stop.record)
        if stop.trace is not None:
            stop.trace.save(stop.run_dir)
        write_node_stats(stop.run_dir, "ecu", stats)
        self.stops.append(stats)
