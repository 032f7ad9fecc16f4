"""Switched adaptive observer of the extended braking stiffness (slides Part I, eqs. 3–4).

On form (2) of :mod:`hil_bench.estimators.xbs_model` (w = (z1, z2 + (c/a) z1), y = w1)::

    dŵ/dt = A(t,y) ŵ + B u + Ψ(t,u,y) θ̂ + (K(t,y) + Υ Γ Υᵀ Cᵀ)(y − C ŵ)      (3a)
    dθ̂/dt = Γ Υᵀ Cᵀ (y − C ŵ)                                               (3b)
    dΥ/dt = (A(t,y) − K(t,y) C) Υ + Ψ(t,u,y)                                (3c)
    K(t,y) = (w1/v_x) (k1^σ, k2^σ)ᵀ,  σ = sign(w1)                           (4)

with Γ = Γᵀ > 0 and the Theorem 1 conditions k1⁺ > 0, k2⁺ < 0, k1⁻ = −k1⁺, k2⁻ = k2⁺, under
which A − K C = (|w1|/v_x)·M with M Hurwitz on both branches (characteristic polynomial
s² + k1⁺ s − a k2⁺). The XBS comes back through the inverse change of coordinates with the
*estimated* ĉ, as the slides do: ẑ1 = ŵ1, ẑ2 = ŵ2 − (ĉ/a) ŵ1. θ̂ = (ĉ, d̂) is in the plant's
sign convention (c = +c2, d = +c2·c3 for Burckhardt; see the sign note in xbs_model).

What the theorem assumes, and how it is enforced here:
  * a minimal dwell time τ_D between switchings of σ: a sign change of w1 switches the gain
    only once τ_D has passed since the last switch (otherwise the previous branch is held).
    The default τ_D is one control period, the least a sampled switch can have: holding the
    branch against the sign of a *noisy* w1 makes A − KC anti-stable at a rate k1⁺|w1|/v_x
    (with the Part II estimates on the plant, τ_D = 5 ms let ẑ2 grow to 1e9; 1 ms kept it
    bounded), while on clean signals 1 ms and 5 ms give the same errors;
  * v_x bounded away from zero: below ``min_speed_mps`` the observer freezes (state held,
    ``frozen=True``), as the ABS stops regulating below its stop speed.

Options beyond the slides:
  * ``lambda_dot``: ``exact`` (the default) replaces every w1/v_x — the slides' λ̇ ≈ z1/v_x —
    by the exact λ̇ = (z1 − λ v̇_x)/v_x, given λ and v̇_x at each step; the construction
    (2)–(4) is unchanged (xbs_model docstring). On the inertial drum this removes the bias of
    the neglected term (closed-loop XBS RMS error 0.32 → 0.05 on dry asphalt, truth signals,
    docs/estimators_xbs.md). A step without λ or v̇_x, and ``lambda_dot: slides``, use the
    slides' approximation: that is the slides' observer verbatim.
  * ``z1_deadzone_mps2`` (default 0, off): where |λ̇·v_x| is below it, the innovation and the
    adaptation stop (the observer predicts with λ̇ = 0). With noisy z1, K(t, y)(y − ŵ1)
    rectifies the noise (E[y·n] = σ_n² ≠ 0) and drifts ŵ2 while nothing excites the observer.
  * a projection of θ̂ on a box that contains every road preset (always on; a standard
    robustness modification of (3b), inactive while θ̂ stays inside). Where it acts it moves ŵ
    by Υ Δθ with θ̂: the injection of (3a) is Υ θ̂̇ for any law of θ̂, so Zhang's
    η = w̃ − Υ θ̃ is unchanged by the projection. Clamping θ̂ alone broke that cancellation on
    every bound hit and ŵ ran away (μ-jump dry → wet on the ECU's z1: ẑ2 to 230, XBS RMSE
    11.8 → 0.78 with ŵ moved along; docs/estimators_xbs.md);
  * the reported ẑ2 is clamped to ``[xbs_min, xbs_max]``, a range that contains the XBS of every
    road preset (Burckhardt: −c3 ≤ z2 ≤ c1·c2 − c3, i.e. [−0.67, 30.2]); the state is not
    touched (projecting ŵ2 instead made the wet → dry jump worse: 1.5 → 2.8). An unclamped
    |ẑ2| ≥ ``XBS_DIVERGED`` counts as a divergence: the observer restarts like on a non-finite
    state (the clamp would otherwise hide it from the ECU's plausibility guard).
  * normalised adaptation, Γ(t) = Γ / (1 + ν |Υ₁|²) used alike in (3a) and (3b) — Zhang's
    cancellation η = w̃ − Υ θ̃, η̇ = (A − KC) η holds for any Γ(t) used consistently. It bounds
    the adaptive injection ΥΓΥᵀCᵀ by λ_max(Γ)/ν: one outlier of the Part II estimate (z1 = −167
    between two samples near +33 on snow) made |Υ₁|² jump, the injection too stiff for the
    sub-step cap, and ẑ2 reach 1e7; with ν = 1 s⁴/m² it stays below 60. In clean ABS cycles
    |Υ₁|² stays below 0.9 (median 0.005), where ν = 1 changes the gain by < 2x.

Discretisation. Between two control instants y, v_x and λ v̇_x are interpolated linearly and u
(the mean pressure rate over the period) is held; the 8 states (ŵ, θ̂, Υ) are integrated with
classical RK4 in sub-steps of length h with h·ρ ≤ 1, where ρ = max|λ̇|·max|eig M| +
λ_max(Γ)·|Υ₁|² bounds the fastest rate of (3) (the error dynamics A − KC and the adaptive
injection ΥΓΥᵀCᵀC), re-evaluated before every sub-step because Υ can grow within a period.
Explicit Euler at 1 ms is unstable at low speed (|λ̇| grows like 1/v_x); RK4 is stable up to
h·ρ ≈ 2.8 on the real axis, so the margin is ~2.8x and the local error ~(hρ)⁵/120. Should the
state still become non-finite (a burst of implausible inputs), the observer restarts ŵ from the
measurement, keeps θ̂ (bounded by the projection, it is not what diverged) and counts it in
``restarts``.

References: slides Part I; Q. Zhang (2002), Adaptive observer for MIMO linear time-varying
systems, IEEE TAC 47(3); T.B. Hoàng et al. (2014), IEEE TCST 22(6); P. Ioannou, J. Sun (1996),
Robust Adaptive Control (projection, dead zone).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from hil_bench.estimators import xbs_kernels
from hil_bench.estimators import xbs_kernels as kern
from hil_bench.estimators.xbs_model import XbsRig

LAMBDA_DOT_MODES = ("slides", "exact")
#: Range of the reported XBS: Burckhardt's z2 = c1·c2·e^{−c2|λ|} − c3 lies in [−c3, c1·c2 − c3];
#: over the road presets that is [−0.67 (dry cobblestone), 30.2 (dry asphalt)], rounded out.
XBS_MIN, XBS_MAX = -1.0, 31.0
#: An unclamped |ẑ2| at least this is a diverged observer (no tyre comes near it): restart.
XBS_DIVERGED = 1e3


def check_gain_conditions(k1_pos: float, k2_pos: float, k1_neg: float, k2_neg: float) -> None:
    """Raise ValueError unless the gains satisfy the conditions of Theorem 1 (slides)."""
    values = {"k1_pos": k1_pos, "k2_pos": k2_pos, "k1_neg": k1_neg, "k2_neg": k2_neg}
    for name, value in values.items():
        if not (isinstance(value, (int, float)) and math.isfinite(value)):
            raise ValueError(f"{name} must be a finite number, got {value!r}")
    if not k1_pos > 0:
        raise ValueError(f"Theorem 1 requires k1_pos > 0, got k1_pos = {k1_pos}")
    if not k2_pos < 0:
        raise ValueError(f"Theorem 1 requires k2_pos < 0, got k2_pos = {k2_pos}")
    if k1_neg != -k1_pos:
        raise ValueError(f"Theorem 1 requires k1_neg = -k1_pos = {-k1_pos}, got k1_neg = {k1_neg}")
    if k2_neg != k2_pos:
        raise ValueError(f"Theorem 1 requires k2_neg = k2_pos = {k2_pos}, got k2_neg = {k2_neg}")


def complete_and_check_common(params: object) -> None:
    """Fill k1_neg/k2_neg from Theorem 1 when None, then validate the fields both observers share.

    For frozen dataclasses (called from ``__post_init__``).
    """
    p = params
    if p.k1_neg is None:
        object.__setattr__(p, "k1_neg", -p.k1_pos)
    if p.k2_neg is None:
        object.__setattr__(p, "k2_neg", p.k2_pos)
    check_gain_conditions(p.k1_pos, p.k2_pos, p.k1_neg, p.k2_neg)
    if not (math.isfinite(p.dwell_time_s) and p.dwell_time_s > 0):
        raise ValueError(
            f"dwell_time_s must be > 0 (Theorem 1 assumes a minimal dwell time), "
            f"got {p.dwell_time_s!r}"
        )
    if not (math.isfinite(p.min_speed_mps) and p.min_speed_mps > 0):
        raise ValueError(
            f"min_speed_mps must be > 0 (v_x bounded away from 0), got {p.min_speed_mps!r}"
        )
    if not (math.isfinite(p.valid_min_speed_mps) and p.valid_min_speed_mps >= 0):
        raise ValueError(f"valid_min_speed_mps must be >= 0, got {p.valid_min_speed_mps!r}")
    if not (p.valid_max_edge_interval_s > 0):  # inf allowed: no edge criterion
        raise ValueError(
            f"valid_max_edge_interval_s must be > 0, got {p.valid_max_edge_interval_s!r}"
        )
    if not (math.isfinite(p.z1_deadzone_mps2) and p.z1_deadzone_mps2 >= 0):
        raise ValueError(f"z1_deadzone_mps2 must be >= 0, got {p.z1_deadzone_mps2!r}")
    if p.lambda_dot not in LAMBDA_DOT_MODES:
        raise ValueError(f"lambda_dot must be one of {LAMBDA_DOT_MODES}, got {p.lambda_dot!r}")
    if not math.isfinite(p.xbs0):
        raise ValueError(f"xbs0 must be finite, got {p.xbs0!r}")
    if not (isinstance(p.max_substeps, int) and p.max_substeps >= 1):
        raise ValueError(f"max_substeps must be an integer >= 1, got {p.max_substeps!r}")


@dataclass(frozen=True)
class SwitchedAdaptiveParams:
    """Gains and guards of the switched adaptive observer (scenario section ``ecu.xbs_observer``).

    k1/k2 are dimensionless (K multiplies them by w1/v_x, in 1/s); Γ is in s³/m² (θ is
    dimensionless, Υ₁ in m/s² and y in m/s²). ``k1_neg``/``k2_neg`` default to the values
    Theorem 1 imposes; given explicitly they must satisfy it.
    """

    k1_pos: float = 150.0
    k2_pos: float = -10.0
    k1_neg: float | None = None
    k2_neg: float | None = None
    gamma_cc_s3_per_m2: float = 5.0e3  #: Γ[0,0], adaptation gain of ĉ
    gamma_dd_s3_per_m2: float = 5.0e3  #: Γ[1,1], adaptation gain of d̂
    gamma_cd_s3_per_m2: float = 0.0  #: Γ[0,1] = Γ[1,0]
    gamma_normalisation_s4_per_m2: float = 1.0  #: ν: Γ(t) = Γ / (1 + ν |Υ₁|²); 0 = off
    theta0_c: float = 40.0  #: initial ĉ (plant convention, c = +c2)
    theta0_d: float = 10.0  #: initial d̂ (plant convention, d = +c2·c3)
    xbs0: float = 25.0  #: initial XBS estimate (free rolling: c1·c2 − c3 of a typical road)
    theta_c_min: float = 2.0  #: projection box of ĉ (covers c2 of every road preset)
    theta_c_max: float = 400.0
    theta_d_min: float = 0.0  #: projection box of d̂ (covers c2·c3 of every road preset)
    theta_d_max: float = 50.0
    dwell_time_s: float = 0.001  #: minimal time between two gain switchings
    min_speed_mps: float = 2.0  #: below this drum speed the observer freezes
    #: valid range of the inputs: below this v_x θ̂ holds and the estimate is flagged not valid
    valid_min_speed_mps: float = 6.0
    #: ... and likewise while the encoder's edge period exceeds this (sparse edges)
    valid_max_edge_interval_s: float = 5.0e-3
    lambda_dot: str = "exact"  #: "exact" ((z1 − λ v̇_x)/v_x) or "slides" (λ̇ ≈ z1/v_x)
    z1_deadzone_mps2: float = 0.0  #: |λ̇ v_x| below this: no innovation, no adaptation
    max_substeps: int = 40  #: cap on RK4 sub-steps per control period (CPU bound)
    xbs_min: float = XBS_MIN  #: the reported ẑ2 is clamped to [xbs_min, xbs_max] ...
    xbs_max: float = XBS_MAX  #: ... (contains every road preset's XBS range)

    def __post_init__(self) -> None:
        complete_and_check_common(self)
        g11, g22, g12 = self.gamma_cc_s3_per_m2, self.gamma_dd_s3_per_m2, self.gamma_cd_s3_per_m2
        if not all(math.isfinite(g) for g in (g11, g22, g12)):
            raise ValueError(f"Γ entries must be finite, got {g11}, {g22}, {g12}")
        if not (g11 > 0 and g11 * g22 - g12 * g12 > 0):
            raise ValueError(
                "Γ = [[gamma_cc, gamma_cd], [gamma_cd, gamma_dd]] must be symmetric positive "
                f"definite, got gamma_cc={g11}, gamma_dd={g22}, gamma_cd={g12}"
            )
        lo, hi = self.xbs_min, self.xbs_max
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise ValueError(f"xbs_min < xbs_max must be finite, got {lo!r}, {hi!r}")
        nu = self.gamma_normalisation_s4_per_m2
        if not (math.isfinite(nu) and nu >= 0):
            raise ValueError(f"gamma_normalisation_s4_per_m2 must be >= 0, got {nu!r}")
        for name in ("theta0_c", "theta0_d", "theta_c_min", "theta_c_max"):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f"{name} must be finite, got {getattr(self, name)!r}")
        for name in ("theta_d_min", "theta_d_max"):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f"{name} must be finite, got {getattr(self, name)!r}")
        if not self.theta_c_min <= self.theta0_c <= self.theta_c_max:
            raise ValueError(
                f"theta0_c = {self.theta0_c} must lie in [theta_c_min, theta_c_max] = "
                f"[{self.theta_c_min}, {self.theta_c_max}]"
            )
        if not self.theta_d_min <= self.theta0_d <= self.theta_d_max:
            raise ValueError(
                f"theta0_d = {self.theta0_d} must lie in [theta_d_min, theta_d_max] = "
                f"[{self.theta_d_min}, {self.theta_d_max}]"
            )

    @property
    def gamma(self) -> tuple[tuple[float, float], tuple[float, float]]:
        g12 = self.gamma_cd_s3_per_m2
        return ((self.gamma_cc_s3_per_m2, g12), (g12, self.gamma_dd_s3_per_m2))


class XbsEstimate(NamedTuple):
    """One observer output (SI; θ in the plant's sign convention).

    A named tuple rather than a frozen dataclass: one is built per observer and period, and a
    frozen dataclass costs ~1 µs to construct.
    """

    z1_hat: float  #: estimated wheel acceleration offset ẑ1 = ŵ1, m/s²
    xbs_hat: float  #: estimated XBS ẑ2 = ŵ2 − (ĉ/a) ŵ1, clamped to [xbs_min, xbs_max]
    theta_c: float  #: ĉ
    theta_d: float  #: d̂
    gain_branch: int  #: σ, +1 or −1: which gain of (4) is active
    frozen: bool  #: True while v_x < min_speed_mps (state held)
    #: inside the valid range (v_x ≥ valid_min_speed_mps, edges not sparse), integrated, and
    #: not the first step after a reset or restart; the viewer hides or marks the rest
    valid: bool = False
    adapting: bool = False  #: θ̂ adapted this step (3b) (never for the augmented-state baseline)


def _spectral_radius_m(k1: float, k2: float, a: float) -> float:
    """max |s| over the roots of s² + k1 s − a k2 (the matrix M of A − KC on either branch)."""
    disc = k1 * k1 + 4.0 * a * k2
    if disc >= 0:
        return (abs(k1) + math.sqrt(disc)) / 2.0
    return math.sqrt(-a * k2)  # complex pair: |s|² = product of the roots = −a k2


_ZERO_PSI = ((0.0, 0.0), (0.0, 0.0))


class SwitchedAdaptiveObserver:
    """Observer (3a)–(3c) with the switched gain (4); a pure step object (no I/O, no clock).

    One control period is one kernel call, :func:`hil_bench.estimators.xbs_kernels.sa_step`
    (σ with its dwell time, the RK4 sub-steps of (3), the projection, the inverse change of
    coordinates; plain floats, numba-compiled when available). The state between periods lives
    in the kernel's vector ``x`` (layout ``xbs_kernels.X_*``); this class checks the inputs,
    holds the state below ``min_speed_mps``, decides the valid range, and restarts on a
    numerical failure.
    """

    #: whether θ̂ adapts (3b); the augmented-state baseline holds it at a nominal road
    _adapt = True
    #: the per-period kernel (the baseline's integrates ŵ only)
    _kernel = staticmethod(xbs_kernels.sa_step)

    def __init__(self, params: SwitchedAdaptiveParams, rig: XbsRig) -> None:
        self.params = params
        self.rig = rig
        g11, g22, g12 = (
            params.gamma_cc_s3_per_m2,
            params.gamma_dd_s3_per_m2,
            params.gamma_cd_s3_per_m2,
        )
        gamma_max = (g11 + g22) / 2 + math.hypot((g11 - g22) / 2, g12)
        a, b = rig.a_mps2, rig.b_mps2_per_pa  # form (2), evaluated once
        self._a = a
        self._nba = -b / a  # Ψ₂₁ = −(b/a) u
        self._exact = params.lambda_dot == "exact"
        self._min_speed = params.min_speed_mps
        self._valid_speed = params.valid_min_speed_mps
        self._valid_edge = params.valid_max_edge_interval_s
        self._xbs_min, self._xbs_max = float(params.xbs_min), float(params.xbs_max)
        constants = [0.0] * xbs_kernels.K_SIZE
        for index, value in (
            (kern.K_A, a),
            (kern.K_B_NEG, -b),  # B = (−b, 0)ᵀ
            (kern.K_NBA, self._nba),
            (kern.K_G11, g11),
            (kern.K_G12, g12),
            (kern.K_G22, g22),
            (kern.K_NU, params.gamma_normalisation_s4_per_m2),
            (kern.K_GAMMA_MAX, gamma_max),
            (kern.K_DEADZONE, params.z1_deadzone_mps2),
            (kern.K_MAX_SUBSTEPS, params.max_substeps),
            (kern.K_C_MIN, params.theta_c_min),
            (kern.K_C_MAX, params.theta_c_max),
            (kern.K_D_MIN, params.theta_d_min),
            (kern.K_D_MAX, params.theta_d_max),
            (kern.K_RHO_M, _spectral_radius_m(params.k1_pos, params.k2_pos, a)),
            (kern.K_K1_POS, params.k1_pos),
            (kern.K_K2_POS, params.k2_pos),
            (kern.K_K1_NEG, params.k1_neg),
            (kern.K_K2_NEG, params.k2_neg),
            (kern.K_DWELL, params.dwell_time_s),
        ):
            constants[index] = float(value)
        # numpy for the compiled kernel, plain lists for the Python one (fast either way)
        self._vector = _array if xbs_kernels.COMPILED else list
        self._k = self._vector(constants)
        self.restarts = 0  #: restarts after a numerical failure, since construction
        self.reset()

    # -- public surface ------------------------------------------------------------------------

    def reset(self, z1: float = 0.0, theta0: tuple[float, float] | None = None) -> None:
        """Restart from ẑ1 = z1, XBS = xbs0 and θ̂ = theta0 (default: the params' θ₀), Υ = 0."""
        p = self.params
        c0, d0 = theta0 if theta0 is not None else (p.theta0_c, p.theta0_d)
        z1, c0, d0 = float(z1), float(c0), float(d0)
        x = [0.0] * xbs_kernels.X_SIZE
        x[kern.X_W1], x[kern.X_W2] = z1, p.xbs0 + c0 / self._a * z1  # w2 = z2 + (ĉ/a) z1
        x[kern.X_C], x[kern.X_D] = c0, d0
        x[kern.X_Y_PREV] = z1
        x[kern.X_V_PREV] = math.nan  # no previous instant
        x[kern.X_SIGMA] = 1.0 if z1 >= 0 else -1.0
        x[kern.X_SINCE_SWITCH] = math.inf
        self._x = self._vector(x)
        self._u = 0.0  # u of the last step (for Ψ)
        self._ran = False  # the last step integrated (Ψ defined)
        self._fresh = True  # no step since the reset: the next estimate is not yet valid
        self.substeps = 0  #: RK4 sub-steps of the last step
        self._last = self._estimate(frozen=True)

    @property
    def psi(self) -> tuple[tuple[float, float], tuple[float, float]]:
        """Ψ(t, u, y) at the end of the last step (zero while held; for the excitation monitor)."""
        if not self._ran:
            return _ZERO_PSI
        x = self._x
        y = float(x[kern.X_Y_PREV])
        lam_dot = (y - float(x[kern.X_Q_PREV])) / float(x[kern.X_V_PREV])
        return ((lam_dot * y, 0.0), (self._nba * self._u, lam_dot))  # form (2a)

    @property
    def upsilon(self) -> tuple[tuple[float, float], tuple[float, float]]:
        u11, u12, u21, u22 = (float(v) for v in self._x[kern.X_U11 : kern.X_U22 + 1])
        return ((u11, u12), (u21, u22))

    @property
    def w_hat(self) -> tuple[float, float]:
        return (float(self._x[kern.X_W1]), float(self._x[kern.X_W2]))

    @property
    def last(self) -> XbsEstimate:
        return self._last

    def step(
        self,
        z1_mps2: float | None,
        u_papers: float,
        vx_mps: float,
        dt_s: float,
        slip: float | None = None,
        vx_dot_mps2: float | None = None,
        edge_interval_s: float | None = None,
    ) -> XbsEstimate:
        """Advance one control period to the instant of this measurement.

        ``z1_mps2`` None means no measurement this period: the observer propagates its model
        with y = ŵ1 (no innovation). ``u_papers`` is the mean pressure rate over the period.
        ``slip`` and ``vx_dot_mps2`` feed the exact λ̇ (``lambda_dot: exact``); when either is
        missing the step uses the slides' λ̇ ≈ z1/v_x. ``edge_interval_s`` is the encoder's
        current edge period (the ECU's :class:`~hil_bench.estimators.xbs_model.EdgePeriod`);
        None means unknown, and only v_x then decides the valid range.
        """
        if not (dt_s > 0 and _isfinite(dt_s)):
            raise ValueError(f"dt_s must be > 0, got {dt_s!r}")
        measured = z1_mps2 is not None and _isfinite(z1_mps2)
        q1 = 0.0
        if self._exact and slip is not None and vx_dot_mps2 is not None:
            q1 = float(slip * vx_dot_mps2)
            if not _isfinite(q1):
                q1 = 0.0
        if not (_isfinite(vx_mps) and vx_mps >= self._min_speed):
            # v_x not bounded away from 0: hold the state (Theorem 1 assumption).
            x = self._x
            x[kern.X_SINCE_SWITCH] += dt_s
            if measured:
                x[kern.X_Y_PREV] = float(z1_mps2)
            x[kern.X_Q_PREV] = q1
            x[kern.X_V_PREV] = math.nan
            self._ran = self._fresh = False
            self._last = self._estimate(frozen=True)
            return self._last
        # the valid range of the inputs (sparse edges or low speed: z1 is poor and |λ̇| large):
        # outside it θ̂ holds (Γ(t) = 0) and the estimate is flagged not valid
        trusted = vx_mps >= self._valid_speed and (
            edge_interval_s is None or edge_interval_s <= self._valid_edge
        )
        adapt = self._adapt and trusted
        u = float(u_papers) if _isfinite(u_papers) else 0.0
        z1 = float(z1_mps2) if measured else 0.0
        r = self._kernel(self._x, self._k, z1, measured, u, float(vx_mps), float(dt_s), q1, adapt)
        if r[5] < 0 or not -XBS_DIVERGED < r[1] < XBS_DIVERGED:
            # numerical failure or divergence (a burst of implausible inputs): restart ŵ from the
            # measurement. θ̂ is kept: the projection holds it finite and inside its box, so it
            # is not what diverged, and it is the road learnt so far (snow: XBS RMSE 6.04 → 5.88)
            self.restarts += 1
            x = self._x
            self.reset(
                z1 if measured else float(x[kern.X_W1]), (float(x[kern.X_C]), float(x[kern.X_D]))
            )
            return self._last
        self.substeps = r[5]
        self._u = u
        self._ran = True
        xbs = r[1]
        if xbs < self._xbs_min:
            xbs = self._xbs_min
        elif xbs > self._xbs_max:
            xbs = self._xbs_max
        est = _new_estimate(
            XbsEstimate,
            (r[0], xbs, r[2], r[3], r[4], False, trusted and not self._fresh, adapt and measured),
        )
        self._fresh = False
        self._last = est
        return est

    # -- internals -------------------------------------------------------------------------------

    def _estimate(self, frozen: bool) -> XbsEstimate:
        """The estimate of a step that did not integrate (reset, held below min_speed_mps)."""
        x = self._x
        w1, w2, c, d = (float(x[i]) for i in (kern.X_W1, kern.X_W2, kern.X_C, kern.X_D))
        sigma = int(x[kern.X_SIGMA])
        # slides: inverse change of coordinates ẑ2 = ŵ2 − (ĉ/a) ŵ1, clamped to the XBS range
        xbs = min(max(w2 - c / self._a * w1, self._xbs_min), self._xbs_max)
        return XbsEstimate(w1, xbs, c, d, sigma, frozen, False, False)


_isfinite = math.isfinite
#: builds the estimate from a tuple without NamedTuple.__new__'s Python-level call
_new_estimate = tuple.__new__


def _array(values: list[float]) -> np.ndarray:
    return np.array(values, dtype=np.float64)
