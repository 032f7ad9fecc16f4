"""Wall-clock pacing for realtime mode: fixed-period deadlines, lateness and misses measured.

Sleeping to the deadline is late by the scheduler's wake-up latency; sleeping to shortly
before it and then spinning trades a little CPU for precision (DESIGN §9: sleep to ≈ 200 µs
before each deadline, then spin: p99 ≈ 250–350 µs late at 12–17 % CPU on these machines).
A period whose start is late by more than one period is a missed deadline; the schedule is
not shifted (the plant's time stays tied to the wall clock), so a long pause shows as several
misses and the following periods run back to back until caught up.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

#: Time before a deadline at which sleeping stops and spinning starts, s.
SPIN_S = 200e-6


class PeriodClock:
    """Deadlines t0 + k·period on ``time.monotonic_ns``; records the lateness of each wake-up."""

    def __init__(self, period_s: float, t0_ns: int | None = None, spin_s: float = SPIN_S) -> None:
        self.period_ns = round(period_s * 1e9)
        self.t0_ns = time.monotonic_ns() if t0_ns is None else t0_ns
        self.spin_ns = round(spin_s * 1e9)
        self.lateness_ns: list[int] = []

    def deadline_ns(self, k: int) -> int:
        return self.t0_ns + k * self.period_ns

    def wait_until(self, k: int, poll: Callable[[float], None] | None = None) -> int:
        """Block until deadline k; ``poll(timeout_s)`` is called while waiting (receive work).

        Returns and records the lateness in ns.
        """
        target = self.deadline_ns(k)
        spin_from = target - self.spin_ns
        while (now := time.monotonic_ns()) < spin_from:
            remaining_s = (spin_from - now) * 1e-9
            if poll is not None:
                poll(remaining_s)
            else:
                time.sleep(remaining_s)
        while (now := time.monotonic_ns()) < target:
            pass
        late = now - target
        self.lateness_ns.append(late)
        return late

    def misses(self) -> int:
        return sum(1 for late in self.lateness_ns if late > self.period_ns)


class StepClock:
    """The realtime ECU's own control-period clock: which period is overdue without its marker.

    Period k ends at ``t0 + (k + 1)·period`` on ``time.monotonic_ns`` (``t0``: the plant's time
    origin, shared by the processes of one host); its marker is expected by then plus
    ``grace_s`` (the link's latency and the scheduler's wake-up, DESIGN §9). Past that the ECU
    runs the period on its own clock (``PeriodInbox.tick``), so a silent link goes stale on time.
    """

    def __init__(self, period_s: float, grace_s: float) -> None:
        self.period_ns = round(period_s * 1e9)
        self.grace_ns = round(grace_s * 1e9)
        self.t0_ns: int | None = None

    def overdue(self, now_ns: int) -> int | None:
        """The newest period whose marker is overdue at ``now_ns`` (None: none yet, or no t0)."""
        if self.t0_ns is None:
            return None
        k = (now_ns - self.t0_ns - self.grace_ns) // self.period_ns - 1
        return k if k >= 0 else None

    def wait_s(self, now_ns: int, last_step: int) -> float:
        """Time until the marker of the period after ``last_step`` is overdue (inf: no t0)."""
        if self.t0_ns is None:
            return float("inf")
        due = self.t0_ns + (last_step + 2) * self.period_ns + self.grace_ns
        return max(due - now_ns, 0) * 1e-9


def percentiles_ms(samples_ns: list[int] | np.ndarray) -> dict[str, float | None]:
    """p50 / p99 / max of nanosecond samples, in ms (None without samples)."""
    if len(samples_ns) == 0:
        return {"p50": None, "p99": None, "max": None}
    a = np.asarray(samples_ns, dtype=float) * 1e-6
    return {
        "p50": float(np.percentile(a, 50)),
        "p99": float(np.percentile(a, 99)),
        "max": float(a.max()),
    }
