"""The plant side of a run's parts: the plant, its sensor-fault stage, when the stop ends.

What the plant node builds, apart from the ECU's modules (:mod:`hil_bench.runner.assemble`
adds the ECU and the monitor's setup), so that a plant process neither imports nor builds
the ECU's estimators and their compiled kernels.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from hil_bench.faults.sensor_faults import SensorFaultInjector
from hil_bench.faults.spec import FaultSpec
from hil_bench.messages import DRUM_SPEED_RESOLUTION_MPS, PRESSURE_RESOLUTION_BAR, Truth
from hil_bench.plant.plant import Plant, PlantParams
from hil_bench.plant.presets import plant_params_from_dict
from hil_bench.plant.sensors import DRUM_SPEED_RAW_MAX, PRESSURE_RAW_MAX
from hil_bench.scenario.schema import Scenario

#: Plant time after the stop (v_x below the stop speed) that a braking run goes on for, so the
#: traces show the release.
RUN_ON_AFTER_STOP_S = 0.05


@dataclass
class PlantParts:
    """What the plant side of one run is built of, from its scenario."""

    scenario: Scenario
    plant: Plant
    sensor_faults: SensorFaultInjector
    n_steps: int
    ecu_reads_truth: bool
    finished: Callable[[Truth], bool]

    @classmethod
    def from_scenario(cls, scenario: Scenario) -> PlantParts:
        return cls(**plant_side(scenario))


def plant_side(scenario: Scenario) -> dict:
    """:class:`PlantParts`' fields, built (also the first fields of the full assembly)."""
    period = 1.0 / scenario.controller.rate_hz
    return {
        "scenario": scenario,
        "plant": Plant(plant_params(scenario)),
        "sensor_faults": build_sensor_faults(scenario),
        "n_steps": math.ceil(scenario.duration_s / period - 1e-9),
        "ecu_reads_truth": needs_truth(scenario),
        "finished": stop_condition(scenario),
    }


def plant_params(scenario: Scenario) -> PlantParams:
    rig = scenario.rig.model_dump()
    return plant_params_from_dict(
        rig, scenario.road.schedule(), 1.0 / scenario.controller.rate_hz, scenario.seed
    )


def fault_specs(scenario: Scenario) -> list[FaultSpec]:
    specs = []
    for fault in scenario.faults:
        data = fault.model_dump()
        kind, start, end = data.pop("kind"), data.pop("start_s"), data.pop("end_s", None)
        specs.append(FaultSpec(kind=kind, start_s=start, end_s=end, params=data))
    return specs


def build_sensor_faults(scenario: Scenario) -> SensorFaultInjector:
    enc = scenario.rig.encoder
    return SensorFaultInjector(
        fault_specs(scenario),
        enc.timer_tick_s,
        scenario.seed,
        teeth=enc.teeth,
        control_period_s=1.0 / scenario.controller.rate_hz,
        edges_per_tooth=2 if enc.edges == "both" else 1,
        # the frame fields' ranges, exact multiples of the resolution: a clamped value rounds
        # to the field's limit, never past it (327.67 bar, not 327.675 -> 327.68)
        pressure_range_bar=(0.0, PRESSURE_RAW_MAX * PRESSURE_RESOLUTION_BAR),
        drum_speed_range_mps=(0.0, DRUM_SPEED_RAW_MAX * DRUM_SPEED_RESOLUTION_MPS),
    )


def needs_truth(scenario: Scenario) -> bool:
    """The research modes in which the ECU is given truth (``signals: true``, ``slip_truth``)."""
    return scenario.controller.signals == "true" or scenario.controller.type == "slip_truth"


def stop_condition(scenario: Scenario) -> Callable[[Truth], bool]:
    """A braking run on an inertial drum ends shortly after the drum falls below the stop speed."""
    if scenario.rig.drum.mode != "inertial" or scenario.controller.type == "none":
        return lambda truth: False
    stop_speed = scenario.braking.stop_speed_mps
    state = {"below_since": None}

    def finished(truth: Truth) -> bool:
        if truth.vx_mps >= stop_speed or truth.t_s < scenario.braking.start_s:
            return False
        if state["below_since"] is None:
            state["below_since"] = truth.t_s
        return truth.t_s - state["below_since"] >= RUN_ON_AFTER_STOP_S

    return finished
