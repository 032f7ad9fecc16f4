"""Sliding windows the diagnostics keep per period, at O(1) or O(log n) cost per sample.

- :class:`SlidingMax`: the maximum of the last ``n`` values, with a monotonic deque (each
  value enters and leaves it once: amortised O(1); Lemire, "Streaming maximum-minimum filter
  using no more than three comparisons per element", Nordic J. Computing 13(4), 2006).
- :class:`TimedHistory`: the last ``n`` (time, value) samples with the maximum over any
  recent span (the monotonic deque searched by time) and the sum over a time range.

Both return exactly what the scan over the window they replace returns (a max does not
depend on the order of evaluation; the range sum adds in time order).
"""

from __future__ import annotations

import math
from bisect import bisect_left, bisect_right
from collections import deque
from itertools import islice


class SlidingMax:
    """max() of the last ``n`` pushed values."""

    def __init__(self, n: int) -> None:
        if n < 1:
            raise ValueError(f"window must hold at least one value, got {n}")
        self.n = n
        self.reset()

    def reset(self) -> None:
        self._seq: deque[int] = deque()  # push numbers of the candidates, oldest first
        self._val: deque[float] = deque()  # their values, strictly decreasing
        self._pushed = 0
        self.size = 0  #: how many values the window holds (at most ``n``)

    def push(self, value: float) -> None:
        seq, val = self._seq, self._val
        while val and val[-1] <= value:  # dominated: never the max again
            val.pop()
            seq.pop()
        k = self._pushed  # this value's push number
        seq.append(k)
        val.append(value)
        self._pushed = k + 1
        if self.size < self.n:
            self.size += 1
        elif seq[0] <= k - self.n:  # the front left the window
            seq.popleft()
            val.popleft()

    @property
    def max(self) -> float:
        """The window's maximum (``-inf`` when empty)."""
        return self._val[0] if self._val else -math.inf


class TimedHistory:
    """The last ``n`` samples (t, v), times non-decreasing, with span max and range sums."""

    def __init__(self, n: int) -> None:
        self.n = n
        self.reset()

    def reset(self) -> None:
        self.times: deque[float] = deque(maxlen=self.n)
        self.values: deque[float] = deque(maxlen=self.n)
        # monotonic deque of the window's suffix maxima: push number, time, value
        self._peak_seq: deque[int] = deque()
        self._peak_t: deque[float] = deque()
        self._peak_v: deque[float] = deque()
        self._pushed = 0

    def push(self, t: float, v: float) -> None:
        self.times.append(t)
        self.values.append(v)
        ps, pt, pv = self._peak_seq, self._peak_t, self._peak_v
        while pv and pv[-1] <= v:  # dominated: never a suffix maximum again
            pv.pop()
            pt.pop()
            ps.pop()
        k = self._pushed  # this sample's push number
        ps.append(k)
        pt.append(t)
        pv.append(v)
        self._pushed = k + 1
        if ps[0] <= k - self.n:  # the front left the window
            ps.popleft()
            pt.popleft()
            pv.popleft()

    def max_since(self, start: float) -> float:
        """max of the values with t >= ``start`` (``-inf`` if none): the first suffix maximum
        at or after ``start``, found by bisection on the peaks' times."""
        i = bisect_left(self._peak_t, start)
        return self._peak_v[i] if i < len(self._peak_v) else -math.inf

    def range(self, t_a: float, t_b: float) -> tuple[int, float]:
        """(count, sum) of the values with ``t_a <= t <= t_b``, summed in time order."""
        i = bisect_left(self.times, t_a)
        j = bisect_right(self.times, t_b)
        if j <= i:
            return 0, 0.0
        return j - i, sum(islice(self.values, i, j))
