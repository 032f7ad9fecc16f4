"""Links and time: the link's counter increments, sample age and staleness, the plant's watchdog.

- the link counts lost, resynchronised (a burst), corrupt, duplicated, reordered and late
  frames (``hil_bench.io.stats.LinkStats``); any increment raises its flag;
- a sample stamped more than ``delay_limit_periods`` before the control instant is late
  (LINK_DELAY), one stamped in the future means the plant's clock restarted (CLOCK_JUMP);
- no sample of a sensor for longer than ``stale_after_s`` is STALE_INPUT;
- the plant's :class:`~hil_bench.messages.PeriodEnd` watchdog bit is PLANT_WATCHDOG.

Plant time going backwards (a restart) is the aggregator's: it resets every check.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

from hil_bench.clock import TIMER_MODULUS, signed_diff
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


class SampleTiming:
    """Age and staleness of one sensor's samples, on plant time."""

    def __init__(self, tick_s: float, period_s: float, stale_after_s: float, delay_limit_s: float):
        self.tick_s = tick_s
        self.period_s = period_s
        self.stale_after_s = stale_after_s
        self.delay_limit_s = delay_limit_s
        self._future_s = -period_s  # older than this (i.e. younger than −1 period): future
        self.reset()

    def reset(self) -> None:
        self.last_sample_s = -math.inf

    def age_flags(self, t_s: float, now: int, sample_ticks: int) -> int:
        """A sample arrived for the period ending at ``t_s`` (timer reading ``now``)."""
        age_s = signed_diff(now, sample_ticks % TIMER_MODULUS, TIMER_BITS) * self.tick_s
        if age_s < self._future_s:
            return _CLOCK_JUMP  # stamped in the future
        # t − max(age, 0), the builtin written out (≈ 0.2 µs a call)
        self.last_sample_s = t_s - (0.0 if age_s < 0.0 else age_s)
        return _LINK_DELAY if age_s > self.delay_limit_s else 0

    def stale(self, t_s: float, start_s: float) -> int:
        """No sample arrived: stale once the last one (or the start) is too long ago."""
        last_s = self.last_sample_s
        since = start_s if start_s > last_s else last_s  # max(last, start)
        return _STALE_INPUT if t_s - since > self.stale_after_s else 0


_CLOCK_JUMP, _LINK_DELAY, _STALE_INPUT = F.CLOCK_JUMP, F.LINK_DELAY, F.STALE_INPUT
