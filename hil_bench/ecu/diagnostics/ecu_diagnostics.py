"""The ECU's diagnostics, one step per control period: every concern's checks, then degradation.

Order within a step: time (a restart resets everything), the link's counters, the pressure
sample (against the brake model) and the drum-speed sample (one kernel call for both,
:mod:`.channels`), the motion bounds from the pressure the brake can have had, the encoder's
edges, the drum against the wheel, the degradation, and the drum stand-in (it follows the
degradation's DRUM_SPEED_DRIFT, :mod:`.drum_standin`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping

from hil_bench.clock import TIMER_MODULUS
from hil_bench.ecu.diagnostics import channels as ch
from hil_bench.ecu.diagnostics.brake_model import BrakeModel, ResidualTrend
from hil_bench.ecu.diagnostics.config import DiagnosticsConfig
from hil_bench.ecu.diagnostics.degradation import DegradationPolicy, Diagnosis
from hil_bench.ecu.diagnostics.drum_model import DrumMomentum
from hil_bench.ecu.diagnostics.drum_standin import DrumStandIn
from hil_bench.ecu.diagnostics.encoder import EncoderMonitor, WheelBounds
from hil_bench.ecu.diagnostics.link import SampleTiming, link_flags
from hil_bench.ecu.diagnostics.sensors import SampleMonitor
from hil_bench.ecu.diagnostics.state import pack
from hil_bench.ecu.diagnostics.wheel_drum import WheelDrumCheck
from hil_bench.ecu.diagnostics.windows import SlidingMax
from hil_bench.faults.flags import FLAG_BITS as F
from hil_bench.messages import (
    DRUM_SPEED_RESOLUTION_MPS,
    PRESSURE_RESOLUTION_BAR,
    DrumSpeedSample,
    EncoderEdge,
    PressureSample,
)

#: control periods behind the recent pressure bound
PRESSURE_HISTORY_STEPS = 32
_PRESSURE_BAD = F.PRESSURE_IMPLAUSIBLE | F.PRESSURE_DROPOUT
# the flags the per-period path reads, as module constants (a namespace lookup each saved)
_CLOCK_JUMP, _STALE_INPUT, _ENCODER, _ENCODER_DROPOUT = (
    F.CLOCK_JUMP, F.STALE_INPUT, F.ENCODER, F.ENCODER_DROPOUT
)  # fmt: skip
_PRESSURE_IMPLAUSIBLE, _DRUM_SPEED_IMPLAUSIBLE = F.PRESSURE_IMPLAUSIBLE, F.DRUM_SPEED_IMPLAUSIBLE
_DRUM_SPEED_DRIFT = F.DRUM_SPEED_DRIFT
_isfinite = math.isfinite
_INF = math.inf
_NAN = math.nan
_PRESSURE_OK = ch.PRESSURE_ARRIVED | ch.PRESSURE_VALID
_DRUM_OK = ch.DRUM_ARRIVED | ch.DRUM_VALID
# the channels' mode bits and kernel, read every period: module names, not attribute lookups
_WATCHDOG, _PRESSURE_ARRIVED, _PRESSURE_VALID = ch.WATCHDOG, ch.PRESSURE_ARRIVED, ch.PRESSURE_VALID
_DRUM_ARRIVED, _DRUM_VALID = ch.DRUM_ARRIVED, ch.DRUM_VALID
_sample_channels = ch.sample_channels


class EcuDiagnostics:
    """Fault detection and degradation advice, one :meth:`step` per control period.

    Pure and deterministic (no clock but the plant time it is given). Inputs are what the
    ECU received; missing data are explicit (``None``), never exceptions. What it knows of
    the rig is ``config`` (a parameter object, filled by the runner from the calibration).
    """

    def __init__(
        self,
        teeth: int,
        timer_tick_s: float,
        control_period_s: float,
        config: DiagnosticsConfig | None = None,
    ) -> None:
        if teeth < 1 or not (timer_tick_s > 0 and control_period_s > 0):
            raise ValueError("teeth >= 1, timer_tick_s > 0 and control_period_s > 0 required")
        cfg = config or DiagnosticsConfig()
        self.cfg = cfg
        self.tick_s = timer_tick_s
        self.period_s = control_period_s
        self.encoder = EncoderMonitor(teeth, timer_tick_s, control_period_s, cfg)
        self.dyn = WheelBounds(cfg)
        self.brake = BrakeModel(cfg, control_period_s)
        self.pressure_trend = ResidualTrend(cfg, control_period_s, PRESSURE_RESOLUTION_BAR)
        self.pressure = SampleMonitor(
            PRESSURE_RESOLUTION_BAR, cfg.pressure_noise_std_bar, cfg.pressure_noise_max_bar,
            0.0, cfg.max_pressure_bar, cfg.max_pressure_rate_bar_per_s, control_period_s,
            cfg.noise_window,
        )  # fmt: skip
        self.drum = SampleMonitor(
            DRUM_SPEED_RESOLUTION_MPS, cfg.drum_speed_noise_std_mps, cfg.drum_speed_noise_max_mps,
            0.0, cfg.max_drum_speed_mps, cfg.max_drum_accel_mps2, control_period_s,
            cfg.noise_window,
        )  # fmt: skip
        delay_limit_s = cfg.delay_limit_periods * control_period_s
        self.pressure_timing = SampleTiming(
            timer_tick_s, control_period_s, cfg.stale_after_s, delay_limit_s
        )
        self.drum_timing = SampleTiming(
            timer_tick_s, control_period_s, cfg.stale_after_s, delay_limit_s
        )
        self.wheel_drum = WheelDrumCheck(cfg, timer_tick_s, control_period_s)
        self.drum_momentum = DrumMomentum(cfg, timer_tick_s, control_period_s)
        self.drum_standin = DrumStandIn(cfg, timer_tick_s, control_period_s)
        # the per-sample checks' state in one pair of arrays: one kernel call steps them all
        # (:mod:`.channels`), in the order of its check indices
        self._samples_s, self._samples_c = pack(
            (self.brake, self.pressure_trend, self.pressure_timing, self.pressure,
             self.drum_timing, self.drum)
        )  # fmt: skip
        self.policy = DegradationPolicy(cfg)
        self._p_recent = SlidingMax(PRESSURE_HISTORY_STEPS)  # max(measured, model) per period
        self._pressure_margin = (
            4 * cfg.pressure_noise_std_bar + cfg.max_pressure_rate_bar_per_s * control_period_s
        )
        # _bounds: the drum cap's noise terms and slip factor (v + 3σ + 2 LSB)(1 + κ)/R
        self._drum_noise3 = 3 * cfg.drum_speed_noise_std_mps
        self._drum_lsb2 = 2 * DRUM_SPEED_RESOLUTION_MPS
        self._drum_slip = 1 + self.wheel_drum.overrun_slip
        self.reset()

    def reset(self) -> None:
        for part in (
            self.encoder, self.brake, self.pressure_trend, self.pressure, self.drum,
            self.pressure_timing, self.drum_timing, self.wheel_drum, self.policy, self._p_recent,
            self.drum_momentum, self.drum_standin,
        ):  # fmt: skip
            part.reset()
        self._t_prev: float | None = None
        self._t_start: float | None = None

    def step(
        self,
        t_s: float,
        edges: tuple[EncoderEdge, ...],
        pressure: PressureSample | None,
        drum_speed: DrumSpeedSample | None,
        pressure_cmd_bar: float | None = None,
        link_events: Mapping[str, int] | None = None,
        plant_watchdog: bool = False,
    ) -> Diagnosis:
        """Diagnose the control period ending at plant time ``t_s``.

        ``edges``, ``pressure``, ``drum_speed``: what arrived for this period (None: no
        sample). ``pressure_cmd_bar``: the command in force at the plant during the period
        (the one computed at the previous step; None: unknown). ``link_events``: increments
        since the last step of the link's counters (``hil_bench.io.stats.LinkStats``: ``lost``,
        ``resyncs``, ``corrupt``, ``duplicates``, ``reordered``; ``late``: frames older than
        the link's age limit, where a link measures it). ``plant_watchdog``: the plant's
        :class:`PeriodEnd` bit.
        """
        tick_s = self.tick_s
        if not _isfinite(t_s / tick_s):  # no plant time: nothing can be judged
            return self.policy.step(self._t_prev or 0.0, _CLOCK_JUMP, False)
        flags = 0
        t_prev = self._t_prev
        if t_prev is not None:
            if t_s < t_prev:  # the plant restarted: start over
                self.reset()
                flags = _CLOCK_JUMP
            elif t_s - t_prev > self.cfg.stale_after_s:
                flags = _STALE_INPUT  # no period reached us for a while
        if self._t_start is None:
            self._t_start = t_s
        self._t_prev = t_s
        held = self.policy.held(t_s)  # raised within hold_s before this step
        now = round(t_s / tick_s) % TIMER_MODULUS
        if link_events or plant_watchdog:
            flags |= link_flags(link_events, plant_watchdog)
        p_bar, v, sample_flags = self._samples(
            t_s, now, pressure, drum_speed, pressure_cmd_bar, plant_watchdog
        )
        flags |= sample_flags
        seen = held | flags
        p_ok = p_bar is not None and not (seen & _PRESSURE_IMPLAUSIBLE)
        p_hi = self._p_recent.max if p_ok else _INF
        encoder, dyn = self.encoder, self.dyn
        # the motion bounds are this period's inputs' (they overwrite the last ones): only
        # computed when an edge or the dropout check needs them (most periods need neither)
        bounded = bool(edges)
        if bounded:
            self._bounds(p_hi, v, seen)
            enc = 0
            for e in edges:
                enc |= encoder.edge(e, now, dyn)
            flags |= enc
        dropout = encoder.dropout_without_bounds(now)
        if dropout is None:
            if not bounded:
                self._bounds(p_hi, v, seen)
            dropout = encoder.dropout_bounded(dyn)
        if dropout:
            flags |= _ENCODER_DROPOUT
        encoder_ok = not ((held | flags) & _ENCODER)
        if flags & _PRESSURE_BAD:
            p_hi = _INF
        flags |= self.wheel_drum.check(t_s, now, v, encoder if encoder_ok else None, p_hi)
        if self.drum_momentum.enabled:
            flags |= self.drum_momentum.check(
                t_s, now, v, None if p_hi == _INF else p_bar,
                encoder.window if encoder_ok else None, encoder.dtheta,
            )  # fmt: skip
        anomaly, encoder.anomaly = encoder.anomaly or bool(flags & _CLOCK_JUMP), False
        # the stand-in's state of the period before: it takes this period's flags after
        stood_in = self.drum_standin.engaged
        diagnosis = self.policy.step(t_s, flags, anomaly, stood_in)
        if self.drum_momentum.enabled:
            active = diagnosis.active_bits
            self.drum_standin.step(
                t_s, now, v, self.brake.p if p_bar is None or active & _PRESSURE_BAD else p_bar,
                encoder.window if encoder_ok else None, encoder.dtheta,
                bool(active & _DRUM_SPEED_DRIFT),
            )  # fmt: skip
        return diagnosis

    @property
    def model_drum_speed_mps(self) -> float | None:
        """The momentum balance's drum speed for the period just diagnosed, while
        DRUM_SPEED_DRIFT is active or handing back to the sensor (None otherwise: use the
        sample): what the ECU uses in place of a drifting drum-speed sensor
        (:mod:`.drum_standin`)."""
        return self.drum_standin.speed_mps

    @property
    def model_pressure_bar(self) -> float | None:
        """The nominal brake actuator's pressure for the period just diagnosed (None before
        it has a state): what the ECU uses in place of a flagged pressure sensor."""
        return self.brake.p

    # -- inputs ----------------------------------------------------------------------------

    def _samples(
        self,
        t_s: float,
        now: int,
        pressure: PressureSample | None,
        drum_speed: DrumSpeedSample | None,
        cmd_bar: float | None,
        watchdog: bool,
    ) -> tuple[float | None, float | None, int]:
        """The pressure and drum-speed samples through their checks (:mod:`.channels`): the
        values the other checks may use (None: none, or not trusted) and the flags raised."""
        mode = _WATCHDOG if watchdog else 0
        p_ticks, p_bar, v_ticks, v = 0, 0.0, 0, 0.0
        if pressure is not None:
            mode |= _PRESSURE_ARRIVED | (_PRESSURE_VALID if pressure.valid else 0)
            p_ticks, p_bar = pressure.t_ticks, float(pressure.pressure_bar)
        if drum_speed is not None:
            mode |= _DRUM_ARRIVED | (_DRUM_VALID if drum_speed.valid else 0)
            v_ticks, v = drum_speed.t_ticks, float(drum_speed.speed_mps)
        if cmd_bar is None or not _isfinite(cmd_bar):
            cmd_bar = _NAN  # unknown
        flags, model = _sample_channels(
            self._samples_s, self._samples_c, t_s, self._t_start, now, mode, p_ticks, p_bar,
            float(cmd_bar), v_ticks, v,
        )  # fmt: skip
        p_out = v_out = None
        if mode & _PRESSURE_OK == _PRESSURE_OK and _isfinite(p_bar):
            p_out = p_bar
            # the recent pressure bound: max(measured, model), the builtin written out
            self._p_recent.push(model if model > p_bar else p_bar)
        if mode & _DRUM_OK == _DRUM_OK and not flags & _DRUM_SPEED_IMPLAUSIBLE:
            v_out = v
            self.wheel_drum.drum.push(t_s, v)  # the plausible drum samples, for the cross checks
        return p_out, v_out, flags

    # -- cross checks ----------------------------------------------------------------------

    def _bounds(self, p_hi: float, v: float | None, seen: int) -> None:
        """Refresh the motion bounds from the pressure the brake can have had recently
        (``p_hi``, inf: unknown) and the drum speed ``v``; ``seen``: flags held or raised."""
        cfg, dyn = self.cfg, self.dyn
        p_max = cfg.max_pressure_bar
        size = self._p_recent.size
        if p_hi != _INF and size:
            p_hi += self._pressure_margin
            # min(p_hi + margin, P_max), the builtin written out
            dyn.set_recent(p_max if p_max < p_hi else p_hi, (size - 1) * self.period_s)
        else:
            dyn.set_recent(p_max, 0.0)
        if v is not None and not seen & _DRUM_SPEED_IMPLAUSIBLE:
            v_hi = v + self._drum_noise3 + self._drum_lsb2
            dyn.drum_cap_radps = v_hi * self._drum_slip / cfg.radius_m
        else:
            dyn.drum_cap_radps = None
