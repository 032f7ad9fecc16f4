"""A stand-in for a drifting drum-speed sensor, from the wheel–drum momentum balance (issue 14).

While DRUM_SPEED_DRIFT is raised the ECU does not feed the flagged drum speed to its loop (the
slip, the observers' v_x and v̇_x, the controller): it uses this stand-in instead, as it uses
the brake model's pressure for a flagged pressure sensor.

Model (slides Part I, as in :mod:`.drum_model`). The wheel, I ω̇ = −R F_x − γ_b P_b, and the
drum, M_eq v̇_x = F_x, share the tyre force, so the drum's acceleration follows from what the
ECU knows of the wheel, v̇_x = F_x / M_eq with F_x = −(I ω̇ + γ_b P_b)/R. Integrated over the
ECU's periods from the last trusted instant t0:

    v_x(t) = v_x(t0) − [I (ω(t) − ω(t0)) + γ_b (Π(t) − Π(t0))] / (R M_eq),   Π = ∫ P_b dt,

i.e. r = v_x + (I ω + γ_b Π)/(R M_eq) held at its value before the fault, and
v_x(t) = r0 − (I ω(t) + γ_b Π(t))/(R M_eq). ω̇ is integrated exactly (ω is measured, not α̂
summed); Π by trapezoids of the trusted pressure (the brake model's while the pressure sensor
is flagged). Nominal I, R, γ_b and M_eq (the calibration, ``DiagnosticsConfig``).

- ω(t): the encoder's mean speed over its newest accepted edges spanning at least
  :data:`OMEGA_SPAN_S` (edge times exact; the pitch and harmonic errors over that span cost
  I/(R M_eq)·A·k·ω ≈ 1.4 mm/s at 80 rad/s on the tudelft rig), lagging by half the span.
- r0: the mean of the per-period r over L = ``drum_momentum_average_s`` ending W =
  ``drum_momentum_window_s`` before the flag's onset — before the residual started to move:
  the trend (:class:`~.brake_model.ResidualTrend`) latches the residual one window back as its
  reference for the same reason. The per-period r of an engaged period is r0 itself, so a
  flag raised again soon after uses the stand-in, not the drifted samples.
- Hand-over: when the flag clears the offset stand-in − measurement at that instant decays
  linearly to zero over L (no step in v_x; the drum filter would turn a step into a v̇_x spike).

Errors: the calibration ε of γ_b/(R M_eq) times the pressure's effect since t0,
ε γ_b ΔΠ/(R M_eq) — 1 % of the speed the brake took off (≈ 5 cm/s over 0.5 s of a 10 m/s²
stop) — against d·t for a sensor drifting at d; unmodelled torques T/(R M_eq) t.

Unavailable (the ECU keeps the measurement) without the drum's M_eq, without a trusted encoder,
or before it has a pre-fault r.

References: slides Part I (wheel and drum dynamics); Gustafsson, IEEE I&M Magazine 13(2), 2010
(analytical redundancy of wheel-speed sensors).
"""

from __future__ import annotations

import math
from collections import deque

from hil_bench.clock import signed_diff
from hil_bench.ecu.diagnostics.config import DiagnosticsConfig
from hil_bench.messages import DRUM_SPEED_RESOLUTION_MPS, TIMER_BITS

#: the encoder's speed for the stand-in: mean over the newest edges spanning at least this
OMEGA_SPAN_S = 0.002


class DrumStandIn:
    """The momentum balance's drum speed, engaged from the ECU's drift flag until the sensor
    agrees with it again (module docstring). :attr:`speed_mps` is the value to use in place of
    this period's drum-speed sample, or None: use the sample."""

    def __init__(self, cfg: DiagnosticsConfig, tick_s: float, period_s: float) -> None:
        self.enabled = cfg.drum_equivalent_mass_kg is not None
        rm = cfg.radius_m * (cfg.drum_equivalent_mass_kg or 1.0)  # R M_eq
        self._ir = cfg.inertia_kgm2 / rm
        self._gr = cfg.brake_gain_nm_per_bar / rm
        self.tick_s = tick_s
        self.period_s = period_s
        self.average_n = max(1, round(cfg.drum_momentum_average_s / period_s))
        self.lag_n = max(1, round(cfg.drum_momentum_window_s / period_s))
        self.blend_n = self.average_n
        self._tolerance = cfg.drum_momentum_tolerance  # ε of I/(R M_eq) and γ_b/(R M_eq)
        self._torque_rate = cfg.drum_momentum_torque_nm / rm  # (m/s)/s
        # agreement band of an L-mean of (sample − stand-in), before the calibration terms:
        # the noise of the mean of L samples (4σ/√L) and 2 LSB; the encoder's error in ω over
        # its span — two edges' angle errors over the span, the harmonic error's slope
        # A k ω — times I/(R M_eq) (see _agrees)
        self._band = (
            4 * cfg.drum_speed_noise_std_mps / math.sqrt(self.average_n)
            + 2 * DRUM_SPEED_RESOLUTION_MPS
            + 2 * cfg.edge_angle_error_max_rad / OMEGA_SPAN_S * self._ir
        )
        self._harmonic = cfg.harmonic_error_max_rad * cfg.harmonic_order_max * self._ir
        self.reset()

    def reset(self) -> None:
        self.speed_mps: float | None = None
        #: per period: r, Π, ω (r None: no trusted sample or speed), the oldest first
        self._hist: deque[tuple[float | None, float, float | None]] = deque(
            maxlen=self.lag_n + self.average_n
        )
        self._pi = 0.0  # Π = ∫ P dt (bar s)
        self._p_prev: float | None = None
        self._t_prev: float | None = None
        #: engaged: the held r, and Π, ω and the time of the anchor
        self._anchor: tuple[float, float, float, float] | None = None
        self._agree: deque[float] = deque(maxlen=self.average_n)  # sample − stand-in
        self._agree_sum = 0.0
        self._offset = 0.0  # hand-over: stand-in − sample when it ended
        self._blend_left = 0
        self._omega_tick: int | None = None  # newest edge of the cached speed
        self._omega: float | None = None

    @property
    def engaged(self) -> bool:
        """The stand-in replaces the sample this period (flagged, or handing over)."""
        return self.speed_mps is not None

    def step(
        self,
        t_s: float,
        now: int,
        v: float | None,
        p_bar: float | None,
        edges: deque[tuple[int, int]] | None,
        dtheta: float,
        flagged: bool,
    ) -> float | None:
        """The period ending at ``t_s``: ``v`` the trusted drum-speed sample (None: none),
        ``p_bar`` the trusted pressure (the brake model's if the sensor is flagged; None:
        none), ``edges`` the encoder's recent accepted (tick, unwrapped count) edges (None:
        untrusted), ``flagged``: DRUM_SPEED_DRIFT active. Returns :attr:`speed_mps`."""
        self._integrate(t_s, p_bar)
        omega = self._speed(now, edges, dtheta)
        ir, gr, pi = self._ir, self._gr, self._pi
        if not flagged and self._anchor is None and not self._blend_left:
            # the healthy path, most periods: only the history for a later anchor
            r = None if v is None or omega is None else v + ir * omega + gr * pi
            self._hist.append((r, pi, omega))
            self.speed_mps = None
            return None
        out: float | None = None
        if omega is not None:
            if self._anchor is None and flagged:
                self._anchor = self._anchor_now(t_s)
            anchor = self._anchor
            if anchor is not None:
                out = anchor[0] - ir * omega - gr * pi  # v_x = r0 − (I ω + γ_b Π)/(R M_eq)
                if flagged or v is None:
                    self._agree.clear()  # a flagged sample is no evidence
                    self._agree_sum = 0.0
                elif self._agrees(t_s, v - out, anchor, omega):
                    self._end(v, out)
                    out = None
        elif self._anchor is not None:
            self._end(v, self.speed_mps)  # the encoder is lost: no stand-in
        if out is None and self._blend_left > 0 and v is not None:
            self._blend_left -= 1
            out = v + self._offset * (self._blend_left / self.blend_n)
        elif out is None:
            self._blend_left = 0
        used = out if out is not None else v
        r = None if used is None or omega is None else used + ir * omega + gr * pi
        self._hist.append((r, pi, omega))
        self.speed_mps = out
        return out

    def _anchor_now(self, t_s: float) -> tuple[float, float, float, float] | None:
        """r0, Π0, ω0 (means over L ending W before now, module docstring) and their time;
        None: no trusted r there."""
        n = len(self._hist) - self.lag_n
        # a row has r only where it has ω (:meth:`step`)
        rows = [h for i, h in enumerate(self._hist) if i < n and h[0] is not None]
        if not rows:
            return None
        k = len(rows)
        r0 = sum(h[0] for h in rows) / k  # type: ignore[misc]
        pi0 = sum(h[1] for h in rows) / k
        omega0 = sum(h[2] for h in rows) / k  # type: ignore[misc]
        return r0, pi0, omega0, t_s - (self.lag_n + 0.5 * self.average_n) * self.period_s

    def _agrees(
        self, t_s: float, diff: float, anchor: tuple[float, float, float, float], omega: float
    ) -> bool:
        """The L-mean of (sample − stand-in) inside the band the stand-in can be trusted to:
        the noise terms, the calibration ε of each term's change since the anchor and the
        unmodelled torques' (module docstring)."""
        agree = self._agree
        if len(agree) == agree.maxlen:
            self._agree_sum -= agree[0]
        agree.append(diff)
        self._agree_sum += diff
        if len(agree) < self.average_n:
            return False
        _, pi0, omega0, t0 = anchor
        band = (
            self._band
            + self._harmonic * abs(omega)
            + self._tolerance * (self._ir * abs(omega - omega0) + self._gr * abs(self._pi - pi0))
            + self._torque_rate * (t_s - t0)
        )
        return abs(self._agree_sum / self.average_n) <= band

    def _end(self, v: float | None, last: float | None) -> None:
        """Hand back to the sample: the offset at this instant fades out over L."""
        self._anchor = None
        self._agree.clear()
        self._agree_sum = 0.0
        if last is not None and v is not None:
            self._offset, self._blend_left = last - v, self.blend_n
        else:
            self._blend_left = 0

    def _integrate(self, t_s: float, p_bar: float | None) -> None:
        """Π to this period's end, trapezoids; a missing pressure holds the last one."""
        p = p_bar if p_bar is not None else self._p_prev
        if p is None:
            return
        if self._t_prev is not None and self._p_prev is not None:
            self._pi += 0.5 * (p + self._p_prev) * (t_s - self._t_prev)
        self._t_prev, self._p_prev = t_s, p

    def _speed(self, now: int, edges: deque[tuple[int, int]] | None, dtheta: float) -> float | None:
        """ω over the newest edges spanning ≥ :data:`OMEGA_SPAN_S` (recomputed per new edge);
        no edge for longer than one spacing at that speed bounds it by Δθ / (time since)."""
        if not edges or len(edges) < 2:
            self._omega_tick = self._omega = None
            return None
        tick_b, count_b = edges[-1]
        if tick_b != self._omega_tick:
            span_ticks = OMEGA_SPAN_S / self.tick_s
            tick_a, count_a = edges[-2]
            for tick, count in reversed(edges):
                tick_a, count_a = tick, count
                if signed_diff(tick_b, tick, TIMER_BITS) >= span_ticks:
                    break
            dt = signed_diff(tick_b, tick_a, TIMER_BITS) * self.tick_s
            self._omega_tick = tick_b
            self._omega = (count_b - count_a) * dtheta / dt if dt > 0 else None
        omega = self._omega
        if omega is not None:
            since_s = signed_diff(now, tick_b, TIMER_BITS) * self.tick_s
            if since_s * omega > dtheta:
                omega = dtheta / since_s  # no edge yet: the wheel turned less than one spacing
        return omega
