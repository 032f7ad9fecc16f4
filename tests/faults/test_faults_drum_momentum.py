"""The drum-speed sensor against the momentum balance of wheel and drum (issue 14).

The reference rig is built from the balance itself, independently of the ECU's code: the tyre
force F_x(t) is prescribed, the wheel's acceleration α(t) too, the pressure follows from the
wheel equation P = (−R F_x − I α)/γ_b and the drum speed from the drum equation integrated in
closed form, v_x(t) = v0 + ∫F_x/M_eq (slides Part I). Edges come from ω = ω0 + ∫α with the
encoder errors of the tudelft preset; sensors carry its noise.
"""

from __future__ import annotations

import json
import math
import sys
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from faults_synthetic import PERIOD_S, RADIUS_M, TICK_S, Rig

from hil_bench.ecu.diagnostics import DiagnosticsConfig, EcuDiagnostics
from hil_bench.faults.flags import FaultFlag as F
from hil_bench.faults.sensor_faults import SensorFaultInjector
from hil_bench.faults.spec import FaultSpec

INERTIA = 1.2
GAIN = 20.0
MASS = 350.0
V0 = 20.0
FX_MEAN = -2800.0  # N: ≈ 0.93 F_z, mid-ABS on dry asphalt
CYCLE_HZ = 8.0  # wheel cycles: α = ᾱ − 120 sin(2π 8 t) rad/s²
DRUM = DiagnosticsConfig(
    pressure_noise_std_bar=0.05, drum_speed_noise_std_mps=0.01, drum_equivalent_mass_kg=MASS
)
DURATION_S = 1.0
FAULT_S = 0.5


def fx(t):
    return FX_MEAN * (1 + 0.1 * np.sin(2 * math.pi * 5 * t))


def alpha(t):
    # the wheel follows the drum on average (ᾱ R = v̇_x), with ABS-like cycles about it
    return FX_MEAN / MASS / RADIUS_M - 120.0 * np.sin(2 * math.pi * CYCLE_HZ * t)


def drum_mps(t: float) -> float:
    """v0 + ∫ F_x / M_eq dt, in closed form."""
    w = 2 * math.pi * 5
    return V0 + FX_MEAN / MASS * (t + 0.1 * (1 - math.cos(w * t)) / w)


def rig(mass_error: float = 0.0) -> Rig:
    omega0 = 0.99 * V0 / RADIUS_M  # 1 % slip

    def pressure(t: float) -> float:
        return float((-RADIUS_M * fx(t) - INERTIA * alpha(t)) / GAIN)  # wheel equation

    def drum(t: float) -> float:
        return V0 + (drum_mps(t) - V0) * (1 + mass_error)

    return Rig(
        omega0_radps=omega0,
        alpha_radps2=alpha,
        pressure_bar=pressure,
        drum_mps=drum,
        pressure_noise_bar=0.05,
        drum_noise_mps=0.01,
    )


def drum_flags(specs=(), cfg: DiagnosticsConfig = DRUM, the_rig: Rig | None = None) -> list[float]:
    """Times of the steps that raised DRUM_SPEED_DRIFT."""
    r = the_rig or rig()
    diag = EcuDiagnostics(r.teeth, TICK_S, PERIOD_S, cfg)
    inj = SensorFaultInjector(list(specs), TICK_S, 3, teeth=r.teeth, control_period_s=PERIOD_S)
    out = []
    for t, frame in r.frames(DURATION_S):
        frame = inj.apply(frame, t)
        d = diag.step(t, frame.edges, frame.pressure, frame.drum_speed)
        if d.flags & F.DRUM_SPEED_DRIFT:
            out.append(t)
    return out


def drift(rate: float) -> FaultSpec:
    return FaultSpec("sensor_drift", FAULT_S, None, {"sensor": "drum_speed", "rate_per_s": rate})


def bias(value: float) -> FaultSpec:
    return FaultSpec("sensor_bias", FAULT_S, None, {"sensor": "drum_speed", "bias": value})


def test_reference_rig_is_a_braking_wheel():
    r = rig()
    p = [r.pressure_bar(t) for t in np.arange(0, DURATION_S, 0.01)]
    assert 20 < min(p) < max(p) < 70  # bar: an ABS-like pressure
    omega = r.omega_at(DURATION_S)
    slip = [RADIUS_M * omega(t) / drum_mps(t) - 1 for t in np.arange(0, DURATION_S, 0.01)]
    assert -0.15 < min(slip) < max(slip) < 0.0


def test_healthy_rig_raises_nothing():
    assert drum_flags() == []


def test_calibration_error_inside_the_tolerance_raises_nothing():
    # a drum whose inertia is 0.5 % above the ECU's M_eq (ε = 1 %)
    assert drum_flags(the_rig=rig(mass_error=-0.005)) == []


def test_calibration_error_beyond_the_tolerance_is_flagged():
    # 10 %: the balance no longer holds, as DiagnosticsConfig says it will then flag
    assert drum_flags(the_rig=rig(mass_error=-0.1))


@pytest.mark.parametrize("rate", [1.0, -1.0, 3.0])
def test_drift_detected_within_50_ms(rate):
    flagged = drum_flags([drift(rate)])
    assert flagged and FAULT_S <= flagged[0] <= FAULT_S + 0.05
    assert not drum_flags([drift(rate)], cfg=replace(DRUM, drum_equivalent_mass_kg=None))


def test_drift_below_the_smallest_detectable_rate_is_not_flagged():
    # d·W below the allowance's fixed part: the docs' limit, not a missed fault
    assert drum_flags([drift(0.2)]) == []


@pytest.mark.parametrize("value", [0.05, -0.05])
def test_bias_below_the_rate_check_is_detected(value):
    # the rate check needs a step above 1.2 a_max T + 4√2 σ + 2 LSB = 0.077 m/s
    assert not drum_flags([bias(value)], cfg=replace(DRUM, drum_equivalent_mass_kg=None))
    flagged = drum_flags([bias(value)])
    assert flagged and FAULT_S <= flagged[0] <= FAULT_S + 0.03


ROOT = Path(__file__).resolve().parents[2]
ABS_STOPS = sorted(p.stem for p in (ROOT / "scenarios").glob("abs_*.yaml"))


def run_with_drum_mass(name: str, out: Path) -> tuple[dict, Any]:
    """A shipped scenario in fast mode, the ECU told the drum's M_eq (what the runner's
    ``diagnostics_config`` fills from ``rig.drum`` once wired); summary and monitor trace."""
    from hil_bench.monitor.monitor import Monitor
    from hil_bench.runner.assemble import Assembly, diagnostics_config, monitor_setup
    from hil_bench.runner.inproc import run_inproc
    from hil_bench.runner.run import prepare_run_folder
    from hil_bench.scenario.load import load_scenario
    from hil_bench.scenario.params import nominal_rig

    scenario = load_scenario(ROOT / "scenarios" / f"{name}.yaml", [])
    prepare_run_folder(out, scenario)
    assembly = Assembly.from_scenario(scenario)
    cfg = diagnostics_config(scenario)
    if cfg.drum_equivalent_mass_kg is None:
        cfg = replace(cfg, drum_equivalent_mass_kg=scenario.rig.drum.equivalent_mass_kg)
    enc = nominal_rig(scenario).encoder
    period = 1.0 / scenario.controller.rate_hz
    assembly.ecu.diagnostics = EcuDiagnostics(enc.teeth, enc.timer_tick_s, period, cfg)
    monitor = Monitor(monitor_setup(scenario), None)
    summary = monitor.finish(out, run_inproc(assembly, monitor, None))
    return summary, monitor.trace


def drum_flag_times(trace: Any) -> list[float]:
    return [
        trace.truth[k].t_s for k, e in sorted(trace.ecu.items())
        if int(e.fault_flags) & F.DRUM_SPEED_DRIFT
    ]  # fmt: skip


def test_bad_day_drum_drift_detected_within_50_ms(tmp_path):
    """faults_bad_day: a 1 m/s² drum drift from 1.8 s, under ABS at ≈ 9 m/s."""
    summary, trace = run_with_drum_mass("faults_bad_day", tmp_path)
    (record,) = [f for f in summary["faults"] if f["kind"] == "sensor_drift"]
    assert record["detected_s"] is not None
    assert record["detected_s"] - record["start_s"] <= 0.05 + 1e-9
    # nothing before the drift (missed edges, pressure noise, frame loss before it)
    assert [t for t in drum_flag_times(trace) if t < 1.8] == []


@pytest.mark.parametrize("name", ABS_STOPS)
def test_shipped_abs_stops_raise_no_drum_flag_and_do_not_move(name, tmp_path):
    """Every shipped ABS stop without faults (the μ-jumps among them): the balance holds, so
    nothing is flagged and every pinned figure is the reference's (a pure addition)."""
    sys.path.insert(0, str(ROOT / "tests" / "reference"))
    import reference as ref

    summary, trace = run_with_drum_mass(name, tmp_path)
    assert drum_flag_times(trace) == []
    want = json.loads(ref.SUMMARIES.read_text())[name]
    got = ref.figures(summary)
    assert [k for k in want if not ref.close(want[k], got[k])] == []
