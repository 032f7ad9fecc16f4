"""Wheel-acceleration / XBS model of the slides' Part I, its form (2), and the Burckhardt truth.

Model (slides eq. 1a–1b), with z1 = R·ω̇ − v̇_x (wheel acceleration offset) and
z2 = dμ/dλ (the extended braking stiffness, XBS)::

    ż1 = −(a / v_x) z1 z2 − b u                                   (1a)
    ż2 = (c z2 + d) z1 / v_x                                      (1b)
    a = R² F_z / I   [m/s²]       b = R γ_b / I   [m/s² per Pa]   u = Ṗ_b   [Pa/s]

so b·u is in m/s³ (γ_b in N·m per Pa: the rig's 20 N·m/bar is 2e-4 N·m/Pa).

Derivation and what (1a–1b) neglect. With λ = (Rω − v_x)/v_x (negative while braking),
I ω̇ = −R μ(λ) F_z − γ_b P_b and F_z constant:

    λ̇  = (R ω̇ − (1 + λ) v̇_x) / v_x = (z1 − λ v̇_x) / v_x         (exact)
    ż1 = −a z2 λ̇ − b u − v̈_x                                     (exact)
    ż2 = μ''(λ) λ̇,   μ''(λ) = c2 (z2 + c3)  for Burckhardt         (exact)

(1a–1b) follow with λ̇ ≈ z1 / v_x and v̈_x ≈ 0, i.e. they drop
  * the term −λ v̇_x / v_x of λ̇: +a z2 λ v̇_x / v_x in ż1 and −(c z2 + d) λ v̇_x / v_x in ż2
    (it is what makes |λ| grow at constant z1 = 0 while the drum slows down);
  * the drum's jerk −v̈_x in ż1; for an inertial drum of mass M_eq, v̈_x = (F_z/M_eq) z2 λ̇,
    a relative error F_z/(M_eq a) = I/(M_eq R²) on the gain of (1a) (3.8 % on the tudelft rig).
On a motor-driven drum at constant speed both terms vanish and (1a–1b) are exact.

Sign note (DESIGN §3). In the plant's convention (λ ≤ 0 braking, μ(λ) = −μ_B(−λ)), the
Burckhardt curve gives z2 = c1 c2 exp(c2 λ) − c3 and μ'' = c2 (z2 + c3), hence
c = +c2 and d = +c2·c3. The slides' c = −c2, d = −c2·c3 are what the positive-slip
derivative gives. Everything here (and the observers' θ̂) uses the plant convention.

Change of coordinates (slides) w1 = z1, w2 = z2 + (c/a) z1 gives form (2)::

    ẇ = A(t, y) w + B u + Ψ(t, u, y) θ,   y = C w,   θ = (c, d)
    A = (w1/v_x) [[0, −a], [0, 0]],   B = (−b, 0)ᵀ,   C = (1, 0),
    Ψ = [[w1²/v_x, 0], [−(b/a) u, w1/v_x]]

Every w1/v_x there is the slides' approximation of λ̇. The same derivation with the exact
λ̇ = (z1 − λ v̇_x)/v_x (λ from the wheel-speed estimate, v̇_x from the drum) gives the same form
with w1/v_x replaced by λ̇ (and w1²/v_x by λ̇·w1): ẇ1 = −a λ̇ w2 + c λ̇ w1 − b u,
ẇ2 = d λ̇ − (b c / a) u. :func:`slip_rate` gives either; the observers take it as an option
(``lambda_dot: slides | exact``). Only v̈_x stays neglected then.

References: slides Part I (Aguado-Rojas, Pasillas-Lépine, Loría 2018); U. Kiencke and
L. Nielsen, Automotive Control Systems (2000), for the Burckhardt model.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

#: Pascal per bar (bar appears only at the edges: frames, CSV, scenario keys).
PA_PER_BAR = 1.0e5


class BurckhardtLike(Protocol):
    """Anything with the three Burckhardt coefficients (e.g. the plant's BurckhardtParams)."""

    @property
    def c1(self) -> float: ...
    @property
    def c2(self) -> float: ...
    @property
    def c3(self) -> float: ...


@dataclass(frozen=True)
class XbsRig:
    """The known rig constants the observers use (wheel, load, brake gain), SI units."""

    radius_m: float
    inertia_kgm2: float
    vertical_load_n: float
    brake_gain_nm_per_pa: float

    def __post_init__(self) -> None:
        for name in ("radius_m", "inertia_kgm2", "vertical_load_n", "brake_gain_nm_per_pa"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"XbsRig.{name} must be a finite number > 0, got {value!r}")

    @classmethod
    def from_bar(
        cls,
        radius_m: float,
        inertia_kgm2: float,
        vertical_load_n: float,
        brake_gain_nm_per_bar: float,
    ) -> XbsRig:
        """Build from the scenario's brake gain in N·m/bar."""
        return cls(radius_m, inertia_kgm2, vertical_load_n, brake_gain_nm_per_bar / PA_PER_BAR)

    @property
    def a_mps2(self) -> float:
        """a = R² F_z / I (slides, below eq. 1)."""
        return self.radius_m**2 * self.vertical_load_n / self.inertia_kgm2

    @property
    def b_mps2_per_pa(self) -> float:
        """b = R γ_b / I (slides, below eq. 1); b·u in m/s³ for u in Pa/s."""
        return self.radius_m * self.brake_gain_nm_per_pa / self.inertia_kgm2


# --- Burckhardt-derived truth (plant sign convention) ----------------------------------------


def theta_true(road: BurckhardtLike) -> tuple[float, float]:
    """True θ = (c, d) of (1b) for a braking wheel, plant convention: (c2, c2·c3)."""
    return (road.c2, road.c2 * road.c3)


def xbs_true(road: BurckhardtLike, slip: float) -> float:
    """XBS = dμ/dλ = c1 c2 exp(−c2 |λ|) − c3 (same value in either slip convention)."""
    return road.c1 * road.c2 * math.exp(-road.c2 * abs(slip)) - road.c3


def z1_true(radius_m: float, alpha_radps2: float, ax_mps2: float) -> float:
    """Wheel acceleration offset z1 = R·ω̇ − v̇_x (slides, state definition)."""
    return radius_m * alpha_radps2 - ax_mps2


# --- Model (1a–1b), coordinates w, form (2) ---------------------------------------------------


def model_rhs(
    z1: float, z2: float, u_papers: float, vx_mps: float, theta: tuple[float, float], rig: XbsRig
) -> tuple[float, float]:
    """Right-hand side (ż1, ż2) of the reduced model (1a–1b)."""
    c, d = theta
    dz1 = -rig.a_mps2 / vx_mps * z1 * z2 - rig.b_mps2_per_pa * u_papers  # slides eq. (1a)
    dz2 = (c * z2 + d) * z1 / vx_mps  # slides eq. (1b)
    return dz1, dz2


def w_from_z(z1: float, z2: float, c: float, a_mps2: float) -> tuple[float, float]:
    """Change of coordinates w1 = z1, w2 = z2 + (c/a) z1 (slides)."""
    return z1, z2 + c / a_mps2 * z1


def z_from_w(w1: float, w2: float, c: float, a_mps2: float) -> tuple[float, float]:
    """Inverse change of coordinates z1 = w1, z2 = w2 − (c/a) w1 (slides)."""
    return w1, w2 - c / a_mps2 * w1


Matrix2 = tuple[tuple[float, float], tuple[float, float]]


def slip_rate(
    z1_mps2: float, vx_mps: float, slip: float | None = None, vx_dot_mps2: float | None = None
) -> float:
    """λ̇ for the observer: the slides' z1/v_x, or the exact (z1 − λ v̇_x)/v_x when λ, v̇_x given."""
    if slip is None or vx_dot_mps2 is None:
        return z1_mps2 / vx_mps  # slides: λ̇ ≈ z1 / v_x
    return (z1_mps2 - slip * vx_dot_mps2) / vx_mps  # exact, see the module docstring


def form2_a(lam_dot: float, rig: XbsRig) -> Matrix2:
    """A(t, y) = (w1/v_x) [[0, −a], [0, 0]] of form (2a); ``lam_dot`` is the slides' w1/v_x."""
    return ((0.0, -rig.a_mps2 * lam_dot), (0.0, 0.0))


def form2_b(rig: XbsRig) -> tuple[float, float]:
    """B = (−b, 0)ᵀ of form (2a)."""
    return (-rig.b_mps2_per_pa, 0.0)


def form2_psi(y: float, lam_dot: float, u_papers: float, rig: XbsRig) -> Matrix2:
    """Ψ(t, u, y) = [[w1²/v_x, 0], [−(b/a) u, w1/v_x]] of form (2a), with w1/v_x = ``lam_dot``."""
    return (
        (lam_dot * y, 0.0),
        (-rig.b_mps2_per_pa / rig.a_mps2 * u_papers, lam_dot),
    )


def form2_rhs(
    w1: float,
    w2: float,
    u_papers: float,
    vx_mps: float,
    theta: tuple[float, float],
    rig: XbsRig,
) -> tuple[float, float]:
    """ẇ = A(t, y) w + B u + Ψ θ with y = w1 (form 2a); equal to (1a–1b) mapped by w."""
    lam_dot = slip_rate(w1, vx_mps)
    A = form2_a(lam_dot, rig)
    B = form2_b(rig)
    P = form2_psi(w1, lam_dot, u_papers, rig)
    c, d = theta
    dw1 = A[0][0] * w1 + A[0][1] * w2 + B[0] * u_papers + P[0][0] * c + P[0][1] * d
    dw2 = A[1][0] * w1 + A[1][1] * w2 + B[1] * u_papers + P[1][0] * c + P[1][1] * d
    return dw1, dw2


class PressureRateFilter:
    """The model input u = Ṗ_b from the measured pressure: backward difference, optional low-pass.

    The observers use the *measured* pressure rate, not the commanded one: the torque that
    drives z1 comes from the actual pressure, which follows the command only through the
    actuator's delay, lag, rate limit and saturation (a step command has an infinite commanded
    rate). The backward difference over the control period is the exact mean rate over that
    period, so the observer's ∫ b u dt equals b·ΔP: the 0.01 bar quantisation of the sensor
    telescopes instead of accumulating. A low-pass (time_constant_s > 0, backward Euler of
    τ ṙ_f = r − r_f) trades that exactness for noise rejection and adds a lag of τ to the brake
    torque seen by (1a), so the default is 0 (no filter). A missing sample holds the last
    pressure and reports rate 0; the next valid sample then carries the whole change, so the
    integral stays exact.
    """

    def __init__(self, time_constant_s: float = 0.0) -> None:
        if not (math.isfinite(time_constant_s) and time_constant_s >= 0):
            raise ValueError(f"time_constant_s must be >= 0, got {time_constant_s!r}")
        self.time_constant_s = time_constant_s
        self.reset()

    def reset(self, pressure_pa: float | None = None) -> None:
        self._last_pa = pressure_pa
        self._rate_papers = 0.0

    def step(self, pressure_pa: float | None, dt_s: float) -> float:
        """Rate of the measured pressure over the last period, in Pa/s."""
        if pressure_pa is None:
            return 0.0
        if self._last_pa is None:
            self._last_pa = pressure_pa
            return 0.0
        raw = (pressure_pa - self._last_pa) / dt_s
        self._last_pa = pressure_pa
        k = dt_s / (self.time_constant_s + dt_s)
        self._rate_papers += k * (raw - self._rate_papers)
        return self._rate_papers


class Stamped(Protocol):
    """Anything with a capture-timer timestamp (e.g. :class:`hil_bench.messages.EncoderEdge`)."""

    @property
    def t_ticks(self) -> int: ...


class EdgePeriod:
    """The encoder's current edge period, for the observers' valid range (sparse edges).

    The larger of the last edge-to-edge interval and the time since the last edge at the
    control instant: the first says how sparse the edges are (the wheel-acceleration fit sees
    few edges per window and z1 is poor), the second grows through a gap or a stop, so the
    period is never under-estimated while no edge comes. ``inf`` before the second edge.
    Timestamps are capture-timer ticks (``timer_bits`` wide; differences are taken modulo the
    wrap, as the hardware counts).
    """

    def __init__(self, timer_tick_s: float, timer_bits: int = 32) -> None:
        if not (math.isfinite(timer_tick_s) and timer_tick_s > 0):
            raise ValueError(f"timer_tick_s must be > 0, got {timer_tick_s!r}")
        self.timer_tick_s = timer_tick_s
        self._mask = (1 << timer_bits) - 1
        self.reset()

    def reset(self) -> None:
        self._last_ticks: int | None = None
        self._interval_s = math.inf

    def step(self, edges: Sequence[Stamped], now_ticks: int) -> float:
        """Feed this period's edges (in order, with ``t_ticks``); the edge period now, s."""
        if edges:
            last = edges[-1].t_ticks
            prev = edges[-2].t_ticks if len(edges) >= 2 else self._last_ticks
            if prev is not None:
                self._interval_s = ((last - prev) & self._mask) * self.timer_tick_s
            self._last_ticks = last
        if self._last_ticks is None:
            return math.inf
        since_s = ((now_ticks - self._last_ticks) & self._mask) * self.timer_tick_s
        interval_s = self._interval_s
        return since_s if since_s > interval_s else interval_s  # max(): ≈ 0.2 µs a call
