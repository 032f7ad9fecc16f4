"""Encoder edge sequencing: unwrap the capture timer and the edge counter, check each edge's
plausibility against the current speed, and keep the tooth index locked to the wheel.

The encoder interface reports, per edge, a 32-bit wrapping capture-timer value and a 16-bit
wrapping edge counter (``hil_bench.messages``). :class:`EdgeSequencer` turns that into accepted
edges ``(ticks, index)``: ``ticks`` the unwrapped capture time (an unbounded int), ``index`` the
unwrapped edge index, whose value modulo the edges per revolution is the tooth index the
compensation is locked to (nominal edge angle = 2π·index/edges_per_rev).

Fault handling (count jumps and interval plausibility, cf. issue 6 "plausibility of edge intervals
against the current speed"). Let d be the counter increment and q the number of edge pitches the
interval spans, q = round(Δt / T_e) with T_e the expected pitch time (the mean of the last two
accepted intervals, i.e. one full pitch also when both edges of a tooth are used):

- d = q = 1: a normal edge;
- d = q > 1: edge events were lost on the way (the counter saw them): no re-lock needed;
- q ≠ d: the counter disagrees with the timing — a missed edge (q > d, e.g. a broken tooth) or a
  spurious one (q < d) — and the index is advanced by q, not d (re-lock); q = 0 drops the edge;
- Δt/T_e too far from any integer: the edge is held as *pending* and judged with the next one
  (a glitch between two real edges explains both); if still unexplained the sequence restarts
  and the lock is reported lost (``EdgeCheck.lock_lost``) so the compensation resets.

The timing check runs only while the speed is high enough that a wheel cannot change the pitch
time by the tolerance within one pitch (``check_min_speed_radps``); below it the counter is
trusted. Counter steps d ≤ 0 (duplicate or direction glitch) and timer steps backwards are
dropped and reported.

How a raw edge follows the previous one (:func:`classify_step`: forward, reordered, duplicate,
backwards, no step) is decided here once, for the sequencer and for the ECU's encoder
diagnostics alike; the wrap arithmetic is :mod:`hil_bench.clock`'s. The physical plausibility
of an interval, with worst-case bounds and a flag per kind, is the diagnostics'
(``hil_bench.ecu.diagnostics.encoder``); the ratio test here serves the index lock, and its
verdict (``EdgeCheck.fault``), which the ECU reports as EDGE_GAP, also catches missed edges
at low speed under high pressure that worst-case bounds must accept.

References: the plausibility test follows common ABS wheel-speed practice (period ratio
against the previous period).
"""

from __future__ import annotations

import math
from typing import NamedTuple

from hil_bench.clock import EDGE_COUNT_MODULUS, TIMER_MODULUS, signed_diff
from hil_bench.messages import EDGE_COUNT_BITS, TIMER_BITS, EncoderEdge

#: Largest pitch multiple the timing check resolves; longer gaps trust the counter.
_MAX_CHECKED_PITCHES = 16

# How a raw edge follows the previous raw edge (plain ints: this runs per edge).
FORWARD = 0  #: timer and counter both stepped forward: an edge to judge
REORDERED = 1  #: the timer stepped back: delivered out of order (older than the last edge)
DUPLICATE = 2  #: neither timer nor counter moved: the same edge again
BACKWARDS = 3  #: the counter stepped back: a direction glitch
NO_STEP = 4  #: an edge without a count step, or counts without time


def classify_step(dt_ticks: int, dc: int) -> int:
    """Classify a raw edge by its signed timer step ``dt_ticks`` and counter step ``dc``
    (both from :func:`hil_bench.clock.signed_diff`) against the previous raw edge."""
    if dt_ticks < 0:
        return REORDERED
    if dt_ticks == 0 and dc == 0:
        return DUPLICATE
    if dc < 0:
        return BACKWARDS
    if dc == 0 or dt_ticks == 0:
        return NO_STEP
    return FORWARD


class AcceptedEdge(NamedTuple):
    """An edge the sequencer accepts: unwrapped capture ticks and unwrapped edge index.

    (A named tuple, built per edge from a plain tuple: a frozen dataclass costs 1 µs more.)"""

    ticks: int
    index: int


class EdgeCheck:
    """What the sequencer concluded from one raw edge.

    Per edge, so built cheaply: only ``accepted`` is set on construction, the verdicts are
    class-level ``False`` until the sequencer raises one on the instance."""

    fault = False  #: a missed, lost, spurious or inconsistent edge was detected
    relocked = False  #: the index was corrected away from the counter (missed/extra edge)
    lock_lost = False  #: the index may be off: anything angle-locked must reset
    restart = False  #: the first accepted edge starts a new contiguous sequence

    def __init__(self) -> None:
        #: edges to use, in order (0, 1 or 2 with a resolved pending)
        self.accepted: list[AcceptedEdge] = []

    def __repr__(self) -> str:
        return (
            f"EdgeCheck(accepted={self.accepted!r}, fault={self.fault}, relocked="
            f"{self.relocked}, lock_lost={self.lock_lost}, restart={self.restart})"
        )


class EdgeSequencer:
    """Unwraps raw :class:`EncoderEdge` values and keeps the edge index locked (module doc)."""

    def __init__(
        self,
        edges_per_rev: int,
        timer_tick_s: float,
        check_min_speed_radps: float,
        ratio_tolerance: float,
        max_gap_s: float,
    ) -> None:
        if not 0.0 < ratio_tolerance < 0.5:
            raise ValueError(f"ratio_tolerance must be in (0, 0.5), got {ratio_tolerance}")
        self._pitch_rad = 2.0 * math.pi / edges_per_rev
        self._tol = ratio_tolerance
        # The check runs when the expected pitch time is at most this many ticks.
        self._check_max_ticks = self._pitch_rad / check_min_speed_radps / timer_tick_s
        self._max_gap_ticks = max_gap_s / timer_tick_s
        self.reset()

    def reset(self) -> None:
        self._last_raw_ticks: int | None = None
        self._ticks = 0  # unwrapped ticks of the last raw edge seen
        self._last_count: int | None = None
        self._index = 0  # index of the last accepted edge
        self._history: list[tuple[int, int]] = []  # (ticks, index) of the last 3 accepted
        self._pending: tuple[int, int] | None = None  # (ticks, counter increment) held back

    def forget_timing(self) -> None:
        """Drop the interval history (after a standstill): the next edge is not checked."""
        self._history = self._history[-1:]
        self._pending = None

    def _expected_pitch_ticks(self) -> float | None:
        """Mean pitch time over the last two accepted intervals if the check applies, else None."""
        if len(self._history) < 3:
            return None
        (t_a, i_a), (t_b, i_b) = self._history[-3], self._history[-1]
        t_e = (t_b - t_a) / (i_b - i_a)
        return t_e if 0.0 < t_e <= self._check_max_ticks else None

    def _accept(self, check: EdgeCheck, ticks: int, steps: int) -> None:
        index = self._index = self._index + steps
        check.accepted.append(_new_edge(AcceptedEdge, (ticks, index)))
        history = self._history
        history.append((ticks, index))
        if len(history) > 3:
            del history[0]

    def _restart(self, check: EdgeCheck, ticks: int, steps: int) -> None:
        check.restart = True
        self._history = []
        self._accept(check, ticks, steps)

    def push(self, edge: EncoderEdge) -> EdgeCheck:
        """Process one raw edge (edges must be pushed in capture order)."""
        check = EdgeCheck()
        raw_t = edge.t_ticks % TIMER_MODULUS
        count = edge.count % EDGE_COUNT_MODULUS
        last_raw_t = self._last_raw_ticks
        if last_raw_t is None:
            self._last_raw_ticks, self._ticks, self._last_count = raw_t, raw_t, count
            self._index = count  # tooth index = raw count until the counter first wraps
            self._restart(check, raw_t, 0)
            return check
        step_t = signed_diff(raw_t, last_raw_t, TIMER_BITS)
        d = signed_diff(count, self._last_count, EDGE_COUNT_BITS)
        if classify_step(step_t, d) != FORWARD:
            # Timer not advancing, or the counter stands still / runs backwards: drop it.
            check.fault = True
            if d < 0:
                self._last_count = count  # follow the counter; timing re-locks the index
            return check
        self._last_raw_ticks = raw_t
        ticks = self._ticks = self._ticks + step_t
        self._last_count = count
        if d != 1:
            check.fault = True

        t_e = self._expected_pitch_ticks()
        if self._pending is not None:
            self._resolve_pending(check, ticks, d, t_e)
            return check
        since_ticks = ticks - self._history[-1][0]
        if since_ticks > self._max_gap_ticks:
            self._restart(check, ticks, d)  # after a long gap nothing is left to check against
            return check
        if t_e is None:
            self._accept(check, ticks, d)  # too slow (or too early) to check: trust the counter
            return check
        ratio = since_ticks / t_e
        q = round(ratio)
        if q > _MAX_CHECKED_PITCHES:
            self._restart(check, ticks, d)  # a long gap: the speed may have changed, trust d
            return check
        if abs(ratio - q) > self._tol:
            check.fault = True
            self._pending = (ticks, d)  # judge it together with the next edge
            return check
        if q != d:
            check.fault = check.relocked = True
        if q == 0:
            return check  # a spurious edge: drop it (its counts are not added to the index)
        self._accept(check, ticks, q)
        return check

    def _resolve_pending(self, check: EdgeCheck, ticks: int, d: int, t_e: float | None) -> None:
        pending_ticks, pending_d = self._pending  # type: ignore[misc]
        self._pending = None
        if t_e is not None:
            ratio = (ticks - self._history[-1][0]) / t_e
            q = round(ratio)
            if q >= 1 and abs(ratio - q) <= self._tol:
                # The pending edge was a glitch between two real edges: drop it.
                check.fault = check.relocked = True
                self._accept(check, ticks, q)
                return
        # Unexplained: the timing (and so the index) cannot be trusted any more.
        check.fault = check.lock_lost = True
        self._restart(check, pending_ticks, pending_d)
        self._accept(check, ticks, d)


#: builds an :class:`AcceptedEdge` from a tuple without NamedTuple.__new__'s Python-level call
_new_edge = tuple.__new__
