"""FrameQueue: the receive FIFO of every link, with a timeout that holds (the soak stall)."""

from __future__ import annotations

import threading
import time

from hil_bench.io.frame_queue import FrameQueue

RESCUE = -1


def test_fifo_and_empty():
    q: FrameQueue[int] = FrameQueue()
    assert q.get(0.0) is None
    for i in range(5):
        q.put(i)
    assert q.qsize() == 5
    assert [q.get(0.0) for _ in range(6)] == [0, 1, 2, 3, 4, None]


def test_timeout_returns_none_after_waiting():
    q: FrameQueue[int] = FrameQueue()
    t0 = time.monotonic()
    assert q.get(0.02) is None
    assert time.monotonic() - t0 >= 0.02  # waited (no upper bound: the machine is shared)


def test_a_blocked_get_wakes_on_put_from_another_thread():
    q: FrameQueue[int] = FrameQueue()
    threading.Timer(0.05, q.put, args=(7,)).start()
    assert q.get(30.0) == 7


def test_expired_deadline_after_a_stale_signal_never_waits_for_the_next_put():
    """The case SimpleQueue gets wrong: signal left released, item already taken, a timeout of
    1 µs. A get that waited past its deadline would wait for the next put; a rescuer thread
    provides that put only if the consumer makes no progress for 0.5 s, and must never have to.
    """
    q: FrameQueue[int] = FrameQueue()
    progress = [0]
    rescues = [0]
    done = threading.Event()

    def rescuer() -> None:
        seen = -1
        while not done.wait(0.5):
            if progress[0] == seen:
                rescues[0] += 1
                q.put(RESCUE)
            seen = progress[0]

    watcher = threading.Thread(target=rescuer, daemon=True)
    watcher.start()
    try:
        for i in range(20_000):
            q.put(i)
            assert q.get(0.0) == i  # the signal lock stays released
            got = q.get(1e-6)
            assert got in (None, RESCUE)
            progress[0] = i
    finally:
        done.set()
        watcher.join()
    assert rescues[0] == 0


def test_many_producers_one_consumer_lose_nothing():
    q: FrameQueue[tuple[int, int]] = FrameQueue()
    n = 5_000

    def produce(p: int) -> None:
        for i in range(n):
            q.put((p, i))

    producers = [threading.Thread(target=produce, args=(p,)) for p in range(4)]
    for t in producers:
        t.start()
    got: dict[int, list[int]] = {p: [] for p in range(4)}
    while sum(map(len, got.values())) < 4 * n:
        item = q.get(10.0)
        assert item is not None
        got[item[0]].append(item[1])
    for t in producers:
        t.join()
    assert all(seq == list(range(n)) for seq in got.values())  # per-producer order kept
    assert q.get(0.0) is None
