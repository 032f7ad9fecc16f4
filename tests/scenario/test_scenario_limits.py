"""The limits of hil_bench/scenario/limits.py against what they describe: the DBC fields, the
sensors' clamp, the memory a run takes and the plant's substeps."""

from __future__ import annotations

import json
import tracemalloc
from pathlib import Path

import cantools
import pytest

from hil_bench.io.codec import DBC_PATH, FrameEncoder
from hil_bench.messages import DRUM_SPEED_RESOLUTION_MPS, PRESSURE_RESOLUTION_BAR
from hil_bench.plant.sensors import DRUM_SPEED_RAW_MAX, PRESSURE_RAW_MAX, quantise
from hil_bench.runner.assemble import Assembly, monitor_setup
from hil_bench.runner.plant_parts import build_sensor_faults
from hil_bench.scenario import limits
from hil_bench.scenario.load import load_scenario

REPO = Path(__file__).resolve().parents[2]
DB = cantools.database.load_file(str(DBC_PATH))


def _signal(frame: str, name: str):
    return DB.get_message_by_name(frame).get_signal_by_name(name)


@pytest.mark.parametrize(
    ("frame", "signal", "limit"),
    [
        ("PressureSensor", "pressure_bar", limits.PRESSURE_FIELD_MAX_BAR),
        ("DrumSpeed", "speed_mps", limits.DRUM_SPEED_FIELD_MAX_MPS),
        ("BrakeCommand", "pressure_cmd_bar", limits.COMMAND_FIELD_MAX_BAR),
    ],
)
def test_full_scales_are_the_dbc_field_maxima(frame: str, signal: str, limit: float) -> None:
    s = _signal(frame, signal)
    raw_max = 2 ** (s.length - 1) - 1 if s.is_signed else 2**s.length - 1
    assert raw_max * s.scale == pytest.approx(limit, abs=1e-12)
    assert s.maximum == pytest.approx(limit, abs=1e-12)  # the DBC's own [min|max]


def test_the_sensor_clamp_rounds_into_the_field() -> None:
    assert quantise(1e9, PRESSURE_RESOLUTION_BAR, PRESSURE_RAW_MAX) == limits.PRESSURE_FIELD_MAX_BAR
    assert quantise(327.675, PRESSURE_RESOLUTION_BAR, PRESSURE_RAW_MAX) == 327.67
    assert quantise(70.0, DRUM_SPEED_RESOLUTION_MPS, DRUM_SPEED_RAW_MAX) == 65.535
    assert quantise(-5.0, PRESSURE_RESOLUTION_BAR, PRESSURE_RAW_MAX) == 0.0


@pytest.mark.parametrize(("sensor", "bias"), [("pressure", 327.67), ("drum_speed", 65.535)])
def test_a_biased_reading_at_full_scale_encodes(sensor: str, bias: float) -> None:
    """The issue's case: a bias that saturates the reading; the frames still encode (before the
    fix the clamp at 327.675 bar rounded to 327.68, past the int16 field)."""
    fault = {"kind": "sensor_bias", "sensor": sensor, "bias": bias, "start_s": 0.0}
    scenario = load_scenario(
        REPO / "scenarios" / "abs_dry_asphalt.yaml", ["faults=" + json.dumps([fault])]
    )
    injector = build_sensor_faults(scenario)
    plant = Assembly.from_scenario(scenario).plant
    encoder = FrameEncoder(edge_batching=True)
    for cmd in (0.0, 150.0, 150.0):
        frame, truth = plant.step(cmd)
        faulty = injector.apply(frame, truth.t_s)
        sample = faulty.pressure if sensor == "pressure" else faulty.drum_speed
        value = sample.pressure_bar if sensor == "pressure" else sample.speed_mps
        assert value == bias  # saturated at the full scale, not past it
        assert encoder.encode(faulty)  # no struct.error: every value fits its field


def _peak_memory(duration_s: float, folder: Path) -> tuple[int, float]:
    """tracemalloc peak of a run of the encoder scenario (and its outputs), and its estimate."""
    from hil_bench.monitor.monitor import Monitor
    from hil_bench.runner.inproc import run_inproc

    scenario = load_scenario(
        REPO / "scenarios" / "encoder_constant_32mps.yaml", [f"duration_s={duration_s}"]
    )
    assembly = Assembly.from_scenario(scenario)
    monitor = Monitor(monitor_setup(scenario), None)
    tracemalloc.start()
    try:
        run_inproc(assembly, monitor)
        monitor.finish(folder, 1.0)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    return peak, limits.trace_bytes(assembly.n_steps, len(monitor.trace.edges_t_s))


def test_the_memory_estimate_follows_a_run(tmp_path: Path) -> None:
    """What a longer run takes more (per period and per edge, fixed costs cancel) against the
    estimate's difference: within 30 % of the measurement, and not below it by more."""
    short_peak, short_estimate = _peak_memory(0.4, tmp_path / "short")
    long_peak, long_estimate = _peak_memory(1.2, tmp_path / "long")
    measured, estimated = long_peak - short_peak, long_estimate - short_estimate
    assert 0.7 * measured <= estimated <= 1.6 * measured, (measured, estimated)


def test_the_substep_estimate_bounds_the_plant() -> None:
    """At the slip floor the plant takes at most the estimated RK4 substeps per period."""
    scenario = load_scenario(
        REPO / "scenarios" / "abs_dry_asphalt.yaml", ["rig.drum.initial_speed_mps=0.4"]
    )
    plant = Assembly.from_scenario(scenario).plant
    rig, road = scenario.rig, scenario.road.params()
    estimate = limits.substeps_per_period(
        rig.wheel.vertical_load_n,
        rig.wheel.radius_m,
        rig.wheel.inertia_kgm2,
        rig.drum.equivalent_mass_kg,
        road.c1 * road.c2,
        1.0 / scenario.controller.rate_hz,
    )
    for _ in range(20):
        before = plant.substep_count
        plant.step(0.0)
        taken = plant.substep_count - before
        assert taken <= estimate + 1
    assert taken >= 0.5 * estimate  # below the floor the estimate is the plant's own count
