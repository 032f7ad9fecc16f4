"""Five-phase hybrid ABS on thresholds of the wheel acceleration offset z1 = R·ω̇ − v̇_x.

After Pasillas-Lépine (2006), as adapted to the TU Delft tyre-in-the-loop rig by Gerard et al.
(2010): the brake pressure moves at a constant rate per phase, and the phase changes when z1
crosses the thresholds −ε⁻ / +ε⁺ (z1 < 0: the wheel decelerates faster than the drum, i.e. the
slip grows, since λ̇ ≈ z1/v_x)::

    phase 1  apply (first application)   rate +r1   → 2 when z1 ≤ −ε⁻   (friction peak passed)
    phase 2  release                      rate −r2   → 3 when z1 ≥ +ε⁺   (wheel re-accelerates)
                                                     or when fully released (command 0)
    phase 3  hold                         rate 0     → 4 when z1 ≤ +ε⁺   (slip near equilibrium)
                                                     or after max_hold_s if fully released
    phase 4  apply (fast re-apply)        rate +r4   → 5 when P ≥ ρ·P_rel;  → 2 when z1 ≤ −ε⁻
    phase 5  slow apply (probe the peak)  rate +r5   → 2 when z1 ≤ −ε⁻
    (phases 1, 4, 5 also → 2 when the ECU's slip estimate is below −slip_guard, and the
    release then runs DUMP_FACTOR × faster while it stays there)
    phase 0  inactive (not braking, or v_x below the stop speed): 0 bar

The cycle after the first application is 2 → 3 → 4 → 5 → 2. P_rel is the measured pressure
when the last release began; phase 4 restores a fraction ρ of it quickly and phase 5 creeps up
to the peak, so the cycle adapts to the road through P_rel (the end of phase 4 is the one
switch that does not use a z1 threshold: a torque level, as in Bosch-type cycles; the fast
re-apply would otherwise cross −ε⁻ by itself). When a release starts, and when a hold starts
because the wheel re-accelerates, the integrated command is re-synchronised to the measured
pressure: the release then starts from the pressure the wheel has, and the hold holds the
pressure at which it recovers, despite the actuator's 3 ms delay and 10 ms lag.

Departures found necessary on the tudelft rig (reference simulator, docs/control.md): the
constant-rate release can empty the command before the wheel responds (low friction: 9 bar on
snow); the release then ends at command 0, and the hold that follows waits for z1 to pass +ε⁺
("armed") — or, if the wheel never re-accelerates that much, ends after ``max_hold_s``.

References: W. Pasillas-Lépine (2006), Hybrid modeling and limit cycle analysis for a class of
five-phase anti-lock brake algorithms, Vehicle System Dynamics 44(2); M. Gerard,
W. Pasillas-Lépine, E. de Vries, M. Verhaegen (2010), Adaptation of hybrid five-phase ABS
algorithms for experimental validation, IFAC AAC.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from hil_bench.control.base import (
    PHASE_INACTIVE,
    ControlInput,
    ControlOutput,
    check_positive,
    clamp,
    is_active,
)

PHASE_APPLY = 1
PHASE_RELEASE = 2
PHASE_HOLD = 3
PHASE_REAPPLY = 4
PHASE_SLOW_APPLY = 5


#: An armed hold (the wheel re-accelerated) ends after this many max_hold_s even if z1 never
#: falls back below ε⁺ — with a biased z1 estimate it may not, and the brake would stay held.
ARMED_HOLD_FACTOR = 4.0
#: a release while the slip is beyond −slip_guard runs this many times faster (a dump): near
#: the stop speed the wheel locks within ≈ 30 ms, before a 500 bar/s release, delayed 3 ms and
#: lagged 10 ms by the actuator, has taken the brake torque off (issue 14)
DUMP_FACTOR = 4.0


@dataclass(frozen=True)
class FivePhaseParams:
    """Thresholds and rates (scenario section ``controller.five_phase``), tuned for tudelft."""

    eps_minus_mps2: float = 30.0  #: ε⁻: release when z1 ≤ −ε⁻
    eps_plus_mps2: float = 10.0  #: ε⁺: hold when z1 ≥ +ε⁺, re-apply when it falls back below
    apply_rate_bar_per_s: float = 500.0  #: r1, phase 1
    release_rate_bar_per_s: float = 500.0  #: r2 (magnitude), phase 2
    reapply_rate_bar_per_s: float = 300.0  #: r4, phase 4
    slow_apply_rate_bar_per_s: float = 50.0  #: r5, phase 5
    reapply_fraction: float = 0.85  #: ρ: phase 4 ends at ρ·P_rel
    max_hold_s: float = 0.06  #: phase 3 ends after this long even without re-acceleration
    #: release also when the ECU's slip estimate is below −this: deep in the unstable branch
    #: near the stop speed, where a z1 threshold (λ̇ ≈ z1/v_x) reacts too late
    slip_guard: float = 0.5
    max_pressure_bar: float = 150.0
    stop_speed_mps: float = 3.0

    def __post_init__(self) -> None:
        check_positive(
            "five_phase",
            eps_minus_mps2=self.eps_minus_mps2,
            eps_plus_mps2=self.eps_plus_mps2,
            apply_rate_bar_per_s=self.apply_rate_bar_per_s,
            release_rate_bar_per_s=self.release_rate_bar_per_s,
            reapply_rate_bar_per_s=self.reapply_rate_bar_per_s,
            max_hold_s=self.max_hold_s,
            slow_apply_rate_bar_per_s=self.slow_apply_rate_bar_per_s,
            max_pressure_bar=self.max_pressure_bar,
            stop_speed_mps=self.stop_speed_mps,
        )
        if not 0 < self.slip_guard <= 1:
            raise ValueError(f"five_phase.slip_guard must be in (0, 1], got {self.slip_guard}")
        if not 0 < self.reapply_fraction <= 1:
            raise ValueError(
                f"five_phase.reapply_fraction must be in (0, 1], got {self.reapply_fraction}"
            )


class FivePhaseAbs:
    """The five-phase cycle as a pure step object."""

    def __init__(self, params: FivePhaseParams) -> None:
        self.params = params
        self._rates = {
            PHASE_APPLY: params.apply_rate_bar_per_s,
            PHASE_RELEASE: -params.release_rate_bar_per_s,
            PHASE_HOLD: 0.0,
            PHASE_REAPPLY: params.reapply_rate_bar_per_s,
            PHASE_SLOW_APPLY: params.slow_apply_rate_bar_per_s,
        }
        self.reset()

    def reset(self) -> None:
        self.phase = PHASE_INACTIVE
        self._cmd_bar = 0.0
        self._release_bar = 0.0
        self._armed = False
        self._in_phase_s = 0.0

    @property
    def release_pressure_bar(self) -> float:
        """P_rel: measured pressure at the start of the last release."""
        return self._release_bar

    def overridden(self, pressure_bar: float) -> None:
        """The ECU commands its safe pressure instead of this cycle (ABS fallback, issue 14).

        The cycle is parked in the fast re-apply at the pressure the brake is given, with the
        last good release pressure P_rel kept: when regulation resumes it re-applies towards
        ρ·P_rel and probes on from there (or releases at once if z1 says the wheel locks),
        instead of continuing from whatever its own phases made of the untrusted signals
        meanwhile — typically a release run down to 0 bar, and a re-apply from nothing.
        """
        if self.phase == PHASE_INACTIVE:
            return
        self.phase = PHASE_REAPPLY
        self._cmd_bar = clamp(pressure_bar, 0.0, self.params.max_pressure_bar)
        self._armed = False
        self._in_phase_s = 0.0

    def _next_phase(self, z1: float, slip: float | None = None) -> int:
        p, phase = self.params, self.phase
        if phase == PHASE_INACTIVE:
            return PHASE_APPLY
        applying = phase in (PHASE_APPLY, PHASE_REAPPLY, PHASE_SLOW_APPLY)
        if applying and slip is not None and slip < -p.slip_guard:
            return PHASE_RELEASE  # the wheel is locking whatever z1 says (issue 14)
        if not math.isfinite(z1):  # no wheel acceleration this period: stay in the phase
            return phase
        if applying and z1 <= -p.eps_minus_mps2:
            return PHASE_RELEASE
        if phase == PHASE_RELEASE and (z1 >= p.eps_plus_mps2 or self._cmd_bar <= 0.0):
            return PHASE_HOLD
        if phase == PHASE_HOLD:
            self._armed = self._armed or z1 >= p.eps_plus_mps2  # the wheel re-accelerated
            if self._armed and z1 <= p.eps_plus_mps2:
                return PHASE_REAPPLY
            if not self._armed and self._in_phase_s >= p.max_hold_s:
                return PHASE_REAPPLY  # fully released, the wheel never re-accelerated past ε⁺
            if self._in_phase_s >= ARMED_HOLD_FACTOR * p.max_hold_s:
                return PHASE_REAPPLY  # z1 never fell back (a biased estimate): probe again
        if phase == PHASE_REAPPLY and self._cmd_bar >= p.reapply_fraction * self._release_bar:
            return PHASE_SLOW_APPLY
        return phase

    def step(self, inp: ControlInput, dt_s: float) -> ControlOutput:
        p = self.params
        if not is_active(inp, p.stop_speed_mps):
            self.reset()
            return ControlOutput(0.0, PHASE_INACTIVE)
        new = self._next_phase(inp.z1_mps2, inp.slip_est)
        if new != self.phase:
            if new == PHASE_RELEASE:
                self._release_bar = inp.pressure_bar
                self._cmd_bar = inp.pressure_bar  # release from the pressure the wheel has
            elif new == PHASE_HOLD:
                self._armed = inp.z1_mps2 >= p.eps_plus_mps2
                if self._armed:  # hold the pressure at which the wheel re-accelerates
                    self._cmd_bar = inp.pressure_bar
            self.phase = new
            self._in_phase_s = 0.0
        self._in_phase_s += dt_s
        rate = self._rates[new]
        if new == PHASE_RELEASE and inp.slip_est is not None and inp.slip_est < -p.slip_guard:
            rate *= DUMP_FACTOR  # locking: dump, the constant-rate release is too slow here
        self._cmd_bar = clamp(self._cmd_bar + rate * dt_s, 0.0, p.max_pressure_bar)
        return ControlOutput(self._cmd_bar, new)
