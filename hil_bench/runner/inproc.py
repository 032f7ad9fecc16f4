"""``--transport inproc --mode fast``: plant, ECU and monitor in one process, as fast as possible.

Each control period: the plant advances under the last command and emits its sensor frame
and truth; the sensor-fault stage transforms the frame; the ECU computes the next command
from the frame; the monitor records. The order is the one lockstep keeps over the links, so
the results are the same to the last bit.

With link faults in the scenario the frames cross a pair of in-memory links (the ``inproc``
transport: encoded, E2E-protected, faulted by the links' transmit filters, checked on
receipt), so a lost period marker or command has the same effect as on a real bus.
"""

from __future__ import annotations

import time
import uuid
from collections.abc import Callable
from dataclasses import replace

from hil_bench.ecu.inbox import PeriodInbox
from hil_bench.estimators import jit
from hil_bench.io.link import open_link
from hil_bench.messages import BrakeCommand, EcuEstimates, SensorFrame, Truth
from hil_bench.monitor.monitor import Monitor
from hil_bench.runner.assemble import Assembly
from hil_bench.runner.link_setup import LinkEvents, link_fault_filter

#: Called as progress(step, n_steps) every ~0.5 s of wall time.
Progress = Callable[[int, int], None]
#: One period's exchange: (sensor frame, truth) -> (command for the plant, the ECU's estimates).
Exchange = Callable[[SensorFrame, Truth], tuple[float | None, EcuEstimates | None]]


def run_inproc(assembly: Assembly, monitor: Monitor, progress: Progress | None = None) -> float:
    """Run the scenario to its end; returns the wall time taken in seconds.

    With ``security.authenticate`` on, the frames cross the links too, signed by the ECU and
    verified by the plant under a key made for this run (one process: it never leaves memory).
    """
    from hil_bench.security.policy import authenticates

    jit.warm_up()  # not inside the first period (a realtime inproc run keeps its deadlines)
    authenticate = authenticates(assembly.scenario)
    if link_fault_filter(assembly.scenario, "sensors") is None and not authenticate:
        return _loop(assembly, monitor, _direct(assembly), progress)
    return _with_links(assembly, monitor, progress, authenticate)


def _direct(assembly: Assembly) -> Exchange:
    ecu, reads_truth = assembly.ecu, assembly.ecu_reads_truth

    def exchange(frame: SensorFrame, truth: Truth) -> tuple[float | None, EcuEstimates | None]:
        cmd, est = ecu.step(
            frame.edges, frame.pressure, frame.drum_speed, frame.period_end,
            truth if reads_truth else None,
        )  # fmt: skip
        return cmd.pressure_cmd_bar, est

    return exchange


def _with_links(
    assembly: Assembly, monitor: Monitor, progress: Progress | None, authenticate: bool = False
) -> float:
    from hil_bench.security.node_link import link_frames, secure_pair

    scenario, ecu = assembly.scenario, assembly.ecu
    channel = {"channel": f"inproc-{uuid.uuid4().hex}"}
    plant_frames = link_frames("plant") if authenticate else {}
    ecu_frames = link_frames("ecu") if authenticate else {}
    with (
        open_link("inproc", channel, role="plant", **plant_frames) as plant_link,
        open_link("inproc", channel, role="ecu", **ecu_frames) as ecu_link,
    ):
        sensors = link_fault_filter(scenario, "sensors")
        commands = link_fault_filter(scenario, "commands")
        plant_link.tx_filter, ecu_link.tx_filter = sensors, commands
        plant_sec = ecu_sec = None
        if authenticate:
            from hil_bench.security.keys import generate_key

            key = generate_key()
            plant_sec, ecu_sec = secure_pair(key, plant_link, ecu_link, sensors, commands)
        events = LinkEvents(ecu_link)
        setup = ecu.setup
        inbox = PeriodInbox(
            assembly.ecu_reads_truth,
            control_period_s=setup.control_period_s,
            timer_tick_s=setup.timer_tick_s,
        )

        def exchange(frame: SensorFrame, truth: Truth) -> tuple[float | None, EcuEstimates | None]:
            for faults in (sensors, commands):
                if faults is not None:
                    faults.t_s = truth.t_s
            if plant_sec is not None:
                plant_sec.expect_period(frame.period_end.step)
                plant_sec.t_s = truth.t_s
            plant_link.send(frame)
            estimates = None
            k = frame.period_end.step

            def compute(periods: list) -> None:
                nonlocal estimates
                for period in periods:
                    ecu.link_events = events()
                    ecu.link_events["reordered"] += period.reordered
                    if ecu_sec is not None:  # as the ECU node does (runner/ecu_node.py)
                        ecu_sec.step = period.end.step
                        ecu.link_events["security_rejected"] = ecu_sec.new_rejections()
                    cmd, estimates = ecu.step(
                        period.edges, period.pressure, period.drum_speed, period.end,
                        truth if assembly.ecu_reads_truth else None,
                    )  # fmt: skip
                    ecu_link.send(cmd)

            while (msg := ecu_link.recv(0.0)) is not None:
                compute(inbox.push(msg))
            compute(inbox.tick(k))  # the marker did not come: the ECU's clock runs the period
            command = None
            # as the lockstep plant: commands up to the answer to period k; the rest stay queued
            while (msg := plant_link.recv(0.0)) is not None:
                if isinstance(msg, BrakeCommand):
                    command = msg.pressure_cmd_bar
                    if msg.step == k:
                        break
            return command, estimates

        wall = _loop(assembly, monitor, exchange, progress)
        monitor.link_stats = {
            "plant": plant_link.stats.as_dict(),
            "ecu": ecu_link.stats.as_dict(),
        }
        monitor.injected = {
            direction: dict(faults.injector.counts)
            for direction, faults in (("sensors", sensors), ("commands", commands))
            if faults is not None
        }
        if plant_sec is not None:
            plant_sec.end_stop()
            context = replace(monitor.setup.context, security=plant_sec.report())
            monitor.setup = replace(monitor.setup, context=context)
    return wall


def _loop(
    assembly: Assembly, monitor: Monitor, exchange: Exchange, progress: Progress | None
) -> float:
    plant, faults = assembly.plant, assembly.sensor_faults
    n_steps = assembly.n_steps
    command: float | None = None
    wall0 = time.perf_counter()
    next_report = wall0 + 2.0  # no progress line for short runs
    for k in range(n_steps):
        frame, truth = plant.step(command)
        frame = faults.apply(frame, truth.t_s)
        command, estimates = exchange(frame, truth)
        monitor.record(frame, truth, estimates)
        if assembly.finished(truth):
            break
        if progress is not None and (now := time.perf_counter()) >= next_report:
            progress(k + 1, n_steps)
            next_report = now + 0.5
    return time.perf_counter() - wall0
