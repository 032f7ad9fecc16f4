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

from hil_bench.ecu.inbox import PeriodInbox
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
    """Run the scenario to its end; returns the wall time taken in seconds."""
    if link_fault_filter(assembly.scenario, "sensors") is None:
        return _loop(assembly, monitor, _direct(assembly), progress)
    return _with_links(assembly, monitor, progress)


def _direct(assembly: Assembly) -> Exchange:
    ecu, reads_truth = assembly.ecu, assembly.ecu_reads_truth

    def exchange(frame: SensorFrame, truth: Truth) -> tuple[float | None, EcuEstimates | None]:
        cmd, est = ecu.step(
            frame.edges, frame.pressure, frame.drum_speed, frame.period_end,
            truth if reads_truth else None,
        )  # fmt: skip
        return cmd.pressure_cmd_bar, est

    return exchange


def _with_links(assembly: Assembly, monitor: Monitor, progress: Progress | None) -> float:
    scenario, ecu = assembly.scenario, assembly.ecu
    channel = {"channel": f"inproc-{uuid.uuid4().hex}"}
    with (
        open_link("inproc", channel, role="plant") as plant_link,
        open_link("inproc", channel, role="ecu") as ecu_link,
    ):
        sensors = link_fault_filter(scenario, "sensors")
        commands = link_fault_filter(scenario, "commands")
        plant_link.tx_filter, ecu_link.tx_filter = sensors, commands
        events = LinkEvents(ecu_link)
        setup = ecu.setup
        inbox = PeriodInbox(
            assembly.ecu_reads_truth,
            control_period_s=setup.control_period_s,
            timer_tick_s=setup.timer_tick_s,
        )

        def exchange(frame: SensorFrame, truth: Truth) -> tuple[float | None, EcuEstimates | None]:
            sensors.t_s = commands.t_s = truth.t_s
            plant_link.send(frame)
            estimates = None
            k = frame.period_end.step

            def compute(periods: list) -> None:
                nonlocal estimates
                for period in periods:
                    ecu.link_events = events()
                    ecu.link_events["reordered"] += period.reordered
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
            "sensors": dict(sensors.injector.counts),
            "commands": dict(commands.injector.counts),
        }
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
