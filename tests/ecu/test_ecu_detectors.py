"""The issue-14 detectors against hand-computed and synthetic cases: the edge-timing noise
statistic (EDGE_JITTER) and the pressure residual's trend (drift)."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "faults"))
from faults_synthetic import PERIOD_S, TICK_S, Rig  # the shared synthetic rig

from hil_bench.ecu.diagnostics import DiagnosticsConfig, EcuDiagnostics
from hil_bench.ecu.diagnostics.brake_model import ResidualTrend
from hil_bench.ecu.diagnostics.encoder import EncoderMonitor, WheelBounds
from hil_bench.faults.flags import FaultFlag as F
from hil_bench.faults.sensor_faults import SensorFaultInjector
from hil_bench.faults.spec import FaultSpec
from hil_bench.messages import PRESSURE_RESOLUTION_BAR, EncoderEdge

TEETH = 60
PITCH_TICKS = 1250  # 1.25 ms a pitch: ω = (2π/60)/1.25 ms = 83.8 rad/s


def _jitter_flags(shift_ticks: int) -> int:
    """A constant-speed stream on whole ticks (Δ⁴t = 0 exactly) with edge 20 shifted."""
    cfg = DiagnosticsConfig()
    mon, dyn = EncoderMonitor(TEETH, TICK_S, PERIOD_S, cfg), WheelBounds(cfg)
    flags = 0
    for j in range(40):
        t = 10_000 + j * PITCH_TICKS + (shift_ticks if j == 20 else 0)
        flags |= mon.edge(EncoderEdge(t, j), t, dyn)
    return flags


def test_one_displaced_edge_against_the_hand_computed_threshold() -> None:
    """A single edge displaced by δ enters five fourth differences with the weights
    (1, −4, 6, −4, 1): Σ(Δ⁴t)² = 70 δ². The window of 8 flags when its mean exceeds
    (3·√70 σ_t)², i.e. when δ > √72 σ_t, σ_t² = (σ_φ/ω)² + tick²/12 with σ_φ = 2.5e-4/5."""
    omega = (2 * math.pi / TEETH) / (PITCH_TICKS * TICK_S)
    sigma_t = math.sqrt((2.5e-4 / 5 / omega) ** 2 + TICK_S**2 / 12)
    k_min = math.floor(math.sqrt(72) * sigma_t / TICK_S) + 1  # 6 ticks
    assert k_min == 6
    assert _jitter_flags(0) & F.EDGE_JITTER == 0
    assert _jitter_flags(k_min - 1) & F.EDGE_JITTER == 0
    assert _jitter_flags(k_min) & F.EDGE_JITTER


def _diagnose(rig: Rig, duration_s: float, specs: list[FaultSpec]) -> list[tuple[float, int]]:
    cfg = DiagnosticsConfig(pressure_noise_std_bar=0.05, drum_speed_noise_std_mps=0.01)
    diag = EcuDiagnostics(rig.teeth, TICK_S, PERIOD_S, cfg)
    inj = SensorFaultInjector(specs, TICK_S, 3, teeth=rig.teeth, control_period_s=PERIOD_S)
    out = []
    for t, frame in rig.frames(duration_s):
        frame = inj.apply(frame, t)
        d = diag.step(t, frame.edges, frame.pressure, frame.drum_speed)
        out.append((t, d.flag_bits))
    return out


def _abs_alpha(t: np.ndarray) -> np.ndarray:
    """ABS-like wheel cycles, 6 Hz, −750 … +450 rad/s² (the healthy streams' of tests/faults)."""
    w = 2 * math.pi / 0.16
    return -600 * np.sin(w * t) + 150 * np.cos(2 * w * t)


BRAKING_RIGS = {
    "hard braking −2000 rad/s²": Rig(
        omega0_radps=83.0, alpha_radps2=-2000.0, pressure_bar=lambda t: 122.0,
        drum_mps=lambda t: 25.0,
    ),
    "ABS-like cycles": Rig(
        omega0_radps=80.0, alpha_radps2=_abs_alpha,
        pressure_bar=lambda t: max(0.0, -float(_abs_alpha(np.array(t))) * 1.2 / 20) + 2.0,
        drum_mps=lambda t: 25.0, pressure_noise_bar=0.05, drum_noise_mps=0.01,
    ),
}  # fmt: skip


@pytest.mark.parametrize("name", sorted(BRAKING_RIGS))
def test_braking_without_jitter_does_not_alarm_and_20_us_jitter_does(name: str) -> None:
    """Braking dynamics stay out of Δ⁴t at speed (the worst-case Δ³ bound had to be 20× looser
    than the jitter); a 20 µs jitter is flagged within 10 ms of its start (20 ms at −2000
    rad/s²), never before."""
    rig = BRAKING_RIGS[name]
    duration = 0.03 if "hard" in name else 0.6
    clean = _diagnose(rig, duration, [])
    assert not any(f & F.EDGE_JITTER for _, f in clean)
    start = duration / 3
    spec = FaultSpec("edge_jitter", start, duration, {"std_s": 20e-6})
    hits = [t for t, f in _diagnose(rig, duration, [spec]) if f & F.EDGE_JITTER]
    # −2000 rad/s² from 83 rad/s: the wheel is below the statistic's 30 rad/s within the 20 ms
    # of jitter, and the constant-deceleration allowance (∝ α³/ω⁷) grows as it slows
    limit_s = 0.020 if "hard" in name else 0.010
    assert hits and hits[0] - start <= limit_s, hits[:3]
    assert not any(t < start for t in hits)


# -- pressure drift ---------------------------------------------------------------------------

CFG = DiagnosticsConfig()  # window 20 ms, 0.3 bar on its own, 5 % relative, 3 ms of lag


def _trend_run(residual, model, n: int) -> list[bool]:
    trend = ResidualTrend(CFG, PERIOD_S, PRESSURE_RESOLUTION_BAR)
    out = []
    for k in range(n):
        p, p_prev = model(k), model(k - 1)
        out.append(trend.step(residual(k, p), p, p - p_prev))
    return out


def test_a_40_bar_per_s_drift_at_constant_pressure_is_flagged_by_hand_count() -> None:
    """Held pressure (model change 0): the allowance is 0.3 bar + 2 LSB = 0.32 bar; a drift
    of 0.04 bar a period from period 30 exceeds it over the window at the 9th period
    (0.36 bar), 9 ms after leaving the noise band."""
    flags = _trend_run(lambda k, p: max(0, k - 30) * 0.04, lambda k: 50.0, 120)
    assert flags.index(True) == 30 + 9
    assert all(flags[39:])  # held while the offset stays away from where it was


def test_a_mismatched_actuator_gain_does_not_alarm_but_drift_on_it_does() -> None:
    """A 5 % gain error makes r = 0.05 P_model, which moves only with the model's pressure:
    under ABS-like ramps (±300 bar/s, 40–55 bar, with holds) the trend stays quiet; the same
    with a 40 bar/s drift on top is flagged in the next hold (on a 300 bar/s
    ramp the allowance for the sample timing alone is 0.9 bar a window)."""

    def ramps(k: int) -> float:  # 50 ms up at 300 bar/s, 25 ms held, 50 ms down, 25 ms held
        k %= 150
        up = min(k, 50) / 50 if k < 75 else max(0, 125 - k) / 50
        return 40.0 + 15.0 * up

    quiet = _trend_run(lambda k, p: 0.05 * p, ramps, 600)
    assert not any(quiet)
    drift = _trend_run(lambda k, p: 0.05 * p + max(0, k - 300) * 0.04, ramps, 600)
    assert not any(drift[:300])
    # the drift starts with a 50 ms ramp; it is flagged once a whole 20 ms window lies in the
    # hold that follows (0.8 bar of drift against the 0.32 bar allowance)
    assert drift.index(True) - 300 <= 50 + 20 + 1


def test_the_flag_ends_when_the_residual_returns() -> None:
    """Drift for 0.1 s, then the sensor is right again: flagged throughout, then clear once
    the residual has sat still for a whole window (20 periods) after the jump back."""
    flags = _trend_run(lambda k, p: 0.04 * (k - 30) if 30 <= k < 130 else 0.0, lambda k: 50.0, 250)
    assert all(flags[39:130])
    assert not any(flags[130 + 2 * 20 + 1 :])


def test_encoder_dropout_is_flagged_for_as_long_as_it_lasts() -> None:
    """A 300 ms dropout at 83 rad/s under 60 bar: flagged within 3 pitches (≈ 4 ms) and then
    every period until the first edge after it. Before, the flag ended ≈ 20 ms in — once the
    worst-case deceleration lets the wheel have stopped — and the ABS fallback with it."""
    rig = Rig(omega0_radps=83.0, pressure_bar=lambda t: 60.0, drum_mps=lambda t: 25.0)
    spec = FaultSpec("encoder_dropout", 0.2, 0.5, {})
    flags = _diagnose(rig, 0.6, [spec])
    hits = [t for t, f in flags if f & F.ENCODER_DROPOUT]
    assert hits and hits[0] - 0.2 <= 0.005
    pitch_s = 2 * math.pi / TEETH / 83.0
    during = [f for t, f in flags if hits[0] <= t < 0.5]
    assert all(f & F.ENCODER_DROPOUT for f in during)
    assert not any(f & F.ENCODER_DROPOUT for t, f in flags if t > 0.5 + 2 * pitch_s)
