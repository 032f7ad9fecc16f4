"""The monitor process (``hil-bench monitor``): the live view of a run, and its run folder.

Observation never back-pressures the loop (DESIGN §10): live, the monitor subscribes only to
the observation streams (truth, the ECU's estimates; best-effort, batched, may drop) and the
heartbeats, and feeds Rerun from them. The plant and the ECU each keep a lossless record of
the frames they sent (``plant_frames.npz``, ``ecu_frames.npz``, :mod:`hil_bench.io.frame_log`)
and save it at the end of the stop, before their stats file. When the plant reports
FINALIZED, the monitor waits for the ECU's FINALIZED (or a timeout), reads both records and
the nodes' stats, merges the records in time order into ``bus.blf`` (python-can's BLF writer,
for ``hil-bench replay``), decodes them with the live links' E2E decoder into the trace, and
writes summary.json and the traces. Periods missing from the records (an ECU killed by a
``process_restart`` fault never saves its record) are taken from the live rows.
``summary.json.observation`` counts the live rows and the drops. A stop the plant abandoned (a
restarted plant announces the next one) is written too, marked ``interrupted``.
"""

from __future__ import annotations

import time
from typing import Any

from hil_bench.io.heartbeat import Heartbeat, NodeState
from hil_bench.messages import EcuEstimates, EncoderEdge, PeriodEnd, PressureSample, Truth
from hil_bench.monitor.monitor import Monitor
from hil_bench.monitor.summary import transport_counts
from hil_bench.runner.assemble import monitor_setup
from hil_bench.runner.link_setup import (
    HEARTBEAT_PERIOD_S,
    frame_log_path,
    link_delta,
    open_node_link,
    read_node_stats,
    send_heartbeat,
)
from hil_bench.runner.plan import Plan

#: After the plant's FINALIZED, wait at most this long for the ECU's.
DRAIN_TIMEOUT_S = 5.0
#: ... and this long for the plant's and the ECU's stats files.
STATS_TIMEOUT_S = 10.0
#: Period of the monitor's ACTIVE beacon during a stop (its liveness, for any subscriber), s.
BEACON_PERIOD_S = 0.1
#: Silent this long during a stop whose plant record is saved: the plant is FINALIZED, s.
FINAL_SILENCE_S = 0.5
#: Give up when nothing arrives for this long.
SILENCE_TIMEOUT_S = 60.0
#: The merged record of the stop's frames (python-can BLF), for ``hil-bench replay``.
RECORDING = "bus.blf"
#: The nodes whose frame records make the run folder.
RECORDING_NODES = ("plant", "ecu")


class _MonitorStop:
    """The monitor's view of one stop: live rows while it runs, the records after it."""

    def __init__(self, plan: Plan, index: int, rerun: Any | None, link: Any) -> None:
        self.index = index
        self.run_dir = plan.run_dir(index)
        self.run_dir.mkdir(parents=True, exist_ok=True)
        for node in RECORDING_NODES:  # a record of an earlier run in this folder is stale
            frame_log_path(self.run_dir, node).unlink(missing_ok=True)
        self.setup = monitor_setup(plan.scenario(index))
        self.monitor = Monitor(self.setup, rerun)
        self.link_before = link.stats.as_dict()
        self.wall0 = time.perf_counter()
        self.cpu0 = time.process_time()
        self.plant_final = False
        self.ecu_final = False

    def take(self, msg: Any) -> None:
        if isinstance(msg, (Truth, EcuEstimates)):
            self.monitor.add_live(msg)

    def finish(self, link: Any, interrupted: bool) -> dict[str, Any]:
        live_wall = time.perf_counter() - self.wall0
        live_cpu = (time.process_time() - self.cpu0) / live_wall if live_wall > 0 else None
        own = link_delta(link.stats.as_dict(), self.link_before)
        wait = 0.0 if interrupted else STATS_TIMEOUT_S
        plant = read_node_stats(self.run_dir, "plant", wait) or {}
        ecu = read_node_stats(self.run_dir, "ecu", wait) or {}
        monitor = self.monitor
        t_assemble = time.perf_counter()
        observation = _assemble(monitor, self.run_dir, {"plant": plant, "ecu": ecu})
        observation["assemble_s"] = time.perf_counter() - t_assemble
        observation["monitor_live_cpu_cores"] = live_cpu
        monitor.setup = _with_stats(monitor.setup, plant, ecu, own, observation)
        wall = time.perf_counter() - self.wall0
        summary = monitor.finish(self.run_dir, plant.get("wall_s", wall))
        if interrupted:
            summary["interrupted"] = True
            from hil_bench.monitor.outputs import write_summary

            write_summary(self.run_dir, summary)
        return summary


def _assemble(monitor: Monitor, run_dir: Any, stats: dict[str, dict]) -> dict[str, Any]:
    """Rebuild the stop's trace from the nodes' frame records; write ``bus.blf``.

    The live rows stay where a record has no row for a period (a node that died before saving).
    Returns the observation accounting for summary.json.
    """
    from hil_bench.io.codec import FrameDecoder
    from hil_bench.io.frame_log import merge_records, read_record
    from hil_bench.io.recording import BusRecorder
    from hil_bench.io.stats import LinkStats
    from hil_bench.monitor.trace import RunTrace

    live = monitor.trace
    logs, used = [], []
    for node in RECORDING_NODES:
        path = frame_log_path(run_dir, node)
        if stats.get(node) and path.exists():
            logs.append(read_record(path))
            used.append(node)
    trace = RunTrace()
    decoder = FrameDecoder(stats=LinkStats())
    pressure: PressureSample | None = None
    pressure_meas: dict[int, float] = {}
    with BusRecorder(run_dir / RECORDING) as recorder:
        for t_ns, frame_id, data, is_fd in merge_records(logs):
            recorder.record(frame_id, data, is_fd, rx=False, timestamp_s=t_ns * 1e-9)
            for msg in decoder.decode(frame_id, data):
                cls = type(msg)
                if cls is EncoderEdge:
                    trace.add_edges((msg,), monitor.setup.timer_tick_s, monitor._unwrap)
                elif cls is PressureSample:
                    pressure = msg
                elif cls is PeriodEnd:
                    if pressure is not None and pressure.valid:
                        pressure_meas[msg.step] = pressure.pressure_bar
                    pressure = None
                elif cls is Truth:
                    trace.add_truth(msg)
                elif cls is EcuEstimates:
                    trace.add_ecu(msg)
    counts = {
        "records": used,
        "truth_rows": len(trace.truth),
        "ecu_rows": len(trace.ecu),
        "live_truth_rows": len(live.truth),
        "live_ecu_rows": len(live.ecu),
    }
    from_live = {"truth": 0, "ecu": 0}
    for name, rows, live_rows in (("truth", trace.truth, live.truth), ("ecu", trace.ecu, live.ecu)):
        for step, row in live_rows.items():
            if step not in rows:
                rows[step] = row
                from_live[name] += 1
    if trace.truth:
        expected = len(trace.truth)
        counts["live_truth_dropped"] = sum(1 for k in trace.truth if k not in live.truth)
        counts["live_ecu_dropped"] = sum(1 for k in trace.ecu if k not in live.ecu)
        counts["periods"] = expected
    counts["rows_from_live"] = from_live
    counts["record_stats"] = {
        k: getattr(decoder.stats, k) for k in ("received", "lost", "corrupt", "duplicates")
    }
    monitor.trace = trace
    monitor._pressure_meas = pressure_meas
    return counts


class MonitorNode:
    def __init__(self, plan: Plan, rerun: Any | None = None) -> None:
        self.plan = plan
        self.rerun = rerun
        self.summaries: list[dict[str, Any]] = []

    def run(self) -> list[dict[str, Any]]:
        # The live path is observation only (truth and estimates, best-effort, batched): a
        # starved monitor drops live rows and never back-pressures the plant.
        with open_node_link(self.plan.scenario(0), "observer") as link:
            self._listen(link)
        return self.summaries

    def _listen(self, link: Any) -> None:
        stop: _MonitorStop | None = None
        next_beat = 0.0
        last_rx = time.monotonic()
        drain_until: float | None = None
        while True:
            now = time.monotonic()
            if now >= next_beat:  # waiting: every 20 ms; during a stop, a beacon every 0.1 s
                if stop is None:
                    send_heartbeat(link, "monitor", NodeState.INACTIVE)
                    next_beat = now + HEARTBEAT_PERIOD_S
                else:
                    send_heartbeat(link, "monitor", NodeState.ACTIVE, stop.index)
                    next_beat = now + BEACON_PERIOD_S
            if (
                stop is not None
                and drain_until is not None
                and (now >= drain_until or stop.ecu_final)
            ):
                self._finish(stop, link, interrupted=False)
                stop, drain_until = None, None
                if self.plan.is_single:
                    return  # its one stop: the plant's UNCONFIGURED adds nothing
            msg = link.recv(HEARTBEAT_PERIOD_S)
            if msg is None:
                if (
                    stop is not None
                    and not stop.plant_final
                    and now - last_rx > FINAL_SILENCE_S
                    and frame_log_path(stop.run_dir, "plant").exists()
                ):
                    # the plant saved its record, so it is FINALIZED, but a starved monitor
                    # dropped those heartbeats with the live rows (observation drops under load)
                    stop.plant_final = True
                    drain_until = now + DRAIN_TIMEOUT_S
                if now - last_rx > SILENCE_TIMEOUT_S:
                    raise TimeoutError("monitor: no frame from the plant")
                continue
            last_rx = now
            if isinstance(msg, Heartbeat):
                if msg.node == "ecu" and msg.state == NodeState.FINALIZED and stop is not None:
                    stop.ecu_final = stop.ecu_final or msg.step == stop.index
                if msg.node != "plant":
                    continue
                if msg.state in (NodeState.INACTIVE, NodeState.ACTIVE):
                    if stop is not None and stop.index != msg.step:  # the plant moved on
                        self._finish(stop, link, interrupted=not stop.plant_final)
                        stop, drain_until = None, None
                    if stop is None:
                        stop = _MonitorStop(self.plan, msg.step, self.rerun, link)
                    if msg.state == NodeState.INACTIVE:
                        send_heartbeat(link, "monitor", NodeState.ACTIVE, msg.step)
                elif msg.state == NodeState.FINALIZED and stop is not None:
                    if msg.step == stop.index and not stop.plant_final:
                        stop.plant_final = True
                        drain_until = time.monotonic() + DRAIN_TIMEOUT_S
                elif msg.state == NodeState.UNCONFIGURED:
                    if stop is not None:
                        self._finish(stop, link, interrupted=not stop.plant_final)
                    return
                continue
            if stop is not None:
                stop.take(msg)

    def _finish(self, stop: _MonitorStop, link: Any, interrupted: bool) -> None:
        self.summaries.append(stop.finish(link, interrupted))


def _with_stats(
    setup: Any, plant: dict, ecu: dict, monitor_link: dict, observation: dict[str, Any]
) -> Any:
    """Fold the nodes' timing and link counts into the monitor's run context.

    ``transport`` counts the control path (the plant's and the ECU's links); each node's own
    view is in ``transport.by_node``; the monitor's best-effort live link is also reported
    apart, in ``transport.observation_live``.
    """
    from dataclasses import replace

    links = {"plant": plant.get("link"), "ecu": ecu.get("link"), "monitor": monitor_link}
    transport = transport_counts(links) | {
        "observation_live": {
            k: monitor_link.get(k) for k in ("received", "lost", "corrupt", "duplicates", "resyncs")
        },
        "injected": {
            direction: node["injected"]
            for direction, node in (("sensors", plant), ("commands", ecu))
            if "injected" in node
        },
    }
    timing = {
        "realtime_factor": plant.get("realtime_factor"),
        "event_latency_ms": ecu.get("event_latency_ms") or {"p50": None, "p99": None, "max": None},
        "loop_lateness_ms": plant.get("loop_lateness_ms"),
        "deadline_misses": plant.get("deadline_misses"),
        "command_round_trip_ms": plant.get("command_round_trip_ms"),
        "ecu_compute_ms": ecu.get("compute_ms"),
        "lockstep_timeouts": plant.get("lockstep_timeouts"),
        # CPU of each process over the stop, in cores (the monitor's while the stop ran live)
        "cpu_cores": {
            "plant": plant.get("cpu_cores"),
            "ecu": ecu.get("cpu_cores"),
            "monitor": observation.get("monitor_live_cpu_cores"),
        },
    }
    context = replace(setup.context, timing=timing, transport_stats=transport)
    if plant.get("security"):  # the plant's SecOC report (docs/security.md)
        context = replace(context, security=plant["security"])
    extra = {"nodes": {"plant": plant, "ecu": ecu}, "observation": observation}
    return replace(setup, context=context, extra_summary=extra)
