"""Links and time: the link's counter increments, sample age and staleness, the plant's watchdog.

- the link counts lost, resynchronised (a burst), corrupt, duplicated, reordered and late
  frames (``hil_bench.io.stats.LinkStats``); any increment raises its flag;
- a sample stamped more than ``delay_limit_periods`` before the control instant is late
  (LINK_DELAY), one stamped in the future means the plant's clock restarted (CLOCK_JUMP);
- no sample of a sensor for longer than ``stale_after_s`` is STALE_INPUT;
- the plant's :class:`~hil_bench.messages.PeriodEnd` watchdog bit is PLANT_WATCHDOG.

Plant time going backwards (a restart) is the aggregator's: it resets every check.

A sensor's timing keeps its state in a float array and steps in plain-float kernels (as the
other per-sample checks, :mod:`.state`), which the sensor's channel kernel calls.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from hil_bench.clock import TIMER_MODULUS, signed_diff
from hil_bench.ecu.diagnostics.state import ArrayChecked
from hil_bench.estimators.jit import jit_enabled, kernel
from hil_bench.faults.flags import FLAG_BITS as F
from hil_bench.messages import TIMER_BITS

#: link counter (``LinkStats``) -> the flag an increment raises
LINK_COUNTER_FLAGS = (
    ("lost", F.LINK_LOSS),
    ("resyncs", F.LINK_LOSS),  # a counter jump beyond the check window: a burst
    ("corrupt", F.LINK_CORRUPT),
    ("duplicates", F.LINK_DUPLICATE),
    ("reordered", F.LINK_REORDER),
    ("late", F.LINK_DELAY),
    # the plant's report (SecurityStatus): no degradation of its own, the plant's watchdog
    # already treats a rejected command as a missing one
    ("security_rejected", F.COMMAND_REJECTED),
)


def link_flags(events: Mapping[str, int] | None, watchdog: bool) -> int:
    """Flags of the link's counter increments since the last step and the plant's watchdog."""
    flags = F.PLANT_WATCHDOG if watchdog else F.NONE
    if events:
        for key, flag in LINK_COUNTER_FLAGS:
            if events.get(key, 0) > 0:
                flags |= flag
    return flags


class SampleTiming(ArrayChecked):
    """Age and staleness of one sensor's samples, on plant time."""

    def __init__(self, tick_s: float, period_s: float, stale_after_s: float, delay_limit_s: float):
        self.tick_s = tick_s
        self.period_s = period_s
        self.stale_after_s = stale_after_s
        self.delay_limit_s = delay_limit_s
        c = np.zeros(IC_SIZE)
        c[IC_TICK] = tick_s
        c[IC_FUTURE] = -period_s  # an age below this (younger than −1 period): the future
        c[IC_STALE_AFTER] = stale_after_s
        c[IC_DELAY_LIMIT] = delay_limit_s
        self._c = c
        self._s = np.zeros(I_SIZE)
        self.reset()

    @property
    def last_sample_s(self) -> float:
        """Plant time of the last sample's instant (−inf: none yet)."""
        return self._s.item(I_LAST_SAMPLE)

    def reset(self) -> None:
        self._s[I_LAST_SAMPLE] = -math.inf

    def age_flags(self, t_s: float, now: int, sample_ticks: int) -> int:
        """A sample arrived for the period ending at ``t_s`` (timer reading ``now``)."""
        return timing_age(self._s, self._c, t_s, now, sample_ticks)

    def stale(self, t_s: float, start_s: float) -> int:
        """No sample arrived: stale once the last one (or the start) is too long ago."""
        return timing_stale(self._s, self._c, t_s, start_s)


# -- kernels -------------------------------------------------------------------------------
I_LAST_SAMPLE, I_SIZE = range(2)
IC_TICK, IC_FUTURE, IC_STALE_AFTER, IC_DELAY_LIMIT, IC_SIZE = range(5)
_CLOCK_JUMP, _LINK_DELAY, _STALE_INPUT = F.CLOCK_JUMP, F.LINK_DELAY, F.STALE_INPUT


def timing_age(s: np.ndarray, c: np.ndarray, t_s: float, now: int, sample_ticks: int) -> int:
    """A sample stamped ``sample_ticks`` arrived for the period ending at ``t_s`` (timer
    reading ``now``): CLOCK_JUMP if stamped in the future, LINK_DELAY if too old."""
    age_s = _signed_diff(now, sample_ticks % TIMER_MODULUS, TIMER_BITS) * c[IC_TICK]
    if age_s < c[IC_FUTURE]:
        return _CLOCK_JUMP  # stamped in the future
    s[I_LAST_SAMPLE] = t_s - (0.0 if age_s < 0.0 else age_s)  # t − max(age, 0)
    return _LINK_DELAY if age_s > c[IC_DELAY_LIMIT] else 0


def timing_stale(s: np.ndarray, c: np.ndarray, t_s: float, start_s: float) -> int:
    """No sample arrived: stale once the last one (or the start) is too long ago."""
    last_s = s[I_LAST_SAMPLE]
    since = start_s if start_s > last_s else last_s  # max(last, start)
    return _STALE_INPUT if t_s - since > c[IC_STALE_AFTER] else 0


#: True when the kernels are numba-compiled (cached on disk next to this module).
COMPILED = jit_enabled()
_signed_diff = kernel(signed_diff)  # the clock's wrap arithmetic, compiled for the kernels
timing_age = kernel(timing_age)
timing_stale = kernel(timing_stale)
