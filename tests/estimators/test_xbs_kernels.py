"""The per-period kernels of the XBS observers: against the previous implementation (bit for
bit), the numba path against the plain-Python path (bit for bit), and analytic solutions."""

from __future__ import annotations

import importlib.util
import math

import numpy as np
import pytest
from scipy.linalg import expm

from hil_bench.estimators import xbs_kernels
from hil_bench.estimators.augmented_state import AugmentedStateObserver, AugmentedStateParams
from hil_bench.estimators.switched_adaptive import (
    SwitchedAdaptiveObserver,
    SwitchedAdaptiveParams,
)
from hil_bench.estimators.xbs_model import XbsRig

RIG = XbsRig.from_bar(0.30, 1.2, 3000.0, 20.0)
DT = 1e-3
#: the valid range off, so the observers adapt everywhere, as the previous implementation did;
#: the reported XBS unclamped (the previous implementation had no range)
UNCLAMPED = {"xbs_min": -1e9, "xbs_max": 1e9}
#: ... and the θ box open: the previous implementation's projection clamped θ̂ alone, the
#: kernels move ŵ along (test_projection_keeps_zhangs_cancellation)
ALWAYS = {
    "valid_min_speed_mps": 0.0,
    **UNCLAMPED,
    "theta_c_min": -1e6,
    "theta_c_max": 1e6,
    "theta_d_min": -1e6,
    "theta_d_max": 1e6,
}


class LegacyObserver:
    """The observer as it was before the kernels (main @ 2dd1388), ported verbatim in its
    arithmetic: lists, a right-hand side per RK4 stage, RK4 sub-steps with h·ρ ≤ 1."""

    def __init__(self, p: SwitchedAdaptiveParams, rig: XbsRig, adapt: bool = True) -> None:
        self.p, self.adapt = p, adapt
        self.a, self.b = rig.a_mps2, rig.b_mps2_per_pa
        g11, g22, g12 = p.gamma_cc_s3_per_m2, p.gamma_dd_s3_per_m2, p.gamma_cd_s3_per_m2
        self.gamma = ((g11, g12), (g12, g22))
        self.gamma_max = (g11 + g22) / 2 + math.hypot((g11 - g22) / 2, g12)
        disc = p.k1_pos * p.k1_pos + 4.0 * self.a * p.k2_pos
        self.rho_m = (
            (abs(p.k1_pos) + math.sqrt(disc)) / 2.0 if disc >= 0 else math.sqrt(-self.a * p.k2_pos)
        )
        self.nu = p.gamma_normalisation_s4_per_m2
        c0, d0 = p.theta0_c, p.theta0_d
        self.state = [0.0, p.xbs0 + c0 / self.a * 0.0, c0, d0, 0.0, 0.0, 0.0, 0.0]
        self.y_prev, self.q_prev, self.v_prev = 0.0, 0.0, None
        self.branch, self.since = 1, math.inf

    def rhs(self, s, y, q, v, u, k1, k2, measured):
        w1, w2, c, d, u11, u12, u21, u22 = s
        if not measured:
            y = w1
        lam_dot = (y - q) / v
        if abs(lam_dot * v) < self.p.z1_deadzone_mps2:
            lam_dot = 0.0
            measured = False
        A = ((0.0, -self.a * lam_dot), (0.0, 0.0))
        B = (-self.b, 0.0)
        P = ((lam_dot * y, 0.0), (-self.b / self.a * u, lam_dot))
        K1, K2 = lam_dot * k1, lam_dot * k2
        e = y - w1 if measured else 0.0
        if self.adapt and measured:
            (g11, g12), (_, g22) = self.gamma
            if self.nu:
                m2 = 1.0 + self.nu * (u11 * u11 + u12 * u12)
                g11, g12, g22 = g11 / m2, g12 / m2, g22 / m2
            gt1 = g11 * u11 + g12 * u12
            gt2 = g12 * u11 + g22 * u12
            inj1 = u11 * gt1 + u12 * gt2
            inj2 = u21 * gt1 + u22 * gt2
            dc, dd = gt1 * e, gt2 * e
        else:
            inj1 = inj2 = dc = dd = 0.0
        dw1 = A[0][1] * w2 + B[0] * u + P[0][0] * c + P[0][1] * d + (K1 + inj1) * e
        dw2 = B[1] * u + P[1][0] * c + P[1][1] * d + (K2 + inj2) * e
        a12 = A[0][1]
        return [
            dw1,
            dw2,
            dc,
            dd,
            -K1 * u11 + a12 * u21 + P[0][0],
            -K1 * u12 + a12 * u22 + P[0][1],
            -K2 * u11 + P[1][0],
            -K2 * u12 + P[1][1],
        ]

    def rk4(self, s, t0, h, inputs):
        dt, y0, y1, q0, q1, v0, v1, u, k1, k2, measured = inputs

        def f(state, t):
            r = t / dt
            return self.rhs(
                state,
                y0 + (y1 - y0) * r,
                q0 + (q1 - q0) * r,
                v0 + (v1 - v0) * r,
                u,
                k1,
                k2,
                measured,
            )

        f1 = f(s, t0)
        f2 = f([x + h / 2 * k for x, k in zip(s, f1, strict=True)], t0 + h / 2)
        f3 = f([x + h / 2 * k for x, k in zip(s, f2, strict=True)], t0 + h / 2)
        f4 = f([x + h * k for x, k in zip(s, f3, strict=True)], t0 + h)
        return [
            x + h / 6 * (a + 2 * b + 2 * c + d)
            for x, a, b, c, d in zip(s, f1, f2, f3, f4, strict=True)
        ]

    def step(self, z1, u, vx, dt, slip, vx_dot):
        p = self.p
        q1 = slip * vx_dot
        y1, y0, q0 = z1, self.y_prev, self.q_prev
        v0 = self.v_prev if self.v_prev is not None else vx
        self.since += dt
        wanted = self.branch if y1 - q1 == 0 else (1 if y1 - q1 > 0 else -1)
        if wanted != self.branch and self.since >= p.dwell_time_s:
            self.branch, self.since = wanted, 0.0
        k1, k2 = (p.k1_pos, p.k2_pos) if self.branch > 0 else (p.k1_neg, p.k2_neg)
        inputs = (dt, y0, y1, q0, q1, v0, vx, u, k1, k2, True)
        rate_y = max(abs(y0 - q0), abs(y1 - q1)) / min(v0, vx) * self.rho_m
        state, t, n = self.state, 0.0, 0
        while t < dt:
            ups2 = state[4] ** 2 + state[5] ** 2
            rho = rate_y + (self.gamma_max * ups2 / (1.0 + self.nu * ups2) if self.adapt else 0.0)
            h = dt - t
            if rho * h > 1.0 and n < p.max_substeps - 1:
                h = 1.0 / rho
            state = self.rk4(state, t, h, inputs)
            if self.adapt:
                state[2] = min(p.theta_c_max, max(p.theta_c_min, state[2]))
                state[3] = min(p.theta_d_max, max(p.theta_d_min, state[3]))
            t = dt if h == dt - t else t + h
            n += 1
        self.state = state
        self.y_prev, self.q_prev, self.v_prev = y1, q1, vx
        w1, w2, c = state[:3]
        return w2 - c / self.a * w1


def abs_like_inputs(n: int = 1500, seed: int = 5):
    """(z1, u, v_x, λ, v̇_x) of an ABS-like cycle with noise: z1 swings ±30 m/s², v_x 25 → 8."""
    rng = np.random.default_rng(seed)
    t = np.arange(1, n + 1) * DT
    z1 = 30.0 * np.sin(2 * np.pi * 7 * t) + rng.normal(0, 2.0, n)
    u = 4e6 * np.cos(2 * np.pi * 7 * t)  # ±40 bar/ms
    vx = 25.0 - 11.0 * t
    slip = -0.05 - 0.04 * np.sin(2 * np.pi * 7 * t)
    vx_dot = np.full(n, -11.0)
    return [tuple(map(float, row)) for row in zip(z1, u, vx, slip, vx_dot, strict=True)]


def test_kernel_gives_the_previous_implementation_bit_for_bit() -> None:
    params = SwitchedAdaptiveParams(**ALWAYS)
    new = SwitchedAdaptiveObserver(params, RIG)
    old = LegacyObserver(params, RIG)
    for z1, u, vx, slip, vx_dot in abs_like_inputs():
        est = new.step(z1, u, vx, DT, slip, vx_dot)
        assert est.xbs_hat == old.step(z1, u, vx, DT, slip, vx_dot)
        assert (est.theta_c, est.theta_d) == (old.state[2], old.state[3])
    assert list(new.upsilon[0] + new.upsilon[1]) == old.state[4:]
    # the cycle exercised the sub-step control and the switching
    assert new.restarts == 0


def test_baseline_kernel_gives_the_previous_implementation_bit_for_bit() -> None:
    new = AugmentedStateObserver(AugmentedStateParams(nominal_road="wet_asphalt", **UNCLAMPED), RIG)
    c, d = new.baseline_params.theta_nominal
    params = SwitchedAdaptiveParams(theta0_c=c, theta0_d=d, theta_c_min=c, theta_c_max=c,
                                    theta_d_min=d, theta_d_max=d, **UNCLAMPED)  # fmt: skip
    old = LegacyObserver(params, RIG, adapt=False)
    for z1, u, vx, slip, vx_dot in abs_like_inputs(seed=8):
        assert new.step(z1, u, vx, DT, slip, vx_dot).xbs_hat == old.step(
            z1, u, vx, DT, slip, vx_dot
        )


def _python_kernels(monkeypatch: pytest.MonkeyPatch):
    """A second copy of the kernel module, loaded with HIL_BENCH_JIT=0: plain Python."""
    monkeypatch.setenv("HIL_BENCH_JIT", "0")
    spec = importlib.util.spec_from_file_location("xbs_kernels_python", xbs_kernels.__file__)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    assert not module.COMPILED
    return module


def test_compiled_and_python_paths_give_the_same_bits(monkeypatch: pytest.MonkeyPatch) -> None:
    if not xbs_kernels.COMPILED:
        pytest.skip("numba disabled (HIL_BENCH_JIT=0): only one path to compare")
    py = _python_kernels(monkeypatch)
    inputs = abs_like_inputs(seed=11)
    results = {}
    for name, module in (("numba", xbs_kernels), ("python", py)):
        monkeypatch.setattr(SwitchedAdaptiveObserver, "_kernel", staticmethod(module.sa_step))
        monkeypatch.setattr(AugmentedStateObserver, "_kernel", staticmethod(module.as_step))
        sa = SwitchedAdaptiveObserver(SwitchedAdaptiveParams(), RIG)
        aug = AugmentedStateObserver(AugmentedStateParams(), RIG)
        rows = []
        for k, (z1, u, vx, slip, vx_dot) in enumerate(inputs):
            edge = 2e-3 if k % 400 < 300 else 8e-3  # some periods outside the valid range
            rows.append((sa.step(z1, u, vx, DT, slip, vx_dot, edge),
                         aug.step(z1, u, vx, DT, slip, vx_dot, edge), sa.upsilon))  # fmt: skip
        results[name] = rows
    assert results["numba"] == results["python"]


def test_baseline_is_exact_for_a_zero_slip_rate() -> None:
    """y ≡ 0, u constant: λ̇ = 0, so ẇ1 = −b u and ẇ2 = −(b c/a) u (3a): linear in t, which RK4
    integrates exactly."""
    obs = AugmentedStateObserver(AugmentedStateParams(), RIG)
    c, _ = obs.baseline_params.theta_nominal
    u = 2.0e6  # Pa/s (20 bar/s)
    w2_0 = obs.w_hat[1]
    for k in range(1, 51):
        obs.step(0.0, u, 20.0, DT)
        w1, w2 = obs.w_hat
        b, a = RIG.b_mps2_per_pa, RIG.a_mps2
        # ŵ1 drifts from y = 0 but the innovation is K(y − ŵ1) with K = λ̇(...) = 0
        assert w1 == pytest.approx(-b * u * k * DT, rel=1e-12)
        assert w2 == pytest.approx(w2_0 - b * c / a * u * k * DT, rel=1e-12)


def _linear_solution(m: np.ndarray, g: np.ndarray, x0: np.ndarray, t: float) -> np.ndarray:
    """x(t) of ẋ = M x + g, by the matrix exponential of the augmented system."""
    n = len(x0)
    big = np.zeros((n + 1, n + 1))
    big[:n, :n], big[:n, n] = m, g
    return (expm(big * t) @ np.append(x0, 1.0))[:n]


def test_baseline_matches_the_exact_solution_at_constant_slip_rate() -> None:
    """y ≡ Y, v constant, u = 0: (3a) is linear with constant coefficients."""
    obs = AugmentedStateObserver(AugmentedStateParams(), RIG)
    c, d = obs.baseline_params.theta_nominal
    p, a = obs.params, RIG.a_mps2
    y, v = 4.0, 20.0
    lam = y / v
    k1, k2 = p.k1_pos, p.k2_pos  # y > 0: the + branch of (4)
    # ẇ = [[−λ̇k1, −aλ̇], [−λ̇k2, 0]] w + (λ̇ y c + λ̇ k1 y, λ̇ d + λ̇ k2 y)
    m = np.array([[-lam * k1, -a * lam], [-lam * k2, 0.0]])
    g = np.array([lam * y * c + lam * k1 * y, lam * d + lam * k2 * y])
    obs.reset(y)
    x0 = np.array(obs.w_hat)
    for _ in range(200):
        obs.step(y, 0.0, v, DT)
    assert np.allclose(obs.w_hat, _linear_solution(m, g, x0, 200 * DT), rtol=1e-7)


def test_adaptive_observer_at_equilibrium_keeps_theta_and_integrates_upsilon() -> None:
    """The plant at an equilibrium of (2) (w constant: u = a λ̇ d / (b c)), the observer started
    on it with θ̂ = θ: the innovation is zero, so ŵ and θ̂ stay, and Υ follows the linear (3c)
    Υ̇ = (A − KC) Υ + Ψ from 0 — compared with its exact solution."""
    params = SwitchedAdaptiveParams(theta0_c=24.0, theta0_d=12.0, **ALWAYS)
    obs = SwitchedAdaptiveObserver(params, RIG)
    a, b = RIG.a_mps2, RIG.b_mps2_per_pa
    c, d = 24.0, 12.0
    y, v = 3.0, 15.0
    lam = y / v
    u = a * lam * d / (b * c)  # ẇ2 = −(b c/a) u + λ̇ d = 0
    w2 = (lam * y * c - b * u) / (a * lam)  # ẇ1 = −a λ̇ w2 + λ̇ y c − b u = 0
    obs.reset(y)
    obs._x[0], obs._x[1] = y, w2  # start on the plant's state (θ̂ = θ, Υ = 0)
    obs._x[8] = y  # y at the previous instant
    for _ in range(100):
        obs.step(y, u, v, DT)
    assert obs.w_hat == pytest.approx((y, w2), rel=1e-12)
    assert (obs.last.theta_c, obs.last.theta_d) == pytest.approx((c, d), rel=1e-12)
    k1, k2 = params.k1_pos, params.k2_pos
    a_kc = np.array([[-lam * k1, -a * lam], [-lam * k2, 0.0]])
    psi = np.array([[lam * y, 0.0], [-b / a * u, lam]])
    # columns of Υ are independent linear systems with the columns of Ψ as inputs
    for col in (0, 1):
        exact = _linear_solution(a_kc, psi[:, col], np.zeros(2), 100 * DT)
        got = np.array(obs.upsilon)[:, col]
        assert np.allclose(got, exact, rtol=1e-7, atol=1e-12)


def _one_period(box: tuple[float, float, float, float]):
    """One period of (3a)–(3c) from a state with Υ ≠ 0 and a large innovation, in one sub-step
    (ρ·dt < 1), with the θ box ``box`` = (c_min, c_max, d_min, d_max)."""
    a, b = RIG.a_mps2, RIG.b_mps2_per_pa
    p = SwitchedAdaptiveParams()
    state = (5.0, 12.0, 24.0, 12.0, 0.4, -0.05, 0.02, 0.01)  # ŵ, θ̂, Υ
    y0, y1, q, v, u = -30.0, -40.0, 0.5, 20.0, 2e6  # z1 far below ŵ1: θ̂ moves fast
    rate_y = max(abs(y0 - q), abs(y1 - q)) / v * 133.0
    return xbs_kernels.sa_period(
        *state, DT, y0, y1, q, q, v, v, u, p.k1_pos, p.k2_pos, True, True, rate_y,
        a, -b, -b / a, 5e3, 0.0, 5e3, 1.0, 5e3, 0.0, 40, *box,
    )  # fmt: skip


def test_projection_keeps_zhangs_cancellation() -> None:
    """The projection moves ŵ by Υ Δθ with θ̂: ŵ − Υ θ̂ — the part of η = w̃ − Υ θ̃ the observer
    holds — is the same as without the box, θ̂ is the clamped one and Υ is untouched."""
    free = _one_period((-1e6, 1e6, -1e6, 1e6))
    assert free[8] == 1  # one sub-step: the projection acts once, at its end
    c_free, d_free = free[2], free[3]
    box = (c_free + 3.0, 1e6, -1e6, d_free - 2.0)  # both bounds cut: ĉ up by 3, d̂ down by 2
    held = _one_period(box)
    assert (held[2], held[3]) == (box[0], box[3])  # exactly on the bounds
    assert held[4:8] == free[4:8]
    u11, u12, u21, u22 = free[4:8]

    def w_minus_upsilon_theta(r):
        return (r[0] - (u11 * r[2] + u12 * r[3]), r[1] - (u21 * r[2] + u22 * r[3]))

    assert w_minus_upsilon_theta(held) == pytest.approx(w_minus_upsilon_theta(free), abs=1e-9)
    assert held[0] != free[0]  # ŵ did move (Υ ≠ 0)
