"""Reassembling control periods from the messages of a link or a recording, on the ECU's clock.

Over a link a period arrives as separate messages: its encoder edges, the pressure and
drum-speed samples, then the period marker (and, in the ``signals: true`` research mode,
the truth, which travels at a lower priority and may come later). :class:`PeriodInbox`
turns that stream back into control steps, in step order, for the ECU.

The ECU's control task runs on its own clock, one step per control period, as a real ECU's
timer task does; the period marker only says "period k is complete" early. So:

- the marker of a period later than the last step computes that period at once (normal case);
- a **tick** of the ECU's clock (:meth:`PeriodInbox.tick`) computes a period whose marker has
  not come — bus-off, a burst of lost frames, a lost or delayed marker — with whatever did
  arrive (maybe nothing), under a marker built from the ECU's own notion of time, so the
  diagnostics see the inputs go stale on time. Where the tick comes from depends on the mode:
  lockstep, the plant's announcement that its link faults withheld the marker (the period
  index is the ECU's time there, so the run stays deterministic); realtime, the ECU's monotonic
  clock; fast inproc, the loop that knows the marker did not arrive;
- a marker of a period already computed is **late** (a delayed frame): it computes nothing, its
  samples join the next step, where their time stamps make them old (LINK_DELAY).

Order: within a period the plant sends edges, the pressure sample, the drum-speed sample, then
the marker; the samples and the marker carry the period's end instant. A sample or marker that
arrives behind one that was sent after it — an older time stamp, or the same instant in the
wrong place — was reordered on the way (:attr:`PeriodInbox.reordered`): that is how the ECU sees
a reorder across frame types, which the per-type alive counters cannot show. Edges are left
out: an edge's own time stamp may lie on either side of a period boundary under edge jitter (a
sensor fault, not the link's), and an edge older than the previous edge is the encoder
diagnostics' LINK_REORDER already. A step back by more than ``restart_ticks`` is not a reorder
but a restarted plant clock (CLOCK_JUMP, the diagnostics' concern).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from hil_bench.clock import signed_diff
from hil_bench.messages import (
    TIMER_BITS,
    DrumSpeedSample,
    EncoderEdge,
    PeriodEnd,
    PressureSample,
    Truth,
)

#: Rank of each sample in the plant's sending order within one period (marker last).
_PRESSURE, _DRUM, _MARKER = 1, 2, 3
_TIMER_MASK = (1 << TIMER_BITS) - 1
#: A marker (or sample) this many control periods behind the newest is a restarted plant, not a
#: delayed or reordered frame: the inbox starts its clock over on it (a delay that long is a
#: dead link anyway).
RESTART_PERIODS = 50


@dataclass(frozen=True)
class Period:
    """What the ECU computes one step from (a sample is None when none arrived for it).

    ``end`` is the period's marker, or — when the step runs on the ECU's clock without it —
    a marker built from the ECU's own time (``on_time`` False). ``reordered``: frames that
    arrived out of the plant's sending order since the last step.
    """

    edges: tuple[EncoderEdge, ...]
    pressure: PressureSample | None
    drum_speed: DrumSpeedSample | None
    end: PeriodEnd
    truth: Truth | None
    on_time: bool = True
    reordered: int = 0


def period_end_ticks(step: int, control_period_s: float, timer_tick_s: float) -> int:
    """The capture-timer reading at the end of period ``step`` — as the plant stamps it
    (``Plant.step``: floor((k + 1) T / tick), modulo the timer width)."""
    return math.floor((step + 1) * control_period_s / timer_tick_s + 1e-6) & _TIMER_MASK


class PeriodInbox:
    """Messages in, control steps out (module docstring).

    Without ``control_period_s`` and ``timer_tick_s`` there is no clock: :meth:`tick` is
    unavailable and every step waits for its marker (replay of a recording).
    """

    def __init__(
        self,
        needs_truth: bool = False,
        *,
        control_period_s: float | None = None,
        timer_tick_s: float | None = None,
    ) -> None:
        self.needs_truth = needs_truth
        self.control_period_s = control_period_s
        self.timer_tick_s = timer_tick_s
        self.restart_ticks = (
            math.inf
            if control_period_s is None or timer_tick_s is None
            else RESTART_PERIODS * control_period_s / timer_tick_s
        )
        self._edges: list[EncoderEdge] = []
        self._pressure: PressureSample | None = None
        self._drum: DrumSpeedSample | None = None
        self._watchdog = False  # a late marker's watchdog bit still counts
        self._closed: dict[int, tuple[Any, ...]] = {}
        self._truth: dict[int, Truth] = {}
        self.last_step = -1  #: last period handed out (the ECU's clock)
        self.late_markers = 0  #: markers of periods already computed (delayed frames)
        self.ticks = 0  #: steps computed on the ECU's clock without their marker
        self.reordered = 0  #: frames received out of the plant's sending order
        self.restarts = 0  #: markers that started the clock over (a restarted plant)
        self._newest_marker = -1  # the latest period a marker has closed (not the clock's)
        self._reordered_pending = 0
        self._last_ticks: int | None = None  # newest plant time stamp received
        self._last_rank = _PRESSURE

    def push(self, msg: Any) -> list[Period]:
        """Take one message; return the steps it completes (often none, at most a few)."""
        if isinstance(msg, EncoderEdge):
            self._edges.append(msg)
        elif isinstance(msg, PressureSample):
            self._order(msg.t_ticks, _PRESSURE)
            self._pressure = msg
        elif isinstance(msg, DrumSpeedSample):
            self._order(msg.t_ticks, _DRUM)
            self._drum = msg
        elif isinstance(msg, PeriodEnd):
            self._order(msg.t_ticks, _MARKER)
            if self.is_restart(msg.step):
                self.restarts += 1
                self.last_step = self._newest_marker = -1
                self._closed.clear()
            self._newest_marker = max(self._newest_marker, msg.step)
            if msg.step <= self.last_step or msg.step in self._closed:
                self.late_markers += 1
                self._watchdog |= msg.watchdog
                return []
            self._close(msg, on_time=True)
        elif isinstance(msg, Truth) and self.needs_truth:
            self._truth[msg.step] = msg
        else:
            return []
        return self._ready()

    def is_restart(self, step: int) -> bool:
        """Whether a marker of period ``step`` means the plant started over (its clock too):
        far behind the newest *marker* — not behind the ECU's own clock, which after a stall of
        both processes runs ahead of the plant's backlog of markers (a realtime ECU once
        computed 222 periods twice that way, taking the backlog for a restarted plant)."""
        return step < self._newest_marker - RESTART_PERIODS

    def tick(self, step: int) -> list[Period]:
        """The ECU's clock says period ``step`` is over: compute it now if no marker did."""
        if self.control_period_s is None or self.timer_tick_s is None:
            raise RuntimeError("PeriodInbox.tick needs control_period_s and timer_tick_s")
        if step <= self.last_step or step in self._closed or any(s > step for s in self._closed):
            return []
        ticks = period_end_ticks(step, self.control_period_s, self.timer_tick_s)
        self.ticks += 1
        self._close(PeriodEnd(step, ticks, False), on_time=False)
        return self._ready()

    def _close(self, end: PeriodEnd, on_time: bool) -> None:
        if self._watchdog and not end.watchdog:
            end = PeriodEnd(end.step, end.t_ticks, True)
        self._closed[end.step] = (
            tuple(self._edges), self._pressure, self._drum, end, on_time, self._reordered_pending,
        )  # fmt: skip
        self._edges.clear()
        self._pressure = self._drum = None
        self._watchdog = False
        self._reordered_pending = 0

    def _order(self, t_ticks: int, rank: int) -> None:
        """Count a sample or marker that arrives behind one the plant sent after it."""
        last = self._last_ticks
        if last is not None:
            back = signed_diff(last, t_ticks, TIMER_BITS)  # > 0: older than the newest seen
            if back > self.restart_ticks:
                last = None  # the plant's clock restarted: start the order over
            elif back > 0 or (back == 0 and rank < self._last_rank):
                self.reordered += 1
                self._reordered_pending += 1
                return
            elif back == 0:
                self._last_rank = rank
                return
        self._last_ticks = t_ticks
        self._last_rank = rank

    def _ready(self) -> list[Period]:
        out = []
        for step in sorted(self._closed):
            if self.needs_truth and step not in self._truth:
                break
            edges, pressure, drum, end, on_time, reordered = self._closed.pop(step)
            self.last_step = max(self.last_step, step)
            truth = self._truth.pop(step, None)
            out.append(Period(edges, pressure, drum, end, truth, on_time, reordered))
        return out
