"""The drum-speed sensor against the rig's momentum balance: a drift or bias of the drum
speed under braking, where it looks like slip to every kinematic check (issue 14).

Model. The wheel and the inertial drum are coupled by the same tyre force (slides Part I:
I ω̇ = −R F_x − γ_b P_b; the drum, an equivalent quarter-car mass: M_eq v̇_x = F_x). Their sum
eliminates the tyre force, whatever the road, the slip or the tyre model:

    R M_eq v̇_x + I ω̇ = −γ_b P_b   ⇒   H(t) = R M_eq v_x + I ω + γ_b Π(t) is constant,
    Π(t) = ∫ P_b dt.

No derivative is needed: over any interval [a, b] the means of v_x and ω and the mean of Π
obey the same balance. The intervals run from edge to edge, so the encoder gives the mean of ω
exactly (up to its angle errors), ω̄ = (θ_b − θ_a)/(b − a) with θ = count · Δθ; the drum speed
and Π are integrated over the periods (trapezoids) and their integrals interpolated at the
edges' times (an integral is smooth: the error is |v̇| T²/8 per end). So, at the latest edge,
over the last ``drum_momentum_average_s`` (L, from the newest edge at least L before it):

    r = v̄_x + (I ω̄ + γ_b Π̄) / (R M_eq)   (m/s)

is constant for a healthy drum sensor, and a drum sensor that drifts at d m/s² moves it at d.
The trend of r over ``drum_momentum_window_s`` (W) is judged by the pressure sensor's
:class:`~hil_bench.ecu.diagnostics.brake_model.ResidualTrend`, with the drum's allowance:

- calibration: a relative error ε (``drum_momentum_tolerance``) of R M_eq, I or γ_b moves r
  by ε times the change of its own term, ε (R M_eq |Δv̄| + I |Δω̄| + γ_b |ΔΠ̄|)/(R M_eq): the
  trend's "model" is the running sum of those absolute changes (its relative term is ε);
- unmodelled torques (bearings, ``drum_momentum_torque_nm``) move r at T/(R M_eq);
- the encoder: the angle error of the four interval ends, 2 (2 e_edge + 2A) / L in ω̄ (A the
  harmonic amplitude bound, e_edge the per-edge error), times I/(R M_eq);
- the drum sensor's noise: two means of L samples, 4√2 σ/√L, plus 2 LSB.

A wheel with edges more than ``MAX_EDGE_INTERVAL_PERIODS`` periods apart is not judged (slow, or
held by the brake: stiction breaks the balance), nor an untrusted encoder or pressure.

Smallest detectable drift: the flag is raised when d (τ − L/2) exceeds the allowance, τ the
time since the drift began, so within τ: d_min(τ) = allowance(W)/(τ − L/2) with τ ≤ W — for the
tudelft rig at ε = 1 % and mid-ABS (≈ 60 bar, ±25 rad/s cycles) about 0.8 m/s² within 50 ms,
docs/faults.md. A step (bias) b is seen once L·allowance/b has passed, down to the allowance.

References: slides Part I (wheel and drum dynamics); Gustafsson, IEEE I&M Magazine 13(2), 2010
(analytical redundancy of wheel-speed sensors).
"""

from __future__ import annotations

import math
from bisect import bisect_left
from collections import deque
from dataclasses import replace

from hil_bench.clock import signed_diff
from hil_bench.ecu.diagnostics.brake_model import ResidualTrend
from hil_bench.ecu.diagnostics.config import DiagnosticsConfig
from hil_bench.faults.flags import FLAG_BITS as F
from hil_bench.messages import DRUM_SPEED_RESOLUTION_MPS, TIMER_BITS

#: a period end is judged only between edges at most this many periods apart (slow wheel)
MAX_EDGE_INTERVAL_PERIODS = 5
#: gaps of samples (periods without a trusted drum and pressure sample) bridged by the means
MAX_SAMPLE_GAP_PERIODS = 3


class DrumMomentum:
    """The momentum balance of wheel and drum against the drum-speed sensor (module docstring).

    Off (every step returns no flag) without ``drum_equivalent_mass_kg``: a drum driven along a
    speed profile, or one whose inertia the ECU does not know, gives no balance.
    """

    def __init__(self, cfg: DiagnosticsConfig, tick_s: float, period_s: float) -> None:
        self.cfg = cfg
        self.tick_s = tick_s
        self.period_s = period_s
        self.enabled = cfg.drum_equivalent_mass_kg is not None
        self.average_n = max(2, round(cfg.drum_momentum_average_s / period_s))
        self._average_s = self.average_n * period_s
        self._rm = cfg.radius_m * (cfg.drum_equivalent_mass_kg or 1.0)  # R M_eq
        self._ir = cfg.inertia_kgm2 / self._rm
        self._gr = cfg.brake_gain_nm_per_bar / self._rm
        self._max_edge_dt = MAX_EDGE_INTERVAL_PERIODS * period_s
        self._max_gap = (MAX_SAMPLE_GAP_PERIODS + 0.5) * period_s
        keep = self.average_n + 2 * MAX_EDGE_INTERVAL_PERIODS + 2  # periods behind an interval
        self._keep = keep
        # encoder angle error of the four interval ends of two means (module docstring)
        angle = 2 * (2 * cfg.edge_angle_error_max_rad + 2 * cfg.harmonic_error_max_rad)
        window_s = cfg.drum_momentum_window_s
        base = (
            angle / self._average_s * self._ir + cfg.drum_momentum_torque_nm * window_s / self._rm
        )
        # ResidualTrend's allowance in the drum's terms: the "model" is the running sum of the
        # balance's absolute changes (relative term ε), no timing term (samples and edges carry
        # their times), the noise of one L-sample mean
        trend_cfg = replace(
            cfg,
            pressure_trend_window_s=window_s,
            pressure_trend_bar=base,
            pressure_noise_std_bar=cfg.drum_speed_noise_std_mps / math.sqrt(self.average_n),
            pressure_residual_rel=cfg.drum_momentum_tolerance,
            pressure_lag_tolerance_s=0.0,
        )
        self.trend = ResidualTrend(trend_cfg, period_s, DRUM_SPEED_RESOLUTION_MPS)
        self._clear()  # the trend is new: its reset kernel is not called at construction

    def reset(self) -> None:
        if self._pristine:  # already reset (most periods of a slow wheel call this again)
            return
        self.trend.reset()
        self._clear()

    def _clear(self) -> None:
        """The balance's own history emptied (the trend's is :meth:`reset`'s)."""
        # period ends: time, ∫v dt and ∫Π dt since the first (Π = ∫P dt)
        self._t: deque[float] = deque(maxlen=self._keep)
        self._iv: deque[float] = deque(maxlen=self._keep)
        self._ipi: deque[float] = deque(maxlen=self._keep)
        self._v_prev = self._p_prev = self._pi = 0.0
        self._edges: deque[tuple[float, float]] = deque()  # accepted edges: time, θ
        self._tick_last: int | None = None
        self._last: tuple[float, float, float] | None = None  # v̄, ω̄, Π̄ of the last interval
        self._changes = 0.0  # running sum of the balance's absolute changes (m/s)
        self._r: float | None = None  # r of the latest interval
        self._start: tuple[float, float, float] | None = None  # interval start: t, ∫v, ∫Π
        self._pristine = True  # nothing recorded since: reset() has nothing to undo

    def check(
        self,
        t_s: float,
        now: int,
        v: float | None,
        p_bar: float | None,
        edges: deque[tuple[int, int]] | None,
        dtheta: float,
    ) -> int:
        """Judge the period ending at ``t_s``: ``v`` and ``p_bar`` the trusted drum-speed and
        pressure samples (None: none, or untrusted), ``edges`` the encoder's recent accepted
        (tick, unwrapped count) edges (None: the encoder is untrusted), ``dtheta`` its
        spacing."""
        if not self.enabled:
            return F.NONE
        if not edges:
            self.reset()
            return F.NONE
        if v is not None and p_bar is not None:
            if not self._record(t_s, v, p_bar):
                return F.NONE
        elif not self._t or t_s - self._t[-1] > self._max_gap:
            self.reset()  # no samples for too long: the integrals would guess
            return F.NONE
        if not self._take_edges(t_s, now, edges, dtheta):
            return F.NONE
        if self._r is None:
            return F.NONE
        return F.DRUM_SPEED_DRIFT if self.trend.step(self._r, self._changes, 0.0) else F.NONE

    def _record(self, t_s: float, v: float, p_bar: float) -> bool:
        """Integrate v and Π to this period's end; False if the history started over."""
        self._pristine = False
        times = self._t
        if times:
            dt = t_s - times[-1]
            if not 0 < dt <= self._max_gap:
                self.reset()
                self._record(t_s, v, p_bar)
                return False
            pi = self._pi + 0.5 * (p_bar + self._p_prev) * dt  # Π = ∫P dt, trapezoid
            self._iv.append(self._iv[-1] + 0.5 * (v + self._v_prev) * dt)
            self._ipi.append(self._ipi[-1] + 0.5 * (pi + self._pi) * dt)
            self._pi = pi
        else:
            self._iv.append(0.0)
            self._ipi.append(0.0)
        times.append(t_s)
        self._v_prev, self._p_prev = v, p_bar
        return True

    def _take_edges(
        self, t_s: float, now: int, window: deque[tuple[int, int]], dtheta: float
    ) -> bool:
        """Take the encoder's new accepted edges; a new interval's r if one arrived. False:
        the wheel is too slow to judge (history started over)."""
        self._pristine = False
        edges, tick_s = self._edges, self.tick_s
        tick_last = window[-1][0]
        if tick_last == self._tick_last:  # no new edge: r stands
            if t_s - edges[-1][0] > self._max_edge_dt:
                self.reset()  # no edge for too long: slow, or held by the brake
                return False
            return True
        new: list[tuple[float, float]] = []
        for tick, count in reversed(window):
            if tick == self._tick_last:
                break
            new.append((t_s - signed_diff(now, tick, TIMER_BITS) * tick_s, count * dtheta))
        self._tick_last = tick_last
        for edge in reversed(new):
            if edges and edge[0] - edges[-1][0] > self._max_edge_dt:
                self.reset()
                self._tick_last = tick_last
                edges = self._edges
            edges.append(edge)
        while len(edges) > 2 and edges[1][0] <= edges[-1][0] - self._average_s:
            edges.popleft()  # keep the newest edge at least L before the latest
        (ta, tha), (tb, thb) = edges[0], edges[-1]
        if tb - ta < self._average_s - 1e-9:
            return True  # not yet an interval of L
        start = self._start if self._start is not None and self._start[0] == ta else None
        if start is None:  # the interval's start moved (most periods it does not)
            at_a = self._integrals(ta)
            if at_a is None:
                return True
            self._start = start = (ta, *at_a)
        at_b = self._integrals(tb)
        if at_b is None:
            return True
        span = tb - ta
        v_mean = (at_b[0] - start[1]) / span
        pi_mean = (at_b[1] - start[2]) / span
        w_mean = (thb - tha) / span
        # H / (R M_eq), H = R M_eq v + I ω + γ_b Π (module docstring)
        self._r = v_mean + self._ir * w_mean + self._gr * pi_mean
        last = self._last
        if last is not None:
            self._changes += (
                abs(v_mean - last[0]) + self._ir * abs(w_mean - last[1])
                + self._gr * abs(pi_mean - last[2])
            )  # fmt: skip
        self._last = (v_mean, w_mean, pi_mean)
        return True

    def _integrals(self, t: float) -> tuple[float, float] | None:
        """∫v dt and ∫Π dt at ``t``, interpolated between the period ends around it."""
        times = self._t
        i = bisect_left(times, t)
        if i == len(times):
            return None
        if times[i] == t:
            return self._iv[i], self._ipi[i]
        if i == 0:
            return None
        t0, t1 = times[i - 1], times[i]
        f = (t - t0) / (t1 - t0)
        return (
            self._iv[i - 1] + f * (self._iv[i] - self._iv[i - 1]),
            self._ipi[i - 1] + f * (self._ipi[i] - self._ipi[i - 1]),
        )
