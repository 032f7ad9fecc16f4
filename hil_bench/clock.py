"""Plant time as the ECU and the monitor see it, and the arithmetic of the rig's wrapping counters.

The rig's capture timer (``TIMER_BITS`` wide, one tick = ``timer_tick_s``) and its edge counter
(``EDGE_COUNT_BITS`` wide) are free-running hardware counters that wrap. This module is the one
home of their modular arithmetic: the signed difference of two readings, and the unwrapping of
a stream of readings into a monotonic count. Everything that compares timer or counter values
(the ECU's diagnostics, the edge sequencer, the wheel-speed estimator, the fault injectors, the
monitor) uses these.
"""

from __future__ import annotations

from hil_bench.messages import EDGE_COUNT_BITS, TIMER_BITS

#: values the capture timer and the edge counter take before they wrap
TIMER_MODULUS = 1 << TIMER_BITS
EDGE_COUNT_MODULUS = 1 << EDGE_COUNT_BITS


def signed_diff(a: int, b: int, bits: int) -> int:
    """``a - b`` on a ``bits``-wide wrapping counter, in ``[-2**(bits-1), 2**(bits-1))``.

    The usual modular difference of free-running counters: correct while the true difference
    is less than half a wrap (71 min of the 1 µs, 32-bit timer; 32768 edges of the counter).
    """
    half = 1 << (bits - 1)
    return (a - b + half) % (1 << bits) - half


class TickUnwrapper:
    """Unwraps a free-running ``bits``-wide hardware timer into a monotonic tick count.

    Valid while consecutive readings are less than half a wrap apart (71 min at 1 µs, 32 bit);
    a reading slightly in the past (reordered) steps back rather than forward by a wrap.
    """

    def __init__(self, bits: int) -> None:
        self._bits = bits
        self._last: int | None = None
        self._offset = 0

    def __call__(self, ticks: int) -> int:
        if self._last is not None:
            self._offset += signed_diff(ticks, self._last, self._bits)
        else:
            self._offset = ticks
        self._last = ticks
        return self._offset
