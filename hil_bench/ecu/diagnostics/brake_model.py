"""The ECU's nominal brake actuator, and the check of the measured pressure against it.

Model (DESIGN §2): the pressure follows the command through a pure delay, a first-order lag
(exact discretisation over the control period, p ← p + (1 − e^{−T/τ})(u − p)), a rate limit
and saturation [0, P_max]; stepped once per control period with the command in force during
that period. The measured pressure must stay within an absolute-plus-relative band of the
model, widened by one period's change (the sample's timing is known to ± one period) and by
the sensor's noise.
"""

from __future__ import annotations

import math
from collections import deque

from hil_bench.ecu.diagnostics.config import DiagnosticsConfig


class BrakeModel:
    """Nominal brake actuator: pure delay, first-order lag, rate limit, saturation."""

    def __init__(self, cfg: DiagnosticsConfig, period_s: float) -> None:
        self.cfg = cfg
        self.period_s = period_s
        self.delay_steps = max(0, round(cfg.brake_delay_s / period_s))
        self.gain = 1.0 - math.exp(-period_s / cfg.brake_time_constant_s)  # exact lag step
        self._rate = cfg.max_pressure_rate_bar_per_s * period_s
        self._p_max = cfg.max_pressure_bar
        # the band of :meth:`implausible`, its terms in the order they are added
        self._band_abs = cfg.pressure_residual_bar
        self._band_rel = cfg.pressure_residual_rel
        self._band_noise = 4 * cfg.pressure_noise_std_bar
        self.reset()

    def reset(self) -> None:
        self.commands: deque[float | None] = deque([None] * self.delay_steps)
        self.p: float | None = None
        self.change = 0.0

    def sync(self, p_bar: float) -> None:
        self.p = min(max(p_bar, 0.0), self.cfg.max_pressure_bar)
        self.change = 0.0

    def step(self, cmd_bar: float | None) -> float | None:
        p_max = self._p_max
        if cmd_bar is not None:
            cmd_bar = _clip(cmd_bar, 0.0, p_max)
        commands = self.commands
        commands.append(cmd_bar)
        delayed = commands.popleft()
        p_prev = self.p
        if p_prev is None or delayed is None:
            self.change = 0.0
            return p_prev
        rate = self._rate
        dp = _clip((delayed - p_prev) * self.gain, -rate, rate)  # lag, then rate limit
        p = _clip(p_prev + dp, 0.0, p_max)  # saturation
        self.change, self.p = p - p_prev, p
        return p

    def implausible(self, measured_bar: float, predicted_bar: float) -> bool:
        """The measured pressure lies outside the model's band (module docstring)."""
        tol = (
            self._band_abs
            + self._band_rel * predicted_bar
            + 1.5 * abs(self.change)  # ± one period of timing
            + self._band_noise  # 4 σ of the sensor noise
        )
        return abs(measured_bar - predicted_bar) > tol


def _clip(value: float, lo: float, hi: float) -> float:
    """``min(max(value, lo), hi)`` with the builtins' exact results (NaN passes through, the
    first argument wins ties), written out: the two builtin calls cost ≈ 0.8 µs here."""
    value = lo if lo > value else value
    return hi if hi < value else value


_Sample = tuple[float, float, float]  # residual, model pressure, model change per period


class ResidualTrend:
    """A pressure sensor that drifts: the residual to the actuator model changes by more than
    the model's change can explain (issue 14: a 40 bar/s drift took 100 ms to leave the
    absolute band of :meth:`BrakeModel.implausible`, and locked the wheel meanwhile).

    Over a window of W periods (``pressure_trend_window_s``) a calibration error of the model
    (gain, lag) moves the residual r = P_meas − P_model only with the model's own pressure:
    |Δr| ≤ ε_rel |ΔP_model| + τ_tol |ΔṖ_model| (a relative gain error, a lag error times the
    change of the rate), plus the sample timing (± one period of change at each end) and the
    sensor's noise (4√2 σ + 2 LSB). Beyond that plus ``pressure_trend_bar`` the sensor moved
    on its own: a drift of rate d is flagged once d·W exceeds the allowance, i.e. within W
    of leaving the noise band wherever the model's pressure moves slowly (holds, slow apply),
    and in the next such phase otherwise.

    Once flagged the residual before the window is kept as the reference, and the flag holds
    while the residual keeps moving or stays away from it by more than the same allowance —
    until it has sat still for a whole window (the cause lasts: a drift keeps moving it).
    """

    def __init__(self, cfg: DiagnosticsConfig, period_s: float, lsb_bar: float) -> None:
        self.cfg = cfg
        self.window = max(2, round(cfg.pressure_trend_window_s / period_s))
        self._rate_tol = cfg.pressure_lag_tolerance_s / period_s  # τ_tol per period of Δ(ΔP)
        self._base = cfg.pressure_trend_bar + 4 * math.sqrt(2.0) * cfg.pressure_noise_std_bar
        self._base += 2 * lsb_bar  # what the residual may move on its own, plus the noise
        self._rel = cfg.pressure_residual_rel
        self.reset()

    def reset(self) -> None:
        #: (residual, model pressure, model change per period) of the last W periods, a ring
        self._hist: list[_Sample | None] = [None] * self.window
        self._i = 0  # where the sample W periods back is (and this one goes)
        self._ref: _Sample | None = None  # latched reference
        self._steady = 0  # periods the latched residual has not moved

    def _allowance(self, now: _Sample, then: _Sample) -> float:
        return (
            self._base
            + self._rel * abs(now[1] - then[1])
            + self._rate_tol * abs(now[2] - then[2])
            + 1.5 * (abs(now[2]) + abs(then[2]))
        )

    def step(self, residual_bar: float, model_bar: float, change_bar: float) -> bool:
        """Push this period's residual, model pressure and model change; True: drifting."""
        now = (residual_bar, model_bar, change_bar)
        i = self._i
        then = self._hist[i]  # W periods back (None while filling)
        self._hist[i] = now
        self._i = i + 1 if i + 1 < self.window else 0
        moving = False
        if then is not None:
            moved = abs(residual_bar - then[0])
            # the allowance is at least its base: the common, quiet case needs no more
            moving = moved > self._base and moved > self._allowance(now, then)
        if self._ref is None:
            if moving:
                self._ref, self._steady = then, 0
            return moving
        # latched: held while the residual keeps moving or stays away from where it was; a
        # residual that has sat still for a whole window releases it (a level left behind is
        # the absolute band's to judge, :meth:`BrakeModel.implausible`; a noise burst must
        # not hold the flag on its last sample)
        self._steady = 0 if moving else self._steady + 1
        away = abs(residual_bar - self._ref[0]) > self._allowance(now, self._ref)
        if (moving or away) and self._steady < self.window:
            return True
        self._ref = None
        return False

    def forget(self) -> None:
        """The model was re-synchronised to the measurement: earlier residuals mean nothing."""
        self.reset()
