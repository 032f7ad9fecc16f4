"""The link interface: open / send / receive with timeout / close, transports as plug-ins.

Shaped like python-can's ``BusABC``: the public methods live here, once — message encoding,
E2E protection and checks, the accounting of :class:`~hil_bench.io.stats.LinkStats`,
recording, the transmit filter through which faults are injected and the receive filter
between the transport and the decoder (SecOC verification) — and a transport
implements only the private hooks ``_open``, ``_close``, ``_send_bytes`` and ``_recv_bytes``,
which move frame bytes, and ``_check_config`` for its own settings.

A link is opened for an endpoint: the frames it publishes and those it subscribes to,
given as message types and/or frame names, or as a role (:data:`ROLES`)::

    with open_link("can", {"port": 43113}, role="ecu") as link:
        link.send(BrakeCommand(step=0, pressure_cmd_bar=12.5))
        msg = link.recv(timeout_s=0.01)      # EncoderEdge, PressureSample, ... or None

Transports register by name in :data:`TRANSPORTS` and are imported only when selected:
importing this module imports neither python-can nor Zenoh.
"""

from __future__ import annotations

import contextlib
import importlib
import threading
import time
from abc import ABC, abstractmethod
from collections import deque
from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import TYPE_CHECKING, Any, ClassVar

from hil_bench.errors import InputError
from hil_bench.io.busload import frame_time_s
from hil_bench.io.frame import Frame
from hil_bench.io.stats import LinkStats
from hil_bench.messages import BrakeCommand, EcuEstimates, SensorFrame, Truth

if TYPE_CHECKING:
    from hil_bench.io.codec import FrameDecoder, FrameEncoder
    from hil_bench.io.frame_log import FrameLog
    from hil_bench.io.recording import BusRecorder

#: transport name -> "module:class", imported on first use
TRANSPORTS: dict[str, str] = {
    "inproc": "hil_bench.io.inproc_link:InprocLink",
    "can": "hil_bench.io.can_link:CanLink",
    "zenoh": "hil_bench.io.zenoh_link:ZenohLink",
}

#: role -> (publish, subscribe). Truth reaches the monitor only. ``monitor`` taps every frame
#: (tests, third-party tools); ``observer`` is the monitor process's live path: observation
#: and lifecycle only, so it puts no load on the control stream (DESIGN §10).
ROLES: dict[str, tuple[tuple[type | str, ...], tuple[type | str, ...]]] = {
    "plant": (
        (SensorFrame, Truth, "HeartbeatPlant"),
        (BrakeCommand, "HeartbeatEcu", "HeartbeatMonitor"),
    ),
    "ecu": (
        (BrakeCommand, EcuEstimates, "HeartbeatEcu"),
        (SensorFrame, "HeartbeatPlant", "HeartbeatMonitor"),
    ),
    "monitor": (
        ("HeartbeatMonitor",),
        (SensorFrame, BrakeCommand, EcuEstimates, Truth, "HeartbeatPlant", "HeartbeatEcu"),
    ),
    "observer": (
        ("HeartbeatMonitor",),
        (EcuEstimates, Truth, "HeartbeatPlant", "HeartbeatEcu"),
    ),
}

_OPEN: set[Link] = set()
_OPEN_LOCK = threading.Lock()

#: Transmit filter: frames about to go on the wire -> the frames that do (fault injection).
TxFilter = Callable[[list[Frame]], Iterable[tuple[int, bytes]]]
#: Receive filter: one frame from the transport -> the frames to decode in its place (none,
#: one, several: e.g. a SecOC receiver that holds a frame until its MAC has come), or None to
#: decode it as it is (the fast path for frames the filter has no business with).
RxFilter = Callable[[Frame], "list[Frame] | None"]
#: Frames a receive call takes past its timeout while the receive filter consumes them (a
#: frame that completes one already there is taken at once; a flood of rejected ones ends it).
MAX_LATE_FRAMES = 64


class LinkConfigError(InputError):
    """A transport setting is unknown or has the wrong type (exit code 2)."""

    def __init__(self, key: str, expected: str, found: str, source: str = "transport") -> None:
        super().__init__(source, f"transport.{key}" if key else "transport", expected, found)


def open_links() -> list[Link]:
    """Links opened and not yet closed (the tests assert none is left behind)."""
    with _OPEN_LOCK:
        return list(_OPEN)


def transport_class(kind: str) -> type[Link]:
    """The link class of a transport name, imported now."""
    if kind not in TRANSPORTS:
        raise LinkConfigError(
            "kind", f"one of {', '.join(sorted(TRANSPORTS))}", repr(kind), source="transport"
        )
    module_name, class_name = TRANSPORTS[kind].split(":")
    cls: type[Link] = getattr(importlib.import_module(module_name), class_name)
    return cls


def open_link(
    kind: str,
    config: Mapping[str, Any] | None = None,
    *,
    role: str | None = None,
    publish: Iterable[type | str] = (),
    subscribe: Iterable[type | str] = (),
    recorder: BusRecorder | FrameLog | None = None,
    source: str = "transport",
) -> Link:
    """Open a link of transport ``kind`` for a role or explicit publish/subscribe sets.

    ``config`` holds the transport's settings (docs/links.md); ``source`` names where they
    came from in error messages (e.g. the scenario file). A ``recorder`` receives every frame
    the link sends or receives.
    """
    if role is not None:
        if role not in ROLES:
            raise ValueError(f"unknown role {role!r}; roles: {', '.join(ROLES)}")
        publish = (*ROLES[role][0], *publish)
        subscribe = (*ROLES[role][1], *subscribe)
    link = transport_class(kind)(
        config, publish=publish, subscribe=subscribe, recorder=recorder, source=source
    )
    return link.open()


class Link(ABC):
    """Base class of the transports. Subclasses implement the four private hooks.

    Not thread-safe for concurrent ``send`` from several threads, nor concurrent ``recv``;
    one sending thread and one receiving thread are fine.
    """

    kind: ClassVar[str] = ""
    #: every accepted config key with its default; the type of the default is enforced
    DEFAULTS: ClassVar[Mapping[str, Any]] = {}

    def __init__(
        self,
        config: Mapping[str, Any] | None = None,
        *,
        publish: Iterable[type | str] = (),
        subscribe: Iterable[type | str] = (),
        recorder: BusRecorder | FrameLog | None = None,
        source: str = "transport",
    ) -> None:
        from hil_bench.io import codec  # cantools: only when a link is made

        self.config: dict[str, Any] = self._parse_config(config or {}, source)
        self.source = source
        self.publish = codec.frame_names(publish)
        self.subscribe = codec.frame_names(subscribe)
        both = self.publish & self.subscribe
        if both:
            raise ValueError(f"a link cannot both publish and subscribe {sorted(both)}")
        self._publish_ids = frozenset(codec.LAYOUTS[n].frame_id for n in self.publish)
        self._subscribe_ids = frozenset(codec.LAYOUTS[n].frame_id for n in self.subscribe)
        self._fd_ids = frozenset(f.frame_id for f in codec.LAYOUTS.values() if f.is_fd)
        self._names = {f.frame_id: f.name for f in codec.LAYOUTS.values()}
        self._check_config()
        self._stats = LinkStats(wire_time_s=None if self.timing is None else 0.0)
        self._encoder: FrameEncoder = codec.FrameEncoder(edge_batching=self.edge_batching)
        self._decoder: FrameDecoder = codec.FrameDecoder(self._subscribe_ids, self._stats)
        self._pending: deque[tuple[Any, int]] = deque()
        self.recorder = recorder
        self.tx_filter: TxFilter | None = None
        self.rx_filter: RxFilter | None = None
        self._rx_ready: deque[tuple[int, bytes, int]] = deque()  # what the rx filter gave
        self._opened_ns: int | None = None
        self._closed_ns: int | None = None

    # -- configuration ---------------------------------------------------------------------

    def _parse_config(self, config: Mapping[str, Any], source: str) -> dict[str, Any]:
        if not isinstance(config, Mapping):
            raise LinkConfigError("", "a mapping of settings", type(config).__name__, source)
        out = dict(self.DEFAULTS)
        for key, value in config.items():
            if key not in self.DEFAULTS:
                valid = ", ".join(sorted(self.DEFAULTS)) or "none"
                raise LinkConfigError(key, f"a {self.kind} setting ({valid})", repr(key), source)
            default = self.DEFAULTS[key]
            if not _type_ok(value, default):
                expected = type(default).__name__ if default is not None else "a value"
                raise LinkConfigError(key, expected, repr(value), source)
            out[key] = value
        return out

    @abstractmethod
    def _check_config(self) -> None:
        """Transport-specific checks of the settings against the frame sets (may raise)."""

    @property
    def timing(self) -> tuple[float, float] | None:
        """(nominal, data) CAN bitrates used for the bus-time accounting; None off CAN."""
        return None

    @property
    def edge_batching(self) -> bool:
        """Whether encoder edges travel in EncoderEdgesFD frames."""
        return False

    # -- lifecycle -------------------------------------------------------------------------

    def open(self) -> Link:
        if self._opened_ns is not None:
            raise RuntimeError(f"{self.kind} link already opened")
        try:
            self._open()
        except BaseException:
            self._close()
            raise
        self._opened_ns = time.monotonic_ns()
        with _OPEN_LOCK:
            _OPEN.add(self)
        return self

    def close(self) -> None:
        if self._opened_ns is None or self._closed_ns is not None:
            return
        with contextlib.suppress(Exception):  # a transport already gone must not stop the close
            self._flush()
        self._closed_ns = time.monotonic_ns()
        with _OPEN_LOCK:
            _OPEN.discard(self)
        self._close()

    @property
    def is_open(self) -> bool:
        return self._opened_ns is not None and self._closed_ns is None

    def __enter__(self) -> Link:
        if self._opened_ns is None:
            self.open()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- data ------------------------------------------------------------------------------

    def send(self, msg: Any) -> None:
        """Encode and send one message (a SensorFrame sends its whole period)."""
        self.send_frames(self._encoder.encode(msg))

    def send_many(self, msgs: Sequence[Any]) -> None:
        """Send several messages, in order (one Zenoh put per frame type).

        Without a transmit filter each message goes to the transport as soon as it is encoded:
        the first (a node's control message: sensor frame, command) is on the wire before the
        others (observation: truth, estimates) cost anything — in lockstep the peer computes
        while they are encoded. With a filter (link faults, SecOC) they pass it in one call.
        """
        if self.tx_filter is None:
            encode = self._encoder.encode
            for msg in msgs:
                self.send_frames(encode(msg))
            return
        frames: list[Frame] = []
        for msg in msgs:
            frames += self._encoder.encode(msg)
        self.send_frames(frames)

    def send_frames(self, frames: list[Frame]) -> None:
        """Send already encoded frames (they must be frames this link publishes).

        With a ``tx_filter`` set, the frames pass through it after the accounting (``sent``
        counts what the application sent); what it returns goes on the wire — call with an
        empty list to let it release frames it holds.
        """
        if not self.is_open:
            raise RuntimeError(f"{self.kind} link is not open")
        stats = self._stats
        timing = self.timing
        publish_ids = self._publish_ids
        for frame_id, data in frames:
            if frame_id not in publish_ids:
                raise ValueError(f"this link does not publish frame 0x{frame_id:03X}")
            stats.bytes_sent += len(data)
            if timing is not None:
                stats.wire_time_s += self._frame_time(frame_id, data, timing)  # type: ignore[operator]
        stats.sent += len(frames)
        by_frame = stats.sent_by_frame
        for frame_id, _ in frames:
            by_frame[self._names[frame_id]] += 1
        if self.tx_filter is not None:
            frames = [Frame(i, d) for i, d in self.tx_filter(list(frames))]
        recorder = self.recorder
        if recorder is not None and frames:
            record_sent = getattr(recorder, "record_sent", None)
            if record_sent is not None:  # a FrameLog: one time stamp per send call
                record_sent(frames, self._fd_ids)
            else:
                for frame_id, data in frames:
                    recorder.record(frame_id, data, frame_id in self._fd_ids, rx=False)
        if frames:
            self._send_bytes(frames)

    def flush(self) -> None:
        """Send what the transport holds for batching (observation frames) now."""
        if self.is_open:
            self._flush()

    def _flush(self) -> None:  # noqa: B027 - an optional hook, like python-can's flush_tx_buffer
        """Transport hook: put held frames on the wire (default: nothing is held)."""

    def recv(self, timeout_s: float = 0.0) -> Any | None:
        """The next message, or None if none completes within ``timeout_s`` (0: poll)."""
        got = self.recv_timed(timeout_s)
        return None if got is None else got[0]

    def recv_timed(self, timeout_s: float = 0.0) -> tuple[Any, int] | None:
        """(message, receive time in ``time.monotonic_ns``) or None on timeout.

        Never raises on bad input: corrupt frames are counted and dropped.
        """
        if self._pending:
            return self._pending.popleft()
        if not self.is_open:
            raise RuntimeError(f"{self.kind} link is not open")
        deadline = time.monotonic() + max(timeout_s, 0.0)
        stats = self._stats
        timing = self.timing
        while True:
            got = self._recv_frame(max(deadline - time.monotonic(), 0.0))
            if got is None:
                return None
            frame_id, data, rx_ns = got
            if frame_id < 0:  # the transport could not even parse it
                stats.corrupt += 1
                if time.monotonic() >= deadline:
                    return None
                continue
            if frame_id in self._publish_ids:  # our own frame looped back (udp_multicast)
                continue
            recorder = self.recorder
            if recorder is not None and getattr(recorder, "records_rx", True):
                recorder.record(frame_id, data, frame_id in self._fd_ids, rx=True)
            if timing is not None and frame_id in self._subscribe_ids:
                stats.wire_time_s += self._frame_time(frame_id, data, timing)  # type: ignore[operator]
            msgs = self._decoder.decode(frame_id, data)
            if msgs:
                for extra in msgs[1:]:
                    self._pending.append((extra, rx_ns))
                return msgs[0], rx_ns

    def _recv_frame(self, timeout_s: float) -> tuple[int, bytes, int] | None:
        """The transport's next frame, through the receive filter when one is set."""
        rx_filter = self.rx_filter
        if rx_filter is None:
            return self._recv_bytes(timeout_s)
        ready = self._rx_ready
        if ready:
            return ready.popleft()
        deadline = time.monotonic() + timeout_s
        late = 0  # frames taken after the deadline: what has arrived, but not a flood for ever
        while late < MAX_LATE_FRAMES:
            left = deadline - time.monotonic()
            late += left <= 0.0
            got = self._recv_bytes(max(left, 0.0))
            if got is None:
                return None
            frame_id, data, rx_ns = got
            if frame_id < 0:
                return got
            out = rx_filter(Frame(frame_id, data))
            if out is None:
                return got
            ready.extend((f.frame_id, f.data, rx_ns) for f in out)
            if ready:
                return ready.popleft()
        return None

    @property
    def stats(self) -> LinkStats:
        """The link's counters (a live object; ``elapsed_s`` updated on each read)."""
        if self._opened_ns is not None:
            end = self._closed_ns if self._closed_ns is not None else time.monotonic_ns()
            self._stats.elapsed_s = (end - self._opened_ns) * 1e-9
        return self._stats

    def _frame_time(self, frame_id: int, data: bytes, timing: tuple[float, float]) -> float:
        return frame_time_s(len(data), frame_id in self._fd_ids, timing[0], timing[1])

    # -- transport hooks -------------------------------------------------------------------

    @abstractmethod
    def _open(self) -> None:
        """Acquire the transport's resources (buses, sessions, queues)."""

    @abstractmethod
    def _close(self) -> None:
        """Release everything ``_open`` acquired; called also after a failed ``_open``."""

    @abstractmethod
    def _send_bytes(self, frames: Sequence[Frame]) -> None:
        """Put the frames on the wire, in order."""

    @abstractmethod
    def _recv_bytes(self, timeout_s: float) -> tuple[int, bytes, int] | None:
        """(frame ID, data, receive time in monotonic ns) of the next frame, None on timeout.

        Frame ID -1 reports input the transport could not parse (counted as corrupt).
        """


def _type_ok(value: Any, default: Any) -> bool:
    if default is None:
        return True
    if isinstance(default, bool):
        return isinstance(value, bool)
    if isinstance(default, float):
        return isinstance(value, (int, float)) and not isinstance(value, bool)
    if isinstance(default, int):
        return isinstance(value, int) and not isinstance(value, bool)
    if isinstance(default, (list, tuple)):
        return isinstance(value, (list, tuple)) and all(isinstance(v, str) for v in value)
    if isinstance(default, Mapping):
        return isinstance(value, Mapping)
    return isinstance(value, type(default))
