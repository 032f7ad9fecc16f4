"""Metrics of a run against plant truth: stopping performance and estimation errors.

All inputs are numpy columns at the control rate (see :mod:`hil_bench.monitor.trace`); SI units.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

#: A wheel counts as locked while R*omega < LOCK_SPEED_RATIO * v_x (slip below -0.9).
LOCK_SPEED_RATIO = 0.1


@dataclass(frozen=True)
class StopMetrics:
    distance_m: float | None
    ideal_distance_m: float | None
    efficiency: float | None
    friction_utilisation: float | None
    duration_s: float | None
    wheel_lock_s: float | None
    stopped: bool


def ideal_stop_distance(
    v0_mps: float,
    v_stop_mps: float,
    t0_s: float,
    peak_decel_segments: Sequence[tuple[float, float]],
) -> float:
    """Distance to slow from v0 to v_stop holding peak friction the whole time (DESIGN §5).

    ``peak_decel_segments`` lists (from_time_s, deceleration_mps2) in time order: the peak
    deceleration μ_peak·F_z/M_eq of the road in force from that time on (μ-jumps). Piecewise
    uniform deceleration: s = Σ (v_i² − v_{i+1}²) / (2 a_i).
    """
    if v0_mps <= v_stop_mps:
        return 0.0
    starts = [t for t, _ in peak_decel_segments]
    v, t, distance = v0_mps, t0_s, 0.0
    for i, (seg_start, decel) in enumerate(peak_decel_segments):
        seg_end = starts[i + 1] if i + 1 < len(starts) else np.inf
        if seg_end <= t:
            continue
        t = max(t, seg_start)
        v_end = max(v - decel * (seg_end - t), v_stop_mps)
        distance += (v * v - v_end * v_end) / (2.0 * decel)
        if v_end <= v_stop_mps:
            return distance
        v, t = v_end, seg_end
    raise ValueError("peak deceleration segments end before the stop speed is reached")


def stop_metrics(
    t_s: np.ndarray,
    vx_mps: np.ndarray,
    wheel_speed_mps: np.ndarray,
    mu: np.ndarray,
    mu_peak: np.ndarray,
    distance_m: np.ndarray,
    *,
    onset_s: float,
    stop_speed_mps: float,
    ideal_distance_m: float | None,
) -> StopMetrics:
    """Stopping distance, efficiency (ideal / actual), friction utilisation and wheel-lock time.

    The stop runs from the brake onset to the first sample with v_x below the stop speed
    (or the end of the run: then ``stopped`` is False, the distance is a lower bound and the
    efficiency is None).
    Friction utilisation is the mean |μ| / μ_peak over the stop.
    """
    active = (t_s >= onset_s) & (vx_mps >= stop_speed_mps)
    if not active.any():
        return StopMetrics(None, ideal_distance_m, None, None, None, None, False)
    first = int(np.argmax(active))
    below = np.nonzero((t_s >= onset_s) & (vx_mps < stop_speed_mps))[0]
    stopped = below.size > 0
    last = int(below[0]) if stopped else len(t_s) - 1
    distance = float(distance_m[last] - distance_m[first])
    duration = float(t_s[last] - t_s[first])
    window = slice(first, last + 1)
    dt = np.diff(t_s, prepend=t_s[0])[window]
    locked = wheel_speed_mps[window] < LOCK_SPEED_RATIO * vx_mps[window]
    # an unfinished stop's distance is only a lower bound: no efficiency for it
    efficiency = ideal_distance_m / distance if (ideal_distance_m and stopped) else None
    utilisation = float(np.mean(np.abs(mu[window]) / mu_peak[window]))
    return StopMetrics(
        distance_m=distance,
        ideal_distance_m=ideal_distance_m,
        efficiency=efficiency,
        friction_utilisation=utilisation,
        duration_s=duration,
        wheel_lock_s=float(np.sum(dt[locked])),
        stopped=stopped,
    )


def rmse(estimate: np.ndarray, truth: np.ndarray, mask: np.ndarray) -> float | None:
    """Root-mean-square error over ``mask`` (None when the mask selects nothing or NaNs only)."""
    err = (estimate - truth)[mask]
    err = err[np.isfinite(err)]
    return float(np.sqrt(np.mean(err * err))) if err.size else None


def mid_stop_window(
    t_s: np.ndarray, vx_mps: np.ndarray, *, onset_s: float, stop_speed_mps: float
) -> tuple[float, float] | None:
    """The middle half of the braking window: [t0 + D/4, t0 + 3D/4], D = t1 − t0.

    The braking window runs from the brake onset t0 to the last sample before v_x falls below
    the stop speed (t1), as in :func:`stop_metrics`. Away from its start (the observers'
    transient) and its end (low speed, sparse edges), it is where θ̂ is meant to have
    converged. None when the run never brakes above the stop speed.
    """
    active = (t_s >= onset_s) & (vx_mps >= stop_speed_mps)
    if not active.any():
        return None
    first = int(np.argmax(active))
    below = np.nonzero((t_s >= onset_s) & (vx_mps < stop_speed_mps))[0]
    last = int(below[0]) - 1 if below.size else len(t_s) - 1
    t0, t1 = float(t_s[first]), float(t_s[max(last, first)])
    return (t0 + (t1 - t0) / 4, t0 + 3 * (t1 - t0) / 4)


def window_mean(t_s: np.ndarray, values: np.ndarray, window: tuple[float, float]) -> float | None:
    """Mean of the finite ``values`` with t in the closed ``window``; None if there are none."""
    inside = (t_s >= window[0]) & (t_s <= window[1]) & np.isfinite(values)
    return float(np.mean(values[inside])) if inside.any() else None
