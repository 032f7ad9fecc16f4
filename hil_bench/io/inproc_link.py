"""The ``inproc`` transport: links of one process exchange frame bytes through queues.

Links on the same ``channel`` name behave like nodes on one bus: a frame sent by one is
queued for every other link on the channel that subscribes to its ID, in order and without
loss. The frames are the encoded bytes, so the codec, the E2E checks and the accounting are
those of the other transports (for tests, sweeps and ``fast`` mode).
"""

from __future__ import annotations

import threading
import time
from collections.abc import Sequence
from typing import Any, ClassVar

from hil_bench.io.frame import Frame
from hil_bench.io.frame_queue import FrameQueue
from hil_bench.io.link import Link, LinkConfigError

_CHANNELS: dict[str, list[InprocLink]] = {}
_LOCK = threading.Lock()


class InprocLink(Link):
    """In-memory link; config: ``channel`` (name shared by the links that talk)."""

    kind: ClassVar[str] = "inproc"
    DEFAULTS: ClassVar[dict[str, Any]] = {"channel": "default"}

    def _check_config(self) -> None:
        if not self.config["channel"]:
            raise LinkConfigError("channel", "a non-empty channel name", "''", self.source)

    def _open(self) -> None:
        self._queue: FrameQueue[Frame] = FrameQueue()
        with _LOCK:
            _CHANNELS.setdefault(self.config["channel"], []).append(self)

    def _close(self) -> None:
        with _LOCK:
            members = _CHANNELS.get(self.config["channel"], [])
            if self in members:
                members.remove(self)
            if not members:
                _CHANNELS.pop(self.config["channel"], None)

    def _send_bytes(self, frames: Sequence[Frame]) -> None:
        with _LOCK:
            peers = [p for p in _CHANNELS.get(self.config["channel"], ()) if p is not self]
        for peer in peers:
            wanted = peer._subscribe_ids
            for frame in frames:
                if frame.frame_id in wanted:
                    peer._queue.put(frame)

    def _recv_bytes(self, timeout_s: float) -> tuple[int, bytes, int] | None:
        frame = self._queue.get(timeout_s)
        if frame is None:
            return None
        return frame.frame_id, frame.data, time.monotonic_ns()
