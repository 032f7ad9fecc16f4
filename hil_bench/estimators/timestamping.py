"""Time-stamping: wheel angle, speed and acceleration from the last n encoder edges.

Model (slides part II, "Time-stamping algorithm"; Merry et al. 2010, 2013): the wheel angle
over the last n events (t_i, θ_i) is approximated by a polynomial of order m,

    θ(t) = p_m t^m + ... + p_1 t + p_0,          solved for p in the least-squares sense,
    ω(t) = Σ_{i≥1} i p_i t^{i-1},   α(t) = Σ_{i≥2} i (i-1) p_i t^{i-2}.

Conditioning (Merry 2010): time is shifted to the latest event and scaled by the window span,
τ = (t_i − t_k)/(t_k − t_{k−n+1}) ∈ [−1, 0], and the angle is taken relative to the latest
event, so the normal equations stay well conditioned for any timer value. Skip (Merry 2013):
with skip s the fit uses every s-th event (k, k−s, …), spanning s times more angle for the
same cost. Time cap (an extension for fast transients at low speed): with ``max_span_s`` set,
events older than that before the latest are left out (at least m + 2 are kept), so the
window's delay stays bounded in time when the wheel is slow. Clamp (Merry 2010): no further
edge has been seen since t_k, so the true angle at the evaluation instant lies in
[θ_k, θ_k + Δ); the estimated angle is clipped to that interval.

Gaps and standstill (departure from the textbook form, which extrapolates forever): when no
edge has come for ``overdue_factor`` times the pitch time the fit predicts, the estimate is
no longer a fit but a bound — the speed decays like 1/gap from the value it had when the edge
became overdue (any faster wheel would have produced an edge) and α is the derivative of that
decay; after ``standstill_timeout_s`` without an edge the wheel is reported at rest (ω = α = 0,
``moving`` False) and the window is cleared so that the next motion starts a fresh fit. A
negative fitted speed (the single-channel encoder cannot sense direction) is reported as rest.

Cost (issue 10.3, a per-period budget): the window is a ring of two arrays and the normal
equations over it — the per-edge cost, n ≈ 30 events — are one kernel, :func:`fit_window`,
compiled by numba (``cache=True``); with numba disabled (``HIL_BENCH_JIT=0``) the same source runs
as Python. Both give the bits of the plain-Python implementation it replaced: the operation
order is kept and numba runs without ``fastmath`` (no reassociation, no FMA contraction). The
per-period evaluation is plain floats (:meth:`PolyFit.motion`).

References: R. Merry, M. van de Molengraft, M. Steinbuch, Mechatronics 20(1), 2010; 23(5), 2013.
"""

from __future__ import annotations

import math
from enum import Enum
from typing import NamedTuple

import numpy as np

from hil_bench.estimators.jit import at_warm_up, jit_enabled, kernel


class FitMode(Enum):
    """How an estimate was formed."""

    EMPTY = "empty"  #: fewer than two edges since the last reset: nothing is known
    FIT = "fit"  #: the polynomial fit, evaluated at the instant
    DECAY = "decay"  #: edge overdue: the speed is a decaying bound, not a fit
    STANDSTILL = "standstill"  #: no edge for longer than the timeout: at rest


class PolyFit(NamedTuple):
    """A fitted polynomial around the latest edge: θ(t_k + dt) = θ_k + Σ_j c_j dt^j (SI units).

    ``coeffs[j]`` is c_j in rad/s^j; ``coeffs[0]`` is the fit's offset from the measured θ_k.
    (A named tuple: built at every edge, cheaply.)
    """

    coeffs: tuple[float, ...]
    events: int  #: events the fit used
    full: bool  #: the window is filled (n events, or as many as the time cap lets in)

    def angle_offset(self, dt_s: float) -> float:
        """θ(t_k + dt) − θ_k in rad."""
        total = 0.0
        for j, c in enumerate(self.coeffs):
            total += c * dt_s**j
        return total

    def derivative(self, order: int, dt_s: float) -> float:
        """d^order θ/dt^order at t_k + dt (order 1: ω in rad/s, 2: α in rad/s², 3: jerk)."""
        total = 0.0
        for j in range(order, len(self.coeffs)):
            total += math.perm(j, order) * self.coeffs[j] * dt_s ** (j - order)
        return total

    def motion(self, dt_s: float) -> tuple[float, float, float]:
        """(θ − θ_k, ω, α) at t_k + dt in one call, per order written out: the values of
        :meth:`angle_offset` and :meth:`derivative` (orders 1, 2) bit for bit — each term
        (j!/(j−d)!·c_j)·dt^(j−d) with dt^j as ``dt**j``, summed from 0.0 and the lowest power up
        (dt⁰ = 1 and dt¹ = dt exactly)."""
        c = self.coeffs
        if len(c) == 4:
            c0, c1, c2, c3 = c
            dt2, dt3 = dt_s**2, dt_s**3
            return (
                0.0 + c0 + c1 * dt_s + c2 * dt2 + c3 * dt3,
                0.0 + c1 + 2 * c2 * dt_s + 3 * c3 * dt2,
                0.0 + 2 * c2 + 6 * c3 * dt_s,
            )
        if len(c) == 3:
            c0, c1, c2 = c
            return 0.0 + c0 + c1 * dt_s + c2 * dt_s**2, 0.0 + c1 + 2 * c2 * dt_s, 0.0 + 2 * c2
        return self.angle_offset(dt_s), self.derivative(1, dt_s), self.derivative(2, dt_s)


class TimeStampingResult(NamedTuple):
    """The time-stamping estimate at one instant (a named tuple: built every period)."""

    mode: FitMode
    angle_rad: float  #: estimated angle (unwrapped, nominal edge angles), clamped if enabled
    omega_radps: float
    alpha_radps2: float
    gap_s: float  #: time since the latest edge


class TimeStampingFit:
    """Least-squares polynomial fit of order m through the last n edges (module docstring).

    Positions are given in edge pitches (``index`` for the raw estimate; a corrected, fractional
    position for the tooth-table baseline); times in unwrapped capture-timer ticks.
    """

    def __init__(
        self,
        order: int,
        events: int,
        skip: int,
        edges_per_rev: int,
        timer_tick_s: float,
        clamp: bool,
        overdue_factor: float,
        standstill_timeout_s: float,
        max_span_s: float | None = None,
    ) -> None:
        if not 1 <= order <= 3 or events < order + 1 or skip < 1:
            raise ValueError(
                f"need 1 <= order <= 3, events >= order + 1, skip >= 1; got {order}, {events}, "
                f"{skip}"
            )
        self._order = order
        self._events = events
        self._skip = skip
        self._pitch_rad = 2.0 * math.pi / edges_per_rev
        self._tick_s = timer_tick_s
        self._clamp = clamp
        self._overdue_factor = overdue_factor
        self._timeout_s = standstill_timeout_s
        # the kernel takes a float; a negative cap means none
        self._max_span_ticks = -1.0 if max_span_s is None else max_span_s / timer_tick_s
        # the window: a ring of the last (n − 1)·s + 1 edges, newest at ``_head``
        size = (events - 1) * skip + 1
        self._ticks = np.zeros(size, dtype=np.int64)
        self._positions = np.zeros(size)
        self.reset()

    def reset(self) -> None:
        self._count = 0  # edges in the ring
        self._head = -1
        self._latest: tuple[int, float] | None = None
        self._fit: PolyFit | None = None
        self._omega_k = 0.0  # the cached fit's ω at the latest edge

    def push(self, ticks: int, position: float) -> None:
        """Add an edge: capture time (unwrapped ticks) and position (edge pitches)."""
        size = self._ticks.shape[0]
        head = self._head + 1
        if head == size:
            head = 0
        self._ticks[head] = ticks
        self._positions[head] = position
        self._head = head
        if self._count < size:
            self._count += 1
        self._latest = (ticks, position)
        self._fit = None

    @property
    def latest(self) -> tuple[int, float] | None:
        """(ticks, position) of the latest edge, or None."""
        return self._latest

    def fit(self) -> PolyFit | None:
        """The polynomial through the window (cached until the next push); None below 2 edges."""
        if self._fit is not None or self._count < 2:
            return self._fit
        used, span_ticks, capped, p0, p1, p2, p3 = fit_window(
            self._ticks, self._positions, self._head, self._count, self._skip, self._events,
            self._order, self._max_span_ticks,
        )  # fmt: skip
        if used == 0:
            return None
        # back from scaled time τ = (t − t_k)/span and pitches to seconds and radians:
        # c_j = p_j Δ / span^j (span⁰ = 1 exactly), for the order the window allows
        order = min(self._order, used - 1)
        span_s = span_ticks * self._tick_s
        pitch = self._pitch_rad
        coeffs = (p0 * pitch, p1 * pitch / span_s, p2 * pitch / span_s**2, p3 * pitch / span_s**3)
        fit = _new_fit(PolyFit, (coeffs[: order + 1], used, capped or used == self._events))
        self._fit = fit
        self._omega_k = fit.motion(0.0)[1]  # ω at the latest edge (= fit.derivative(1, 0.0))
        return fit

    def evaluate(self, gap_s: float) -> TimeStampingResult:
        """Angle, speed and acceleration ``gap_s`` after the latest edge (module docstring)."""
        latest = self._latest
        fit = self._fit  # the cached fit; fit() computes it after a push
        if fit is None:
            fit = self.fit()
        if latest is None or fit is None:
            return TimeStampingResult(FitMode.EMPTY, 0.0, 0.0, 0.0, gap_s)
        theta_k = latest[1] * self._pitch_rad
        if gap_s > self._timeout_s:
            self.reset()
            return TimeStampingResult(FitMode.STANDSTILL, theta_k, 0.0, 0.0, gap_s)
        omega_k = self._omega_k
        overdue_s = self._overdue_factor * self._pitch_rad / omega_k if omega_k > 0 else 0.0
        if gap_s > overdue_s:
            # Bound decaying like 1/gap from the speed at the overdue instant (departure, above).
            omega = max(fit.derivative(1, overdue_s), 0.0) * overdue_s / gap_s
            return TimeStampingResult(
                FitMode.DECAY, theta_k + self._pitch_rad, omega, -omega / gap_s, gap_s
            )
        offset, omega, alpha = fit.motion(gap_s)
        angle = theta_k + offset
        if self._clamp:  # Merry 2010: the angle stays in the quantisation interval
            # min(max(angle, θ_k), θ_k + Δ), the builtins written out (≈ 0.8 µs a period)
            angle = theta_k if theta_k > angle else angle
            top = theta_k + self._pitch_rad
            angle = top if top < angle else angle
        if omega <= 0.0:
            return _new_result(TimeStampingResult, (_FIT, angle, 0.0, 0.0, gap_s))
        return _new_result(TimeStampingResult, (_FIT, angle, omega, alpha, gap_s))


#: builds a result from a tuple without NamedTuple.__new__'s Python-level call (per period)
_new_result = tuple.__new__
_new_fit = tuple.__new__  # the same for the fit (per edge)
_FIT = FitMode.FIT  # read every period: a module constant, not the enum's class lookup


# -- kernel --------------------------------------------------------------------------------
# fmt: off


def fit_window(ticks: np.ndarray, positions: np.ndarray, head: int, count: int, skip: int,
               events: int, order: int, max_span_ticks: float
               ) -> tuple[int, int, bool, float, float, float, float]:
    """The least-squares polynomial through the ring's window, in scaled units (Merry 2010).

    The ring holds ``count`` edges, newest at ``head``; the fit uses every ``skip``-th one from
    the newest (k, k − s, …, at most ``events``), the time cap leaving out those older than
    ``max_span_ticks`` (≥ 0; keeps at least m + 2). Returns (events used, span in ticks, capped,
    p_0 … p_3) with θ − θ_k = Δ Σ_j p_j τ^j, τ = (t − t_k)/span ∈ [−1, 0], Δ the pitch
    (p_j = 0 above the order used); events used = 0 when the span is not positive.
    """
    size = ticks.shape[0]
    used = (count - 1) // skip + 1
    if used > events:
        used = events
    t_k = ticks[head]
    pos_k = positions[head]
    capped = False
    if max_span_ticks >= 0.0 and t_k - ticks[(head - (used - 1) * skip) % size] > max_span_ticks:
        # time cap (extension): drop events older than the cap, keep at least m + 2
        keep = 0
        for i in range(used):
            if t_k - ticks[(head - i * skip) % size] <= max_span_ticks:
                keep += 1
        used = min(used, max(keep, order + 2))
        capped = True
    span_ticks = t_k - ticks[(head - (used - 1) * skip) % size]
    if span_ticks <= 0:
        return 0, 0, False, 0.0, 0.0, 0.0, 0.0
    m = min(order, used - 1)
    # Normal equations in scaled time τ ∈ [−1, 0] (Merry 2010), written out for m ≤ 3
    inv_span = 1.0 / span_ticks
    s1 = s2 = s3 = s4 = s5 = s6 = 0.0  # Σ τ^j
    r0 = r1 = r2 = r3 = 0.0  # Σ τ^j y
    for i in range(used):
        at = (head - i * skip) % size
        x = (ticks[at] - t_k) * inv_span
        y = positions[at] - pos_k
        x2 = x * x
        x3 = x2 * x
        s1 += x
        s2 += x2
        s3 += x3
        s4 += x2 * x2
        s5 += x3 * x2
        s6 += x3 * x3
        r0 += y
        r1 += x * y
        r2 += x2 * y
        r3 += x3 * y
    sums = (float(used), s1, s2, s3, s4, s5, s6)
    rhs = (r0, r1, r2, r3)
    # Cholesky of the (m+1)×(m+1) matrix A_ij = Σ τ^(i+j): A = L Lᵀ, then L z = r, Lᵀ p = z
    n = m + 1
    low = np.zeros((4, 4))
    for i in range(n):
        for j in range(i + 1):
            acc = sums[i + j]
            for k in range(j):
                acc -= low[i, k] * low[j, k]
            if i == j:
                if acc < 0.0:
                    raise ValueError("math domain error")  # as math.sqrt in Python
                low[i, j] = math.sqrt(acc)
            else:
                low[i, j] = acc / low[j, j]
    z = np.zeros(4)
    for i in range(n):
        acc = rhs[i]
        for k in range(i):
            acc -= low[i, k] * z[k]
        z[i] = acc / low[i, i]
    p = np.zeros(4)
    for i in range(n - 1, -1, -1):
        acc = z[i]
        for k in range(i + 1, n):
            acc -= low[k, i] * p[k]
        p[i] = acc / low[i, i]
    return (int(used), int(span_ticks), capped,
            float(p[0]), float(p[1]), float(p[2]), float(p[3]))


# fmt: on


#: True when :func:`fit_window` is numba-compiled (cached on disk next to this module).
COMPILED = jit_enabled()
fit_window = kernel(fit_window)


@at_warm_up()
def _warm_up() -> None:
    """:func:`fit_window` on a tiny window (:func:`~hil_bench.estimators.jit.warm_up`)."""
    fit_window(np.arange(4, dtype=np.int64), np.arange(4.0), 3, 4, 1, 4, 3, -1.0)
