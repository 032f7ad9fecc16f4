"""The sensor samples of one control period through their checks, in one compiled call.

Pressure: the brake model steps with the command in force (:mod:`.brake_model`); a sample's
age (:mod:`.link`), then — valid and finite — its residual to the model (band and trend) and
the sensor's own range, rate, noise and stuck checks (:mod:`.sensors`). Drum speed: the
sample's age, then the sensor's checks on the value itself. No sample: stale once the last
one is too long ago. Each check keeps its state in its own slice of the packed arrays
(:func:`.state.pack`), and this kernel calls each check's kernel on its slice, in the order
of the Python steps it replaces — ``EcuDiagnostics._pressure`` and ``_drum_sample`` — so the
bits are theirs; one numba call (≈ 0.6 µs) instead of seven Python ones (≈ 6 µs).
"""

from __future__ import annotations

import math

import numpy as np

from hil_bench.ecu.diagnostics.brake_model import (
    B_CHANGE,
    brake_implausible,
    brake_step,
    brake_sync,
    trend_reset,
    trend_step,
)
from hil_bench.ecu.diagnostics.link import timing_age, timing_stale
from hil_bench.ecu.diagnostics.sensors import sample_check, sample_reset
from hil_bench.estimators.jit import at_warm_up, jit_enabled, kernel
from hil_bench.faults.flags import FLAG_BITS as F

#: ``mode`` bits of :func:`sample_channels`: which samples arrived, valid, and the watchdog
PRESSURE_ARRIVED, PRESSURE_VALID, DRUM_ARRIVED, DRUM_VALID, WATCHDOG = 1, 2, 4, 8, 16
#: the checks' order in the packed arrays (each one's state and constant offsets in the header)
BRAKE, TREND, PRESSURE_TIMING, PRESSURE_SENSOR, DRUM_TIMING, DRUM_SENSOR = range(6)
_PRESSURE_DROPOUT, _PRESSURE_IMPLAUSIBLE = F.PRESSURE_DROPOUT, F.PRESSURE_IMPLAUSIBLE
_DRUM_SPEED_DROPOUT, _DRUM_SPEED_IMPLAUSIBLE = F.DRUM_SPEED_DROPOUT, F.DRUM_SPEED_IMPLAUSIBLE


def sample_channels(s: np.ndarray, c: np.ndarray, t_s: float, t_start_s: float, now: int,
                    mode: int, p_ticks: int, p_bar: float, cmd_bar: float, v_ticks: int,
                    v_mps: float) -> tuple[int, float]:  # fmt: skip
    """Flags of this period's pressure and drum-speed samples (``mode``: which arrived, which
    are valid), and the model pressure to bound the recent pressure with (0: none).

    ``cmd_bar``: the command in force during the period (NaN: unknown); ``t_start_s``: the
    plant time of the first period (staleness before any sample)."""
    bs, bc = s[int(c[2 * BRAKE]) :], c[int(c[2 * BRAKE + 1]) :]
    ts, tc = s[int(c[2 * TREND]) :], c[int(c[2 * TREND + 1]) :]
    # pressure: the brake model steps whether a sample came or not
    predicted = brake_step(bs, bc, cmd_bar)  # NaN: the model has no state yet
    model = 0.0
    its, itc = s[int(c[2 * PRESSURE_TIMING]) :], c[int(c[2 * PRESSURE_TIMING + 1]) :]
    if not mode & PRESSURE_ARRIVED:  # not received: the link counts the loss; stale if it lasts
        flags = timing_stale(its, itc, t_s, t_start_s)
    else:
        flags = timing_age(its, itc, t_s, now, p_ticks)
        ms, mc = s[int(c[2 * PRESSURE_SENSOR]) :], c[int(c[2 * PRESSURE_SENSOR + 1]) :]
        if not mode & PRESSURE_VALID:
            flags |= _PRESSURE_DROPOUT
        elif not math.isfinite(p_bar):
            sample_reset(ms)  # what the sensor check does with a non-finite value
            flags |= _PRESSURE_IMPLAUSIBLE
        else:
            if (predicted != predicted and cmd_bar == cmd_bar) or mode & WATCHDOG:
                brake_sync(bs, bc, p_bar)  # start, or the plant holds its own safe pressure
                trend_reset(ts, tc)  # earlier residuals mean nothing now
                predicted = math.nan
            residual = p_bar
            if predicted == predicted:
                residual = p_bar - predicted
                if brake_implausible(bs, bc, p_bar, predicted):
                    flags |= _PRESSURE_IMPLAUSIBLE
                if trend_step(ts, tc, residual, predicted, bs[B_CHANGE]):
                    flags |= _PRESSURE_IMPLAUSIBLE
                model = predicted
            if sample_check(ms, mc, t_s, p_bar, residual):
                flags |= _PRESSURE_IMPLAUSIBLE
    # drum speed
    dts, dtc = s[int(c[2 * DRUM_TIMING]) :], c[int(c[2 * DRUM_TIMING + 1]) :]
    if not mode & DRUM_ARRIVED:
        flags |= timing_stale(dts, dtc, t_s, t_start_s)
    else:
        flags |= timing_age(dts, dtc, t_s, now, v_ticks)
        if not mode & DRUM_VALID:
            flags |= _DRUM_SPEED_DROPOUT
        else:
            ds, dc = s[int(c[2 * DRUM_SENSOR]) :], c[int(c[2 * DRUM_SENSOR + 1]) :]
            if sample_check(ds, dc, t_s, v_mps, v_mps):
                flags |= _DRUM_SPEED_IMPLAUSIBLE
    return flags, model


#: True when the kernel is numba-compiled (cached on disk next to this module).
COMPILED = jit_enabled()
sample_channels = kernel(sample_channels)


@at_warm_up()
def _warm_up() -> None:
    """Every per-sample kernel on neutral inputs (:func:`~hil_bench.estimators.jit.warm_up`):
    a restarted ECU joins a stop in progress."""
    from hil_bench.ecu.diagnostics.brake_model import BrakeModel, ResidualTrend
    from hil_bench.ecu.diagnostics.config import DiagnosticsConfig
    from hil_bench.ecu.diagnostics.link import SampleTiming
    from hil_bench.ecu.diagnostics.sensors import SampleMonitor
    from hil_bench.ecu.diagnostics.state import pack

    cfg = DiagnosticsConfig()
    timing = (1e-6, 1e-3, 5e-3, 2.5e-3)
    checks = (
        BrakeModel(cfg, 1e-3), ResidualTrend(cfg, 1e-3, 0.01), SampleTiming(*timing),
        SampleMonitor(0.01, 0.0, 0.5, 0.0, 150.0, 3000.0, 1e-3, 4), SampleTiming(*timing),
        SampleMonitor(0.01, 0.0, 0.5, 0.0, 100.0, 15.0, 1e-3, 4),
    )  # fmt: skip
    s, c = pack(checks)
    for mode in (0, PRESSURE_ARRIVED | PRESSURE_VALID | DRUM_ARRIVED | DRUM_VALID | WATCHDOG):
        for cmd in (math.nan, 10.0):
            sample_channels(s, c, 1e-3, 0.0, 1000, mode, 1000, 1.0, cmd, 1000, 1.0)
            sample_channels(s, c, 2e-3, 0.0, 2000, mode, 2000, 1.5, cmd, 2000, 1.5)
