"""A node's lossless record of the frames it sends, kept in memory and saved at the stop.

Observation never blocks the loop (DESIGN §10, CONVENTIONS 13): the live path to the monitor
may drop, so each node keeps its own complete record of what it put on the wire — the plant
its sensor frames and truth, the ECU its commands and estimates — and the monitor assembles
the run folder from those records after the stop (:func:`merge_logs`, then the same decoder
as a live link). Recording a frame is two list appends (≈ 0.1 µs); nothing touches the disk
until :meth:`FrameLog.save` at the stop.

File format (``<node>_frames.npz``, numpy's uncompressed ``.npz``): ``t_ns`` (int64, wall clock
``time.time_ns`` of the send, so records of one host merge in order), ``frame_id`` (uint16),
``length`` (uint8), ``is_fd`` (bool) and ``data`` (uint8, the frames' bytes concatenated).
"""

from __future__ import annotations

import time
from collections.abc import Iterable, Iterator, Sequence
from pathlib import Path

import numpy as np

from hil_bench.io.frame import Frame


class FrameLog:
    """Frames sent by one node, in send order, with their wall-clock send time.

    Has the ``record`` method of :class:`~hil_bench.io.recording.BusRecorder`, so a link takes
    either as its ``recorder``; received frames (``rx=True``) are not kept — every frame is
    recorded once, by its sender.
    """

    #: a link skips the per-frame ``record`` call for received frames when this is False
    records_rx = False

    def __init__(self) -> None:
        self._t_ns: list[int] = []
        self._frames: list[tuple[int, bytes, bool]] = []

    def __len__(self) -> int:
        return len(self._frames)

    def record(
        self, frame_id: int, data: bytes, is_fd: bool, rx: bool, timestamp_s: float | None = None
    ) -> None:
        if rx:
            return
        self._t_ns.append(time.time_ns() if timestamp_s is None else round(timestamp_s * 1e9))
        self._frames.append((frame_id, data, is_fd))

    def record_sent(self, frames: Sequence[Frame], fd_ids: frozenset[int]) -> None:
        """All frames of one send call, stamped once."""
        now = time.time_ns()
        t_ns, out = self._t_ns, self._frames
        for frame_id, data in frames:
            t_ns.append(now)
            out.append((frame_id, data, frame_id in fd_ids))

    def clear(self) -> None:
        self._t_ns.clear()
        self._frames.clear()

    def save(self, path: Path) -> Path:
        """Write the record atomically (a ``.tmp`` file renamed), off the hot path."""
        frames = self._frames
        lengths = np.fromiter((len(f[1]) for f in frames), np.uint8, len(frames))
        data = np.frombuffer(b"".join(f[1] for f in frames), np.uint8)
        tmp = path.with_name(f".{path.name}.tmp")
        with tmp.open("wb") as fh:
            np.savez(
                fh,
                t_ns=np.asarray(self._t_ns, np.int64),
                frame_id=np.fromiter((f[0] for f in frames), np.uint16, len(frames)),
                length=lengths,
                is_fd=np.fromiter((f[2] for f in frames), bool, len(frames)),
                data=data,
            )
        tmp.replace(path)
        return path


def load_log(path: Path) -> list[tuple[int, int, bytes, bool]]:
    """``(t_ns, frame_id, data, is_fd)`` of every frame of a saved record, in send order."""
    with np.load(path) as z:
        t_ns, ids, lengths, fds = z["t_ns"], z["frame_id"], z["length"], z["is_fd"]
        data = z["data"].tobytes()
    ends = np.cumsum(lengths, dtype=np.int64)
    starts = ends - lengths
    return [
        (int(t), int(i), data[s:e], bool(fd))
        for t, i, s, e, fd in zip(
            t_ns.tolist(), ids.tolist(), starts.tolist(), ends.tolist(), fds.tolist(), strict=True
        )
    ]


def merge_logs(
    logs: Iterable[list[tuple[int, int, bytes, bool]]],
) -> Iterator[tuple[int, int, bytes, bool]]:
    """The frames of several records in time order (stable: a node's own order is kept)."""
    merged = [(frame[0], n, k, frame) for n, log in enumerate(logs) for k, frame in enumerate(log)]
    merged.sort(key=lambda x: x[:3])
    for _, _, _, frame in merged:
        yield frame
