"""The time-stamping fit's kernel (``timestamping.fit_window`` over a ring buffer, issue 10.3)
against the previous implementation, bit for bit, and the numba path against the Python path.

``LegacyFit`` is the fit as it was before the kernel (main @ f5bd032), ported verbatim in its
arithmetic: a deque window, the normal equations in plain Python, a Cholesky solve on lists,
``sum`` for the angle and ``math.perm`` for the derivatives."""

from __future__ import annotations

import math
from collections import deque
from itertools import islice

import numpy as np
import pytest

from hil_bench.estimators import timestamping
from hil_bench.estimators.timestamping import FitMode, PolyFit, TimeStampingFit

EDGES_PER_REV = 60


class LegacyFit:
    """The previous TimeStampingFit (fit and evaluate), verbatim in its arithmetic."""

    def __init__(self, order, events, skip, tick_s, clamp, overdue, timeout, max_span_s=None):
        self.order, self.events, self.skip, self.tick_s = order, events, skip, tick_s
        self.pitch = 2.0 * math.pi / EDGES_PER_REV
        self.clamp, self.overdue, self.timeout = clamp, overdue, timeout
        self.max_span = None if max_span_s is None else max_span_s / tick_s
        self.buffer: deque[tuple[int, float]] = deque(maxlen=(events - 1) * skip + 1)

    def push(self, ticks: int, position: float) -> None:
        self.buffer.append((ticks, position))

    def fit(self):
        if len(self.buffer) < 2:
            return None
        used = list(islice(reversed(self.buffer), 0, None, self.skip))[: self.events]
        t_k, pos_k = used[0]
        capped = False
        if self.max_span is not None and t_k - used[-1][0] > self.max_span:
            keep = sum(1 for t, _ in used if t_k - t <= self.max_span)
            used = used[: max(keep, self.order + 2)]
            capped = True
        span_ticks = t_k - used[-1][0]
        if span_ticks <= 0:
            return None
        order = min(self.order, len(used) - 1)
        inv_span = 1.0 / span_ticks
        s1 = s2 = s3 = s4 = s5 = s6 = 0.0
        r0 = r1 = r2 = r3 = 0.0
        for t, pos in used:
            x = (t - t_k) * inv_span
            y = pos - pos_k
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
        sums = (float(len(used)), s1, s2, s3, s4, s5, s6)
        rhs = [r0, r1, r2, r3][: order + 1]
        size = order + 1
        p = _legacy_solve([[sums[i + j] for j in range(size)] for i in range(size)], rhs)
        span_s = span_ticks * self.tick_s
        coeffs = tuple(p[j] * self.pitch / span_s**j for j in range(size))
        return coeffs, len(used), capped or len(used) == self.events

    def evaluate(self, gap_s: float):
        fit = self.fit()
        if not self.buffer or fit is None:
            return (FitMode.EMPTY, 0.0, 0.0, 0.0, gap_s)
        coeffs = fit[0]
        theta_k = self.buffer[-1][1] * self.pitch
        if gap_s > self.timeout:
            self.buffer.clear()
            return (FitMode.STANDSTILL, theta_k, 0.0, 0.0, gap_s)
        omega_k = _legacy_derivative(coeffs, 1, 0.0)
        overdue_s = self.overdue * self.pitch / omega_k if omega_k > 0 else 0.0
        if gap_s > overdue_s:
            omega = max(_legacy_derivative(coeffs, 1, overdue_s), 0.0) * overdue_s / gap_s
            return (FitMode.DECAY, theta_k + self.pitch, omega, -omega / gap_s, gap_s)
        angle = theta_k + sum(c * gap_s**j for j, c in enumerate(coeffs))
        if self.clamp:
            angle = min(max(angle, theta_k), theta_k + self.pitch)
        omega = _legacy_derivative(coeffs, 1, gap_s)
        alpha = _legacy_derivative(coeffs, 2, gap_s)
        if omega <= 0.0:
            return (FitMode.FIT, angle, 0.0, 0.0, gap_s)
        return (FitMode.FIT, angle, omega, alpha, gap_s)


def _legacy_derivative(coeffs, order, dt_s):
    total = 0.0
    for j in range(order, len(coeffs)):
        total += math.perm(j, order) * coeffs[j] * dt_s ** (j - order)
    return total


def _legacy_solve(a, b):
    n = len(b)
    low = [[0.0] * n for _ in range(n)]
    for i in range(n):
        row = low[i]
        for j in range(i + 1):
            other = low[j]
            acc = a[i][j]
            for k in range(j):
                acc -= row[k] * other[k]
            row[j] = math.sqrt(acc) if i == j else acc / other[j]
    z = [0.0] * n
    for i in range(n):
        acc = b[i]
        for k in range(i):
            acc -= low[i][k] * z[k]
        z[i] = acc / low[i][i]
    x = [0.0] * n
    for i in range(n - 1, -1, -1):
        acc = z[i]
        for k in range(i + 1, n):
            acc -= low[k][i] * x[k]
        x[i] = acc / low[i][i]
    return x


def _edges(rng: np.random.Generator, n: int, slowing: bool) -> list[tuple[int, float]]:
    """Jittered edges of a wheel at 20–120 rad/s (1 µs ticks), slowing down if asked, with
    fractional positions (as the tooth-table baseline pushes) now and then."""
    omega = rng.uniform(20.0, 120.0)
    pitch_ticks = 2.0 * math.pi / EDGES_PER_REV / omega * 1e6
    t, out = int(rng.integers(0, 2**40)), []
    for j in range(n):
        growth = 1.0 + (0.02 * j if slowing else 0.0)
        t += max(1, round(pitch_ticks * growth * rng.uniform(0.97, 1.03)))
        position = float(j) + (rng.normal(0.0, 0.01) if j % 3 == 0 else 0.0)
        out.append((t, position))
    return out


CASES = [
    # order, events, skip, time cap (s)
    (1, 10, 1, None),
    (2, 20, 1, None),
    (3, 30, 1, None),
    (3, 8, 3, None),
    (2, 12, 2, 0.02),
    (3, 30, 1, 0.01),
    (3, 5, 1, 1e-4),  # the cap keeps m + 2 events
]


@pytest.mark.parametrize(("order", "events", "skip", "cap"), CASES)
def test_fit_and_evaluate_are_the_previous_implementations_bit_for_bit(
    order: int, events: int, skip: int, cap: float | None
) -> None:
    rng = np.random.default_rng(order * 100 + events + skip)
    modes: set[FitMode] = set()
    for trial in range(6):
        new = TimeStampingFit(order, events, skip, EDGES_PER_REV, 1e-6, True, 2.5, 0.1, cap)
        old = LegacyFit(order, events, skip, 1e-6, True, 2.5, 0.1, cap)
        edges = _edges(rng, 3 * events * skip + 5, slowing=trial % 2 == 1)
        for k, (ticks, position) in enumerate(edges):
            new.push(ticks, position)
            old.push(ticks, position)
            assert new.latest == old.buffer[-1]
            got, want = new.fit(), old.fit()
            if want is None:
                assert got is None
                continue
            assert got is not None
            assert (got.coeffs, got.events, got.full) == want  # exact, not approx
            # fit and decay; now and then a standstill, which clears both windows
            gaps = (0.0, 1e-4, 7e-4, 3e-3, 0.02) + ((0.2, 1e-4) if k % 11 == 10 else ())
            for gap in gaps:
                result = new.evaluate(gap)
                assert tuple(result) == old.evaluate(gap)
                modes.add(result.mode)
            assert (new.latest is None) == (not old.buffer)
    assert modes == {FitMode.FIT, FitMode.DECAY, FitMode.STANDSTILL, FitMode.EMPTY}


def test_a_window_without_time_span_has_no_fit_as_before() -> None:
    new = TimeStampingFit(2, 5, 1, EDGES_PER_REV, 1e-6, True, 2.5, 0.1)
    old = LegacyFit(2, 5, 1, 1e-6, True, 2.5, 0.1)
    for fit in (new, old):
        fit.push(1000, 0.0)
        fit.push(1000, 1.0)
    assert new.fit() is None and old.fit() is None
    assert new.evaluate(1e-4).mode is FitMode.EMPTY


@pytest.mark.parametrize("n_coeffs", [2, 3, 4])
def test_motion_is_angle_offset_and_derivatives_bit_for_bit(n_coeffs: int) -> None:
    """:meth:`PolyFit.motion` (written out per order) equals the generic sums exactly."""
    rng = np.random.default_rng(n_coeffs)
    for _ in range(500):
        coeffs = tuple(
            float(c)
            for c in rng.normal(0.0, 10.0, n_coeffs) * 10.0 ** rng.integers(-3, 6, n_coeffs)
        )
        fit = PolyFit(coeffs, 10, True)
        for dt in (0.0, -0.0, float(rng.uniform(0.0, 5e-3)), float(rng.uniform(-1e-3, 0.0))):
            want = (fit.angle_offset(dt), fit.derivative(1, dt), fit.derivative(2, dt))
            assert fit.motion(dt) == want
            legacy = (
                sum(c * dt**j for j, c in enumerate(coeffs)),
                _legacy_derivative(coeffs, 1, dt),
                _legacy_derivative(coeffs, 2, dt),
            )
            assert want == legacy


def test_numba_and_python_paths_give_the_same_bits() -> None:
    """The compiled kernel against its own source run as Python (``HIL_BENCH_JIT=0``)."""
    if not timestamping.COMPILED:
        pytest.skip("numba disabled (HIL_BENCH_JIT=0)")
    kernel = timestamping.fit_window
    assert kernel._cache is not None and type(kernel._cache).__name__ == "FunctionCache"
    rng = np.random.default_rng(11)
    for order, events, skip, cap in CASES:
        size = (events - 1) * skip + 1
        edges = _edges(rng, size + 7, slowing=True)
        ticks = np.zeros(size, dtype=np.int64)
        positions = np.zeros(size)
        for k, (t, pos) in enumerate(edges):
            head = k % size
            ticks[head], positions[head] = t, pos
            count = min(k + 1, size)
            if count < 2:
                continue
            args = (
                ticks,
                positions,
                head,
                count,
                skip,
                events,
                order,
                -1.0 if cap is None else cap / 1e-6,
            )
            assert kernel(*args) == kernel.py_func(*args)
