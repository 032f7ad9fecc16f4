"""Phase logic of the ABS controllers on scripted inputs, and their parameter validation."""

from __future__ import annotations

import math

import pytest

from hil_bench.control.base import ControlInput
from hil_bench.control.five_phase import FivePhaseAbs, FivePhaseParams
from hil_bench.control.pressure_profile import PressureProfile, PressureProfileParams
from hil_bench.control.slip_truth import SlipTruthController, SlipTruthParams
from hil_bench.control.xbs_hybrid import XbsHybridAbs, XbsHybridParams

DT = 1e-3
BASE = ControlInput(
    t_s=0.0,
    omega_radps=60.0,
    alpha_radps2=0.0,
    z1_mps2=0.0,
    vx_mps=20.0,
    vx_dot_mps2=-9.0,
    pressure_bar=0.0,
    xbs=10.0,
    slip=-0.05,
    braking=True,
)


def inp(**kw) -> ControlInput:
    return BASE._replace(**kw)


# --- five-phase ------------------------------------------------------------------------------

FP = FivePhaseParams(
    eps_minus_mps2=20.0,
    eps_plus_mps2=10.0,
    apply_rate_bar_per_s=500.0,
    release_rate_bar_per_s=400.0,
    reapply_rate_bar_per_s=300.0,
    slow_apply_rate_bar_per_s=50.0,
    reapply_fraction=0.8,
    max_hold_s=0.02,
)


def test_five_phase_full_cycle_transitions_and_rates() -> None:
    c = FivePhaseAbs(FP)
    out = c.step(inp(), DT)
    assert (out.phase, out.pressure_cmd_bar) == (1, pytest.approx(0.5))  # apply at r1
    for _ in range(9):
        out = c.step(inp(z1_mps2=-19.9), DT)  # just above −ε⁻: keeps applying
    assert (out.phase, out.pressure_cmd_bar) == (1, pytest.approx(5.0))
    # 1 → 2 at z1 ≤ −ε⁻: the release starts from the measured pressure
    out = c.step(inp(z1_mps2=-20.0, pressure_bar=40.0), DT)
    assert (out.phase, out.pressure_cmd_bar) == (2, pytest.approx(40.0 - 0.4))
    assert c.release_pressure_bar == 40.0
    out = c.step(inp(z1_mps2=9.9, pressure_bar=39.0), DT)
    assert (out.phase, out.pressure_cmd_bar) == (2, pytest.approx(40.0 - 0.8))
    # 2 → 3 at z1 ≥ +ε⁺: hold the measured pressure
    out = c.step(inp(z1_mps2=10.0, pressure_bar=36.0), DT)
    assert (out.phase, out.pressure_cmd_bar) == (3, 36.0)
    out = c.step(inp(z1_mps2=25.0, pressure_bar=36.0), DT)
    assert (out.phase, out.pressure_cmd_bar) == (3, 36.0)
    # 3 → 4 when z1 falls back to +ε⁺
    out = c.step(inp(z1_mps2=10.0, pressure_bar=36.0), DT)
    assert (out.phase, out.pressure_cmd_bar) == (4, pytest.approx(36.3))
    # 4 → 5 once the command is at ρ·P_rel = 32 bar (here already): slow apply at r5
    out = c.step(inp(z1_mps2=0.0, pressure_bar=36.0), DT)
    assert (out.phase, out.pressure_cmd_bar) == (5, pytest.approx(36.3 + 0.05))
    out = c.step(inp(z1_mps2=-5.0, pressure_bar=36.0), DT)
    assert (out.phase, out.pressure_cmd_bar) == (5, pytest.approx(36.4))
    # 5 → 2 at z1 ≤ −ε⁻
    out = c.step(inp(z1_mps2=-21.0, pressure_bar=37.0), DT)
    assert (out.phase, c.release_pressure_bar) == (2, 37.0)


def test_five_phase_reapply_until_fraction_of_release_pressure() -> None:
    c = FivePhaseAbs(FP)
    c.step(inp(), DT)
    c.step(inp(z1_mps2=-30.0, pressure_bar=50.0), DT)  # release from 50 bar
    c.step(inp(z1_mps2=12.0, pressure_bar=20.0), DT)  # hold at 20 bar
    out = c.step(inp(z1_mps2=5.0, pressure_bar=20.0), DT)  # re-apply from 20 bar
    phases = [out.phase]
    for _ in range(80):
        out = c.step(inp(z1_mps2=-5.0, pressure_bar=out.pressure_cmd_bar), DT)
        phases.append(out.phase)
    # 20 → 40 bar (= 0.8·50) at 300 bar/s takes 66.7 ms, then slow apply
    assert phases.index(5) == 67
    # 4 → 2 directly when the re-apply overshoots the peak
    c2 = FivePhaseAbs(FP)
    c2.step(inp(), DT)
    c2.step(inp(z1_mps2=-30.0, pressure_bar=50.0), DT)
    c2.step(inp(z1_mps2=12.0, pressure_bar=20.0), DT)
    assert c2.step(inp(z1_mps2=5.0, pressure_bar=20.0), DT).phase == 4
    assert c2.step(inp(z1_mps2=-20.0, pressure_bar=25.0), DT).phase == 2


def test_five_phase_full_release_falls_back_to_hold_then_reapply() -> None:
    c = FivePhaseAbs(FP)
    c.step(inp(), DT)
    c.step(inp(z1_mps2=-30.0, pressure_bar=1.0), DT)  # release from 1 bar: empty in 2.5 ms
    phases = [c.step(inp(z1_mps2=-5.0, pressure_bar=0.5), DT).phase for _ in range(4)]
    assert phases == [2, 2, 3, 3]  # command reached 0: hold, not armed (z1 < ε⁺)
    # the hold times out after max_hold_s without re-acceleration
    more = [c.step(inp(z1_mps2=2.0, pressure_bar=0.0), DT).phase for _ in range(25)]
    assert more.index(4) == 18  # 20 ms after the hold began (2 hold steps already)


def test_five_phase_inactive_when_not_braking_or_slow() -> None:
    c = FivePhaseAbs(FP)
    for _ in range(5):
        c.step(inp(z1_mps2=-1.0), DT)
    out = c.step(inp(braking=False), DT)
    assert (out.phase, out.pressure_cmd_bar) == (0, 0.0)
    assert c.step(inp(vx_mps=2.9), DT).phase == 0
    assert c.step(inp(), DT).phase == 1  # restarts with a first application
    # a missing z1 keeps the phase
    assert c.step(inp(z1_mps2=math.nan), DT).phase == 1


def test_five_phase_params_validation() -> None:
    for kwargs in (
        {"eps_minus_mps2": 0.0},
        {"release_rate_bar_per_s": -1.0},
        {"reapply_fraction": 1.5},
        {"max_hold_s": math.inf},
    ):
        with pytest.raises(ValueError, match="five_phase"):
            FivePhaseParams(**kwargs)


# --- XBS hybrid ----------------------------------------------------------------------------------

XH = XbsHybridParams(
    xbs_low=0.5,
    xbs_high=2.0,
    apply_rate_bar_per_s=500.0,
    release_rate_bar_per_s=100.0,
    reapply_rate_bar_per_s=150.0,
    max_hold_s=0.01,
    z1_guard_mps2=40.0,
    z1_recover_mps2=15.0,
    guard_release_rate_bar_per_s=1000.0,
    lock_omega_radps=1.0,
)


def test_xbs_hybrid_band_logic() -> None:
    c = XbsHybridAbs(XH)
    out = c.step(inp(xbs=25.0), DT)
    assert (out.phase, out.pressure_cmd_bar) == (1, pytest.approx(0.5))
    out = c.step(inp(xbs=2.01), DT)
    assert (out.phase, out.pressure_cmd_bar) == (1, pytest.approx(1.0))
    out = c.step(inp(xbs=2.0), DT)  # in the band: go on slowly, down to its lower edge
    assert (out.phase, out.pressure_cmd_bar) == (4, pytest.approx(1.15))
    assert c.step(inp(xbs=0.5), DT).phase == 4
    out = c.step(inp(xbs=0.49, pressure_bar=31.0), DT)  # below the band: release
    assert (out.phase, out.pressure_cmd_bar) == (2, pytest.approx(31.0 - 0.1))
    out = c.step(inp(xbs=0.3, pressure_bar=31.0), DT)
    assert (out.phase, out.pressure_cmd_bar) == (2, pytest.approx(31.0 - 0.2))
    out = c.step(inp(xbs=0.6, pressure_bar=29.0), DT)  # back in the band: hold
    assert (out.phase, out.pressure_cmd_bar) == (3, 29.0)
    out = c.step(inp(xbs=2.5, pressure_bar=29.0), DT)  # above the band: re-apply at once
    assert (out.phase, out.pressure_cmd_bar) == (4, pytest.approx(29.15))
    assert c.step(inp(xbs=0.1, pressure_bar=29.0), DT).phase == 2
    assert c.step(inp(xbs=1.0, pressure_bar=28.0), DT).phase == 3
    # a hold in the band lasts max_hold_s = 10 ms, then probes again
    phases = [c.step(inp(xbs=1.0, pressure_bar=28.0), DT).phase for _ in range(12)]
    assert phases.index(4) == 9
    assert c.step(inp(xbs=None), DT).phase == 4  # a missing XBS keeps the phase
    assert c.step(inp(xbs=0.2), DT).phase == 2  # and the band rules again


def test_xbs_hybrid_guard_releases_a_locking_wheel() -> None:
    c = XbsHybridAbs(XH)
    c.step(inp(xbs=25.0), DT)
    # the XBS says "apply" but the wheel decelerates: release from the measured 50 bar ...
    out = c.step(inp(xbs=8.0, z1_mps2=-40.0, pressure_bar=50.0), DT)
    assert (out.phase, out.pressure_cmd_bar) == (2, pytest.approx(50.0 - 1.0))  # ... fast
    c2 = XbsHybridAbs(XH)
    c2.step(inp(xbs=25.0), DT)
    out = c2.step(inp(xbs=8.0, z1_mps2=-45.0, pressure_bar=5.0), DT)
    assert (out.phase, out.pressure_cmd_bar) == (2, pytest.approx(4.0))
    # latched: a locked wheel shows z1 = −v̇_x > 0 but below z1_recover, and ω ≈ 0
    for z1, omega in ((5.0, 60.0), (14.9, 60.0), (30.0, 0.5)):
        assert c2.step(inp(xbs=8.0, z1_mps2=z1, omega_radps=omega), DT).phase == 2
    out = c2.step(inp(xbs=8.0, z1_mps2=15.0, pressure_bar=2.0), DT)
    assert (out.phase, out.pressure_cmd_bar) == (3, 2.0)  # re-accelerating: hold
    c3 = XbsHybridAbs(XH)
    c3.step(inp(xbs=25.0), DT)
    assert c3.step(inp(xbs=25.0, omega_radps=0.0), DT).phase == 2  # locked: released


def test_xbs_hybrid_recovers_from_a_stale_estimate_at_zero_pressure() -> None:
    c = XbsHybridAbs(XH)
    c.step(inp(xbs=25.0), DT)
    c.step(inp(xbs=0.1, pressure_bar=0.15), DT)  # release: 0.15 bar → 0 in 2 steps
    phases = [c.step(inp(xbs=-3.0, pressure_bar=0.0), DT).phase for _ in range(4)]
    assert phases == [2, 4, 4, 4]  # fully released yet below the band: re-apply
    assert c.step(inp(xbs=1.0), DT).phase == 4  # the estimate is back in the band
    assert c.step(inp(xbs=0.1), DT).phase == 2  # and the band rules again


def test_xbs_hybrid_params_validation() -> None:
    with pytest.raises(ValueError, match="xbs_high"):
        XbsHybridParams(xbs_low=2.0, xbs_high=1.0)
    with pytest.raises(ValueError, match="xbs_low"):
        XbsHybridParams(xbs_low=-0.5)
    c = XbsHybridAbs(XbsHybridParams())
    assert c.step(inp(vx_mps=1.0), DT).pressure_cmd_bar == 0.0


# --- slip truth, pressure profile ----------------------------------------------------------------


def test_slip_truth_pi_law_by_hand() -> None:
    p = SlipTruthParams(slip_target=-0.1, kp_bar_per_mps=10.0, ki_bar_per_m=100.0)
    c = SlipTruthController(p)
    out = c.step(inp(slip=-0.05, vx_mps=20.0), DT)  # e = 0.05·20 = 1 m/s (too little slip)
    assert out.pressure_cmd_bar == pytest.approx(100.0 * 1.0 * DT + 10.0 * 1.0)
    out = c.step(inp(slip=-0.2, vx_mps=20.0), DT)  # e = −2 m/s: P_i clamps at 0
    assert out.pressure_cmd_bar == 0.0
    with pytest.raises(ValueError, match="true slip"):
        c.step(inp(slip=None), DT)
    with pytest.raises(ValueError, match="slip_target"):
        SlipTruthParams(slip_target=0.1)
    assert c.step(inp(braking=False, slip=None), DT).phase == 0


def test_pressure_profile_interpolates() -> None:
    p = PressureProfileParams(profile_bar=((0.2, 0.0), (0.3, 100.0), (0.5, 20.0)))
    c = PressureProfile(p)
    cases = {0.0: 0.0, 0.2: 0.0, 0.25: 50.0, 0.3: 100.0, 0.4: 60.0, 0.5: 20.0, 9.0: 20.0}
    for t, bar in cases.items():
        out = c.step(inp(t_s=t), DT)
        assert (out.phase, out.pressure_cmd_bar) == (1, pytest.approx(bar))
    assert c.step(inp(t_s=0.25, braking=False), DT).pressure_cmd_bar == 0.0
    for points, message in (
        ((), "at least one"),
        (((0.0, 10.0), (0.0, 20.0)), "increase"),
        (((0.0, 200.0),), "pressure"),
        (((math.nan, 1.0),), "finite"),
    ):
        with pytest.raises(ValueError, match=message):
            PressureProfileParams(profile_bar=points)


def test_five_phase_resumes_from_the_safe_pressure_after_a_fallback() -> None:
    """While the ECU overrides the cycle (ABS fallback) it does not step it on the untrusted
    signals (they would run its command down and overwrite P_rel): ``overridden`` parks it in
    the re-apply at the safe pressure with the last good P_rel kept, so regulation resumes
    there (issue 14: it restarted from 0 bar)."""
    c = FivePhaseAbs(FP)
    c.step(inp(), DT)
    c.step(inp(z1_mps2=-25.0, pressure_bar=50.0), DT)  # release from 50 bar: P_rel = 50
    for _ in range(200):  # the fallback: the ECU parks the cycle instead of stepping it
        c.overridden(35.0)  # the ECU's safe pressure, below ρ·P_rel = 40 bar
    assert c.release_pressure_bar == 50.0
    out = c.step(inp(z1_mps2=0.0, pressure_bar=35.0), DT)  # fallback over, signals sane
    assert (out.phase, out.pressure_cmd_bar) == (4, pytest.approx(35.0 + 0.3))  # re-apply at r4
    for _ in range(17):  # the check precedes the ramp: 35.3 + 16 × 0.3 ≥ 40 = ρ·P_rel at the 17th
        out = c.step(inp(z1_mps2=0.0, pressure_bar=38.0), DT)
    assert out.phase == 5
    out = c.step(inp(z1_mps2=-25.0, pressure_bar=40.3), DT)  # a locking wheel: release
    assert (out.phase, out.pressure_cmd_bar) == (2, pytest.approx(40.3 - 0.4))
    idle = FivePhaseAbs(FP)
    idle.overridden(40.0)  # not regulating (inactive): nothing to park
    assert idle.step(inp(braking=False), DT).phase == 0


def test_five_phase_slip_guard_releases_and_dumps_a_locking_wheel() -> None:
    """Near the stop speed z1 reacts late (λ̇ ≈ z1/v_x): a slip estimate below −slip_guard
    starts the release whatever z1 says, and the release runs DUMP_FACTOR × faster while the
    slip stays there (issue 14: locks at 3–4 m/s under single faults)."""
    from hil_bench.control.five_phase import DUMP_FACTOR

    c = FivePhaseAbs(FP)
    c.step(inp(), DT)
    out = c.step(inp(z1_mps2=-5.0, pressure_bar=50.0, slip_est=-0.4), DT)  # inside the guard
    assert out.phase == 1
    out = c.step(inp(z1_mps2=-5.0, pressure_bar=50.0, slip_est=-0.6), DT)
    assert (out.phase, out.pressure_cmd_bar) == (2, pytest.approx(50.0 - DUMP_FACTOR * 0.4))
    out = c.step(inp(z1_mps2=-5.0, pressure_bar=49.0, slip_est=-0.3), DT)  # recovering
    assert (out.phase, out.pressure_cmd_bar) == (2, pytest.approx(50.0 - DUMP_FACTOR * 0.4 - 0.4))
    with pytest.raises(ValueError, match="slip_guard"):
        FivePhaseParams(slip_guard=0.0)
