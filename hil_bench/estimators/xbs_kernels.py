"""One control period of each XBS observer as a plain-float kernel (compiled by numba if present).

The observers of :mod:`~hil_bench.estimators.switched_adaptive` and
:mod:`~hil_bench.estimators.augmented_state` call these once per control period; everything
per period — the right-hand side of (3a)–(3c), the RK4 stages, the sub-step control, the
projection of θ̂ — is here, on plain floats (no tuples rebuilt per stage, no properties
re-evaluated), so that numba can compile it unchanged. With numba absent or disabled
(``HIL_BENCH_JIT=0``) the same source runs as Python and gives the same bits: the operation
order is the original implementation's, numba runs without ``fastmath`` (no reassociation, no
FMA contraction), so IEEE arithmetic is identical. Measured costs are in docs/estimators_xbs.md
(``hil-bench bench xbs``).

State of the switched adaptive observer: ŵ = (w1, w2), θ̂ = (c, d), Υ = [[u11, u12], [u21, u22]]
(row-major). Form (2) with λ̇ in place of w1/v_x (λ̇ = (y − q)/v, q = λ v̇_x for the exact slip
rate, q = 0 for the slides' λ̇ ≈ w1/v_x)::

    A(t,y) = [[0, −a λ̇], [0, 0]]   B = (−b, 0)ᵀ   Ψ = [[λ̇ y, 0], [−(b/a) u, λ̇]]      (2a)
    K(t,y) = λ̇ (k1^σ, k2^σ)ᵀ                                                          (4)

Constants passed in: ``a`` = R² F_z / I, ``b_neg`` = −b, ``nba`` = −b/a, Γ = [[g11, g12],
[g12, g22]], ν of the normalisation Γ(t) = Γ / (1 + ν |Υ₁|²).

Inputs over the period [0, dt]: y, q, v linear from (y0, q0, v0) to (y1, q1, v1), u held;
``measured`` False means no z1 this period (the model runs on its own output, no innovation);
``adapt`` False holds θ̂ (Γ(t) = 0 in (3a) and (3b) alike, which keeps Zhang's cancellation;
Υ still follows (3c)).

References: slides Part I (eqs. 2–4); Q. Zhang (2002), IEEE TAC 47(3).
"""

from __future__ import annotations

import math

import numpy as np

from hil_bench.estimators.jit import at_warm_up, jit_enabled, kernel

# fmt: off


def sa_rhs(w1: float, w2: float, c: float, d: float,
           u11: float, u12: float, u21: float, u22: float,
           y: float, q: float, v: float, u: float, k1: float, k2: float,
           measured: bool, adapt: bool, a: float, b_neg: float, nba: float,
           g11: float, g12: float, g22: float, nu: float, deadzone: float,
           ) -> tuple[float, float, float, float, float, float, float, float]:
    """Right-hand side of (3a)–(3c) at one instant, for the state (ŵ, θ̂, Υ)."""
    if not measured:
        y = w1  # no measurement: the model runs on its own output, no innovation
    lam_dot = (y - q) / v  # the slides' w1/v_x (q = 0), or the exact λ̇
    if abs(lam_dot * v) < deadzone:
        lam_dot = 0.0  # dead zone: nothing to learn from, predict with λ̇ = 0
        measured = False
    a12 = -a * lam_dot                  # A(t,y)₁₂ = −a w1/v_x              (2a)
    p11 = lam_dot * y                   # Ψ₁₁ = w1²/v_x                     (2a)
    p21 = nba * u                       # Ψ₂₁ = −(b/a) u                    (2a)
    p22 = lam_dot                       # Ψ₂₂ = w1/v_x                      (2a)
    K1 = lam_dot * k1                   # K(t,y) = (w1/v_x)(k1^σ, k2^σ)ᵀ     (4)
    K2 = lam_dot * k2
    e = y - w1 if measured else 0.0     # y − C ŵ
    if adapt and measured:
        if nu:  # normalised adaptation: the same Γ(t) in (3a) and (3b)
            m2 = 1.0 + nu * (u11 * u11 + u12 * u12)
            g11, g12, g22 = g11 / m2, g12 / m2, g22 / m2
        gt1 = g11 * u11 + g12 * u12     # Γ Υᵀ Cᵀ (Υᵀ Cᵀ = first row of Υ)
        gt2 = g12 * u11 + g22 * u12
        inj1 = u11 * gt1 + u12 * gt2    # (Υ Γ Υᵀ Cᵀ)₁
        inj2 = u21 * gt1 + u22 * gt2    # (Υ Γ Υᵀ Cᵀ)₂
        dc = gt1 * e                    # dθ̂/dt = Γ Υᵀ Cᵀ (y − C ŵ)       (3b)
        dd = gt2 * e
    else:
        inj1 = inj2 = dc = dd = 0.0
    # dŵ/dt = A ŵ + B u + Ψ θ̂ + (K + Υ Γ Υᵀ Cᵀ)(y − C ŵ)                  (3a)
    dw1 = a12 * w2 + b_neg * u + p11 * c + 0.0 * d + (K1 + inj1) * e
    dw2 = 0.0 * u + p21 * c + p22 * d + (K2 + inj2) * e
    # dΥ/dt = (A − K C) Υ + Ψ,  A − K C = [[−K1, A₁₂], [−K2, 0]]             (3c)
    du11 = -K1 * u11 + a12 * u21 + p11
    du12 = -K1 * u12 + a12 * u22 + 0.0
    du21 = -K2 * u11 + p21
    du22 = -K2 * u12 + p22
    return dw1, dw2, dc, dd, du11, du12, du21, du22


def sa_period(w1: float, w2: float, c: float, d: float,
              u11: float, u12: float, u21: float, u22: float,
              dt: float, y0: float, y1: float, q0: float, q1: float, v0: float, v1: float,
              u: float, k1: float, k2: float, measured: bool, adapt: bool, rate_y: float,
              a: float, b_neg: float, nba: float, g11: float, g12: float, g22: float,
              nu: float, gamma_max: float, deadzone: float, max_substeps: int,
              c_min: float, c_max: float, d_min: float, d_max: float,
              ) -> tuple[float, float, float, float, float, float, float, float, int]:
    """Integrate (3a)–(3c) over one control period: RK4 sub-steps with h·ρ ≤ 1.

    ``rate_y`` = max|λ̇|·max|eig M| over the period (the error dynamics A − KC); the adaptive
    injection's rate λ_max(Γ(t))|Υ₁|² is added before every sub-step (Υ can grow within a
    period). Returns the new state and the number of sub-steps.
    """
    dy, dq, dv = y1 - y0, q1 - q0, v1 - v0
    t = 0.0
    n = 0
    while t < dt:
        # h·ρ ≤ 1 with ρ from the current Υ (it can grow fast within a period)
        ups2 = u11 * u11 + u12 * u12
        rho = rate_y + (gamma_max * ups2 / (1.0 + nu * ups2) if adapt else 0.0)
        h = dt - t
        if rho * h > 1.0 and n < max_substeps - 1:
            h = 1.0 / rho
        hh = h / 2
        # classical RK4; y, q, v linear in time over the period, u held
        r = t / dt
        a1, a2, a3, a4, a5, a6, a7, a8 = sa_rhs(
            w1, w2, c, d, u11, u12, u21, u22,
            y0 + dy * r, q0 + dq * r, v0 + dv * r, u, k1, k2, measured, adapt,
            a, b_neg, nba, g11, g12, g22, nu, deadzone)
        r = (t + hh) / dt
        b1, b2, b3, b4, b5, b6, b7, b8 = sa_rhs(
            w1 + hh * a1, w2 + hh * a2, c + hh * a3, d + hh * a4,
            u11 + hh * a5, u12 + hh * a6, u21 + hh * a7, u22 + hh * a8,
            y0 + dy * r, q0 + dq * r, v0 + dv * r, u, k1, k2, measured, adapt,
            a, b_neg, nba, g11, g12, g22, nu, deadzone)
        c1, c2, c3, c4, c5, c6, c7, c8 = sa_rhs(
            w1 + hh * b1, w2 + hh * b2, c + hh * b3, d + hh * b4,
            u11 + hh * b5, u12 + hh * b6, u21 + hh * b7, u22 + hh * b8,
            y0 + dy * r, q0 + dq * r, v0 + dv * r, u, k1, k2, measured, adapt,
            a, b_neg, nba, g11, g12, g22, nu, deadzone)
        r = (t + h) / dt
        d1, d2, d3, d4, d5, d6, d7, d8 = sa_rhs(
            w1 + h * c1, w2 + h * c2, c + h * c3, d + h * c4,
            u11 + h * c5, u12 + h * c6, u21 + h * c7, u22 + h * c8,
            y0 + dy * r, q0 + dq * r, v0 + dv * r, u, k1, k2, measured, adapt,
            a, b_neg, nba, g11, g12, g22, nu, deadzone)
        h6 = h / 6
        w1 = w1 + h6 * (a1 + 2 * b1 + 2 * c1 + d1)
        w2 = w2 + h6 * (a2 + 2 * b2 + 2 * c2 + d2)
        c = c + h6 * (a3 + 2 * b3 + 2 * c3 + d3)
        d = d + h6 * (a4 + 2 * b4 + 2 * c4 + d4)
        u11 = u11 + h6 * (a5 + 2 * b5 + 2 * c5 + d5)
        u12 = u12 + h6 * (a6 + 2 * b6 + 2 * c6 + d6)
        u21 = u21 + h6 * (a7 + 2 * b7 + 2 * c7 + d7)
        u22 = u22 + h6 * (a8 + 2 * b8 + 2 * c8 + d8)
        # projection of θ̂ on its box (a standard robustness modification of (3b)), moving ŵ
        # by Υ Δθ with it: the injection of (3a) is Υ θ̂̇, so η = w̃ − Υ θ̃ is unchanged
        dc = dd = 0.0
        if c < c_min:
            dc, c = c_min - c, c_min
        elif c > c_max:
            dc, c = c_max - c, c_max
        if d < d_min:
            dd, d = d_min - d, d_min
        elif d > d_max:
            dd, d = d_max - d, d_max
        if dc != 0.0 or dd != 0.0:
            w1 = w1 + (u11 * dc + u12 * dd)
            w2 = w2 + (u21 * dc + u22 * dd)
        t = dt if h == dt - t else t + h
        n += 1
    return w1, w2, c, d, u11, u12, u21, u22, n


def as_rhs(w1: float, w2: float, c: float, d: float,
           y: float, q: float, v: float, u: float, k1: float, k2: float,
           measured: bool, a: float, b_neg: float, nba: float, deadzone: float,
           ) -> tuple[float, float]:
    """Right-hand side of (3a) with Γ = 0 and θ fixed (the augmented-state observer).

    Υ is not needed: with Γ = 0 it does not act on ŵ.
    """
    if not measured:
        y = w1  # no measurement: the model runs on its own output, no innovation
    lam_dot = (y - q) / v  # the slides' w1/v_x (q = 0), or the exact λ̇
    if abs(lam_dot * v) < deadzone:
        lam_dot = 0.0
        measured = False
    a12 = -a * lam_dot                  # A(t,y)₁₂ = −a w1/v_x              (2a)
    p11 = lam_dot * y                   # Ψ₁₁ = w1²/v_x                     (2a)
    p21 = nba * u                       # Ψ₂₁ = −(b/a) u                    (2a)
    p22 = lam_dot                       # Ψ₂₂ = w1/v_x                      (2a)
    K1 = lam_dot * k1                   # K(t,y) = (w1/v_x)(k1^σ, k2^σ)ᵀ     (4)
    K2 = lam_dot * k2
    e = y - w1 if measured else 0.0     # y − C ŵ
    # dŵ/dt = A ŵ + B u + Ψ θ + K (y − C ŵ)                (3a) with Γ = 0
    # (the "+ 0.0" terms keep the operation order, hence the bits, of the shared form)
    dw1 = a12 * w2 + b_neg * u + p11 * c + 0.0 * d + (K1 + 0.0) * e
    dw2 = 0.0 * u + p21 * c + p22 * d + (K2 + 0.0) * e
    return dw1, dw2


def as_period(w1: float, w2: float, c: float, d: float,
              u11: float, u12: float, u21: float, u22: float,
              dt: float, y0: float, y1: float, q0: float, q1: float, v0: float, v1: float,
              u: float, k1: float, k2: float, measured: bool, adapt: bool, rate_y: float,
              a: float, b_neg: float, nba: float, g11: float, g12: float, g22: float,
              nu: float, gamma_max: float, deadzone: float, max_substeps: int,
              c_min: float, c_max: float, d_min: float, d_max: float,
              ) -> tuple[float, float, float, float, float, float, float, float, int]:
    """Integrate (3a) with θ fixed over one control period: RK4 sub-steps with h·ρ ≤ 1.

    The signature is :func:`sa_period`'s, so both observers share one call; θ, Υ, Γ, the
    projection box and ``adapt`` are passed through unused (Γ = 0).
    """
    dy, dq, dv = y1 - y0, q1 - q0, v1 - v0
    t = 0.0
    n = 0
    while t < dt:
        rho = rate_y + 0.0
        h = dt - t
        if rho * h > 1.0 and n < max_substeps - 1:
            h = 1.0 / rho
        hh = h / 2
        r = t / dt
        a1, a2 = as_rhs(w1, w2, c, d, y0 + dy * r, q0 + dq * r, v0 + dv * r, u, k1, k2,
                        measured, a, b_neg, nba, deadzone)
        r = (t + hh) / dt
        b1, b2 = as_rhs(w1 + hh * a1, w2 + hh * a2, c, d,
                        y0 + dy * r, q0 + dq * r, v0 + dv * r, u, k1, k2,
                        measured, a, b_neg, nba, deadzone)
        c1, c2 = as_rhs(w1 + hh * b1, w2 + hh * b2, c, d,
                        y0 + dy * r, q0 + dq * r, v0 + dv * r, u, k1, k2,
                        measured, a, b_neg, nba, deadzone)
        r = (t + h) / dt
        d1, d2 = as_rhs(w1 + h * c1, w2 + h * c2, c, d,
                        y0 + dy * r, q0 + dq * r, v0 + dv * r, u, k1, k2,
                        measured, a, b_neg, nba, deadzone)
        h6 = h / 6
        w1 = w1 + h6 * (a1 + 2 * b1 + 2 * c1 + d1)
        w2 = w2 + h6 * (a2 + 2 * b2 + 2 * c2 + d2)
        t = dt if h == dt - t else t + h
        n += 1
    return w1, w2, c, d, u11, u12, u21, u22, n


#: Layout of the observer's state vector x (float64) between periods.
X_W1, X_W2, X_C, X_D, X_U11, X_U12, X_U21, X_U22 = range(8)  # ŵ, θ̂, Υ (row-major)
X_Y_PREV, X_Q_PREV, X_V_PREV = 8, 9, 10  # y, q = λ v̇_x, v_x at the last instant (v: NaN = none)
X_SIGMA, X_SINCE_SWITCH = 11, 12  # σ of (4) (±1) and the time since its last switch, s
X_SIZE = 13
#: Layout of the constants vector k (float64): sa_period's constants, then (4)'s and ρ_M.
(K_A, K_B_NEG, K_NBA, K_G11, K_G12, K_G22, K_NU, K_GAMMA_MAX, K_DEADZONE, K_MAX_SUBSTEPS,
 K_C_MIN, K_C_MAX, K_D_MIN, K_D_MAX, K_RHO_M, K_K1_POS, K_K2_POS, K_K1_NEG, K_K2_NEG,
 K_DWELL) = range(20)
K_SIZE = 20


def sa_step(x, k, z1: float, measured: bool, u: float, vx: float, dt: float, q1: float,
            adapt: bool) -> tuple[float, float, float, float, int, int]:
    """One control period of the switched adaptive observer; updates ``x`` in place.

    σ of (4) with the minimal dwell time τ_D (switch only if τ_D has passed since the last
    switch), ρ of the error dynamics, then :func:`sa_period`. Returns (ẑ1, ẑ2, ĉ, d̂, σ,
    sub-steps) with ẑ2 = ŵ2 − (ĉ/a) ŵ1 (inverse change of coordinates); sub-steps = −1 and
    ``x`` untouched when the new state is not finite (the caller restarts the observer).
    """
    w1 = x[0]
    y1 = z1 if measured else w1
    y0 = x[8] if measured else w1
    q0 = x[9]
    v0 = x[10] if x[10] == x[10] else vx  # NaN: no previous instant
    since = x[12] + dt
    sigma = x[11]
    lam_dot_v = y1 - q1  # σ = sign(w1) (4), or of λ̇ v_x for the exact slip rate
    wanted = sigma if lam_dot_v == 0 else (1.0 if lam_dot_v > 0 else -1.0)
    if wanted != sigma and since >= k[19]:
        sigma = wanted
        since = 0.0
    if sigma > 0:
        k1, k2 = k[15], k[16]
    else:
        k1, k2 = k[17], k[18]
    rate_y = max(abs(y0 - q0), abs(y1 - q1)) / min(v0, vx) * k[14]  # max|λ̇|·max|eig M|
    r = sa_period(x[0], x[1], x[2], x[3], x[4], x[5], x[6], x[7],
                  dt, y0, y1, q0, q1, v0, vx, u, k1, k2, measured, adapt, rate_y,
                  k[0], k[1], k[2], k[3], k[4], k[5], k[6], k[7], k[8], int(k[9]),
                  k[10], k[11], k[12], k[13])
    total = r[0] + r[1] + r[2] + r[3] + r[4] + r[5] + r[6] + r[7]
    if not math.isfinite(total):  # non-finite iff an entry is (or it overflows: diverged too)
        return (x[0], x[1], x[2], x[3], int(x[11]), -1)
    x[0], x[1], x[2], x[3], x[4], x[5], x[6], x[7] = r[0], r[1], r[2], r[3], r[4], r[5], r[6], r[7]
    x[8], x[9], x[10], x[11], x[12] = y1, q1, vx, sigma, since
    return (r[0], r[1] - r[2] / k[0] * r[0], r[2], r[3], int(sigma), r[8])


def as_step(x, k, z1: float, measured: bool, u: float, vx: float, dt: float, q1: float,
            adapt: bool) -> tuple[float, float, float, float, int, int]:
    """:func:`sa_step` for the augmented-state observer (:func:`as_period`: θ fixed)."""
    w1 = x[0]
    y1 = z1 if measured else w1
    y0 = x[8] if measured else w1
    q0 = x[9]
    v0 = x[10] if x[10] == x[10] else vx
    since = x[12] + dt
    sigma = x[11]
    lam_dot_v = y1 - q1
    wanted = sigma if lam_dot_v == 0 else (1.0 if lam_dot_v > 0 else -1.0)
    if wanted != sigma and since >= k[19]:
        sigma = wanted
        since = 0.0
    if sigma > 0:
        k1, k2 = k[15], k[16]
    else:
        k1, k2 = k[17], k[18]
    rate_y = max(abs(y0 - q0), abs(y1 - q1)) / min(v0, vx) * k[14]
    r = as_period(x[0], x[1], x[2], x[3], x[4], x[5], x[6], x[7],
                  dt, y0, y1, q0, q1, v0, vx, u, k1, k2, measured, adapt, rate_y,
                  k[0], k[1], k[2], k[3], k[4], k[5], k[6], k[7], k[8], int(k[9]),
                  k[10], k[11], k[12], k[13])
    if not math.isfinite(r[0] + r[1]):
        return (x[0], x[1], x[2], x[3], int(x[11]), -1)
    x[0], x[1] = r[0], r[1]
    x[8], x[9], x[10], x[11], x[12] = y1, q1, vx, sigma, since
    return (r[0], r[1] - r[2] / k[0] * r[0], r[2], r[3], int(sigma), r[8])


# fmt: on


#: True when the kernels below are numba-compiled (cached on disk next to this module).
COMPILED = jit_enabled()
if COMPILED:
    # The period kernels resolve the rhs functions through the module globals at compile
    # time, so compile the rhs first. No fastmath: the bits stay the Python path's.
    sa_rhs, as_rhs = kernel(sa_rhs), kernel(as_rhs)
    sa_period, as_period = kernel(sa_period), kernel(as_period)
    sa_step, as_step = kernel(sa_step), kernel(as_step)


@at_warm_up()
def _warm_up() -> None:
    """One period of each kernel on neutral inputs (:func:`~hil_bench.estimators.jit.warm_up`)."""
    x = np.zeros(X_SIZE)
    x[X_W2], x[X_C], x[X_D], x[X_SIGMA], x[X_V_PREV] = 25.0, 40.0, 10.0, 1.0, np.nan
    k = np.array([225.0, -5e-3, -2e-5, 5e3, 0.0, 5e3, 1.0, 5e3, 0.0, 40.0, 2.0, 400.0,
                  0.0, 50.0, 133.0, 150.0, -10.0, -150.0, -10.0, 1e-3])  # fmt: skip
    sa_step(x, k, 1.0, True, 0.0, 20.0, 1e-3, 0.0, True)
    as_step(x, k, 1.0, True, 0.0, 20.0, 1e-3, 0.0, False)
