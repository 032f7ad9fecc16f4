"""The model-aided wheel-speed method (``estimators/model_aided``) against independent references:
scipy's ODE solver for the wheel and its prediction, analytic edges (``test_wheel_speed_synth``)
for the measurements."""

from __future__ import annotations

import math
import types

import numpy as np
import pytest
import test_wheel_speed_synth as synth  # analytic edges (pytest puts this folder on sys.path)
from scipy.integrate import solve_ivp

from hil_bench.estimators import model_aided
from hil_bench.estimators.wheel_speed import WheelSpeedEstimator, WheelSpeedParams
from hil_bench.messages import EncoderEdge

R, INERTIA, LOAD, GAIN_NM_PER_BAR = 0.3, 1.2, 3000.0, 20.0
DRY = (1.2801, 23.99, 0.52)  # Burckhardt c1, c2, c3 (DESIGN §2)


def params(**kw: object) -> WheelSpeedParams:
    return WheelSpeedParams(method="model_aided", **kw)  # type: ignore[arg-type]


def _mu(slip: float) -> float:
    """μ(λ) in braking (λ ≤ 0), DESIGN §2; written here apart from hil_bench.plant."""
    c1, c2, c3 = DRY
    kappa = max(-slip, 0.0)
    return -(c1 * (1.0 - math.exp(-c2 * kappa)) - c3 * kappa)


def braked_wheel(vx: float, pressure_bar, t_end: float) -> synth.Motion:
    """A wheel braked against a drum at constant v_x, integrated by scipy (rtol 1e-11)."""

    def rhs(t: float, y: np.ndarray) -> list[float]:
        slip = (R * y[1] - vx) / vx
        alpha = (-R * _mu(slip) * LOAD - GAIN_NM_PER_BAR * pressure_bar(t)) / INERTIA
        return [y[1], alpha]

    sol = solve_ivp(rhs, (0.0, t_end), [0.0, vx / R], method="DOP853", rtol=1e-11,
                    atol=1e-12, dense_output=True, max_step=2e-4)  # fmt: skip

    def alpha(t: float) -> float:
        return rhs(t, sol.sol(t))[1]

    return synth.Motion(lambda t: float(sol.sol(t)[0]), lambda t: float(sol.sol(t)[1]), alpha)


def abs_like_pressure(t: float) -> float:
    """30 ± 30 bar at 6 Hz from 0.3 s: ABS-like slip cycles (as the wheel-speed bench's)."""
    return 0.0 if t < 0.3 else 30.0 * (1.0 - math.cos(2.0 * math.pi * 6.0 * (t - 0.3)))


def drive(est: WheelSpeedEstimator, motion: synth.Motion, t_end: float, f, vx: float,
          pressure_bar=lambda t: 0.0, tick_offset: int = 0, count0: int = 0):  # fmt: skip
    """Period by period, the ECU's order: inputs at the period's end, its edges, the estimate."""
    edges = synth.edge_times(motion, t_end, est.params.edges_per_rev, f)
    enc = synth.to_encoder_edges(edges, count0, tick_offset)
    times, out = [], []
    periods = synth.periods(enc, [e.ticks for e in edges], t_end, tick_offset=tick_offset)
    for t_s, batch in periods:
        t_plant = t_s - tick_offset * 1e-6
        est.set_inputs(pressure_bar(t_plant) * 1e5, vx, 0.0)
        est.push_edges(batch)
        out.append(est.estimate(t_s))
        times.append(t_plant)
    return np.array(times), synth.columns(out)


def rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(x * x)))


def test_prediction_matches_an_ode_solver_and_its_covariance_the_flow_jacobian() -> None:
    """predict() integrates θ̇ = ω, ω̇ = g − u_b, ġ = −k z2 λ̇ (module docstring) like DOP853,
    also over a stiff slip mode (many sub-steps), and carries P with the flow's Jacobian."""
    k = R * LOAD / INERTIA
    vx, vx_dot, u0, du = 6.0, -8.0, 900.0, 5.0e4  # du: the actuator's 3000 bar/s
    x0 = np.array([1.0, 18.0, 850.0, 25.0, 0.0, 0.0])

    cz, dz = 24.0, 12.5  # ż2 = (c z2 + d) λ̇, dry asphalt's c2 and c2·c3

    def rhs(t: float, y: np.ndarray) -> list[float]:
        alpha = y[2] - (u0 + du * t)
        slip_rate = (R * alpha - R * y[1] * vx_dot / vx) / vx
        return [y[1], alpha, -k * y[3] * slip_rate, (cz * y[3] + dz) * slip_rate]

    dt = 2.0e-3  # slip-mode rate k z2 R / v_x ≈ 940 /s: 4 sub-steps
    dt_p = dt  # the covariance over the same 4 sub-steps
    ref = solve_ivp(rhs, (0.0, dt), x0[:4], method="DOP853", rtol=1e-12, atol=1e-12).y[:, -1]
    q = np.zeros(6)

    def flow(x: np.ndarray, step: float = dt) -> np.ndarray:
        x = x.copy()
        model_aided.predict(x, np.zeros((6, 6)), step, u0, du, vx, vx_dot, R, k, cz, dz, q)
        return x

    assert flow(x0)[:4] == pytest.approx(ref, rel=1e-4)  # RK4 at h·rate ≤ 0.5
    # covariance: P(dt) ≈ J P0 Jᵀ with J the finite-difference Jacobian of the flow
    rng = np.random.default_rng(3)
    a = rng.normal(size=(6, 6)) * np.array([1e-4, 0.1, 5.0, 1.0, 1e-4, 1e-4])
    p0 = a @ a.T
    jac = np.empty((6, 6))
    for i in range(6):
        h = 1e-6 * max(1.0, abs(x0[i]))
        e = np.zeros(6)
        e[i] = h
        jac[:, i] = (flow(x0 + e, dt_p) - flow(x0 - e, dt_p)) / (2 * h)
    p = p0.copy()
    model_aided.predict(x0.copy(), p, dt_p, u0, du, vx, vx_dot, R, k, cz, dz, q)
    expected = jac @ p0 @ jac.T
    scale = np.sqrt(np.outer(np.diag(expected), np.diag(expected)))
    assert np.max(np.abs(p - expected) / scale) < 0.03


def test_constant_speed_alpha_error_far_below_raw() -> None:
    """No brake, constant speed, 1/rev eccentricity and pitch errors: α stays near 0."""
    omega = 32.0 / R
    motion = synth.polynomial_motion(omega)
    f = synth.eccentric_error(1.5e-3, 0.3, 5e-5)
    t, c = drive(WheelSpeedEstimator(params()), motion, 3.0, f, vx=32.0)
    after = t > 1.0
    raw, est = rms(c["alpha_raw_radps2"][after]), rms(c["alpha_radps2"][after])
    assert 20 * math.log10(raw / est) >= 20.0, (raw, est)
    assert rms(c["omega_radps"][after] - omega) < 0.6 * rms(c["omega_raw_radps"][after] - omega)


def test_braked_wheel_acceleration_follows_the_ode_without_lag() -> None:
    """ABS-like braking: α̂ tracks the ODE's α far better than the fit, and not by a lag."""
    motion = braked_wheel(20.0, abs_like_pressure, 1.6)
    f = synth.eccentric_error(1.5e-3, 0.3, 5e-5)
    t, c = drive(WheelSpeedEstimator(params()), motion, 1.6, f, 20.0, abs_like_pressure)
    truth = np.array([motion.alpha(x) for x in t])
    window = t > 0.5
    err = c["alpha_radps2"][window] - truth[window]
    err_raw = c["alpha_raw_radps2"][window] - truth[window]
    # measured: 36 vs 110 rad/s² (the errors sit at the onsets of deep slip, where the XBS
    # random walk lags the tyre curve)
    assert rms(err) < 0.4 * rms(err_raw), (rms(err), rms(err_raw))
    assert rms(err) < 0.35 * rms(truth[window]), (rms(err), rms(truth[window]))
    est, ref = c["alpha_radps2"][window], truth[window]
    shifted = [rms(est[s:] - ref[: len(ref) - s]) for s in range(6)]
    # no lag to speak of: the best time shift (measured: 2 ms) removes < 15 % of the error
    assert min(shifted) > 0.85 * shifted[0], shifted


def test_the_measured_pressure_is_what_makes_it_work() -> None:
    """The same run without the pressure input is much worse: the model uses its input."""
    motion = braked_wheel(20.0, abs_like_pressure, 1.6)
    errors = []
    for given in (abs_like_pressure, lambda t: 0.0):
        est = WheelSpeedEstimator(params())
        t, c = drive(est, motion, 1.6, synth.no_error, 20.0, given)
        truth = np.array([motion.alpha(x) for x in t])
        errors.append(rms((c["alpha_radps2"] - truth)[t > 0.5]))
    assert errors[1] > 3 * errors[0], errors


def test_counter_and_timer_wrap_change_nothing() -> None:
    motion = synth.sinusoidal_speed(60.0, 8.0, 4.0)
    f = synth.eccentric_error(1.5e-3, 0.3, 5e-5)
    _, plain = drive(WheelSpeedEstimator(params()), motion, 1.0, f, vx=18.0)
    offset = (1 << 32) - 400_000  # the timer wraps 0.4 s into the run
    _, wrapped = drive(WheelSpeedEstimator(params()), motion, 1.0, f, 18.0,
                       tick_offset=offset, count0=65_500)  # fmt: skip
    for name in ("omega_radps", "alpha_radps2"):
        # the same to rounding (θ and the angle-error phase differ by whole revolutions/teeth)
        assert wrapped[name] == pytest.approx(plain[name], rel=1e-6, abs=1e-3)


def test_a_long_gap_decays_to_no_motion() -> None:
    """Edges stop at 0.5 s: the estimate becomes a decaying bound, then rest (ω = α = 0)."""
    est = WheelSpeedEstimator(params())
    omega = 50.0
    edges = [e for e in synth.edge_times(synth.polynomial_motion(omega), 0.5, 60)]
    enc = synth.to_encoder_edges(edges)
    out = []
    for t_s, batch in synth.periods(enc, [e.ticks for e in edges], 0.8):
        est.set_inputs(0.0, omega * R, 0.0)
        est.push_edges(batch)
        out.append((t_s, est.estimate(t_s)))
    before = [w for t, w in out if 0.3 < t < 0.5]
    assert all(abs(w.omega_radps - omega) < 0.1 for w in before)
    gap = [w for t, w in out if 0.52 < t < 0.59]  # the last edge came at 0.4985 s
    assert all(w.omega_radps < omega and not w.valid for w in gap)
    assert [w.omega_radps for w in gap] == sorted((w.omega_radps for w in gap), reverse=True)
    rest = [w for t, w in out if t > 0.6]
    assert rest and all(w.omega_radps == w.alpha_radps2 == 0.0 and not w.moving for w in rest)


def test_standstill_then_motion_restarts_from_the_fit() -> None:
    """At rest the filter reports rest; when the wheel turns again it starts afresh."""
    est = WheelSpeedEstimator(params())
    est.set_inputs(0.0, 0.0, 0.0)
    for k in range(1, 200):
        w = est.estimate(k * 1e-3)
        assert w.omega_radps == 0.0 and w.alpha_radps2 == 0.0
    omega = 40.0
    motion = synth.polynomial_motion(omega)
    edges = [e for e in synth.edge_times(motion, 1.0, 60) if e.t_s > 0.2]
    enc = synth.to_encoder_edges(edges)
    last = None
    for t_s, batch in synth.periods(enc, [e.ticks for e in edges], 1.0):
        if t_s <= 0.2:
            continue
        est.set_inputs(0.0, omega * R, 0.0)
        est.push_edges(batch)
        last = est.estimate(t_s)
    assert last is not None and last.valid and abs(last.omega_radps - omega) < 0.05


def _missed_edge_run(
    missing: bool, omega: float = 32.0 / R
) -> tuple[np.ndarray, np.ndarray, WheelSpeedEstimator]:
    motion = synth.polynomial_motion(omega)
    edges = synth.edge_times(motion, 2.0, 60, synth.eccentric_error(1.5e-3, 0.3, 5e-5))
    enc = synth.to_encoder_edges(edges)
    kept, ticks, shift = [], [], 0
    for e, edge in zip(enc, edges, strict=True):
        if missing and 1.0 <= edge.t_s < 1.2 and e.count % 60 == 17:
            shift -= 1  # the edge never comes
            continue
        kept.append(EncoderEdge(e.t_ticks, (e.count + shift) % (1 << 16)))
        ticks.append(edge.ticks)
    est = WheelSpeedEstimator(params())
    times, alpha = [], []
    for t_s, batch in synth.periods(kept, ticks, 2.0):
        est.set_inputs(0.0, 32.0, 0.0)
        est.push_edges(batch)
        times.append(t_s)
        alpha.append(est.estimate(t_s).alpha_radps2)  # truth: 0
    return np.array(times), np.array(alpha), est


def test_missed_edges_relock_and_the_filter_stays_on_its_angle() -> None:
    t, clean, _ = _missed_edge_run(False)
    t, err, est = _missed_edge_run(True)
    assert est.relocks >= 3 and est.lock_losses == 0
    after = t > 1.5
    assert rms(err[after]) < 1.5 * rms(clean[after]) + 0.2
    assert np.isfinite(err).all()


def test_missed_edges_below_the_sequencers_check_speed_are_found_by_the_filter() -> None:
    """At 20 rad/s the edge sequencer trusts the counter (its ratio test starts at 25 rad/s),
    so a missing edge reaches the filter as the next index: the filter finds that its
    predicted angle lies a whole pitch beyond that edge — more than the wheel can fall behind
    in one pitch time (½ D τ², D ≈ 2|g| + 100 rad/s² ≈ 100 here, τ ≈ 5 ms: 1.3 mrad against a
    pitch of 105 mrad) — assigns it the next tooth, and keeps running on its angle (issue 14;
    before, each such edge was an innovation beyond 0.45 pitch: the filter was lost and
    restarted). The no-pulse bound moves on as well, so α̂ does not dive in the gap."""
    omega = 20.0
    t, clean, _ = _missed_edge_run(False, omega)
    t, err, est = _missed_edge_run(True, omega)
    model = est._model
    assert model is not None and model.running
    n_missing = 4  # 1.0 … 1.2 s at 20 rad/s: 0.64 revolutions per 0.2 s ⇒ tooth 17 comes ≤ once
    assert 1 <= model.skipped <= n_missing and est.lock_losses == 0
    after = t > 1.5
    assert rms(err[after]) < 1.5 * rms(clean[after]) + 0.2
    gap = (t >= 1.0) & (t < 1.3)
    assert np.abs(err[gap]).max() < 20.0, np.abs(err[gap]).max()  # no dive towards −ω/τ


def test_both_edges_with_a_duty_cycle_error_and_tilt() -> None:
    """Both edges counted, 5 % pulse-width error, 1/rev and 2/rev errors: the filter's angle
    error model (harmonics and the duty-cycle state) keeps α far below raw."""
    omega = 25.0 / R
    motion = synth.polynomial_motion(omega)
    ecc = synth.eccentric_error(4e-3, 0.3, 2e-4, pulse_width=0.05)

    def f(j: int, edges_per_rev: int) -> float:
        phi = 2.0 * math.pi * (j % edges_per_rev) / edges_per_rev
        return ecc(j, edges_per_rev) + 1.5e-3 * math.sin(2 * phi + 1.1)

    t, c = drive(WheelSpeedEstimator(params(edges="both")), motion, 3.0, f, vx=25.0)
    after = t > 1.5
    raw, est = rms(c["alpha_raw_radps2"][after]), rms(c["alpha_radps2"][after])
    assert est < 0.1 * raw, (raw, est)


def test_the_kernel_is_compiled_with_a_cache() -> None:
    """numba compiles the kernel once per machine (cache=True): later processes load it."""
    for kernel in (model_aided.predict, model_aided.edge_step, model_aided.bound_step):
        assert kernel._cache is not None and type(kernel._cache).__name__ == "FunctionCache"
    for kernel in (model_aided.edge_kernel, model_aided.advance_kernel, model_aided.healthy):
        assert kernel._cache is not None and type(kernel._cache).__name__ == "FunctionCache"


# -- the per-call kernels against the previous implementation (issue 10.3) ------------------


def _legacy_healthy(f: model_aided.ModelAidedFilter) -> bool:
    """ModelAidedFilter._healthy as it was (main @ f5bd032): numpy on the state."""
    x = f._x
    return (
        bool(np.isfinite(x).all())
        and x[model_aided.OMEGA] >= 0.0
        and abs(x[model_aided.TYRE]) < f._tyre_bound
        and f._p[model_aided.OMEGA, model_aided.OMEGA] < 1e6
    )


def _legacy_edge(f: model_aided.ModelAidedFilter, t_s: float, index: int) -> bool:
    """ModelAidedFilter.edge as it was before the per-call kernels (with issue 14's missed-edge
    handling): edge_step with every constant an argument, then the health check in Python."""
    if f._t_s is None:
        return False
    index += f.skipped
    dt = t_s - f._t_s
    u_b, du_b = f._brake_term(f._t_s)
    innovation, sigma, skipped = model_aided.edge_step(
        f._x, f._p, dt, index * f._pitch, f._parity(index), f.params.angle_harmonics, u_b,
        du_b, f._vx, f._vx_dot, f._r, f._k, f._cz, f._dz, f._q, f._noise_var, f._pitch,
        f._shortfall(t_s),
    )  # fmt: skip
    if dt > 0.0:
        f._t_s = t_s
        f._t_edge = t_s
    f.skipped += skipped
    f._index = index + skipped
    f.last_innovation = innovation / sigma
    if not _legacy_healthy(f) or abs(innovation) > f._lost:
        f.stop()
        return False
    return True


def _legacy_advance(f: model_aided.ModelAidedFilter, t_s: float) -> tuple[float, float] | None:
    """ModelAidedFilter.advance as it was."""
    period_s = t_s - f._t_ctrl if f._t_ctrl is not None and t_s > f._t_ctrl else f._period_s
    result = None
    if f._t_s is not None:
        dt = t_s - f._t_s
        if dt > 0.0:
            u_b, du_b = f._brake_term(f._t_s)
            nxt = f._index + 1
            model_aided.bound_step(
                f._x, f._p, dt, nxt * f._pitch, f._parity(nxt), f.params.angle_harmonics,
                u_b, du_b, f._vx, f._vx_dot, f._r, f._k, f._cz, f._dz, f._q, f._noise_var,
                f._bound_var, f._pitch, f._shortfall(t_s),
            )  # fmt: skip
            f._t_s = t_s
        if _legacy_healthy(f):
            result = float(f._x[model_aided.OMEGA]), float(f._x[model_aided.TYRE]) - f._u_next
        else:
            f.stop()
    f._t_ctrl, f._period_s, f._u_prev = t_s, period_s, f._u_next
    return result


@pytest.mark.parametrize("both_edges", [False, True])
def test_filter_steps_are_the_previous_implementations_bit_for_bit(both_edges: bool) -> None:
    """An ABS-like braked wheel through two filters, one with ``edge`` and ``advance`` as they
    were: every output and the state are equal exactly, period by period. Every 150th edge
    carries the next edge's index, a pitch off: the filter is lost there and is restarted from
    the motion (both alike), so the divergence path is compared too."""
    n_e = 120 if both_edges else 60
    motion = braked_wheel(20.0, abs_like_pressure, 1.2)
    edges = synth.edge_times(motion, 1.2, n_e, synth.eccentric_error(1.5e-3, 0.3, 5e-5))
    pa = model_aided.ModelAidedParams(R, INERTIA, LOAD, GAIN_NM_PER_BAR * 1e-5, n_e, both_edges)
    runs = []
    for legacy in (False, True):
        f = model_aided.ModelAidedFilter(pa)
        edge = types.MethodType(_legacy_edge, f) if legacy else f.edge
        advance = types.MethodType(_legacy_advance, f) if legacy else f.advance
        out, lost, k = [], 0, 0
        for step in range(1, 1201):
            t_ctrl = step * 1e-3
            f.set_inputs(abs_like_pressure(t_ctrl) * 1e5, 20.0, 0.0)
            while k < len(edges) and edges[k].t_s < t_ctrl:
                e = edges[k]
                index = e.j + 1 if k % 150 == 149 else e.j
                k += 1
                t_edge = e.ticks * 1e-6
                if not f.running:
                    f.start(t_edge, index, motion.omega(t_edge), motion.alpha(t_edge))
                elif not edge(t_edge, index):
                    lost += 1
                out.append(f.last_innovation)
            out.append(advance(t_ctrl))
            out.append(f.state.tobytes())
        runs.append((out, lost))
    (new, new_lost), (old, old_lost) = runs
    assert new_lost == old_lost >= 3
    assert new == old  # exact: floats, states as bytes
