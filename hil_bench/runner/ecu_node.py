"""The ECU process: the device under test behind a link (``hil-bench ecu``).

It buffers the sensor frames of a period and computes when the period's marker
(:class:`PeriodEnd`) arrives — in every mode, so lockstep over a link is the inproc run.
For each stop of its plan it builds a fresh ECU when the plant announces the stop (or, after
a restart, when it hears the beacon of the stop in progress and joins it there).
Measured: event age (arrival of the period marker against the plant clock, realtime) and
the compute time per step.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

from hil_bench.ecu.inbox import Period, PeriodInbox
from hil_bench.io.frame_log import FrameLog
from hil_bench.io.heartbeat import Heartbeat, NodeState
from hil_bench.messages import PeriodEnd, Truth
from hil_bench.runner.assemble import build_ecu, needs_truth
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
from hil_bench.runner.pacing import percentiles_ms
from hil_bench.runner.plan import Plan

#: The ECU gives up when nothing arrives from the plant for this long.
SILENCE_TIMEOUT_S = 30.0


class _EcuStop:
    """The ECU of one stop and its measurements."""

    def __init__(self, plan: Plan, index: int, link: Any, security: Any = None) -> None:
        scenario = plan.scenario(index)
        self.security = security  #: EcuSecurity when authenticating
        self.index = index
        self.run_dir: Path = plan.run_dir(index)
        self.realtime = scenario.transport.mode == "realtime"
        self.ecu = build_ecu(scenario)
        self.inbox = PeriodInbox(needs_truth(scenario))
        self.period_ns = round(1e9 / scenario.controller.rate_hz)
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
        self.event_age_ns: list[int] = []
        self.steps = 0
        self._t0_ns: int | None = None
        self._wall0 = time.perf_counter()
        self._cpu0 = time.process_time()

    def take(self, msg: Any, rx_ns: int, link: Any) -> None:
        if isinstance(msg, PeriodEnd) and self.realtime:
            if self._t0_ns is None:
                self._t0_ns = read_clock(self.run_dir)
            if self._t0_ns is not None:
                self.event_age_ns.append(rx_ns - (self._t0_ns + (msg.step + 1) * self.period_ns))
        for period in self.inbox.push(msg):
            self._compute(period, link)

    def _compute(self, period: Period, link: Any) -> None:
        t_start = time.perf_counter_ns()
        self.ecu.link_events = self.link_events()
        security = self.security
        if security is not None:
            security.step = period.end.step  # the freshness of what is sent for this step
            self.ecu.link_events = {
                **self.ecu.link_events,
                "security_rejected": security.new_rejections(),  # the plant's report
            }
        if self.fault_filter is not None:
            self.fault_filter.t_s = (period.end.step + 1) * self.ecu.setup.control_period_s
        command, estimates = self.ecu.step(
            period.edges, period.pressure, period.drum_speed, period.end, period.truth
        )
        link.send_many((command, estimates))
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
            "link": link_delta(link.stats.as_dict(), self.link_before),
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
            got = link.recv_timed(HEARTBEAT_PERIOD_S)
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
        write_node_stats(stop.run_dir, "ecu", stats)
        self.stops.append(stats)
