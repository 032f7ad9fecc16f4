"""Switched adaptive observer (3a–3c, 4), the augmented-state baseline, and the PE monitor."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from test_xbs_reference_sim import ROADS, QuarterCarDrum, RefRig, Road

from hil_bench.estimators.augmented_state import (
    AugmentedStateObserver,
    AugmentedStateParams,
    resolve_road,
)
from hil_bench.estimators.excitation import ExcitationMonitor, ExcitationParams
from hil_bench.estimators.switched_adaptive import (
    SwitchedAdaptiveObserver,
    SwitchedAdaptiveParams,
)
from hil_bench.estimators.xbs_model import XbsRig, theta_true, w_from_z
from hil_bench.plant import tyre

RIG = XbsRig.from_bar(0.30, 1.2, 3000.0, 20.0)
DT = 1e-3


def peak_pressure_bar(road: Road) -> float:
    """Brake pressure whose torque balances the peak tyre torque: R μ* F_z / γ_b."""
    return road.mu_peak * 0.30 * 3000.0 / 20.0


def triangle(t: float, low: float, high: float, period: float, t0: float = 0.05) -> float:
    """Pressure ramps between low and high (after a ramp-up from 0 over t0)."""
    if t < t0:
        return low * t / t0
    phase = ((t - t0) % period) / period
    return low + (high - low) * (2 * phase if phase < 0.5 else 2 - 2 * phase)


def open_loop(road: Road, observers, duration_s: float, changes=(), v_mps: float = 20.0):
    """Reference sim on a drum held at speed (model 1a–1b exact), pressure ramps near the peak."""
    sim = QuarterCarDrum(RefRig(drum="constant"), road, v_mps, road_changes=changes)
    high = peak_pressure_bar(changes[0][1] if changes else road)
    for obs in observers:
        obs.reset(0.0)
    rows = []
    for k in range(round(duration_s / DT)):
        s = sim.step(triangle(k * DT, 0.3 * high, 0.97 * high, 0.3))
        rows.append(
            (s, [o.step(s.z1_mps2, s.pressure_rate_papers, s.vx_mps, DT) for o in observers])
        )
    return rows


def rms(values) -> float:
    return float(np.sqrt(np.mean(np.square(values))))


# --- parameters: the conditions of Theorem 1 and the guards ---------------------------------


def test_gain_conditions_of_theorem_1_are_enforced() -> None:
    p = SwitchedAdaptiveParams(k1_pos=30.0, k2_pos=-2.0)
    assert (p.k1_neg, p.k2_neg) == (-30.0, -2.0)  # derived from Theorem 1
    SwitchedAdaptiveParams(k1_pos=30.0, k2_pos=-2.0, k1_neg=-30.0, k2_neg=-2.0)
    bad = [
        ({"k1_pos": 0.0}, "k1_pos > 0"),
        ({"k1_pos": -5.0}, "k1_pos > 0"),
        ({"k2_pos": 0.0}, "k2_pos < 0"),
        ({"k2_pos": 3.0}, "k2_pos < 0"),
        ({"k1_neg": 5.0}, "k1_neg = -k1_pos"),
        ({"k2_neg": -1.0}, "k2_neg = k2_pos"),
        ({"gamma_cc_s3_per_m2": 0.0}, "positive definite"),
        ({"gamma_cd_s3_per_m2": 6.0e3}, "positive definite"),
        ({"dwell_time_s": 0.0}, "dwell time"),
        ({"min_speed_mps": 0.0}, "bounded away"),
        ({"theta0_c": 1000.0}, "theta0_c"),
        ({"lambda_dot": "approx"}, "lambda_dot"),
        ({"z1_deadzone_mps2": -1.0}, "z1_deadzone"),
        ({"gamma_normalisation_s4_per_m2": -1.0}, "normalisation"),
        ({"k1_pos": math.nan}, "finite"),
    ]
    for kwargs, message in bad:
        with pytest.raises(ValueError, match=message):
            SwitchedAdaptiveParams(**kwargs)
    with pytest.raises(ValueError, match="k2_pos < 0"):
        AugmentedStateParams(k2_pos=1.0)
    with pytest.raises(ValueError, match="unknown nominal road"):
        AugmentedStateParams(nominal_road="mud")


def test_dwell_time_holds_the_gain_branch() -> None:
    p = SwitchedAdaptiveParams(dwell_time_s=0.005)
    obs = SwitchedAdaptiveObserver(p, RIG)
    obs.reset(0.5)  # starts on the + branch, no switch yet
    signs = [-1, -1, 1, 1, 1, 1, -1, -1, -1, -1, -1, -1, 1, 1]
    branches = [obs.step(0.5 * s, 0.0, 20.0, DT).gain_branch for s in signs]
    # step 0: first switch (no previous one); then each switch waits 5 ms after the last
    assert branches == [-1, -1, -1, -1, -1, 1, 1, 1, 1, 1, -1, -1, -1, -1]
    assert branches[:5] != [np.sign(s) for s in signs[:5]]


def test_freezes_below_the_minimum_speed() -> None:
    obs = SwitchedAdaptiveObserver(SwitchedAdaptiveParams(min_speed_mps=2.0), RIG)
    obs.reset(0.0)
    for k in range(50):
        running = obs.step(5.0 * math.sin(k / 5), 1e7, 10.0, DT)
    assert not running.frozen
    frozen = [obs.step(20.0, 1e8, 1.5, DT) for _ in range(20)]
    assert all(e.frozen for e in frozen)
    held = {(e.z1_hat, e.xbs_hat, e.theta_c, e.theta_d) for e in frozen}
    assert held == {(running.z1_hat, running.xbs_hat, running.theta_c, running.theta_d)}
    assert not obs.step(20.0, 0.0, 2.5, DT).frozen


# --- the discretisation against the continuous observer --------------------------------------


def test_matches_a_matrix_form_integration_of_the_slides_observer() -> None:
    """(3a)–(3c) written with numpy matrices and integrated by solve_ivp (rtol 1e-10), with the
    same piecewise-linear y and held u, against the RK4 step object over 400 periods (the
    projection box is opened: from θ₀ = (40, 10), ĉ passes through negative values here)."""
    road = ROADS["dry_asphalt"]
    sim = QuarterCarDrum(RefRig(drum="constant"), road, 20.0)
    rec = [sim.step(triangle(k * DT, 15.0, 50.0, 0.2)) for k in range(400)]
    wide = {"theta_c_min": -1e9, "theta_c_max": 1e9, "theta_d_min": -1e9, "theta_d_max": 1e9}
    p = SwitchedAdaptiveParams(lambda_dot="slides", gamma_normalisation_s4_per_m2=0.0, **wide)
    obs = SwitchedAdaptiveObserver(p, RIG)
    obs.reset(0.0)
    branches = [obs.step(s.z1_mps2, s.pressure_rate_papers, s.vx_mps, DT).gain_branch for s in rec]

    a, b = RIG.a_mps2, RIG.b_mps2_per_pa
    gamma = np.array(p.gamma)
    C = np.array([[1.0, 0.0]])
    Bm = np.array([-b, 0.0])
    ys = [0.0] + [s.z1_mps2 for s in rec]

    def rhs(t: float, x: np.ndarray, k: int) -> np.ndarray:
        w, th, ups = x[0:2], x[2:4], x[4:8].reshape(2, 2)
        y = ys[k] + (ys[k + 1] - ys[k]) * (t - k * DT) / DT
        v, u = rec[k].vx_mps, rec[k].pressure_rate_papers
        A = y / v * np.array([[0.0, -a], [0.0, 0.0]])
        Psi = np.array([[y * y / v, 0.0], [-b / a * u, y / v]])
        kk = (p.k1_pos, p.k2_pos) if branches[k] > 0 else (p.k1_neg, p.k2_neg)
        K = y / v * np.array([[kk[0]], [kk[1]]])
        err = y - (C @ w)[0]
        gain = K[:, 0] + (ups @ gamma @ ups.T @ C.T)[:, 0]
        dw = A @ w + Bm * u + Psi @ th + gain * err
        dth = (gamma @ ups.T @ C.T)[:, 0] * err
        dups = (A - K @ C) @ ups + Psi
        return np.concatenate([dw, dth, dups.ravel()])

    x = np.array([0.0, p.xbs0, p.theta0_c, p.theta0_d, 0.0, 0.0, 0.0, 0.0])
    for k in range(len(rec)):
        sol = solve_ivp(rhs, (k * DT, (k + 1) * DT), x, args=(k,), rtol=1e-10, atol=1e-12)
        x = sol.y[:, -1]
    # RK4 with h·ρ ≤ 1: measured agreement 6e-6 relative after 0.4 s
    assert np.allclose(obs.w_hat, x[0:2], rtol=5e-5)
    assert np.allclose([obs.last.theta_c, obs.last.theta_d], x[2:4], rtol=5e-5)
    assert np.allclose(np.array(obs.upsilon).ravel(), x[4:8], rtol=5e-5, atol=1e-6)


def test_missing_measurement_propagates_the_model() -> None:
    """z1 None: no innovation, ŵ follows A(ŵ1) ŵ + B u + Ψ(ŵ1, u) θ̂ (checked by solve_ivp)."""
    p = SwitchedAdaptiveParams()
    obs = SwitchedAdaptiveObserver(p, RIG)
    obs.reset(-8.0)
    a, b, v, u = RIG.a_mps2, RIG.b_mps2_per_pa, 15.0, 2.0e7
    c, d = p.theta0_c, p.theta0_d

    def model(_t: float, w: np.ndarray) -> list[float]:
        s = w[0] / v
        return [-a * s * w[1] - b * u + w[0] * s * c, -b / a * u * c + s * d]

    w0 = list(obs.w_hat)
    for _ in range(20):
        est = obs.step(None, u, v, DT)
    ref = solve_ivp(model, (0.0, 20 * DT), w0, rtol=1e-11, atol=1e-11).y[:, -1]
    assert obs.w_hat == pytest.approx(tuple(ref), rel=1e-5)  # RK4 at h = 1 ms: 2e-6
    assert (est.theta_c, est.theta_d) == (c, d)  # no adaptation without a measurement


def test_survives_outliers_and_restarts_on_numerical_failure() -> None:
    """One implausible z1 sample (an estimator glitch) leaves the estimate bounded and it
    re-converges; a non-finite state restarts the observer instead of propagating NaN."""
    road = ROADS["dry_asphalt"]
    sim = QuarterCarDrum(RefRig(drum="constant"), road, 20.0)
    obs = SwitchedAdaptiveObserver(SwitchedAdaptiveParams(), RIG)
    obs.reset(0.0)
    high = peak_pressure_bar(road)
    errors = []
    for k in range(3000):
        s = sim.step(triangle(k * DT, 0.3 * high, 0.97 * high, 0.3))
        z1 = s.z1_mps2 - 200.0 if k == 1500 else s.z1_mps2
        est = obs.step(z1, s.pressure_rate_papers, s.vx_mps, DT)
        errors.append(est.xbs_hat - s.xbs)
    assert max(abs(e) for e in errors[1500:]) < 60.0  # measured 43 (1e7 without normalising)
    assert rms(errors[2300:]) < 0.05  # re-converged within 0.8 s (measured 0.03)
    assert obs.restarts == 0
    with np.errstate(over="ignore", invalid="ignore"):
        est = obs.step(1e200, 0.0, 20.0, DT)  # overflows the state
    assert obs.restarts == 1 and math.isfinite(est.xbs_hat)


# --- convergence on noise-free open-loop runs (model 1a–1b exact) ---------------------------


def test_converges_on_dry_asphalt_and_identifies_theta() -> None:
    road = ROADS["dry_asphalt"]
    rows = open_loop(road, [SwitchedAdaptiveObserver(SwitchedAdaptiveParams(), RIG)], 3.0)
    c, d = theta_true(road)
    last = [(s, e[0]) for s, e in rows[2000:]]
    xbs_err = [e.xbs_hat - s.xbs for s, e in last]
    z1_err = [e.z1_hat - s.z1_mps2 for s, e in last]
    # measured: RMS 0.019, max 0.050 (XBS spans 4..27 here); ẑ1 RMS 0.01 m/s²
    assert rms(xbs_err) < 0.04 and max(map(abs, xbs_err)) < 0.1
    assert rms(z1_err) < 0.05
    # the transformed state w2 converges too (slides' figure "real vs estimated states")
    w2_true = [w_from_z(s.z1_mps2, s.xbs, c, RIG.a_mps2)[1] for s, _ in last]
    w2_hat = [w_from_z(e.z1_hat, e.xbs_hat, e.theta_c, RIG.a_mps2)[1] for _, e in last]
    assert rms(np.subtract(w2_hat, w2_true)) < 0.04
    assert np.std(w2_true) > 1.0  # the run does excite w2
    final = rows[-1][1][0]
    # measured: ĉ = 23.88 (true 23.99), d̂ = 13.78 (true 12.47), from (40, 10). d is weakly
    # identifiable and still drifts towards the truth (13.58 at 6 s); with the box open it is
    # 14.28. The 12.55 measured before came from the projection clamping θ̂ alone on its bound
    # hit at the start, which broke Zhang's cancellation (see the kernel's projection).
    assert final.theta_c == pytest.approx(c, rel=0.01)
    assert final.theta_d == pytest.approx(d, rel=0.12)


@pytest.mark.parametrize("name", ["wet_asphalt", "dry_cobblestone"])
def test_converges_on_other_roads_where_the_baseline_is_biased(name: str) -> None:
    road = ROADS[name]
    sa = SwitchedAdaptiveObserver(SwitchedAdaptiveParams(), RIG)
    base = AugmentedStateObserver(AugmentedStateParams(nominal_road="dry_asphalt"), RIG)
    rows = open_loop(road, [sa, base], 3.0)
    err_sa = [e[0].xbs_hat - s.xbs for s, e in rows[2000:]]
    err_base = [e[1].xbs_hat - s.xbs for s, e in rows[2000:]]
    # measured: adaptive 0.017 / 0.007, baseline 1.58 / 2.76
    assert rms(err_sa) < 0.04
    assert rms(err_base) > 0.5
    assert rms(err_base) > 20 * rms(err_sa)
    c, _ = theta_true(road)
    # ĉ is identified (wet 33.5 for 33.8, cobblestone 7.3 for 6.46); d̂ is weakly excited by
    # ramps of this size (docs/estimators_xbs.md) and is not checked here
    assert rows[-1][1][0].theta_c == pytest.approx(c, rel=0.15)


def test_baseline_is_unbiased_on_its_nominal_road() -> None:
    road = ROADS["dry_asphalt"]
    base = AugmentedStateObserver(AugmentedStateParams(nominal_road="dry_asphalt"), RIG)
    rows = open_loop(road, [base], 2.5)
    assert rms([e[0].xbs_hat - s.xbs for s, e in rows[1500:]]) < 0.04  # measured 0.013
    assert {(e[0].theta_c, e[0].theta_d) for _, e in rows} == {theta_true(road)}
    with pytest.raises(ValueError, match="fixed"):
        base.reset(0.0, (30.0, 5.0))


def test_reconverges_after_a_mu_jump() -> None:
    """Dry → wet asphalt at 1.5 s, ramps sized for the wet road: θ̂ and the XBS follow."""
    dry, wet = ROADS["dry_asphalt"], ROADS["wet_asphalt"]
    sa = SwitchedAdaptiveObserver(SwitchedAdaptiveParams(), RIG)
    base = AugmentedStateObserver(AugmentedStateParams(nominal_road="dry_asphalt"), RIG)
    rows = open_loop(dry, [sa, base], 3.0, changes=((1.5, wet),))
    t = np.array([s.t_s for s, _ in rows])
    err_sa = np.array([e[0].xbs_hat - s.xbs for s, e in rows])
    err_base = np.array([e[1].xbs_hat - s.xbs for s, e in rows])
    late = t > 2.2
    # measured: adaptive 0.12 after 0.7 s, baseline 1.46 (biased by its dry θ)
    assert rms(err_sa[late]) < 0.25
    assert rms(err_base[late]) > 4 * rms(err_sa[late])
    assert rows[-1][1][0].theta_c == pytest.approx(theta_true(wet)[0], rel=0.05)


def test_observer_on_the_plant_truth() -> None:
    """The joint chain's observer on the real plant (quantised pressure sensor, no noise)."""
    from hil_bench.estimators.xbs_model import PressureRateFilter, z1_true
    from hil_bench.plant.plant import Plant
    from hil_bench.plant.presets import plant_params_from_dict, rig_preset

    rig = rig_preset("tudelft")
    rig["drum"].update({"mode": "speed_profile", "profile_mps": [[0.0, 20.0]]})
    rig["sensors"] = {"pressure_noise_std_bar": 0.0, "drum_speed_noise_std_mps": 0.0}
    road = tyre.ROAD_PRESETS["dry_asphalt"]
    plant = Plant(plant_params_from_dict(rig, tyre.RoadSchedule(road)))
    obs = SwitchedAdaptiveObserver(SwitchedAdaptiveParams(), RIG)
    obs.reset(0.0)
    rate = PressureRateFilter()
    high = tyre.peak_mu(road) * 0.30 * 3000.0 / 20.0
    errors = []
    for k in range(2500):
        frame, truth = plant.step(triangle(k * DT, 0.3 * high, 0.97 * high, 0.3))
        u = rate.step(frame.pressure.pressure_bar * 1e5, DT)
        z1 = z1_true(0.30, truth.alpha_radps2, truth.ax_mps2)
        est = obs.step(z1, u, frame.drum_speed.speed_mps, DT)
        if k >= 1500:
            errors.append(est.xbs_hat - truth.xbs)
    assert rms(errors) < 0.06  # measured 0.021


def test_resolve_road_accepts_presets_and_coefficients() -> None:
    assert resolve_road("snow") is tyre.ROAD_PRESETS["snow"]
    custom = Road(1.0, 20.0, 0.4)
    assert resolve_road(custom) is custom
    assert AugmentedStateParams(nominal_road=custom).theta_nominal == (20.0, 8.0)


# --- persistency of excitation ----------------------------------------------------------------


def test_excitation_monitor_window_and_eigenvalues() -> None:
    rng = np.random.default_rng(3)
    mon = ExcitationMonitor(ExcitationParams(window_s=0.05, period_s=DT))
    psis = [rng.normal(size=(2, 2)) for _ in range(120)]
    for k, psi in enumerate(psis):
        mon.push(tuple(map(tuple, psi)))
        window = psis[max(0, k - 49) : k + 1]
        M = sum(p.T @ p for p in window) * DT
        assert np.allclose(mon.matrix(), M, rtol=1e-12)
        assert np.allclose(mon.eigenvalues(), np.linalg.eigvalsh(M), rtol=1e-9, atol=1e-15)
        assert mon.full == (k >= 49)
    # a constant rank-one Ψ is not exciting: λ_min = 0, λ_max = T·|Ψ|²
    mon.reset()
    for _ in range(50):
        mon.push(((1.0, 0.0), (2.0, 0.0)))
    lo, hi = mon.eigenvalues()
    assert lo == pytest.approx(0.0, abs=1e-15) and hi == pytest.approx(0.05 * 5.0)
    with pytest.raises(ValueError):
        ExcitationParams(window_s=1e-4, period_s=1e-3)


def test_excitation_during_ramps_is_persistent() -> None:
    """Ψ of the observer over 0.3 s windows (one ramp cycle): λ_min stays away from zero."""
    road = ROADS["dry_asphalt"]
    obs = SwitchedAdaptiveObserver(SwitchedAdaptiveParams(), RIG)
    mon = ExcitationMonitor(ExcitationParams(window_s=0.3, period_s=DT))
    sim = QuarterCarDrum(RefRig(drum="constant"), road, 20.0)
    obs.reset(0.0)
    lows = []
    for k in range(1500):
        s = sim.step(triangle(k * DT, 15.0, 50.0, 0.3))
        obs.step(s.z1_mps2, s.pressure_rate_papers, s.vx_mps, DT)
        mon.push(obs.psi)
        if k > 400:
            lows.append(mon.eigenvalues()[0])
    assert min(lows) > 1e-3


# --- the range of the reported XBS -----------------------------------------------------------


def test_xbs_range_contains_every_road_preset() -> None:
    """[xbs_min, xbs_max] holds dμ/dλ of every preset over all slips (the plant's tyre)."""
    p = SwitchedAdaptiveParams()
    slips = np.linspace(-1.0, 1.0, 4001)
    for name, road in tyre.ROAD_PRESETS.items():
        values = [tyre.xbs(float(s), road) for s in slips]
        assert p.xbs_min <= min(values) and max(values) <= p.xbs_max, name
    assert AugmentedStateParams().xbs_min == p.xbs_min  # the baseline shares the range


def test_reported_xbs_is_clamped_but_the_state_is_not() -> None:
    """An estimate beyond the range is reported at its bound; ŵ keeps its own value (projecting
    ŵ2 made the wet → dry μ-jump worse), so the observer's dynamics are those of (3)."""
    obs = SwitchedAdaptiveObserver(SwitchedAdaptiveParams(xbs0=45.0), RIG)
    assert obs.last.xbs_hat == 31.0
    w1, w2 = obs.w_hat
    assert w2 - obs.last.theta_c / RIG.a_mps2 * w1 == pytest.approx(45.0)
    est = obs.step(0.0, 0.0, 20.0, DT)  # y = ŵ1 = 0: nothing moves
    assert est.xbs_hat == 31.0 and obs.restarts == 0
    low = SwitchedAdaptiveObserver(SwitchedAdaptiveParams(xbs0=-5.0, xbs_min=-2.0), RIG)
    assert low.last.xbs_hat == -2.0
    with pytest.raises(ValueError, match="xbs_min < xbs_max"):
        SwitchedAdaptiveParams(xbs_min=3.0, xbs_max=2.0)


def test_a_diverged_estimate_restarts_the_observer_and_keeps_theta() -> None:
    """|ẑ2| ≥ 1e3 before the clamp is a divergence: restart, as on a non-finite state (the clamp
    would hide it from the ECU's plausibility guard). ŵ restarts from the measurement, θ̂ —
    bounded by its box, not what diverged — is kept."""
    obs = SwitchedAdaptiveObserver(SwitchedAdaptiveParams(), RIG)
    obs.reset(0.0, theta0=(90.0, 6.0))
    obs._x[1] = 5e3  # ŵ2 far beyond any tyre
    est = obs.step(1.0, 0.0, 20.0, DT)
    assert obs.restarts == 1 and not est.valid
    assert est.xbs_hat == pytest.approx(SwitchedAdaptiveParams().xbs0)
    assert est.z1_hat == 1.0 and (est.theta_c, est.theta_d) == pytest.approx((90.0, 6.0), abs=1e-2)
    with np.errstate(over="ignore", invalid="ignore"):
        est = obs.step(1e200, 0.0, 20.0, DT)  # a non-finite state: the same restart
    assert obs.restarts == 2 and (est.theta_c, est.theta_d) == pytest.approx((90.0, 6.0), abs=1e-2)
