"""A FIFO from a transport's receive threads to the node's thread, with a timeout that holds.

``queue.SimpleQueue.get(timeout=t)`` can block far past ``t``: when its internal lock is free
on entry (a ``put`` came while nobody waited, and the item was taken with ``get_nowait``), the
first attempt takes the lock at once, the queue is still empty, and the time left is
recomputed; if the deadline has passed by more than 1 µs meanwhile (a preemption, the GIL),
the time left is negative, and a negative wait means *forever* to
``PyThread_acquire_lock_timed`` — it then returns only at the next ``put``
(``Modules/_queuemodule.c``, CPython 3.10–3.14; ``threading.Lock.acquire`` guards against
exactly this, SimpleQueue does not). In the realtime plant, which polls with timeouts of tens
of µs before each deadline and whose peers answer only what it sends, that was a deadlock: the
intermittent Zenoh soak stall of issue 10 (the plant stuck in ``get(timeout=22 µs)`` at
period 4 838 for 30 s, the ECU waiting for that period's frames). Reproduce with
``python -m hil_bench.io.frame_queue`` (a few in 20 000 trials here).

Same structure as SimpleQueue — a deque and a lock released to signal "not empty" — but the
wait is ``Lock.acquire(timeout=remaining)`` with ``remaining > 0`` checked first.
"""

from __future__ import annotations

import threading
import time
from collections import deque
from typing import Generic, TypeVar

T = TypeVar("T")


class FrameQueue(Generic[T]):
    """Many producers (receive threads), one consumer; ``get`` returns None on timeout."""

    __slots__ = ("_items", "_signal")

    def __init__(self) -> None:
        self._items: deque[T] = deque()
        self._signal = threading.Lock()  # held while the consumer may sleep; released by put
        self._signal.acquire()

    def put(self, item: T) -> None:
        self._items.append(item)  # before the signal: a consumer that wakes finds it
        signal = self._signal
        if signal.locked():  # no signal pending yet
            try:  # noqa: SIM105 (a with-statement costs several times this per frame)
                signal.release()
            except RuntimeError:  # another producer posted it in between
                pass

    def get(self, timeout_s: float = 0.0) -> T | None:
        """The oldest item, waiting at most ``timeout_s`` (0: do not wait) for one."""
        items = self._items
        if items:
            return items.popleft()
        if timeout_s <= 0.0:
            return None
        deadline = time.monotonic() + timeout_s
        while True:
            # a release may be stale (its item already taken): then the loop goes round
            self._signal.acquire(timeout=timeout_s)
            if items:
                return items.popleft()
            timeout_s = deadline - time.monotonic()
            if timeout_s <= 0.0:
                return None

    def qsize(self) -> int:
        return len(self._items)


def _reproduce(trials: int = 20_000) -> None:
    """Count timed gets that outlive their timeout, SimpleQueue against FrameQueue."""
    import queue

    simple: queue.SimpleQueue[int] = queue.SimpleQueue()

    def simple_get(timeout_s: float) -> int | None:
        try:
            return simple.get(timeout=timeout_s) if timeout_s > 0 else simple.get_nowait()
        except queue.Empty:
            return None

    ours: FrameQueue[int] = FrameQueue()
    for name, get, put in (
        ("SimpleQueue", simple_get, simple.put),
        ("FrameQueue", ours.get, ours.put),
    ):
        stuck = 0
        for _ in range(trials):
            put(0)
            get(0.0)  # takes the item without waiting: the signal lock is left released
            rescue = threading.Timer(0.05, put, args=(1,))  # ends a get stuck past its 1 µs
            rescue.start()
            stuck += get(1e-6) == 1  # 1: it waited for the rescue, 50 ms
            rescue.cancel()
            rescue.join()
            while get(0.0) is not None:
                pass
        print(f"{name}: get(timeout=1 µs) waited for the next put in {stuck} of {trials} trials")


if __name__ == "__main__":
    _reproduce()
