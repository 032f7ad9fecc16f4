"""Wheel speed and acceleration from encoder edges: the ECU-facing facade (slides part II).

Per control period the ECU calls :meth:`WheelSpeedEstimator.push_edges` with that period's edges
(in capture order), then :meth:`WheelSpeedEstimator.estimate` once at the control instant. The
chain is:

    EncoderEdge ──► EdgeSequencer (unwrap timer and counter, plausibility, tooth-index lock)
                ──► TimeStampingFit (Merry LS polynomial, clamp, gap decay)   → ω_m, α_m (raw)
                ──► method: compensated (slides eqs. 5–9) | notch | tooth_table | raw  → ω̂, α̂
                    | model_aided (``model_aided``: an EKF over the edge instants with the
                      measured pressure and the drum speed as inputs, :meth:`set_inputs`)

Time base: the estimator unwraps the 32-bit capture timer itself. ``estimate(t_s)`` takes the
control instant in seconds of plant time, ``t_s = T * timer_tick_s`` where T is the capture-timer
value at that instant unwrapped by any epoch that is a multiple of the timer period (2**32 ticks)
— e.g. ``hil_bench.clock.TickUnwrapper(TIMER_BITS)(period_end.t_ticks) * timer_tick_s``, the
plant time since its start. The estimator aligns the two unwrappings at the first call (they
differ by a whole number of timer periods) and measures the time since the latest edge from
there.

Compensated outputs: the slides' compensation runs on the fit evaluated at the latest edge
(θ_m = that edge's nominal angle, see ``encoder_compensation``); the corrected ω̂, α̂ are carried
to the control instant with the corrected higher derivatives (ω̂(t) = ω̂_k + α̂_k·dt + ½ ĵ_k dt²,
α̂(t) = α̂_k + ĵ_k·dt, ĵ_k the compensated jerk of the cubic fit, zero for m ≤ 2), so the
compensation adds no delay.
While the estimate is a decaying bound (edge overdue) every method reports the raw bound.

References: slides part II; Merry et al. 2010, 2013 (see ``timestamping``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, fields
from typing import TYPE_CHECKING, NamedTuple

from hil_bench.clock import TIMER_MODULUS
from hil_bench.estimators.edge_unwrap import EdgeSequencer
from hil_bench.estimators.encoder_compensation import EncoderCompensator
from hil_bench.estimators.notch import TrackingNotch
from hil_bench.estimators.timestamping import FitMode, PolyFit, TimeStampingFit
from hil_bench.estimators.tooth_table import ToothTable
from hil_bench.messages import EncoderEdge

if TYPE_CHECKING:
    from hil_bench.estimators.model_aided import ModelAidedFilter

METHODS = ("compensated", "raw", "notch", "tooth_table", "model_aided")
EDGE_MODES = ("rising", "both")
_TIMER_MOD = TIMER_MODULUS
_FIT, _EMPTY, _STANDSTILL = FitMode.FIT, FitMode.EMPTY, FitMode.STANDSTILL


@dataclass(frozen=True)
class WheelSpeedParams:
    """Parameters of the wheel-speed estimator (scenario section ``ecu.wheel_speed``).

    The encoder keys (``teeth``, ``edges``, ``timer_tick_s``) must describe the rig's encoder.
    """

    method: str = "compensated"  #: compensated | raw | notch | tooth_table | model_aided
    teeth: int = 60  #: teeth of the code wheel
    edges: str = "rising"  #: rising | both (the counter then counts both edges of a tooth)
    timer_tick_s: float = 1.0e-6  #: capture-timer tick
    fit_order: int = 3  #: m, order of the time-stamping polynomial (1..3)
    fit_events: int = 30  #: n, edges in the fit window
    fit_skip: int = 1  #: s, use every s-th edge (Merry 2013)
    fit_window_max_s: float | None = None  #: leave out edges older than this (None: no cap)
    clamp: bool = True  #: keep the estimated angle inside the quantisation interval
    #: edge overdue after this many predicted pitch times (> 2: one missed edge is not a stop)
    overdue_factor: float = 2.5
    standstill_timeout_s: float = 0.1  #: no edge for this long ⇒ at rest
    harmonics: int = 10  #: M, Fourier harmonics of the compensation
    adaptation_memory_rev: float = 20.0  #: RLS forgetting memory, in wheel revolutions
    rls_initial_covariance: float = 1.0  #: RLS P(0) = this × I (ϑ in rad of angle error)
    adaptation_gate: float = 4.0  #: learn only from samples within this × their running RMS
    freeze_speed_radps: float = 10.0  #: adaptation, table learning and notch off below this
    edge_check_min_speed_radps: float = 25.0  #: edge-interval plausibility checked above this
    edge_ratio_tolerance: float = 0.25  #: accepted distance of interval/pitch from an integer
    notch_harmonics: int = 2  #: notch baseline: harmonics of the revolution frequency notched
    notch_bandwidth_frac: float = 0.5  #: notch baseline: −3 dB width / notch frequency
    table_memory_rev: float = 20.0  #: tooth-table baseline: averaging memory, in revolutions
    table_gate_frac: float = 0.02  #: tooth-table baseline: skip pitch ratios off by more than this
    #: model_aided: the nominal rig (filled in from ``ecu.nominal``) and the filter's noises
    radius_m: float = 0.30  #: R
    inertia_kgm2: float = 1.2  #: I
    vertical_load_n: float = 3000.0  #: F_z
    brake_gain_nm_per_bar: float = 20.0  #: γ_b
    model_harmonics: int = 2  #: harmonics of the code wheel's angle error in the filter
    model_edge_noise_rad: float = 3.0e-4  #: σ_φ of an edge's angle
    model_accel_noise: float = 30.0  #: √PSD of the ω̇ model error, rad/s²/√Hz
    model_tyre_noise: float = 300.0  #: √PSD of the tyre-term model error, rad/s³/√Hz
    model_xbs_noise: float = 300.0  #: √PSD of the XBS random walk, 1/(s·√Hz)
    model_xbs_slope: float = 0.0  #: nominal c of ż2 = (c z2 + d) λ̇ (0, 0: random walk)
    model_xbs_offset: float = 0.0  #: nominal d of ż2 = (c z2 + d) λ̇

    def __post_init__(self) -> None:
        def bad(name: str, expected: str) -> ValueError:
            return ValueError(f"{name}: expected {expected}, found {getattr(self, name)!r}")

        def integer(name: str, low: int, high: int) -> None:
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
                raise bad(name, f"an integer in [{low}, {high}]")

        def number(name: str, low: float, high: float, low_open: bool = True) -> None:
            value = getattr(self, name)
            ok = isinstance(value, (int, float)) and not isinstance(value, bool)
            ok = ok and math.isfinite(value) and value <= high
            ok = ok and (value > low if low_open else value >= low)
            if not ok:
                bracket = "(" if low_open else "["
                raise bad(name, f"a number in {bracket}{low}, {high}]")

        if self.method not in METHODS:
            raise bad("method", "one of " + ", ".join(METHODS))
        if self.edges not in EDGE_MODES:
            raise bad("edges", "one of " + ", ".join(EDGE_MODES))
        if not isinstance(self.clamp, bool):
            raise bad("clamp", "true or false")
        integer("teeth", 4, 10_000)
        number("timer_tick_s", 0.0, 1.0e-3)
        integer("fit_order", 1, 3)
        integer("fit_events", self.fit_order + 1, 1_000)
        integer("fit_skip", 1, 64)
        if self.fit_window_max_s is not None:
            number("fit_window_max_s", 0.0, 10.0)
        number("overdue_factor", 1.0, 100.0)
        number("standstill_timeout_s", 0.0, 60.0)
        integer("harmonics", 1, self.edges_per_rev // 2)
        number("adaptation_memory_rev", 0.0, 1.0e6)
        number("rls_initial_covariance", 0.0, 1.0e6)
        number("adaptation_gate", 1.0, 1.0e3)
        number("freeze_speed_radps", 0.0, 1.0e4, low_open=False)
        number("edge_check_min_speed_radps", 0.0, 1.0e5)
        number("edge_ratio_tolerance", 0.0, 0.45)
        integer("notch_harmonics", 1, 20)
        number("notch_bandwidth_frac", 0.0, 2.0)
        number("table_memory_rev", 0.0, 1.0e6)
        number("table_gate_frac", 0.0, 1.0)
        number("radius_m", 0.0, 10.0)
        number("inertia_kgm2", 0.0, 1.0e3)
        number("vertical_load_n", 0.0, 1.0e6)
        number("brake_gain_nm_per_bar", 0.0, 1.0e4)
        integer("model_harmonics", 1, 8)
        number("model_edge_noise_rad", 0.0, 1.0)
        number("model_accel_noise", 0.0, 1.0e6)
        number("model_tyre_noise", 0.0, 1.0e8)
        number("model_xbs_noise", 0.0, 1.0e8)
        number("model_xbs_slope", -1.0e4, 1.0e4)
        number("model_xbs_offset", -1.0e4, 1.0e4)

    @property
    def edges_per_rev(self) -> int:
        """Counted edges per revolution: teeth, or twice the teeth with both edges."""
        return self.teeth * (2 if self.edges == "both" else 1)

    @classmethod
    def field_names(cls) -> tuple[str, ...]:
        """The keys of the scenario section, in declaration order."""
        return tuple(f.name for f in fields(cls))


class WheelSpeed(NamedTuple):
    """The estimate at one control instant (a named tuple: built every period, cheaply)."""

    omega_raw_radps: float  #: time-stamping alone
    alpha_raw_radps2: float
    omega_radps: float  #: the selected method's output (equal to raw for ``raw``)
    alpha_radps2: float
    angle_rad: float  #: estimated angle, nominal edge angles (2π·index/edges_per_rev)
    moving: bool  #: False when no edge for the standstill timeout (ω = α = 0) or none yet
    edge_fault: bool  #: a missed, lost, extra or inconsistent edge was detected this step
    valid: bool  #: a full-window fit (or a detected standstill); False while filling or overdue


#: builds a WheelSpeed from a tuple without NamedTuple.__new__'s Python-level call (per period)
_new_speed = tuple.__new__


def compensated_harmonics(params: WheelSpeedParams) -> list[int]:
    """Fourier orders of the compensation: 1..M, and with both edges also N_e/2 = teeth.

    A duty-cycle (pulse-width) error shifts every falling edge: the pattern (−1)^j over the
    edge index j, i.e. the harmonic k = N_e/2 of the edge angle 2πj/N_e, far above any useful M.
    (Its sine term vanishes at the edges; the covariance bound keeps that direction tame.)
    """
    orders = list(range(1, params.harmonics + 1))
    if params.edges == "both" and params.teeth > params.harmonics:
        orders.append(params.teeth)
    return orders


class WheelSpeedEstimator:
    """Wheel speed and acceleration from encoder edges (module docstring)."""

    def __init__(self, params: WheelSpeedParams) -> None:
        self.params = params
        p = params
        n_e = p.edges_per_rev
        self._pitch_rad = 2.0 * math.pi / n_e
        self._tick_s = p.timer_tick_s
        self._method = p.method
        # edges a fault stays inside the fit window (no learning from such windows)
        self._window_edges = (p.fit_events - 1) * p.fit_skip + 1
        self._seq = EdgeSequencer(
            n_e,
            p.timer_tick_s,
            p.edge_check_min_speed_radps,
            p.edge_ratio_tolerance,
            max_gap_s=p.standstill_timeout_s,
        )

        def new_fit() -> TimeStampingFit:
            return TimeStampingFit(
                p.fit_order,
                p.fit_events,
                p.fit_skip,
                n_e,
                p.timer_tick_s,
                p.clamp,
                p.overdue_factor,
                p.standstill_timeout_s,
                p.fit_window_max_s,
            )

        self._raw = new_fit()
        self._comp = (
            EncoderCompensator(
                compensated_harmonics(p),
                p.fit_order,
                p.adaptation_memory_rev,
                p.rls_initial_covariance,
                p.adaptation_gate,
                n_e,
            )
            if p.method == "compensated"
            else None
        )
        self._table = (
            ToothTable(n_e, p.table_memory_rev, p.table_gate_frac)
            if p.method == "tooth_table"
            else None
        )
        self._corrected = new_fit() if p.method == "tooth_table" else None
        self._model: ModelAidedFilter | None = None
        if p.method == "model_aided":
            # imported here: numba costs ≈ 1 s of start-up that the other methods need not pay
            from hil_bench.estimators.model_aided import ModelAidedFilter, ModelAidedParams

            self._model = ModelAidedFilter(
                ModelAidedParams(
                    radius_m=p.radius_m,
                    inertia_kgm2=p.inertia_kgm2,
                    vertical_load_n=p.vertical_load_n,
                    brake_gain_nm_per_pa=p.brake_gain_nm_per_bar * 1e-5,
                    edges_per_rev=n_e,
                    both_edges=p.edges == "both",
                    angle_harmonics=min(p.model_harmonics, n_e // 2 - 1),
                    edge_noise_rad=p.model_edge_noise_rad,
                    accel_noise=p.model_accel_noise,
                    tyre_noise=p.model_tyre_noise,
                    xbs_noise=p.model_xbs_noise,
                    xbs_slope=p.model_xbs_slope,
                    xbs_offset=p.model_xbs_offset,
                )
            )
        if p.method == "notch":
            self._notches = (
                TrackingNotch(p.notch_harmonics, p.notch_bandwidth_frac, p.freeze_speed_radps),
                TrackingNotch(p.notch_harmonics, p.notch_bandwidth_frac, p.freeze_speed_radps),
            )
        self.reset()

    # -- lifecycle ---------------------------------------------------------------------------

    def reset(self) -> None:
        self._seq.reset()
        self._raw.reset()
        if self._comp is not None:
            self._comp.reset()
        if self._table is not None and self._corrected is not None:
            self._table.reset()
            self._corrected.reset()
        if self.params.method == "notch":
            for notch in self._notches:
                notch.reset()
        if self._model is not None:
            self._model.reset()
        self._offset_ticks: float | None = None
        self._fault = False
        self._new_edge = False
        self._edges_since_fault = 0
        self._speed_hint = 0.0  # latest fitted speed, for the freeze decisions
        self._last_t_s: float | None = None
        self._rest_angle_rad: float | None = None  # angle of the wheel while at rest
        self._comp_edge: tuple[float, float, float] | None = None  # (ω̂, α̂, ĵ) at the edge
        self.relocks = 0  #: index corrections so far (missed/extra edges)
        self.lock_losses = 0  #: angle-locked state resets so far

    @property
    def coefficients(self) -> list[list[float]] | None:
        """[ϑ̂', ϑ̂'', (ϑ̂''')] of the compensation, or None for the other methods."""
        if self._comp is None:
            return None
        return [theta.tolist() for theta in self._comp.coefficients]

    @property
    def tooth_ratios(self) -> list[float] | None:
        """The tooth-table baseline's learned pitch ratios, or None for the other methods."""
        return list(self._table.ratios) if self._table is not None else None

    # -- inputs ------------------------------------------------------------------------------

    def set_inputs(self, pressure_pa: float, vx_mps: float, vx_dot_mps2: float) -> None:
        """The period's measured brake pressure and drum v_x, v̇_x (``model_aided`` only;
        the others ignore them). Held until the next call; never called: no brake, v_x = 0."""
        if self._model is not None:
            self._model.set_inputs(pressure_pa, vx_mps, vx_dot_mps2)

    def push_edges(self, edges: Sequence[EncoderEdge]) -> None:
        """The edges of one control period, in capture order."""
        if not edges:  # most periods at low speed: nothing to do
            return
        learn = self._speed_hint >= self.params.freeze_speed_radps
        for edge in edges:
            check = self._seq.push(edge)
            if check.fault:
                self._fault = True
                self._edges_since_fault = 0
            if check.relocked:
                self.relocks += 1
            if check.lock_lost:
                self.lock_losses += 1
                self._lose_lock()
            elif check.restart:
                self._restart_sequence()
            for accepted in check.accepted:
                self._raw.push(accepted.ticks, float(accepted.index))
                if self._table is not None and self._corrected is not None:
                    position = self._table.push(
                        accepted.ticks,
                        accepted.index,
                        learn and self._edges_since_fault >= self._window_edges,
                    )
                    self._corrected.push(accepted.ticks, position)
                if self._model is not None and self._model.running:
                    self._model.edge(accepted.ticks * self._tick_s, accepted.index)
                self._edges_since_fault += 1
                self._new_edge = True

    def _restart_sequence(self) -> None:
        """A new contiguous edge sequence (after a long gap): fresh windows, tables kept."""
        self._raw.reset()
        if self._comp is not None:
            self._comp.restart_separation()
        if self._table is not None and self._corrected is not None:
            self._table.restart()
            self._corrected.reset()
        if self._model is not None:
            self._model.stop()
        self._comp_edge = None

    def _lose_lock(self) -> None:
        """The tooth index may be off: forget everything angle-locked."""
        self._restart_sequence()
        if self._comp is not None:
            self._comp.reset()
        if self._table is not None:
            self._table.reset()
        if self._model is not None:
            self._model.reset()

    # -- output ------------------------------------------------------------------------------

    def _gap_s(self, t_s: float, ticks: int) -> float:
        """Seconds from the edge at unwrapped ``ticks`` to the control instant ``t_s``."""
        tick_s = self._tick_s
        t_ticks = t_s / tick_s
        if self._offset_ticks is None:
            d = (t_ticks - ticks) % _TIMER_MOD
            if d >= _TIMER_MOD / 2:
                d -= _TIMER_MOD
            self._offset_ticks = round((t_ticks - ticks - d) / _TIMER_MOD) * float(_TIMER_MOD)
        return (t_ticks - ticks - self._offset_ticks) * tick_s

    def estimate(self, t_s: float) -> WheelSpeed:
        """The estimate at the control instant ``t_s`` (plant time, s; module docstring)."""
        fault, self._fault = self._fault, False
        new_edge, self._new_edge = self._new_edge, False
        dt_call_s = t_s - self._last_t_s if self._last_t_s is not None else 0.0
        self._last_t_s = t_s
        latest = self._raw.latest
        if latest is None:  # nothing yet, or at rest since the last standstill
            self._speed_hint = 0.0
            at_rest = self._rest_angle_rad is not None
            angle = self._rest_angle_rad if self._rest_angle_rad is not None else 0.0
            return WheelSpeed(0.0, 0.0, 0.0, 0.0, angle, False, fault, at_rest)
        offset_ticks = self._offset_ticks
        if offset_ticks is None:
            gap_s = self._gap_s(t_s, latest[0])
        else:  # _gap_s once the offset is known, written out (every period)
            tick_s = self._tick_s
            gap_s = (t_s / tick_s - latest[0] - offset_ticks) * tick_s
        raw = self._raw.evaluate(gap_s)
        fit = self._raw.fit()
        mode = raw.mode
        if mode is _STANDSTILL:
            self._seq.forget_timing()
            self._restart_sequence()
            self._speed_hint = 0.0
            self._rest_angle_rad = raw.angle_rad
            return WheelSpeed(0.0, 0.0, 0.0, 0.0, raw.angle_rad, False, fault, True)
        self._rest_angle_rad = None
        moving = mode is not _EMPTY
        valid = mode is _FIT and fit is not None and fit.full
        omega_raw, alpha_raw = raw.omega_radps, raw.alpha_radps2
        self._speed_hint = omega_raw
        omega, alpha = omega_raw, alpha_raw
        method = self._method
        if mode is not _FIT or fit is None:
            if method == "notch":
                for notch in self._notches:
                    notch.reset()
            self._comp_edge = None
            if self._model is not None:
                self._model.stop()
                self._model.advance(latest[0] * self._tick_s + raw.gap_s)
        elif method == "model_aided":
            omega, alpha = self._model_aided(fit, latest, raw.gap_s, valid, omega, alpha)
        elif method == "compensated":
            omega, alpha = self._compensated(fit, latest[1], raw.gap_s, new_edge, valid)
        elif method == "notch":
            omega = self._notches[0].step(omega_raw, omega_raw, dt_call_s)
            alpha = self._notches[1].step(alpha_raw, omega_raw, dt_call_s)
        elif method == "tooth_table" and self._corrected is not None:
            corrected = self._corrected.evaluate(raw.gap_s)
            if corrected.mode is _FIT:
                omega, alpha = corrected.omega_radps, corrected.alpha_radps2
        if omega_raw == 0.0:  # the fit says the wheel stopped: so does every method
            omega = alpha = 0.0
        return _new_speed(
            WheelSpeed, (omega_raw, alpha_raw, omega, alpha, raw.angle_rad, moving, fault, valid)
        )

    def _model_aided(
        self,
        fit: PolyFit,
        latest: tuple[int, float],
        gap_s: float,
        valid: bool,
        omega_raw: float,
        alpha_raw: float,
    ) -> tuple[float, float]:
        """The model-aided filter at the control instant; (re)started from a full fit at the
        latest edge once the wheel turns fast enough; the raw fit until then."""
        model = self._model
        assert model is not None
        t_edge_s = latest[0] * self._tick_s
        if not model.running and valid and omega_raw >= self.params.freeze_speed_radps:
            order = self.params.fit_order
            alpha_k = fit.derivative(2, 0.0) if order >= 2 else 0.0
            model.start(t_edge_s, round(latest[1]), fit.derivative(1, 0.0), alpha_k)
        estimate = model.advance(t_edge_s + gap_s)  # also when not running: the input clock
        return estimate if estimate is not None else (omega_raw, alpha_raw)

    def _compensated(
        self, fit: PolyFit, position_k: float, gap_s: float, new_edge: bool, valid: bool
    ) -> tuple[float, float]:
        """Slides' stages 1–3 at the latest edge, carried to the control instant."""
        assert self._comp is not None
        if fit.events != self.params.fit_events:
            # A window shortened by the time cap is not the filter the coefficients describe.
            self._comp_edge = None
            self._comp.restart_separation()
            order = self.params.fit_order
            return fit.derivative(1, gap_s), fit.derivative(2, gap_s) if order >= 2 else 0.0
        if new_edge or self._comp_edge is None:
            order = self.params.fit_order
            derivatives = tuple(fit.derivative(d, 0.0) for d in range(1, order + 1))
            adapt = (
                valid
                and derivatives[0] >= self.params.freeze_speed_radps
                and self._edges_since_fault >= self._window_edges
            )
            corrected = self._comp.step(position_k * self._pitch_rad, derivatives, adapt)
            self._comp_edge = (*corrected, 0.0, 0.0)[:3]
        omega_k, alpha_k, jerk_k = self._comp_edge
        omega = omega_k + alpha_k * gap_s + 0.5 * jerk_k * gap_s * gap_s
        alpha = alpha_k + jerk_k * gap_s
        return omega, alpha
