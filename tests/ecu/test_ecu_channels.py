"""The per-sample checks stepped in one kernel call (diagnostics.channels) against the same
checks stepped one by one through their own methods in the documented order, on random
streams of arriving, missing, invalid, late, future and non-finite samples; and the
diagnostics give the same bits with numba and without (HIL_BENCH_JIT=0, a subprocess)."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

from hypothesis import given, settings
from hypothesis import strategies as st

from hil_bench.ecu.diagnostics import DiagnosticsConfig, EcuDiagnostics
from hil_bench.ecu.diagnostics import channels as ch
from hil_bench.ecu.diagnostics.brake_model import BrakeModel, ResidualTrend
from hil_bench.ecu.diagnostics.link import SampleTiming
from hil_bench.ecu.diagnostics.sensors import SampleMonitor
from hil_bench.ecu.diagnostics.state import pack
from hil_bench.faults.flags import FLAG_BITS as F
from hil_bench.messages import DRUM_SPEED_RESOLUTION_MPS, PRESSURE_RESOLUTION_BAR

TICK_S, PERIOD_S = 1e-6, 1e-3
CFG = DiagnosticsConfig(pressure_noise_std_bar=0.05, drum_speed_noise_std_mps=0.01)


def _checks() -> tuple:
    """The six per-sample checks of EcuDiagnostics, in the order of channels' indices."""
    delay_s = CFG.delay_limit_periods * PERIOD_S
    return (
        BrakeModel(CFG, PERIOD_S),
        ResidualTrend(CFG, PERIOD_S, PRESSURE_RESOLUTION_BAR),
        SampleTiming(TICK_S, PERIOD_S, CFG.stale_after_s, delay_s),
        SampleMonitor(PRESSURE_RESOLUTION_BAR, CFG.pressure_noise_std_bar,
                      CFG.pressure_noise_max_bar, 0.0, CFG.max_pressure_bar,
                      CFG.max_pressure_rate_bar_per_s, PERIOD_S, CFG.noise_window),
        SampleTiming(TICK_S, PERIOD_S, CFG.stale_after_s, delay_s),
        SampleMonitor(DRUM_SPEED_RESOLUTION_MPS, CFG.drum_speed_noise_std_mps,
                      CFG.drum_speed_noise_max_mps, 0.0, CFG.max_drum_speed_mps,
                      CFG.max_drum_accel_mps2, PERIOD_S, CFG.noise_window),
    )  # fmt: skip


def _one_by_one(checks, t_s, t0, now, p, cmd, watchdog, d) -> tuple[int, float]:
    """The steps the kernel replaces, through each check's own method (the reference)."""
    brake, trend, p_timing, p_sensor, d_timing, d_sensor = checks
    predicted = brake.step(cmd)
    flags, model = 0, 0.0
    if p is None:
        flags |= p_timing.stale(t_s, t0)
    else:
        ticks, valid, value = p
        flags |= p_timing.age_flags(t_s, now, ticks)
        if not valid:
            flags |= F.PRESSURE_DROPOUT
        elif not math.isfinite(value):
            p_sensor.check(t_s, value, value)
            flags |= F.PRESSURE_IMPLAUSIBLE
        else:
            if (predicted is None and cmd is not None) or watchdog:
                brake.sync(value)
                trend.forget()
                predicted = None
            residual = value
            if predicted is not None:
                residual = value - predicted
                flags |= F.PRESSURE_IMPLAUSIBLE if brake.implausible(value, predicted) else 0
                if trend.step(residual, predicted, brake.change):
                    flags |= F.PRESSURE_IMPLAUSIBLE
                model = predicted
            flags |= F.PRESSURE_IMPLAUSIBLE if p_sensor.check(t_s, value, residual) else 0
    if d is None:
        flags |= d_timing.stale(t_s, t0)
    else:
        ticks, valid, value = d
        flags |= d_timing.age_flags(t_s, now, ticks)
        if not valid:
            flags |= F.DRUM_SPEED_DROPOUT
        elif d_sensor.check(t_s, value, value):
            flags |= F.DRUM_SPEED_IMPLAUSIBLE
    return flags, model


# a sample: None (not received) or (age in ticks: late, future or on time; valid; value)
values = st.floats(-5, 200) | st.sampled_from([math.nan, math.inf, 50.0, 50.01])
samples = st.none() | st.tuples(st.sampled_from([0, 0, 0, 300, 4000, -2000]), st.booleans(),
                                values)  # fmt: skip
periods = st.tuples(
    samples, samples, st.none() | st.floats(0, 160) | st.just(math.nan), st.booleans(),
    st.integers(1, 3),  # periods since the last one
)  # fmt: skip


@settings(max_examples=60, deadline=None)
@given(stream=st.lists(periods, min_size=1, max_size=120))
def test_one_kernel_call_equals_the_checks_one_by_one(stream):
    reference, packed = _checks(), _checks()
    s, c = pack(packed)
    t0 = t = 0.01
    for p, d, cmd, watchdog, gap in stream:
        t += gap * PERIOD_S
        now = round(t / TICK_S)
        cmd_in = None if cmd is None or not math.isfinite(cmd) else cmd
        expected = _one_by_one(reference, t, t0, now, _stamped(p, now), cmd_in, watchdog,
                               _stamped(d, now))  # fmt: skip
        mode = ch.WATCHDOG if watchdog else 0
        p_ticks, p_bar, v_ticks, v = 0, 0.0, 0, 0.0
        if p is not None:
            mode |= ch.PRESSURE_ARRIVED | (ch.PRESSURE_VALID if p[1] else 0)
            p_ticks, p_bar = now - p[0], p[2]
        if d is not None:
            mode |= ch.DRUM_ARRIVED | (ch.DRUM_VALID if d[1] else 0)
            v_ticks, v = now - d[0], d[2]
        got = ch.sample_channels(s, c, t, t0, now, mode, p_ticks, p_bar,
                                 math.nan if cmd_in is None else cmd_in, v_ticks, v)  # fmt: skip
        assert got == expected
    # the packed checks' own views see what the kernel left: the same state as the reference
    for ref, chk in zip(reference, packed, strict=True):
        assert ref._s.tobytes() == chk._s.tobytes()


def _stamped(sample, now):
    return None if sample is None else (now - sample[0], sample[1], sample[2])


def test_pack_binds_each_check_to_its_slice():
    """After packing, a check's own methods and the packed arrays are one state."""
    checks = _checks()
    brake = checks[0]
    brake.sync(40.0)
    s, c = pack(checks)
    assert brake.p == 40.0  # the state moved with it
    brake.step(60.0)
    at = int(c[2 * ch.BRAKE])
    assert s[at] == brake.p and brake._s.base is s


_RUN = """
import json, math, sys
sys.path.insert(0, {faults!r})
from faults_synthetic import Rig
from hil_bench.ecu.diagnostics import DiagnosticsConfig, EcuDiagnostics
from hil_bench.messages import PressureSample
cfg = DiagnosticsConfig(pressure_noise_std_bar=0.05, drum_speed_noise_std_mps=0.01)
rig = Rig(omega0_radps=80.0, alpha_radps2=-60.0, pressure_bar=lambda t: 30.0 + 200 * t,
          drum_mps=lambda t: 24.0 - 3 * t, pressure_noise_bar=0.05, drum_noise_mps=0.01)
diag = EcuDiagnostics(rig.teeth, 1e-6, 1e-3, cfg)
out, cmd = [], None
for k, (t, f) in enumerate(rig.frames(0.4)):
    p = f.pressure
    if 150 <= k < 250:  # a drift, then a stuck sensor, then dropouts and a late sample
        p = PressureSample(p.t_ticks, p.pressure_bar + 0.04 * (k - 150))
    elif 250 <= k < 300:
        p = PressureSample(p.t_ticks, 55.0)
    elif k % 37 == 0:
        p = PressureSample(p.t_ticks - 5000, p.pressure_bar, k % 2 == 0)
    d = diag.step(t, f.edges, p, None if k % 53 == 0 else f.drum_speed, cmd)
    out.append((d.flag_bits, d.active_bits, diag.model_pressure_bar))
    cmd = 30.0 + 200 * t
print(json.dumps(out))
"""


def test_diagnostics_give_the_same_bits_with_and_without_numba():
    faults = str(Path(__file__).resolve().parents[1] / "faults")
    code = _RUN.format(faults=faults)
    runs = []
    for jit in ("1", "0"):
        env = {**os.environ, "HIL_BENCH_JIT": jit}
        done = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                              text=True, timeout=300, check=True)  # fmt: skip
        runs.append(json.loads(done.stdout))
    assert runs[0] == runs[1]
    flags = [f for f, _, _ in runs[0]]
    assert any(f & F.PRESSURE_IMPLAUSIBLE for f in flags)  # the stream exercises the checks
    assert any(f & F.STALE_INPUT for f in flags) or any(f & F.LINK_DELAY for f in flags)


def test_the_packed_diagnostics_reset_in_place():
    """A plant restart (time backwards) resets every check inside the packed arrays."""
    diag = EcuDiagnostics(60, TICK_S, PERIOD_S, CFG)
    arrays = diag._samples_s
    fresh = arrays.copy()
    diag.brake.sync(20.0)
    assert diag.brake.p == 20.0 and arrays.tobytes() != fresh.tobytes()
    diag.reset()
    assert diag._samples_s is arrays and diag.brake.p is None
    assert arrays.tobytes() == fresh.tobytes()
