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
        self.reset()

    def reset(self) -> None:
        self.commands: deque[float | None] = deque([None] * self.delay_steps)
        self.p: float | None = None
        self.change = 0.0

    def sync(self, p_bar: float) -> None:
        self.p = min(max(p_bar, 0.0), self.cfg.max_pressure_bar)
        self.change = 0.0

    def step(self, cmd_bar: float | None) -> float | None:
        p_max = self.cfg.max_pressure_bar
        if cmd_bar is not None:
            cmd_bar = min(max(cmd_bar, 0.0), p_max)
        self.commands.append(cmd_bar)
        delayed = self.commands.popleft()
        if self.p is None or delayed is None:
            self.change = 0.0
            return self.p
        rate = self._rate
        dp = min(max((delayed - self.p) * self.gain, -rate), rate)
        p = min(max(self.p + dp, 0.0), p_max)
        self.change, self.p = p - self.p, p
        return p

    def implausible(self, measured_bar: float, predicted_bar: float) -> bool:
        """The measured pressure lies outside the model's band (module docstring)."""
        c = self.cfg
        tol = (
            c.pressure_residual_bar
            + c.pressure_residual_rel * predicted_bar
            + 1.5 * abs(self.change)  # ± one period of timing
            + 4 * c.pressure_noise_std_bar
        )
        return abs(measured_bar - predicted_bar) > tol
