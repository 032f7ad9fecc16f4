"""The incremental windows behind the diagnostics and the drum-speed filter, against the scans
they replace (brute force over the same history), on random streams."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hil_bench.ecu.diagnostics.sensors import SampleMonitor
from hil_bench.ecu.diagnostics.windows import SlidingMax, TimedHistory
from hil_bench.estimators.drum_speed import DrumSpeedFilter, DrumSpeedParams, line_fit_weights

SETTINGS = settings(max_examples=80, deadline=None)
values = st.floats(-1e6, 1e6, allow_nan=False) | st.sampled_from([0.0, 1.0, math.inf])


@SETTINGS
@given(n=st.integers(1, 12), xs=st.lists(values, min_size=1, max_size=80))
def test_sliding_max_is_the_max_of_the_last_n(n, xs):
    w = SlidingMax(n)
    for k, x in enumerate(xs):
        w.push(x)
        window = xs[max(0, k + 1 - n) : k + 1]
        assert w.max == max(window) and w.size == len(window)


@SETTINGS
@given(
    n=st.integers(1, 30),
    steps=st.lists(st.tuples(st.integers(0, 3), values, st.floats(-5, 40)), min_size=1),
    span=st.floats(0, 40),
)
def test_timed_history_span_max_and_range_sum(n, steps, span):
    h, hist, t = TimedHistory(n), [], 0.0
    for dt, v, start in steps:
        t += dt  # times non-decreasing, repeats allowed
        h.push(t, v)
        hist = [*hist, (t, v)][-n:]
        assert h.max_since(start) == max((u for s, u in hist if s >= start), default=-math.inf)
        seen = [u for s, u in hist if start <= s <= start + span]
        count, total = h.range(start, start + span)
        assert count == len(seen)
        assert total == sum(seen) or (math.isnan(total) and math.isnan(sum(seen)))


def _sorted_median_noisy(d2: list[float], limit: float) -> bool:
    """The scan the noise check replaces: sorted window, upper median, against the limit."""
    return sorted(d2)[len(d2) // 2] / (0.6745 * math.sqrt(6.0)) > limit


@SETTINGS
@given(xs=st.lists(st.floats(0, 2), min_size=3, max_size=60), window=st.integers(2, 16))
def test_noise_count_equals_the_sorted_median(xs, window):
    """SampleMonitor's noise verdict (a count beyond the limit) is the sorted median's."""
    m = SampleMonitor(0.01, 0.0, 0.3, -1e9, 1e9, 1e12, 1e-3, window)
    m.stuck_n = None  # judge the noise alone
    d2: list[float] = []
    for k, x in enumerate(xs):
        bad = m.check(k * 1e-3, x, x)
        if k >= 2:
            d2 = [*d2, abs(xs[k] - 2 * xs[k - 1] + xs[k - 2])][-window:]
        expected = len(d2) > window // 2 and _sorted_median_noisy(d2, 0.3)
        assert bad == expected


def test_drum_filter_equals_the_weights_over_long_streams():
    """The running sums give the closed-form LS line (numpy dot with the weights) to 1e-9
    over 20 windows and more, through re-sums; a non-finite sample is forgotten."""
    n, period = 41, 1e-3
    slope_w, level_w = line_fit_weights(n, period)
    rng = np.random.default_rng(7)
    v = np.round(30.0 - 9.0 * np.arange(2000) * period + 0.02 * rng.standard_normal(2000), 3)
    f = DrumSpeedFilter(DrumSpeedParams(window_s=0.04, period_s=period))
    for k, x in enumerate(v):
        out = f.step(float(x))
        assert out.valid == (k >= n - 1)
        if out.valid:
            w = v[k - n + 1 : k + 1]
            assert out.vx_dot_mps2 == pytest.approx(float(w @ slope_w), abs=1e-9)
            assert out.vx_mps == pytest.approx(float(w @ level_w), abs=1e-9)
    assert not math.isfinite(f.step(math.inf).vx_mps)
    for x in v[: 2 * n]:
        out = f.step(float(x))
    assert out.vx_dot_mps2 == pytest.approx(float(v[n : 2 * n] @ slope_w), abs=1e-9)
