"""Edge-by-edge physical plausibility of the encoder stream, and the wheel-motion bounds it uses.

Per edge, on the interval τ between consecutive edges and the count step n:

- the true mean speed over an interval lies in ω̄ ∈ [nΔθ(1−δ)/(τ+tick), nΔθ(1+δ)/(τ−tick)],
  δ = (2 e_edge + min(k A Φ, 2A))/Φ for Φ = nΔθ (per-edge pitch/pulse-width error e_edge,
  smooth harmonic error of amplitude A up to order k; slides Part II: θ_m = θ_r + f_r(θ_r));
- two mean speeds a span S apart differ by at most U·S up and D·S down, with
  D = γ_b P_hi / I + a_drum/R (the brake decelerates; the tyre can only pull the wheel down
  as fast as the drum slows) and U = R μ_max F_z / I (slides Part I: I ω̇ = −R F_x − γ_b P_b,
  |F_x| ≤ μ_max F_z): outside ⇒ EDGE_GAP (too slow: a missing edge doubles τ) or EXTRA_EDGE
  (too fast);
- a count step > 1 consistent with the time ⇒ EDGE_GAP (edges not received; counts right);
- the third difference of edge times Δ³t = T'''(θ) Δθ³ + errors, with
  |T'''| ≤ 3A²/ω⁵ + J/ω⁴ (T(θ) the inverse trajectory, J the jerk bound) and errors
  ≤ 8 e_edge/ω + 4 ticks ⇒ EDGE_JITTER beyond;
- the RMS of the fourth difference of edge times (edges of one kind, ``jitter_window`` of
  them, above ``jitter_min_speed_radps``) against a healthy encoder's level
  √70 σ_t, σ_t² = (σ_φ/ω)² + tick²/12 (σ_φ = ``edge_angle_error_max_rad``/5, the tolerance's
  1σ; floor quantisation uniform over a tick) ⇒ EDGE_JITTER beyond ``jitter_factor`` × it.
  This is the statistic that separates jitter from braking: the edge times' dynamics T(θ)
  are smooth, so Δ⁴t = T⁗(θ) Δθ⁴ is small at speed (what a constant deceleration leaves,
  15|α|³Δθ⁴/ω⁷ with α measured over the window, is allowed twice over), while white timing
  noise of σ enters
  with the weights (1, −4, 6, −4, 1), √70 σ (issue 14: the worst-case Δ³ bound below is
  20× looser than a 20 µs jitter under braking);
- no edge although the wheel, decelerating at most D from its last speed, must have turned
  ``dropout_edges`` edges since the last one ⇒ ENCODER_DROPOUT, held until the next edge;
- the raw step rules (reordered, duplicate, backwards, no step) are the edge sequencer's
  (:func:`hil_bench.estimators.edge_unwrap.classify_step`), mapped here onto flags.

These bounds are worst cases, so a clean stream never raises a flag. (The edge sequencer of
the wheel-speed estimator has its own ratio test; it decides only how far to advance the
tooth index, never a flag.)

References: slides Part I (wheel dynamics), Part II (encoder imperfections); Merry et al.,
Mechatronics 20(1), 2010 (time stamps); Gustafsson, IEEE I&M Magazine 13(2), 2010.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Iterable
from typing import NamedTuple

from hil_bench.clock import EDGE_COUNT_MODULUS, TIMER_MODULUS, signed_diff
from hil_bench.ecu.diagnostics.config import DiagnosticsConfig
from hil_bench.estimators.edge_unwrap import (
    BACKWARDS,
    DUPLICATE,
    FORWARD,
    REORDERED,
    classify_step,
)
from hil_bench.faults.flags import FLAG_BITS as F
from hil_bench.messages import EDGE_COUNT_BITS, TIMER_BITS, EncoderEdge

_OMEGA_MIN_RADPS = 0.01  # below, the wheel counts as stopped: no timing bound applies
_STEP_FLAGS = {REORDERED: F.LINK_REORDER, DUPLICATE: F.LINK_DUPLICATE}
_EDGE_GAP, _EDGE_JITTER = F.EDGE_GAP, F.EDGE_JITTER


class Interval(NamedTuple):
    """Bounds of the true mean wheel speed between edge ticks ``a`` and ``b``."""

    lo: float
    hi: float
    a: int
    b: int


class WheelBounds:
    """The per-step bounds of wheel motion, from the pressure the brake can have."""

    def __init__(self, cfg: DiagnosticsConfig) -> None:
        self.cfg = cfg
        k = self._k_model = 1.0 + cfg.model_tolerance
        self._brake_decel_per_bar = k * cfg.brake_gain_nm_per_bar / cfg.inertia_kgm2
        drum_term = cfg.max_drum_accel_mps2 / cfg.radius_m
        # slides Part I: I ω̇ = −R F_x − γ_b P_b, |F_x| ≤ μ_max F_z
        self.accel_max = (
            k * cfg.radius_m * cfg.mu_max * cfg.vertical_load_n / cfg.inertia_kgm2
            + drum_term
            + cfg.wheel_accel_margin_radps2
        )
        self._decel_base = drum_term + cfg.wheel_accel_margin_radps2
        self.decel_any = self._brake_decel_per_bar * cfg.max_pressure_bar + self._decel_base
        self._jerk_brake = cfg.brake_gain_nm_per_bar * cfg.max_pressure_rate_bar_per_s
        self._jerk_tyre = cfg.radius_m * cfg.vertical_load_n * cfg.xbs_max
        self._radius = cfg.radius_m
        self._drum_accel = cfg.max_drum_accel_mps2
        self._inertia = cfg.inertia_kgm2
        self.recent_span_s = 0.0  #: spans up to this long saw at most ``pressure_hi_bar``
        self.pressure_hi_bar = cfg.max_pressure_bar
        self.drum_cap_radps: float | None = None
        self.refresh()

    def refresh(self) -> None:
        """Recompute the recent deceleration bound after ``pressure_hi_bar`` changed."""
        self.decel_recent = self._brake_decel_per_bar * self.pressure_hi_bar + self._decel_base

    def set_recent(self, pressure_hi_bar: float, span_s: float) -> None:
        """Spans up to ``span_s`` saw at most ``pressure_hi_bar``: set both and refresh."""
        self.pressure_hi_bar = pressure_hi_bar
        self.recent_span_s = span_s
        self.decel_recent = self._brake_decel_per_bar * pressure_hi_bar + self._decel_base

    def decel_max(self, span_s: float) -> float:
        """Largest wheel deceleration over a span ending now (rad/s²)."""
        return self.decel_recent if span_s <= self.recent_span_s else self.decel_any

    def jerk_max(self, accel: float, v_mps: float) -> float:
        """|α̇| ≤ (γ_b Ṗ + R F_z |dμ/dλ| |λ̇|)/I, λ̇ = (R α − (1+λ) v̇)/v."""
        v_mps = 1e-3 if v_mps < 1e-3 else v_mps  # max(v, 1 mm/s), the builtin written out
        slip_rate = (self._radius * accel + self._drum_accel) / v_mps
        return self._k_model * (self._jerk_brake + self._jerk_tyre * slip_rate) / self._inertia


class EncoderMonitor:
    """Edge-by-edge plausibility of the encoder stream (module docstring)."""

    def __init__(self, teeth: int, tick_s: float, period_s: float, cfg: DiagnosticsConfig):
        self.cfg = cfg
        self.tick_s = tick_s
        self.per_rev = teeth * cfg.edges_per_tooth
        self.dtheta = 2.0 * math.pi / self.per_rev
        self.slope = cfg.harmonic_order_max * cfg.harmonic_error_max_rad
        self.future_ticks = max(1, round(period_s / tick_s))
        self.k_window = max(4, self.per_rev // 4)
        order_pitch = cfg.harmonic_order_max * self.dtheta
        self._jitter_smooth = cfg.harmonic_error_max_rad * order_pitch**3
        # _jitter's constant factors: Δθ³, the encoder errors' 8 (e_edge + smooth), 4 ticks
        self._dtheta3 = self.dtheta**3
        self._jitter_err8 = 8 * (cfg.edge_angle_error_max_rad + self._jitter_smooth)
        self._ticks4_s = 4 * tick_s
        self._radius = cfg.radius_m
        self._dropout_need = cfg.dropout_edges * self.dtheta + 2 * (
            cfg.edge_angle_error_max_rad + cfg.harmonic_error_max_rad
        )
        self._spacing: dict[int, float] = {}  # spacing_error(n), memoised: n takes few values
        self._three_spacings_lo = 3 * self.dtheta * (1 - self.spacing_error(3))  # 3Δθ(1 − δ₃)
        # jitter statistic: edges of one kind (both edges: every other one, so the duty-cycle
        # pattern (−1)^j does not enter), healthy per-edge angle error σ_φ
        self._stride = cfg.edges_per_tooth
        self._sigma_phi = cfg.edge_angle_error_max_rad / 5.0
        self._jitter_n = cfg.jitter_window
        # the window's sum of (Δ⁴t/σ_t)² beyond n·(factor·√70)²
        self._jitter_limit_sum = 70.0 * cfg.jitter_factor**2 * cfg.jitter_window
        self._jitter_min_w = cfg.jitter_min_speed_radps
        self._d4_step = self._stride * self.dtheta  # the angle between edges of one kind
        self._d4_kinematic = 30.0 * self._d4_step**4  # 2 × 15 Δθ⁴ (constant deceleration)
        self._tick2_12 = tick_s * tick_s / 12.0
        self.reset()

    def reset(self) -> None:
        self.last: tuple[int, int] | None = None  # (tick, count)
        self.count = 0  # unwrapped edge count
        self.accepted: deque[Interval] = deque(maxlen=3)
        self.candidates: list[Interval] = []
        self.unit: list[int] = []  # ticks of the last four edges one count apart (Δ³t)
        self.window: deque[tuple[int, int]] = deque(maxlen=self.k_window + 1)
        self.rev: deque[tuple[int, int]] = deque(maxlen=self.per_rev + 1)
        self.anomaly = False  # an anomaly since the last step (read and cleared by the caller)
        self._summaries_valid = False  # window/revolution summaries: recomputed after an edge
        self._refs: list[tuple[float, float]] | None = None  # dropout: (before_s, lo) per ref
        self._w_bound = math.inf  # dropout: an upper bound of the slowest speed at the last edge
        self._elapsed = 0.0  # dropout: time since the last edge, for dropout_bounded
        self._dropped = False  # ENCODER_DROPOUT raised since the last edge
        self._forget_jitter()

    def _forget_jitter(self) -> None:
        self._d4_gaps: deque[int] = deque(maxlen=4 * self._stride)  # one-count intervals, ticks
        self._d4_sq: deque[float] = deque()  # (Δ⁴t / σ_t)² of the window
        self._d4_sum = 0.0

    # -- error bounds ----------------------------------------------------------------------

    def spacing_error(self, n: int) -> float:
        """Relative bound of the angle error over ``n`` edge spacings."""
        d = self._spacing.get(n)
        if d is None:
            c = self.cfg
            phi = n * self.dtheta
            d = (
                2 * c.edge_angle_error_max_rad + min(self.slope * phi, 2 * c.harmonic_error_max_rad)
            ) / phi
            if len(self._spacing) < 64:
                self._spacing[n] = d
        return d

    def interval(self, n: int, a: int, b: int) -> Interval:
        return self._interval(n, a, b, signed_diff(b, a, TIMER_BITS))

    def _interval(self, n: int, a: int, b: int, dt_ticks: int) -> Interval:
        """:meth:`interval` with the ticks from ``a`` to ``b`` already known."""
        tick = self.tick_s
        tau = dt_ticks * tick
        phi = n * self.dtheta
        d = self._spacing.get(n)
        if d is None:
            d = self.spacing_error(n)
        lo = phi * (1 - d) / (tau + tick)
        hi = phi * (1 + d) / (tau - tick) if tau > tick else math.inf
        return _new_interval(Interval, (lo, hi, a, b))

    def verdict(self, refs: Iterable[Interval], new: Interval, dyn: WheelBounds) -> int:
        """−1: slower than any reference allows, +1: faster than any allows, 0: consistent.

        Judged against each recent accepted interval, so one or two intervals shortened or
        lengthened within the bounds (a glitch next to an edge) cannot make the next clean
        interval look wrong."""
        slow = fast = True
        recent_span, recent, decel_any = dyn.recent_span_s, dyn.decel_recent, dyn.decel_any
        accel_max, tick = dyn.accel_max, self.tick_s
        new_lo, new_hi, _, new_b = new
        for ref_lo, ref_hi, ref_a, _ in refs:
            span = signed_diff(new_b, ref_a, TIMER_BITS) * tick
            decel = recent if span <= recent_span else decel_any  # dyn.decel_max(span)
            slow &= new_hi < ref_lo - decel * span
            fast &= new_lo > ref_hi + accel_max * span
            if not (slow or fast):
                return 0  # consistent with this reference: the verdict cannot change
        return -1 if slow else 1 if fast else 0

    # -- per edge --------------------------------------------------------------------------

    def edge(self, edge: EncoderEdge, now: int, dyn: WheelBounds) -> int:
        t, c = edge.t_ticks % TIMER_MODULUS, edge.count % EDGE_COUNT_MODULUS
        if signed_diff(t, now, TIMER_BITS) > self.future_ticks:
            return F.CLOCK_JUMP  # latched after the period it arrived in: a restarted clock
        if self.last is None:
            self.last = (t, c)
            self._refs = None
            self._dropped = False
            return F.NONE
        a, last_c = self.last
        dc = signed_diff(c, last_c, EDGE_COUNT_BITS)
        dt = signed_diff(t, a, TIMER_BITS)
        kind = classify_step(dt, dc)
        if kind != FORWARD and kind in _STEP_FLAGS:
            return _STEP_FLAGS[kind]  # the last edge stays the reference
        self.last = (t, c)
        self._refs = None  # the dropout references change with the last edge
        self._dropped = False  # an edge: a dropout, if any, has ended
        self.count += dc
        if kind != FORWARD:
            self.anomaly = True
            self._forget()
            return F.DIRECTION_GLITCH if kind == BACKWARDS else F.EXTRA_EDGE
        new = self._interval(dc, a, t, dt)
        verdict = self.verdict(self.accepted, new, dyn) if self.accepted else None
        if dyn.drum_cap_radps is not None and new.lo > 1.5 * dyn.drum_cap_radps:
            verdict = 1  # faster than the drum allows, by far more than any slip
        if verdict == 0:
            return self._accept(new, dc, dyn)
        cands = self.candidates = [*self.candidates[-2:], new]
        if len(cands) == 3 and not (
            self.verdict((cands[0],), cands[1], dyn) or self.verdict((cands[1],), cands[2], dyn)
        ):  # three mutually consistent intervals: (re-)acquire the reference
            self.accepted.clear()
            self.accepted.extend(cands)
            self.candidates = []
        if verdict is None:
            return F.NONE
        self.anomaly = True
        self._forget()
        return F.EDGE_GAP if verdict < 0 else F.EXTRA_EDGE

    def _forget(self) -> None:
        """An anomaly: the speed windows and the third differences start over."""
        self.unit.clear()
        self._forget_jitter()
        self.window.clear()
        self.rev.clear()
        self._summaries_valid = False

    def _accept(self, new: Interval, dc: int, dyn: WheelBounds) -> int:
        self.accepted.append(new)
        if self.candidates:
            self.candidates = []
        a, b, count = new.a, new.b, self.count
        for hist in (self.window, self.rev):
            if not hist:
                hist.append((a, count - dc))
            hist.append((b, count))
        self._summaries_valid = False
        unit = self.unit
        if dc > 1:
            unit[:] = (b,)
            self._forget_jitter()
            return _EDGE_GAP  # edges not received (the count is right)
        if unit:  # the last four edges one count apart
            unit.append(b)
            if len(unit) > 4:
                del unit[0]
        else:
            unit += (a, b)
        return self._jitter(dyn) | self._timing_noise(b - a)

    def _timing_noise(self, dt_ticks: int) -> int:
        """The fourth-difference statistic of the module docstring (EDGE_JITTER), given the
        new one-count interval's timer difference ``b − a``.

        From the last 4·s one-count intervals (s = edges of one kind per tooth), summed s at
        a time to J1..J4: Δ⁴t = J4 − 3 J3 + 3 J2 − J1 (Δ⁴ of the times is Δ³ of the
        intervals), kept incrementally: O(1) per edge."""
        gaps = self._d4_gaps
        gaps.append(dt_ticks % TIMER_MODULUS)  # a forward step: the interval in ticks
        s = self._stride
        if len(gaps) < 4 * s:
            return F.NONE
        if s == 1:
            j1, j2, j3, j4 = gaps
        else:
            g = list(gaps)
            j1, j2, j3, j4 = (sum(g[i * s : (i + 1) * s]) for i in range(4))
        tick = self.tick_s
        span = (j1 + j2 + j3 + j4) * tick
        if span <= 0 or j1 + j2 <= 0 or j3 + j4 <= 0:
            return F.NONE
        step = self._d4_step
        w = 4 * step / span
        if w < self._jitter_min_w:
            if self._d4_sq:
                self._d4_sq.clear()
                self._d4_sum = 0.0
            return F.NONE
        d4 = (j4 - 3 * j3 + 3 * j2 - j1) * tick
        # kinematics: at constant α, t = T(θ) has T⁗ = −15 α³/ω⁷; α from the window's first
        # and last two spacings (jitter averages out of them), allowed twice over
        alpha = (2 * step / ((j3 + j4) * tick) - 2 * step / ((j1 + j2) * tick)) / (0.5 * span)
        w2 = w * w
        a = abs(alpha)
        kinematic = self._d4_kinematic * a * a * a / (w2 * w2 * w2 * w)
        excess = abs(d4) - kinematic
        if excess < 0.0:
            excess = 0.0
        z = excess * excess / ((self._sigma_phi / w) ** 2 + self._tick2_12)
        window = self._d4_sq
        window.append(z)
        self._d4_sum += z
        if len(window) > self._jitter_n:
            self._d4_sum -= window.popleft()
        elif len(window) < self._jitter_n:
            return F.NONE
        # mean of (Δ⁴t)² beyond (factor·√70 σ_t)²: timing noise no healthy encoder has
        return _EDGE_JITTER if self._d4_sum > self._jitter_limit_sum else 0

    def _jitter(self, dyn: WheelBounds) -> int:
        unit = self.unit
        if len(unit) < 4:
            return 0
        t0, t1, t2, t3 = unit
        tick = self.tick_s
        d3 = (signed_diff(t3, t2, TIMER_BITS) - 2 * signed_diff(t2, t1, TIMER_BITS)
              + signed_diff(t1, t0, TIMER_BITS)) * tick  # fmt: skip
        span = signed_diff(t3, t0, TIMER_BITS) * tick
        decel = dyn.decel_recent if span <= dyn.recent_span_s else dyn.decel_any  # decel_max
        accel = dyn.accel_max
        accel = accel if accel > decel else decel  # max(decel, accel_max), written out
        w = self._three_spacings_lo / (span + tick) - accel * span
        if w < _OMEGA_MIN_RADPS:
            return 0
        jerk = dyn.jerk_max(accel, self._radius * w)
        # T''' of the inverse trajectory t = T(θ): (3α² − ω α̇)/ω⁵
        physics = (3 * accel**2 / w**5 + jerk / w**4) * self._dtheta3
        errors = self._jitter_err8 / w + self._ticks4_s  # 8 (e_edge + e_smooth)/ω + 4 ticks
        return _EDGE_JITTER if abs(d3) > 1.2 * (physics + errors) else 0

    # -- per step --------------------------------------------------------------------------

    def dropout(self, now: int, dyn: WheelBounds) -> bool:
        """No edge since the last one although the wheel must have turned several."""
        verdict = self.dropout_without_bounds(now)
        return verdict if verdict is not None else self.dropout_bounded(dyn)

    def dropout_without_bounds(self, now: int) -> bool | None:
        """:meth:`dropout`'s verdict where no motion bounds can change it, None where they
        can (then :meth:`dropout_bounded` with this period's bounds decides): the caller
        computes the bounds only for the periods that need them."""
        if self.last is None or not self.accepted:
            return False
        last_t = self.last[0]
        elapsed = signed_diff(now, last_t, TIMER_BITS) * self.tick_s
        if elapsed <= 0:
            return False
        if self._dropped:
            # held until the next edge (the cause lasts): later the worst-case bounds would
            # let the wheel have stopped meanwhile, and the flag would end ≈ 20 ms into a
            # dropout of any length (issue 14)
            return True
        if self._refs is None:  # how long before the last edge each reference began
            tick = self.tick_s
            refs = self._refs = [
                (signed_diff(last_t, r.a, TIMER_BITS) * tick, r.lo) for r in self.accepted
            ]
            # w0 below is at most the lo of any reference that began before the last edge
            # (it subtracts d·before ≥ 0), so θ ≤ w0·elapsed ≤ this · elapsed
            w_bound = math.inf
            for before, lo in refs:
                if before >= 0.0 and lo < w_bound:
                    w_bound = lo
            self._w_bound = w_bound
        if self._w_bound * elapsed <= self._dropout_need:
            return False  # the wheel cannot have turned enough yet, whatever the bounds
        self._elapsed = elapsed
        return None

    def dropout_bounded(self, dyn: WheelBounds) -> bool:
        """:meth:`dropout` after :meth:`dropout_without_bounds` returned None (same period)."""
        elapsed = self._elapsed
        w0, decel = math.inf, 0.0  # the slowest the wheel can be at the last edge
        recent_span, recent, decel_any = dyn.recent_span_s, dyn.decel_recent, dyn.decel_any
        for before, lo in self._refs:  # type: ignore[union-attr]
            d = recent if before + elapsed <= recent_span else decel_any  # dyn.decel_max
            if lo - d * before < w0:
                w0, decel = lo - d * before, d
        if w0 < _OMEGA_MIN_RADPS:
            return False
        stop_s = w0 / decel
        theta = w0 * elapsed - decel * elapsed**2 / 2 if elapsed < stop_s else w0 * stop_s / 2
        self._dropped = theta > self._dropout_need
        return self._dropped

    def _summarise(self) -> None:
        """The window's and the revolution's mean speeds: they change only with an edge."""
        self._window_summary = self._rev_summary = None
        if len(self.window) >= 2:
            (ta, ca), (tb, cb) = self.window[0], self.window[-1]
            n = cb - ca
            span = signed_diff(tb, ta, TIMER_BITS) * self.tick_s
            if n >= self.k_window and span > 0:
                err = self.spacing_error(n) + self.tick_s / span
                self._window_summary = (n * self.dtheta / span, err, span, tb)
        if len(self.rev) >= 2:
            (ta, ca), (tb, cb) = self.rev[0], self.rev[-1]
            span = signed_diff(tb, ta, TIMER_BITS) * self.tick_s
            if cb - ca == self.per_rev and span > 0:
                self._rev_summary = (2.0 * math.pi / span, ta, tb)
        self._summaries_valid = True

    def window_speed(self, now: int) -> tuple[float, float, float] | None:
        """Mean wheel speed over the last ``k_window`` accepted spacings, its relative error
        bound and how long ago the window began (s); None if there is none recent."""
        if not self._summaries_valid:
            self._summarise()
        if self._window_summary is None:
            return None
        omega, err, span, tb = self._window_summary
        age = signed_diff(now, tb, TIMER_BITS) * self.tick_s
        if age > span:
            return None  # the wheel may have slowed since
        return omega, err, age + span

    def rev_speed(self) -> tuple[float, int, int] | None:
        """Mean speed over the last full revolution (every angle error cancels: the same
        edge begins and ends it) and the revolution's first and last edge ticks."""
        if not self._summaries_valid:
            self._summarise()
        return self._rev_summary


#: builds an :class:`Interval` from a tuple without NamedTuple.__new__'s Python-level call
_new_interval = tuple.__new__
