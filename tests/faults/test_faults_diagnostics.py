"""ECU diagnostics: silent on healthy streams, each fault detected within 50 ms of its start."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from faults_synthetic import PERIOD_S, RADIUS_M, TEETH, TICK_S, Actuator, Rig, quantise

from hil_bench.ecu.diagnostics import DiagnosticsConfig, EcuDiagnostics
from hil_bench.faults.flags import FaultFlag as F
from hil_bench.faults.schedule import FaultLog
from hil_bench.faults.sensor_faults import SensorFaultInjector
from hil_bench.faults.spec import FaultSpec
from hil_bench.messages import (
    PRESSURE_RESOLUTION_BAR,
    DrumSpeedSample,
    EncoderEdge,
    PressureSample,
)

NOISY = DiagnosticsConfig(pressure_noise_std_bar=0.05, drum_speed_noise_std_mps=0.01)


def diagnose(rig, duration_s, specs=(), cfg=NOISY, command=None, actuator=None, seed=3):
    """Run the rig through the injector and the diagnostics; [(t_s, Diagnosis)].

    ``command(t)`` is the ECU's command computed at step t; the diagnostics get it at the
    next step (the command in force during that period), and so does ``actuator``."""
    diag = EcuDiagnostics(rig.teeth, TICK_S, PERIOD_S, cfg)
    inj = SensorFaultInjector(
        list(specs),
        TICK_S,
        seed,
        teeth=rig.teeth,
        control_period_s=PERIOD_S,
        edges_per_tooth=rig.edges_per_tooth,
    )
    out, cmd = [], None
    for t, frame in rig.frames(duration_s):
        if actuator is not None:
            p = actuator.advance(t)
            sample = PressureSample(frame.pressure.t_ticks, quantise(p, PRESSURE_RESOLUTION_BAR))
            frame = replace(frame, pressure=sample)
        frame = inj.apply(frame, t)
        out.append(
            (t, diag.step(t, frame.edges, frame.pressure, frame.drum_speed, pressure_cmd_bar=cmd))
        )
        if command is not None:
            cmd = command(t)
            if actuator is not None:
                actuator.command(t, cmd)
    return out


def raised(result):
    """Every flag raised anywhere in the run."""
    total = F.NONE
    for _, d in result:
        total |= d.flags
    return total


# -- healthy streams: no flag ----------------------------------------------------------------

ABS_W = 2 * math.pi / 0.16  # an ABS-like wheel cycle: −750 .. +450 rad/s², 6 Hz


def abs_alpha(t):
    return -600 * np.sin(ABS_W * t) + 150 * np.cos(2 * ABS_W * t)


def abs_pressure(t):  # the brake pressure such a deceleration needs (γ_b P ≥ −I α), + 2 bar
    return max(0.0, -float(abs_alpha(t)) * 1.2 / 20) + 2.0


HEALTHY = {
    "free rolling 25 m/s": (Rig(pressure_noise_bar=0.05, drum_noise_mps=0.01), 3.0, NOISY),
    "braking at 5 % slip": (
        Rig(
            omega0_radps=0.95 * 25 / RADIUS_M,
            pressure_bar=lambda t: 40.0,
            drum_mps=lambda t: 25.0,
            pressure_noise_bar=0.05,
            drum_noise_mps=0.01,
        ),
        3.0,
        NOISY,
    ),
    "ABS-like wheel cycles": (
        Rig(
            omega0_radps=80.0,
            alpha_radps2=abs_alpha,
            pressure_bar=abs_pressure,
            drum_mps=lambda t: 25.0,
            pressure_noise_bar=0.05,
            drum_noise_mps=0.01,
        ),
        3.0,
        NOISY,
    ),
    "hard braking −2000 rad/s²": (
        Rig(
            omega0_radps=83.0,
            alpha_radps2=-2000.0,
            pressure_bar=lambda t: 122.0,
            drum_mps=lambda t: 25.0,
        ),
        0.03,
        DiagnosticsConfig(),
    ),
    "spin-up +900 rad/s²": (
        Rig(omega0_radps=20.0, alpha_radps2=900.0, drum_mps=lambda t: 25.0),
        0.06,
        DiagnosticsConfig(),
    ),
    "both edges, 2 mrad pulse-width error": (
        Rig(edges_per_tooth=2, pulse_width_error_rad=2e-3),
        2.0,
        DiagnosticsConfig(edges_per_tooth=2, edge_angle_error_max_rad=2.25e-3),
    ),
}


@pytest.mark.parametrize("name", sorted(HEALTHY))
def test_healthy_stream_raises_no_flag(name):
    rig, duration, cfg = HEALTHY[name]
    result = diagnose(rig, duration, cfg=cfg)
    assert raised(result) == F.NONE
    assert not any(d.degraded.abs_fallback or d.degraded.freeze_observers for _, d in result)


def square(t):
    return 120.0 if t % 0.1 < 0.05 else 10.0


def sine(t):
    return 60.0 + 50.0 * math.sin(2 * math.pi * 7 * t)


@pytest.mark.parametrize(
    ("command", "actuator"),
    [
        (square, Actuator()),
        (sine, Actuator()),
        (square, Actuator(delay_s=0.0035, tau_s=0.011)),  # a plant 0.5 ms / 1 ms off nominal
    ],
)
def test_pressure_following_the_commands_raises_no_flag(command, actuator):
    result = diagnose(Rig(), 1.0, cfg=DiagnosticsConfig(), command=command, actuator=actuator)
    assert raised(result) == F.NONE


# -- each fault detected within 50 ms, nothing before, quiet after recovery -------------------

FREE = Rig(pressure_noise_bar=0.05, drum_noise_mps=0.01)
BRAKING = Rig(
    omega0_radps=0.95 * 25 / RADIUS_M,
    pressure_bar=lambda t: 20.0,
    drum_mps=lambda t: 25.0,
    pressure_noise_bar=0.05,
    drum_noise_mps=0.01,
)
START, END, RUN = 0.5, 0.7, 1.0


def tooth_soon_after(rig, t_s, delay_s=0.02):
    """The tooth whose edge passes about ``delay_s`` after ``t_s``."""
    times = rig.edge_times_s(RUN)
    return int(np.searchsorted(times, t_s + delay_s) + 1) % TEETH


ENCODER = [
    ("missing_edges", {"probability": 0.2}),
    ("extra_edges", {"rate_hz": 200.0}),
    ("edge_jitter", {"std_s": 20e-6}),
    ("encoder_dropout", {}),
    ("broken_tooth", None),
    ("direction_glitch", {"edges": 2}),
]
SENSORS = [
    (BRAKING, "sensor_noise", {"sensor": "pressure", "std": 2.0}),
    (BRAKING, "sensor_bias", {"sensor": "pressure", "bias": 5.0}),
    (BRAKING, "sensor_drift", {"sensor": "pressure", "rate_per_s": 200.0}),
    (BRAKING, "sensor_stuck", {"sensor": "pressure"}),
    (BRAKING, "sensor_dropout", {"sensor": "pressure"}),
    (FREE, "sensor_noise", {"sensor": "drum_speed", "std": 0.2}),
    (FREE, "sensor_bias", {"sensor": "drum_speed", "bias": 0.5}),
    (FREE, "sensor_bias", {"sensor": "drum_speed", "bias": -0.5}),
    (FREE, "sensor_drift", {"sensor": "drum_speed", "rate_per_s": 10.0}),
    (FREE, "sensor_drift", {"sensor": "drum_speed", "rate_per_s": -10.0}),
    (FREE, "sensor_stuck", {"sensor": "drum_speed"}),
    (FREE, "sensor_dropout", {"sensor": "drum_speed"}),
]
CASES = [(rig, kind, params) for rig in (FREE, BRAKING) for kind, params in ENCODER] + SENSORS


def case_id(case):
    rig, kind, params = case
    where = "free" if rig is FREE else "braking"
    extra = "" if not params else "-" + "-".join(str(v) for v in params.values())
    return f"{kind}{extra}-{where}"


@pytest.mark.parametrize("case", CASES, ids=[case_id(c) for c in CASES])
def test_fault_is_detected_within_50_ms_and_the_ecu_recovers(case):
    rig, kind, params = case
    if kind == "broken_tooth":
        params = {"tooth": tooth_soon_after(rig, START)}
    spec = FaultSpec(kind, START, END, params)
    level = rig.pressure_bar(0.0)
    result = diagnose(rig, RUN, [spec], command=lambda t: level)
    log = FaultLog([spec])
    for t, d in result:
        log.update(t, d.flags)
    detected = log.records()[0]["detected_s"]
    assert detected is not None and detected - START <= 0.050
    assert raised([r for r in result if r[0] < START]) == F.NONE
    assert raised([r for r in result if r[0] >= END + 0.15]) == F.NONE


# -- links, time, degradation ----------------------------------------------------------------


def steady(diag, t0_s, n, rig=FREE, **kw):
    """Feed ``n`` periods of a healthy rig from ``t0_s``; the last diagnosis."""
    last = None
    for t, f in rig.frames(t0_s + n * PERIOD_S):
        if t > t0_s:
            last = diag.step(t, f.edges, f.pressure, f.drum_speed, **kw)
    return last


def test_link_counter_deltas_map_to_flags():
    diag = EcuDiagnostics(TEETH, TICK_S, PERIOD_S, NOISY)
    steady(diag, 0.0, 50)
    t, f = list(FREE.frames(0.051))[-1]
    events = {"lost": 2, "corrupt": 1, "duplicates": 0, "reordered": 3, "late": 1}
    d = diag.step(t, f.edges, f.pressure, f.drum_speed, link_events=events)
    assert d.flags == F.LINK_LOSS | F.LINK_CORRUPT | F.LINK_REORDER | F.LINK_DELAY
    t, f = list(FREE.frames(0.052))[-1]
    d = diag.step(t, f.edges, f.pressure, f.drum_speed, link_events={"resyncs": 1, "sent": 9})
    assert d.flags == F.LINK_LOSS


def test_old_samples_flag_delay_and_missing_samples_go_stale():
    diag = EcuDiagnostics(TEETH, TICK_S, PERIOD_S, NOISY)
    frames = list(FREE.frames(0.1))
    for t, f in frames[:50]:
        diag.step(t, f.edges, f.pressure, f.drum_speed)
    t, f = frames[50]
    old = DrumSpeedSample(f.drum_speed.t_ticks - 3000, f.drum_speed.speed_mps)
    assert diag.step(t, f.edges, f.pressure, old).flags & F.LINK_DELAY
    stale = []
    for t, f in frames[51:60]:
        stale.append(bool(diag.step(t, f.edges, None, f.drum_speed).flags & F.STALE_INPUT))
    assert stale == [False] * 5 + [True] * 4  # no pressure for more than 5 ms


def test_no_sample_at_all_from_the_start_goes_stale():
    diag = EcuDiagnostics(TEETH, TICK_S, PERIOD_S, NOISY)
    stale = [bool(diag.step(k * PERIOD_S, (), None, None).flags & F.STALE_INPUT) for k in range(9)]
    assert stale == [False] * 6 + [True] * 3


def test_time_going_backwards_is_a_clock_jump_and_starts_over():
    diag = EcuDiagnostics(TEETH, TICK_S, PERIOD_S, NOISY)
    frames = list(FREE.frames(0.2))
    for t, f in frames:
        diag.step(t, f.edges, f.pressure, f.drum_speed)
    t, f = frames[10]
    d = diag.step(t, f.edges, f.pressure, f.drum_speed)
    assert d.flags & F.CLOCK_JUMP and d.degraded.freeze_observers and d.degraded.abs_fallback


def test_plant_watchdog_bit_is_reported():
    diag = EcuDiagnostics(TEETH, TICK_S, PERIOD_S, NOISY)
    assert steady(diag, 0.0, 5, plant_watchdog=True).flags & F.PLANT_WATCHDOG


def test_duplicate_reordered_and_future_edges():
    diag = EcuDiagnostics(TEETH, TICK_S, PERIOD_S, NOISY)
    frames = list(FREE.frames(0.1))
    for t, f in frames[:60]:
        diag.step(t, f.edges, f.pressure, f.drum_speed)
    t, f = frames[60]
    last = frames[59][1].edges[-1]
    dup = diag.step(t, (last, *f.edges), f.pressure, f.drum_speed)
    assert dup.flags == F.LINK_DUPLICATE
    t, f = frames[61]
    late = EncoderEdge(last.t_ticks - 100, last.count - 1)
    assert diag.step(t, (*f.edges, late), f.pressure, f.drum_speed).flags == F.LINK_REORDER
    t, f = frames[62]
    future = EncoderEdge(f.period_end.t_ticks + 5000, f.edges[-1].count + 1)
    assert diag.step(t, (*f.edges, future), f.pressure, f.drum_speed).flags & F.CLOCK_JUMP


def test_edges_lost_on_the_link_are_a_gap_without_freeze():
    """A count jump consistent with the time is edges not received: the counts are right,
    so the wheel's motion stays trusted: no freeze."""
    diag = EcuDiagnostics(TEETH, TICK_S, PERIOD_S, NOISY)
    frames = list(FREE.frames(0.2))
    seen = []
    for k, (t, f) in enumerate(frames):
        d = diag.step(t, () if k == 100 else f.edges, f.pressure, f.drum_speed)
        seen.append(d)
    assert seen[101].flags == F.EDGE_GAP
    assert not any(d.degraded.freeze_observers for d in seen)


def test_missing_edge_freezes_the_observers_for_the_hold_time():
    spec = FaultSpec("missing_edges", 0.5, 0.5015, {"probability": 1.0})  # one or two edges
    result = diagnose(FREE, 0.8, [spec], command=lambda t: 0.0)
    flagged = [t for t, d in result if d.flags & F.ENCODER]
    assert len(flagged) == 1 and 0.5 < flagged[0] < 0.505
    frozen = [t for t, d in result if d.degraded.freeze_observers]
    assert frozen[0] == flagged[0] and frozen[-1] - frozen[0] == pytest.approx(0.049, abs=1e-9)
    assert not any(d.degraded.abs_fallback for _, d in result)


def test_dropout_falls_back_and_resets_the_observers_after_recovery():
    spec = FaultSpec("encoder_dropout", 0.5, 0.7, {})
    result = diagnose(FREE, 1.2, [spec], command=lambda t: 0.0)
    fallback = [t for t, d in result if d.degraded.abs_fallback]
    assert 0.5 < fallback[0] < 0.51
    assert 0.7 + 0.1 <= fallback[-1] < 0.7 + 0.2  # held after the last dropout flag
    resets = [t for t, d in result if d.degraded.reset_observers]
    assert len(resets) == 1 and resets[0] > fallback[0] + 0.2
    assert not result[-1][1].degraded.freeze_observers


def test_an_implausible_drum_sample_needs_no_fallback_while_the_stand_in_drives_v_x():
    """DRUM_SPEED_IMPLAUSIBLE falls back to the safe pressure, unless the loop's v_x comes from
    the momentum balance (the stand-in engaged for a drifting sensor): then the sample is not
    used, and the ABS regulates on (fault bench: 100 ms of fallback at each drift's end, gone)."""
    from hil_bench.ecu.diagnostics.degradation import DegradationPolicy

    for stood_in, fallback in ((False, True), (True, False)):
        policy = DegradationPolicy(DiagnosticsConfig())
        first = policy.step(1.0, int(F.DRUM_SPEED_IMPLAUSIBLE), False, stood_in)
        assert first.degraded.abs_fallback is fallback
        assert first.degraded.freeze_observers  # the observers still hold either way
    policy = DegradationPolicy(DiagnosticsConfig())  # any other fallback cause still falls back
    assert policy.step(1.0, int(F.STALE_INPUT), False, True).degraded.abs_fallback
