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
from array import array
from collections.abc import Iterable, Iterator, Sequence
from pathlib import Path

import numpy as np

from hil_bench.io.frame import Frame


class FrameLog:
    """Frames sent by one node, in send order, with their wall-clock send time.

    Has the ``record`` method of :class:`~hil_bench.io.recording.BusRecorder`, so a link takes
    either as its ``recorder``; received frames (``rx=True``) are not kept — every frame is
    recorded once, by its sender. The columns are typed arrays (``array``, ``bytearray``): no
    Python object per frame, so a long record costs the garbage collector nothing.
    """

    #: a link skips the per-frame ``record`` call for received frames when this is False
    records_rx = False

    def __init__(self) -> None:
        self._t_ns = array("q")
        self._ids = array("H")
        self._lengths = array("B")
        self._fd = bytearray()
        self._data = bytearray()

    def __len__(self) -> int:
        return len(self._ids)

    def record(
        self, frame_id: int, data: bytes, is_fd: bool, rx: bool, timestamp_s: float | None = None
    ) -> None:
        if rx:
            return
        self._t_ns.append(time.time_ns() if timestamp_s is None else round(timestamp_s * 1e9))
        self._ids.append(frame_id)
        self._lengths.append(len(data))
        self._fd.append(is_fd)
        self._data += data

    def record_sent(self, frames: Sequence[Frame], fd_ids: frozenset[int]) -> None:
        """All frames of one send call, stamped once."""
        now = time.time_ns()
        for frame_id, data in frames:
            self._t_ns.append(now)
            self._ids.append(frame_id)
            self._lengths.append(len(data))
            self._fd.append(frame_id in fd_ids)
            self._data += data

    def clear(self) -> None:
        self.__init__()  # type: ignore[misc]

    def save(self, path: Path) -> Path:
        """Write the record atomically (a ``.tmp`` file renamed), off the hot path."""
        tmp = path.with_name(f".{path.name}.tmp")
        with tmp.open("wb") as fh:
            np.savez(
                fh,
                t_ns=np.frombuffer(self._t_ns, np.int64),
                frame_id=np.frombuffer(self._ids, np.uint16),
                length=np.frombuffer(self._lengths, np.uint8),
                is_fd=np.frombuffer(self._fd, np.uint8).astype(bool),
                data=np.frombuffer(self._data, np.uint8),
            )
        tmp.replace(path)
        return path


def read_record(path: Path) -> dict[str, np.ndarray]:
    """A saved record as its columns (``t_ns``, ``frame_id``, ``length``, ``is_fd``, ``start``,
    ``data``): no Python object per frame until one is asked for."""
    with np.load(path) as z:
        cols = {k: z[k] for k in ("t_ns", "frame_id", "length", "is_fd", "data")}
    ends = np.cumsum(cols["length"], dtype=np.int64)
    cols["start"] = ends - cols["length"]
    return cols


def load_log(path: Path) -> list[tuple[int, int, bytes, bool]]:
    """``(t_ns, frame_id, data, is_fd)`` of every frame of a saved record, in send order."""
    return list(_frames(read_record(path), None))


#: Frames turned into Python objects at a time when a record is read back (bounds the memory).
_CHUNK = 4096


def _frames(
    cols: dict[str, np.ndarray], order: np.ndarray | None
) -> Iterator[tuple[int, int, bytes, bool]]:
    data = cols["data"].tobytes()
    names = ("t_ns", "frame_id", "start", "length", "is_fd")
    n = len(cols["t_ns"])
    for first in range(0, n, _CHUNK):
        pick = slice(first, first + _CHUNK) if order is None else order[first : first + _CHUNK]
        rows = zip(*(cols[k][pick].tolist() for k in names), strict=True)
        for t, i, start, length, fd in rows:
            yield t, i, data[start : start + length], bool(fd)


def merge_records(
    records: Sequence[dict[str, np.ndarray]],
) -> Iterator[tuple[int, int, bytes, bool]]:
    """The frames of several records (:func:`read_record`) in time order, one at a time;
    stable, so a node's own order is kept among frames of the same time stamp."""
    if not records:
        return iter(())
    offsets = np.cumsum([0] + [len(r["data"]) for r in records[:-1]])
    cols = {
        k: np.concatenate([r[k] for r in records]) for k in ("t_ns", "frame_id", "length", "is_fd")
    }
    cols["start"] = np.concatenate(
        [r["start"] + off for r, off in zip(records, offsets, strict=True)]
    )
    cols["data"] = np.concatenate([r["data"] for r in records])
    return _frames(cols, np.argsort(cols["t_ns"], kind="stable"))


def merge_logs(
    logs: Iterable[list[tuple[int, int, bytes, bool]]],
) -> Iterator[tuple[int, int, bytes, bool]]:
    """The frames of several loaded records in time order (stable: a node's own order is kept)."""
    merged = [(frame[0], n, k, frame) for n, log in enumerate(logs) for k, frame in enumerate(log)]
    merged.sort(key=lambda x: x[:3])
    for _, _, _, frame in merged:
        yield frame
