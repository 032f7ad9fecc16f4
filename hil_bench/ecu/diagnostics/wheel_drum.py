"""The drum-speed sensor against the wheel: the cross checks that catch a drum sensor lying
within its own range and rate bounds (a bias, a drift).

- overrun: a wheel without drive torque runs faster than the drum only by the positive slip
  that decelerates it with the drum, κ ≤ 2 (I a_max/R²)/(F_z XBS_min): R ω̄ (1 − δ) over the
  encoder's recent window must stay below the drum's fastest over that window, v_hi (1 + κ);
- free rolling: with no brake pressure and no wheel acceleration the tyre carries almost no
  force, so over the last full revolution (every encoder angle error cancels) the wheel runs
  at the drum's speed, |R ω̄ − v̄_x| ≤ κ v̄_x, κ = 2 μ/XBS_min for the tyre force μ F_z the
  measured pressure and acceleration allow (slides Part I: R F_x = −(I ω̇ + γ_b P_b); linear
  tyre, ×2 for its curvature).

The histories behind them are incremental (:mod:`.windows`): the drum's fastest over a span
is a monotonic-deque lookup, the highest recent pressure a sliding max.
"""

from __future__ import annotations

import math
from collections import deque

from hil_bench.clock import signed_diff
from hil_bench.ecu.diagnostics.config import DiagnosticsConfig
from hil_bench.ecu.diagnostics.encoder import EncoderMonitor
from hil_bench.ecu.diagnostics.windows import SlidingMax, TimedHistory
from hil_bench.faults.flags import FLAG_BITS as F
from hil_bench.messages import DRUM_SPEED_RESOLUTION_MPS, TIMER_BITS

DRUM_HISTORY_S = 0.25  #: drum samples kept for the cross checks
_NONE, _DRUM_SPEED_IMPLAUSIBLE = F.NONE, F.DRUM_SPEED_IMPLAUSIBLE  # read every period


class WheelDrumCheck:
    """The drum speed against the wheel's encoder speed (module docstring)."""

    def __init__(self, cfg: DiagnosticsConfig, tick_s: float, period_s: float) -> None:
        self.cfg = cfg
        self.tick_s = tick_s
        self.period_s = period_s
        self.overrun_slip = (
            2 * cfg.inertia_kgm2 * cfg.max_drum_accel_mps2
            / (cfg.radius_m**2 * cfg.vertical_load_n * cfg.xbs_min)
        )  # fmt: skip
        self._radius_m = cfg.radius_m
        self._overrun_factor = 1 + self.overrun_slip  # (1 + κ), per period: computed once
        self._tol_v = 3 * cfg.drum_speed_noise_std_mps + 2 * DRUM_SPEED_RESOLUTION_MPS
        self._settle_steps = max(1, round(cfg.free_rolling_settle_s / period_s)) + 1
        #: the plausible drum-speed samples (t_s, v): the aggregator pushes them
        self.drum = TimedHistory(round(DRUM_HISTORY_S / period_s) + 1)
        self._free_p = SlidingMax(self._settle_steps)  # highest pressure bound, settle window
        self.reset()

    def reset(self) -> None:
        self.drum.reset()
        self._free_p.reset()
        self._free_w: deque[float | None] = deque(maxlen=self._settle_steps)  # rev speeds

    def check(
        self,
        t_s: float,
        now: int,
        v: float | None,
        encoder: EncoderMonitor | None,
        p_hi: float,
    ) -> int:
        """Judge the period ending at ``t_s``: ``v`` the drum sample (None: none trusted),
        ``encoder`` None while the encoder is untrusted, ``p_hi`` the highest pressure the
        brake can have had recently (inf: unknown)."""
        rev = encoder.rev_speed() if encoder is not None else None
        self._free_p.push(p_hi)
        self._free_w.append(None if rev is None else rev[0])
        if v is None or encoder is None:
            return _NONE
        overrun = self._overrun(t_s, now, v, encoder)
        if overrun or rev is None:  # _free_rolling judges nothing without a revolution
            return overrun
        return self._free_rolling(t_s, now, rev)

    def _overrun(self, t_s: float, now: int, v: float, encoder: EncoderMonitor) -> int:
        """No drive torque on the wheel: R ω ≤ v_x (1 + overrun) over the last window."""
        wheel = encoder.window_speed(now)
        if wheel is None:
            return _NONE
        omega, err, since_s = wheel
        # the drum's fastest while the window's edges came in (v itself is the latest sample);
        # max(v, drum max) written out as the builtin evaluates it (without its call cost)
        drum_hi = self.drum.max_since(t_s - since_s - self.period_s)
        v_hi = drum_hi if drum_hi > v else v
        if self._radius_m * omega * (1 - err) > v_hi * self._overrun_factor + self._tol_v:
            return _DRUM_SPEED_IMPLAUSIBLE
        return _NONE

    def _free_rolling(self, t_s: float, now: int, rev: tuple[float, int, int] | None) -> int:
        """A free-rolling wheel runs at the drum's speed (module docstring)."""
        cfg = self.cfg
        if rev is None or self._free_p.size < self._settle_steps:
            return _NONE
        p_hi = self._free_p.max
        w0, w1 = self._free_w[0], self._free_w[-1]
        if p_hi >= cfg.free_rolling_pressure_bar or w0 is None or w1 is None:
            return F.NONE
        accel = abs(w1 - w0) / cfg.free_rolling_settle_s
        k = 1.0 + cfg.model_tolerance
        # slides Part I: R F_x = −(I ω̇ + γ_b P_b)
        mu = (
            k
            * (cfg.brake_gain_nm_per_bar * p_hi + cfg.inertia_kgm2 * accel)
            / (cfg.radius_m * cfg.vertical_load_n)
        )
        if mu > cfg.free_rolling_mu:
            return F.NONE  # the tyre carries force: the slip may be large
        omega, ta, tb = rev
        t_a = t_s - signed_diff(now, ta, TIMER_BITS) * self.tick_s - self.period_s / 2
        t_b = t_s - signed_diff(now, tb, TIMER_BITS) * self.tick_s + self.period_s / 2
        n, total = self.drum.range(t_a, t_b)
        if n < 0.5 * (t_b - t_a) / self.period_s:
            return F.NONE  # too few drum samples over that revolution
        v_mean = total / n
        tol = (
            2 * mu / cfg.xbs_min * v_mean
            + 5 * cfg.drum_speed_noise_std_mps / math.sqrt(n)
            + 2 * DRUM_SPEED_RESOLUTION_MPS
            + cfg.radius_m * accel * self.period_s  # window ends: ± half a period
        )
        if abs(cfg.radius_m * omega - v_mean) > tol:
            return F.DRUM_SPEED_IMPLAUSIBLE
        return F.NONE
