"""A real bus recording for the replay tests: a short inproc run whose plant link records."""

from __future__ import annotations

import uuid
from pathlib import Path

from hil_bench.ecu.inbox import PeriodInbox
from hil_bench.io.link import open_link
from hil_bench.io.recording import BusRecorder
from hil_bench.runner.assemble import Assembly
from hil_bench.scenario.load import load_scenario


def record_short_run(scenario_path: Path, out: Path, periods: int = 60) -> Path:
    """Plant and ECU of ``scenario_path`` over a pair of inproc links for ``periods`` periods;
    the plant's link records what it sends and receives (python-can's writer for ``out``)."""
    assembly = Assembly.from_scenario(load_scenario(scenario_path))
    channel = {"channel": f"rec-{uuid.uuid4().hex}"}
    inbox = PeriodInbox(assembly.ecu_reads_truth)
    command = None
    with (
        BusRecorder(out) as recorder,
        open_link("inproc", channel, role="plant", recorder=recorder) as plant,
        open_link("inproc", channel, role="ecu") as ecu,
    ):
        for _ in range(periods):
            frame, truth = assembly.plant.step(command)
            plant.send(frame)
            plant.send(truth)
            while (msg := ecu.recv(0.0)) is not None:
                for period in inbox.push(msg):
                    cmd, est = assembly.ecu.step(
                        period.edges, period.pressure, period.drum_speed, period.end, None
                    )
                    ecu.send(cmd)
                    ecu.send(est)
            command = None
            while (msg := plant.recv(0.0)) is not None:
                if hasattr(msg, "pressure_cmd_bar") and not hasattr(msg, "omega_radps"):
                    command = msg.pressure_cmd_bar
    return out
