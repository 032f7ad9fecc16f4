"""The ECU core: what the device under test computes each control period, from sensor frames only.

Chain (DESIGN §3, slides Parts I and II joined — the slides' future work):
encoder edges → wheel speed ω̂ and acceleration α̂ (time-stamping + compensation);
drum-speed samples → v_x and v̇_x; z1 = R·α̂ − v̇_x; pressure samples → u = Ṗ_b;
(z1, u, v_x) → switched adaptive and augmented-state XBS observers; the controller maps
the signals to a brake-pressure command, quantised to the command frame's resolution.

Pure and deterministic: no I/O, no wall clock. The same object runs inproc, in the
``hil-bench ecu`` process behind a link, and in ``hil-bench replay``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any

from hil_bench.clock import TickUnwrapper
from hil_bench.control.base import ControlInput, Controller, ControlOutput
from hil_bench.ecu.diagnostics import EcuDiagnostics
from hil_bench.estimators.augmented_state import AugmentedStateObserver
from hil_bench.estimators.drum_speed import DrumSpeedFilter
from hil_bench.estimators.excitation import ExcitationMonitor, ExcitationParams
from hil_bench.estimators.switched_adaptive import SwitchedAdaptiveObserver
from hil_bench.estimators.wheel_speed import WheelSpeedEstimator
from hil_bench.estimators.xbs_model import EdgePeriod, PressureRateFilter
from hil_bench.faults.flags import FLAG_BITS
from hil_bench.messages import (
    COMMAND_RESOLUTION_BAR,
    TIMER_BITS,
    BrakeCommand,
    DrumSpeedSample,
    EcuEstimates,
    EncoderEdge,
    PeriodEnd,
    PressureSample,
    Truth,
)


@dataclass(frozen=True)
class EcuSetup:
    """What the ECU knows of the rig and the run (nothing of the road)."""

    radius_m: float
    timer_tick_s: float
    control_period_s: float
    braking_start_s: float
    stop_speed_mps: float
    max_pressure_bar: float
    use_true_signals: bool = False  #: the scenario's ``signals: true`` research mode


class Ecu:
    """One control step per :class:`PeriodEnd`: estimates, then the brake command."""

    def __init__(
        self,
        setup: EcuSetup,
        wheel_speed: WheelSpeedEstimator,
        drum_speed: DrumSpeedFilter,
        pressure_rate: PressureRateFilter,
        switched_adaptive: SwitchedAdaptiveObserver,
        augmented_state: AugmentedStateObserver,
        controller: Controller,
        diagnostics: EcuDiagnostics,
        excitation: ExcitationMonitor | None = None,
    ) -> None:
        self.setup = setup
        self.wheel_speed = wheel_speed
        self.drum_speed = drum_speed
        self.pressure_rate = pressure_rate
        self.switched_adaptive = switched_adaptive
        self.augmented_state = augmented_state
        self.controller = controller
        self.diagnostics = diagnostics
        #: persistency of excitation of the switched adaptive observer (slides: eig M(t))
        self.excitation = excitation or ExcitationMonitor(
            ExcitationParams(period_s=setup.control_period_s)
        )
        #: the encoder's edge period, for the observers' valid range
        self.edge_period = EdgePeriod(setup.timer_tick_s, TIMER_BITS)
        #: increments of the link's E2E counters since the last step (set by the ECU node)
        self.link_events: Mapping[str, int] | None = None
        self.reset()

    def reset(self) -> None:
        for part in (
            self.wheel_speed,
            self.drum_speed,
            self.pressure_rate,
            self.switched_adaptive,
            self.augmented_state,
            self.controller,
            self.diagnostics,
            self.excitation,
            self.edge_period,
        ):
            part.reset()
        self._clock = TickUnwrapper(TIMER_BITS)
        self._pressure_bar = 0.0
        self._last_cmd_bar: float | None = None
        self._sa: Any = None
        self._aug: Any = None
        self._fallback = SafePressure()

    def step(
        self,
        edges: tuple[EncoderEdge, ...],
        pressure: PressureSample | None,
        drum_speed: DrumSpeedSample | None,
        period_end: PeriodEnd,
        truth: Truth | None = None,
    ) -> tuple[BrakeCommand, EcuEstimates]:
        """Compute control period ``period_end.step``; ``None`` marks a sample that did not arrive.

        ``truth`` is read only in the ``signals: true`` research mode (and by ``slip_truth``).

        Per-period cost (issue 10.3, ``hil-bench bench ecu``): the glue is plain floats in
        local names; ``ControlInput`` is built as a plain tuple, ``BrakeCommand`` and
        ``EcuEstimates`` positionally (a keyword call of EcuEstimates costs 2 µs more; its
        field order is checked at import, :data:`_ESTIMATE_FIELDS`).
        """
        s = self.setup
        dt = s.control_period_s
        radius = s.radius_m
        t_s = self._clock(period_end.t_ticks) * s.timer_tick_s

        diagnostics = self.diagnostics
        diagnosis = diagnostics.step(
            t_s, edges, pressure, drum_speed,
            self._last_cmd_bar, self.link_events, period_end.watchdog,
        )  # fmt: skip
        degraded = diagnosis.degraded
        v_mps = drum_speed.speed_mps if drum_speed is not None and drum_speed.valid else None
        if (v_model := diagnostics.model_drum_speed_mps) is not None:
            # a drifting drum sensor never feeds the loop either: the momentum balance's v_x
            # stands in while DRUM_SPEED_DRIFT is active, then hands back (drum_standin)
            v_mps = v_model
        drum = self.drum_speed.step(v_mps)
        vx, vx_dot = drum.vx_mps, drum.vx_dot_mps2
        p_bar = pressure.pressure_bar if pressure is not None and pressure.valid else None
        if diagnosis.active_bits & _PRESSURE_SUSPECT:
            # a flagged sensor never feeds the loop (issue 14): the brake model's pressure
            # stands in for it in the wheel-speed input, the controller and the fallback
            p_bar = diagnostics.model_pressure_bar
        if p_bar is not None:
            self._pressure_bar = p_bar
        # the model-aided wheel-speed method takes the measured pressure and v_x, v̇_x as inputs
        wheel_speed = self.wheel_speed
        wheel_speed.set_inputs(self._pressure_bar * 1e5, vx, vx_dot)
        wheel_speed.push_edges(edges)
        wheel = wheel_speed.estimate(t_s)
        u_pa_per_s = self.pressure_rate.step(None if p_bar is None else p_bar * 1e5, dt)

        # slides: z1 = R ω̇ − v̇_x (wheel acceleration offset), from Part II and the drum speed
        z1 = radius * wheel.alpha_radps2 - vx_dot
        freeze = degraded.freeze_observers
        z1_in = z1 if (wheel.moving and drum.valid and not freeze) else None
        if degraded.reset_observers:
            self.switched_adaptive.reset()
            self.augmented_state.reset()
        # exact slip rate λ̇ = (z1 − λ v̇_x)/v_x needs the slip: from the ECU's own ω̂ and v_x
        slip = (radius * wheel.omega_radps - vx) / vx if vx > 0 else None
        edge_period_s = self.edge_period.step(edges, period_end.t_ticks)
        if freeze and self._sa is not None:
            # frozen: hold the last estimates; integrating the untrusted u and v_x would drift
            sa, aug = self._sa._replace(valid=False), self._aug._replace(valid=False)
            self.excitation.push(_NO_EXCITATION)
        else:
            # each observer guarded: one whose state diverged (overflow, non-finite or
            # implausible output) is re-initialised and steps again, as an ECU resets a
            # diverged estimator (_restarted_step; the check written out here, per period)
            sa_obs, aug_obs = self.switched_adaptive, self.augmented_state
            try:
                sa = sa_obs.step(z1_in, u_pa_per_s, vx, dt, slip, vx_dot, edge_period_s)
                sa_ok = abs(sa.xbs_hat) < XBS_PLAUSIBLE and _isfinite(sa.theta_c)
            except ArithmeticError:
                sa_ok = False
            try:
                aug = aug_obs.step(z1_in, u_pa_per_s, vx, dt, slip, vx_dot, edge_period_s)
                aug_ok = abs(aug.xbs_hat) < XBS_PLAUSIBLE and _isfinite(aug.theta_c)
            except ArithmeticError:
                aug_ok = False
            if not (sa_ok and aug_ok):
                obs_in = (z1_in, u_pa_per_s, vx, dt, slip, vx_dot, edge_period_s)
                if not sa_ok:
                    sa = _restarted_step(sa_obs, obs_in)
                if not aug_ok:
                    aug = _restarted_step(aug_obs, obs_in)
            self.excitation.push(sa_obs.psi)
        self._sa, self._aug = sa, aug
        pe_eig_min, pe_eig_max = self.excitation.eigenvalues()

        if s.use_true_signals and truth is not None:
            braking = t_s >= s.braking_start_s and truth.vx_mps >= s.stop_speed_mps
            inp = _control_input(
                ControlInput,
                (
                    t_s,
                    truth.omega_radps,
                    truth.alpha_radps2,
                    radius * truth.alpha_radps2 - truth.ax_mps2,  # z1
                    truth.vx_mps,
                    truth.ax_mps2,
                    truth.pressure_bar,
                    truth.xbs,
                    truth.slip,
                    braking,
                    truth.slip,  # slip_est
                ),
            )
        else:
            braking = t_s >= s.braking_start_s and vx >= s.stop_speed_mps
            inp = _control_input(
                ControlInput,
                (
                    t_s,
                    wheel.omega_radps,
                    wheel.alpha_radps2,
                    z1,
                    vx,
                    vx_dot,
                    self._pressure_bar,
                    sa.xbs_hat,
                    truth.slip if truth is not None else None,
                    braking,
                    slip,  # slip_est
                ),
            )
        # in the fallback a controller that can be parked is not stepped on the untrusted
        # signals (they would overwrite its last good release pressure): it is parked at the
        # safe pressure and resumes from there, not from 0 bar (issue 14)
        fallback = degraded.abs_fallback and braking
        overridden = getattr(self.controller, "overridden", None) if fallback else None
        out = _PARKED if overridden is not None else self.controller.step(inp, dt)
        requested = self._fallback.step(
            out.pressure_cmd_bar, self._pressure_bar, braking, degraded.abs_fallback
        )
        phase = PHASE_FALLBACK if fallback else out.phase
        if overridden is not None:
            overridden(requested)
        # the command: clamped to [0, max] and rounded to the command frame's resolution
        # (lossless on the wire); min(max(p, 0), max_bar) with comparisons, as the builtins
        # evaluate it, without their call cost
        if not _isfinite(requested):
            requested = 0.0
        max_bar = s.max_pressure_bar
        clamped = 0.0 if requested < 0.0 else requested
        clamped = max_bar if clamped > max_bar else clamped
        cmd_bar = round(clamped / COMMAND_RESOLUTION_BAR) * COMMAND_RESOLUTION_BAR
        self._last_cmd_bar = cmd_bar
        step = period_end.step
        command = BrakeCommand(step, cmd_bar)
        estimates = EcuEstimates(  # positional, in the order of _ESTIMATE_FIELDS
            step,
            t_s,
            wheel.omega_raw_radps,
            wheel.alpha_raw_radps2,
            wheel.omega_radps,
            wheel.alpha_radps2,
            z1,  # z1_mps2
            sa.xbs_hat,  # xbs_switched_adaptive
            aug.xbs_hat,  # xbs_augmented_state
            sa.theta_c,
            sa.theta_d,
            cmd_bar,  # pressure_cmd_bar
            phase,  # abs_phase
            # fault_flags: the edge sequencer's ratio test also sees missed edges below the
            # diagnostics' worst-case bounds (low speed, high pressure): it counts as EDGE_GAP
            diagnosis.flag_bits | (_EDGE_GAP if wheel.edge_fault else 0),
            pe_eig_min,
            pe_eig_max,
            sa.valid,  # xbs_switched_adaptive_valid
            aug.valid,  # xbs_augmented_state_valid
        )
        return command, estimates


#: EcuEstimates' leading fields, in the order :meth:`Ecu.step` passes them
_ESTIMATE_FIELDS = (
    "step", "t_s", "omega_raw_radps", "alpha_raw_radps2", "omega_radps", "alpha_radps2",
    "z1_mps2", "xbs_switched_adaptive", "xbs_augmented_state", "theta_c", "theta_d",
    "pressure_cmd_bar", "abs_phase", "fault_flags", "pe_eig_min", "pe_eig_max",
    "xbs_switched_adaptive_valid", "xbs_augmented_state_valid",
)  # fmt: skip
if tuple(f.name for f in fields(EcuEstimates))[: len(_ESTIMATE_FIELDS)] != _ESTIMATE_FIELDS:
    raise ImportError("EcuEstimates' fields moved: update Ecu.step and _ESTIMATE_FIELDS")
#: builds a ControlInput from a tuple without NamedTuple.__new__'s Python-level call
_control_input = tuple.__new__
_EDGE_GAP = FLAG_BITS.EDGE_GAP
_isfinite = math.isfinite
_PRESSURE_SUSPECT = FLAG_BITS.PRESSURE_IMPLAUSIBLE | FLAG_BITS.PRESSURE_DROPOUT
#: Ψ of a period in which the observers did not run (held): no excitation.
_NO_EXCITATION = ((0.0, 0.0), (0.0, 0.0))

#: abs_phase while the ECU overrides the controller with its safe pressure.
PHASE_FALLBACK = 9
_PARKED = ControlOutput(0.0, PHASE_FALLBACK)  # a parked controller's (ignored) output


class SafePressure:
    """The ABS fallback: a pressure that brakes without locking when the signals are untrusted.

    Each time the controller starts a release (its command falls by more than ``DROP_BAR`` in
    one period), the measured pressure is the pressure at which the wheel passed the friction
    peak; the fallback holds ``FRACTION`` of the last such pressure — under-braking a little
    rather than locking the wheel on signals that cannot be trusted. Before the first release
    it holds the same fraction of the pressure reached so far (the peak is not yet passed, so
    that does not lock either); with no pressure yet it releases (0 bar).
    """

    FRACTION = 0.8
    DROP_BAR = 0.3

    def __init__(self) -> None:
        self._peak_bar: float | None = None
        self._prev_bar: float | None = None
        self._releasing = False
        self._max_bar = 0.0

    def step(
        self, requested_bar: float, measured_bar: float, braking: bool, fallback: bool
    ) -> float:
        if not braking:
            self._prev_bar, self._releasing = None, False
            return requested_bar
        if not fallback:
            prev = self._prev_bar
            if prev is not None and requested_bar < prev - self.DROP_BAR:
                if not self._releasing:
                    self._peak_bar = measured_bar
                self._releasing = True
            elif prev is not None and requested_bar >= prev:
                self._releasing = False
            self._prev_bar = requested_bar
            if measured_bar > self._max_bar:  # max(highest, measured), the builtin written out
                self._max_bar = measured_bar
            return requested_bar
        reference = self._peak_bar if self._peak_bar is not None else self._max_bar
        return self.FRACTION * reference


#: |XBS| beyond this is no tyre (Burckhardt presets: c1·c2 − c3 ≤ 31 at zero slip): divergence.
XBS_PLAUSIBLE = 1e3


def _restarted_step(observer: Any, inputs: tuple[Any, ...]) -> Any:
    """The observer re-initialised after a diverged step (:meth:`Ecu.step`), and that step
    again."""
    observer.reset()
    return observer.step(*inputs)
