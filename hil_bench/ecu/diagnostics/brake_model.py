"""The ECU's nominal brake actuator, and the check of the measured pressure against it.

Model (DESIGN §2): the pressure follows the command through a pure delay, a first-order lag
(exact discretisation over the control period, p ← p + (1 − e^{−T/τ})(u − p)), a rate limit
and saturation [0, P_max]; stepped once per control period with the command in force during
that period. The measured pressure must stay within an absolute-plus-relative band of the
model, widened by one period's change (the sample's timing is known to ± one period) and by
the sensor's noise.

Both checks keep their state in float arrays (:mod:`.state`) and step in plain-float kernels
(numba, cached; ``HIL_BENCH_JIT=0`` runs the same source as Python, with the same bits):
the pressure channel's kernel (:mod:`.ecu_diagnostics`) steps them with the pressure
sensor's own checks in one call. In the arrays ``NaN`` stands for "none": no command known,
no model state yet, a ring slot not yet filled.
"""

from __future__ import annotations

import math

import numpy as np

from hil_bench.ecu.diagnostics.config import DiagnosticsConfig
from hil_bench.ecu.diagnostics.state import ArrayChecked, loaded
from hil_bench.estimators.jit import at_warm_up, jit_enabled, kernel, python

_NONE = math.nan


class BrakeModel(ArrayChecked):
    """Nominal brake actuator: pure delay, first-order lag, rate limit, saturation."""

    def __init__(self, cfg: DiagnosticsConfig, period_s: float) -> None:
        self.cfg = cfg
        self.period_s = period_s
        self.delay_steps = max(0, round(cfg.brake_delay_s / period_s))
        self.gain = 1.0 - math.exp(-period_s / cfg.brake_time_constant_s)  # exact lag step
        c = np.zeros(BC_SIZE)
        c[BC_GAIN] = self.gain
        c[BC_RATE] = cfg.max_pressure_rate_bar_per_s * period_s
        c[BC_P_MAX] = cfg.max_pressure_bar
        # the band of :meth:`implausible`, its terms in the order they are added
        c[BC_BAND_ABS] = cfg.pressure_residual_bar
        c[BC_BAND_REL] = cfg.pressure_residual_rel
        c[BC_BAND_NOISE] = 4 * cfg.pressure_noise_std_bar
        c[BC_DELAY] = self.delay_steps
        self._c = c
        self._s = np.zeros(B_RING + self.delay_steps)
        python(brake_reset)(self._s, self._c)  # no machine code loaded at construction

    @property
    def p(self) -> float | None:
        """The model's pressure (bar; None before it has a state)."""
        p = self._s.item(B_P)
        return None if p != p else p

    @property
    def change(self) -> float:
        """The model pressure's change in the last step (bar)."""
        return self._s.item(B_CHANGE)

    def reset(self) -> None:
        loaded(brake_reset)(self._s, self._c)  # the constructor's reset loads no machine code

    def sync(self, p_bar: float) -> None:
        brake_sync(self._s, self._c, p_bar)

    def step(self, cmd_bar: float | None) -> float | None:
        """One period with the command ``cmd_bar`` (finite, or None: unknown); the model's
        pressure after it (None before it has a state)."""
        p = brake_step(self._s, self._c, _NONE if cmd_bar is None else cmd_bar)
        return None if p != p else p

    def implausible(self, measured_bar: float, predicted_bar: float) -> bool:
        """The measured pressure lies outside the model's band (module docstring)."""
        return brake_implausible(self._s, self._c, measured_bar, predicted_bar)


# -- kernels -------------------------------------------------------------------------------
# BrakeModel: state (B_*) — the model pressure (NaN: none yet), its last change, the delay
# ring's oldest slot, the ring of delayed commands (NaN: unknown); constants (BC_*).
B_P, B_CHANGE, B_HEAD, B_RING = range(4)
(BC_GAIN, BC_RATE, BC_P_MAX, BC_BAND_ABS, BC_BAND_REL, BC_BAND_NOISE, BC_DELAY,
 BC_SIZE) = range(8)  # fmt: skip


def _clip(value: float, lo: float, hi: float) -> float:
    """``min(max(value, lo), hi)`` with the builtins' exact results (NaN passes through)."""
    value = lo if lo > value else value
    return hi if hi < value else value


def brake_reset(s: np.ndarray, c: np.ndarray) -> None:
    s[B_P] = _NONE
    s[B_CHANGE] = 0.0
    s[B_HEAD] = 0.0
    for i in range(int(c[BC_DELAY])):
        s[B_RING + i] = _NONE


def brake_sync(s: np.ndarray, c: np.ndarray, p_bar: float) -> None:
    """Start the model at the measured ``p_bar`` (saturated)."""
    s[B_P] = _clip(p_bar, 0.0, c[BC_P_MAX])
    s[B_CHANGE] = 0.0


def brake_step(s: np.ndarray, c: np.ndarray, cmd_bar: float) -> float:
    """One period with ``cmd_bar`` (NaN: unknown); the model pressure (NaN: no state)."""
    p_max = c[BC_P_MAX]
    if cmd_bar == cmd_bar:
        cmd_bar = _clip(cmd_bar, 0.0, p_max)
    delay = int(c[BC_DELAY])
    if delay > 0:  # pure delay: the command of ``delay`` periods ago comes out
        head = int(s[B_HEAD])
        delayed = s[B_RING + head]
        s[B_RING + head] = cmd_bar
        s[B_HEAD] = head + 1 if head + 1 < delay else 0
    else:
        delayed = cmd_bar
    p_prev = s[B_P]
    if p_prev != p_prev or delayed != delayed:
        s[B_CHANGE] = 0.0
        return p_prev
    rate = c[BC_RATE]
    # first-order lag, exact over the period: p ← p + (1 − e^{−T/τ})(u − p); rate limit
    dp = _clip((delayed - p_prev) * c[BC_GAIN], -rate, rate)
    p = _clip(p_prev + dp, 0.0, p_max)  # saturation
    s[B_CHANGE] = p - p_prev
    s[B_P] = p
    return p


def brake_implausible(s: np.ndarray, c: np.ndarray, measured_bar: float,
                      predicted_bar: float) -> bool:  # fmt: skip
    """|P_meas − P_model| beyond P_abs + ε_rel P_model + 1.5 |ΔP_model| + 4 σ (the band)."""
    tol = (
        c[BC_BAND_ABS]
        + c[BC_BAND_REL] * predicted_bar
        + 1.5 * abs(s[B_CHANGE])  # ± one period of timing
        + c[BC_BAND_NOISE]  # 4 σ of the sensor noise
    )
    return abs(measured_bar - predicted_bar) > tol


class ResidualTrend(ArrayChecked):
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
        base = cfg.pressure_trend_bar + 4 * math.sqrt(2.0) * cfg.pressure_noise_std_bar
        base += 2 * lsb_bar  # what the residual may move on its own, plus the noise
        c = np.zeros(TC_SIZE)
        c[TC_BASE] = base
        c[TC_REL] = cfg.pressure_residual_rel
        c[TC_RATE_TOL] = cfg.pressure_lag_tolerance_s / period_s  # τ_tol per period of Δ(ΔP)
        c[TC_WINDOW] = self.window
        self._c = c
        self._s = np.zeros(T_RING + 3 * self.window)
        python(trend_reset)(self._s, self._c)  # no machine code loaded at construction

    def reset(self) -> None:
        loaded(trend_reset)(self._s, self._c)  # the constructor's reset loads no machine code

    def step(self, residual_bar: float, model_bar: float, change_bar: float) -> bool:
        """Push this period's residual, model pressure and model change; True: drifting."""
        return trend_step(self._s, self._c, residual_bar, model_bar, change_bar)

    def forget(self) -> None:
        """The model was re-synchronised to the measurement: earlier residuals mean nothing."""
        self.reset()


# ResidualTrend: state (T_*) — the ring's slot of the sample W periods back (where this one
# goes), the latched reference (residual, model, change; NaN: none), the periods it has sat
# still, then the ring of (residual, model pressure, model change) of the last W periods.
T_AT, T_REF, T_STEADY, T_RING = 0, 1, 4, 5
TC_BASE, TC_REL, TC_RATE_TOL, TC_WINDOW, TC_SIZE = range(5)


def trend_reset(s: np.ndarray, c: np.ndarray) -> None:
    s[T_AT] = 0.0
    s[T_REF] = _NONE
    s[T_STEADY] = 0.0
    for i in range(3 * int(c[TC_WINDOW])):
        s[T_RING + i] = _NONE


def _allowance(c: np.ndarray, model: float, change: float, then_model: float,
               then_change: float) -> float:  # fmt: skip
    """What the residual may move between two periods: base + ε_rel |ΔP_model|
    + τ_tol |Δ(ΔP_model)| + 1.5 (|ΔP_model| now and then: the sample timing)."""
    return (
        c[TC_BASE]
        + c[TC_REL] * abs(model - then_model)
        + c[TC_RATE_TOL] * abs(change - then_change)
        + 1.5 * (abs(change) + abs(then_change))
    )


def trend_step(s: np.ndarray, c: np.ndarray, residual: float, model: float,
               change: float) -> bool:  # fmt: skip
    """Push this period's residual, model pressure and model change; True: drifting."""
    window = int(c[TC_WINDOW])
    at = int(s[T_AT])
    slot = T_RING + 3 * at
    then_r, then_m, then_ch = s[slot], s[slot + 1], s[slot + 2]  # W periods back (NaN: none)
    s[slot], s[slot + 1], s[slot + 2] = residual, model, change
    s[T_AT] = at + 1 if at + 1 < window else 0
    moving = False
    if then_r == then_r:
        moved = abs(residual - then_r)
        # the allowance is at least its base: the common, quiet case needs no more
        moving = moved > c[TC_BASE] and moved > _allowance(c, model, change, then_m, then_ch)
    if s[T_REF] != s[T_REF]:
        if moving:
            s[T_REF], s[T_REF + 1], s[T_REF + 2] = then_r, then_m, then_ch
            s[T_STEADY] = 0.0
        return moving
    # latched: held while the residual keeps moving or stays away from where it was; a
    # residual that has sat still for a whole window releases it (a level left behind is
    # the absolute band's to judge, :func:`brake_implausible`; a noise burst must not hold
    # the flag on its last sample)
    steady = 0.0 if moving else s[T_STEADY] + 1.0
    s[T_STEADY] = steady
    away = abs(residual - s[T_REF]) > _allowance(c, model, change, s[T_REF + 1], s[T_REF + 2])
    if (moving or away) and steady < window:
        return True
    s[T_REF] = _NONE
    return False


#: True when the kernels are numba-compiled (cached on disk next to this module).
COMPILED = jit_enabled()
_clip = kernel(_clip)
brake_reset = kernel(brake_reset)
brake_sync = kernel(brake_sync)
brake_step = kernel(brake_step)
brake_implausible = kernel(brake_implausible)
_allowance = kernel(_allowance)
trend_reset = kernel(trend_reset)
trend_step = kernel(trend_step)


@at_warm_up()
def _warm_up() -> None:
    """The kernels the classes call, on neutral inputs (:func:`~.jit.warm_up`)."""
    from hil_bench.ecu.diagnostics.config import DiagnosticsConfig

    cfg = DiagnosticsConfig()
    model, trend = BrakeModel(cfg, 1e-3), ResidualTrend(cfg, 1e-3, 0.01)
    brake_reset(model._s, model._c)  # the kernels themselves: reset() runs them once loaded
    model.sync(10.0)
    model.implausible(10.0, model.step(20.0) or 0.0)
    trend_reset(trend._s, trend._c)
    trend.step(0.0, 10.0, 0.0)
