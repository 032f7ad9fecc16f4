"""Freshness values of secured frames: the sender's counter and the receiver's check (SecOC).

The complete freshness value (FV, 64 bit) of one data ID is ``stop << STOP_SHIFT | counter``:
the stop index in the high bits, a counter that only grows within the stop in the low
``STOP_SHIFT`` bits (AUTOSAR SWS SecOC's counter-based FV; the stop plays the role of the
"trip counter" of the FVM profiles). Only the ``TRUNCATED_BITS`` least significant bits of
the counter travel in the frame; the receiver rebuilds the rest as SWS_SecOC_00094 does:

- the counter is the value with those low bits nearest to a reference: the latest accepted
  counter, or — where the receiver knows what to expect, as the plant knows the period a
  command must answer — that expected value (the time-synchronised FV of SecOC, where the
  receiver's clock is the reference; a plain SecOC counter FV takes the latest accepted one);
- the attempt is fresh if it is greater than the latest accepted counter and at most
  ``window`` ahead of the reference (the acceptance window), and then only if its MAC
  verifies — the latest value moves only after a successful verification (SWS_SecOC_00235).

So a repeated or older frame (a replay recorded earlier in the stop) fails the freshness check,
and a frame of an earlier stop fails the MAC (its FV had another stop; the receiver cannot tell
that from a forgery, as in SecOC). The counter is the sender's choice as long as it grows:
:class:`FreshnessCounter` takes a floor, so that an ECU restarted in the middle of a stop
resumes above every value it sent before (the period it answers, for the brake command).
Pure state objects: no I/O, no clock.
"""

from __future__ import annotations

from enum import Enum

STOP_SHIFT = 40  #: bits of the per-stop counter in the complete FV
STOP_MAX = (1 << (64 - STOP_SHIFT)) - 1
COUNTER_MAX = (1 << STOP_SHIFT) - 1
TRUNCATED_BITS = 16  #: counter bits carried in the frame
TRUNCATED_MASK = (1 << TRUNCATED_BITS) - 1
_HALF = 1 << (TRUNCATED_BITS - 1)
#: Default acceptance window: how far ahead of the reference a fresh counter may be.
DEFAULT_WINDOW = 1024


def complete_value(stop: int, counter: int) -> int:
    """The 64-bit FV of ``counter`` in ``stop``."""
    if not 0 <= stop <= STOP_MAX or not 0 <= counter <= COUNTER_MAX:
        raise ValueError(f"freshness out of range: stop {stop}, counter {counter}")
    return (stop << STOP_SHIFT) | counter


def truncated(value: int) -> int:
    """The low TRUNCATED_BITS of an FV: what the frame carries."""
    return value & TRUNCATED_MASK


class FreshnessCounter:
    """Sender side: one strictly growing counter per data ID and stop."""

    __slots__ = ("_last", "_stop")

    def __init__(self, stop: int = 0) -> None:
        self._stop = stop
        self._last = 0

    def begin_stop(self, stop: int) -> None:
        """A new stop: the counter starts again (the stop bits of the FV changed)."""
        self._stop = stop
        self._last = 0

    def next(self, floor: int = 0) -> int:
        """The next complete FV: the counter is ``max(last + 1, floor)``."""
        self._last = max(self._last + 1, floor)
        return complete_value(self._stop, self._last)


class Freshness(Enum):
    """What the receiver's freshness check makes of an attempt (before the MAC check)."""

    FRESH = "fresh"  #: newer than the latest accepted value, within the window
    STALE = "stale"  #: not newer: a repeat or a replay
    BEYOND_WINDOW = "beyond_window"  #: further ahead than the acceptance window


class FreshnessVerifier:
    """Receiver side of one data ID: rebuilds the complete FV and checks it.

    ``candidate(bits)`` gives the complete FV to verify the MAC with and its verdict;
    ``accept(value)`` records it after the MAC verified.
    """

    __slots__ = ("_latest", "_stop", "window")

    def __init__(self, stop: int = 0, window: int = DEFAULT_WINDOW) -> None:
        if not 1 <= window < _HALF:
            raise ValueError(f"acceptance window must be 1..{_HALF - 1}, got {window}")
        self.window = window
        self._stop = stop
        self._latest = 0  # counter of the latest accepted FV in this stop (0: none yet)

    def begin_stop(self, stop: int) -> None:
        """The receiver's stop: FVs of any other stop fail the MAC from now on."""
        self._stop = stop
        self._latest = 0

    @property
    def latest(self) -> int:
        """The complete FV last accepted in this stop (its counter is 0 before the first)."""
        return complete_value(self._stop, self._latest)

    def candidate(self, bits: int, reference: int | None = None) -> tuple[int, Freshness]:
        """The complete FV that the received truncated ``bits`` stand for, and its verdict.

        ``reference`` is the counter the receiver expects next, if it knows one; the latest
        accepted counter otherwise (or if that is newer).
        """
        latest = self._latest
        ref = latest if reference is None else max(reference, latest)
        delta = ((bits - ref + _HALF) & TRUNCATED_MASK) - _HALF  # in [-2^15, 2^15)
        counter = ref + delta  # the nearest counter to ref with these low bits
        if counter <= latest:
            return complete_value(self._stop, max(counter, 0)), Freshness.STALE
        if counter - ref > self.window or counter > COUNTER_MAX:
            return complete_value(self._stop, min(counter, COUNTER_MAX)), Freshness.BEYOND_WINDOW
        return complete_value(self._stop, counter), Freshness.FRESH

    def accept(self, value: int) -> None:
        """Record a verified FV as the latest (only ever forward)."""
        stop, counter = value >> STOP_SHIFT, value & COUNTER_MAX
        if stop != self._stop or counter <= self._latest:
            raise ValueError("accept() takes a fresh candidate of this stop")
        self._latest = counter
