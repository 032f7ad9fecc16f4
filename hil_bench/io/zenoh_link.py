"""The ``zenoh`` transport: Eclipse Zenoh 1.x publish/subscribe, one put per period and lane.

Frames travel in **lanes**, one key each (``<key_prefix>/<lane>``): ``sensors`` (a period's
edges, pressure, drum speed and period marker, from the plant), ``command`` (the ECU's brake
command), ``heartbeat/<node>`` (each node's own), and the observation lanes ``truth`` and
``estimates``. Every lane has one sending node, so a router's access control can allow each
node exactly the keys it sends (:mod:`hil_bench.security.zenoh_acl`).
A payload is a batch of DBC frames, each as ``frame ID (uint16 LE), length (uint8), data`` —
the same bytes as on CAN — so one ``send`` of a period is one put, and one codec serves both
links.

Two classes of lanes (DESIGN §10, control path vs observation):

- **control** (sensors, command, heartbeat): reliable, ``CongestionControl.BLOCK`` (the
  default DROP loses data under load: 4,935 of 5,000 messages at 5 kHz, DESIGN §4), one put
  per ``send`` call. Priorities follow the CAN IDs: command ``REAL_TIME``, sensors
  ``INTERACTIVE_HIGH``, heartbeats ``DATA_HIGH``.
- **observation** (truth, estimates): ``CongestionControl.DROP`` at priority ``DATA``, held and
  put as one batch every ``observation_batch_s`` (20 ms): a slow monitor loses live rows
  (counted by the monitor) and never back-pressures the loop; the lossless record is each
  node's own :class:`~hil_bench.io.frame_log.FrameLog`.

Receiving (``receive``): with ``callback`` (the default) Zenoh's receive thread runs a Python
callback per sample, which takes the GIL and hands the sample to the node's thread through a
:class:`~hil_bench.io.frame_queue.FrameQueue` — timeouts to the µs, as the realtime plant's
polling needs. With ``channel`` (lockstep) the link's control lane (``sensors`` for the ECU,
``command`` for the plant) goes into a Zenoh FIFO channel that the node's thread blocks on:
Zenoh's thread never takes the GIL for it, so the node's thread wakes once per sample instead
of waking, finding the GIL held by the callback and sleeping again (≈ 60 µs less per round
trip here, ``hil-bench bench links``). The other lanes (heartbeats) keep their callback, which
wakes the channel with an empty session-local sample; a timer does the same every
``CHANNEL_TICK_S``, so that a wait with a timeout ends at most that late. The control lane's
samples are taken before the other lanes' (each of these was received after the control
samples already in the channel), so the order of arrival is kept where lockstep depends on it.

Defaults (DESIGN §4, §8): peer mode, listening on loopback only, multicast scouting off.
"""

from __future__ import annotations

import json
import os
import re
import struct
import threading
import time
from collections import deque
from collections.abc import Mapping, Sequence
from typing import Any, ClassVar

import zenoh

from hil_bench.io.codec import LAYOUTS
from hil_bench.io.frame import COMMAND_FRAMES, SENSOR_FRAMES, Frame
from hil_bench.io.frame_queue import FrameQueue
from hil_bench.io.link import Link, LinkConfigError

MODES = ("peer", "client", "router")
CONNECT_RETRY = {"period_init_ms": 50, "period_max_ms": 1000, "period_increase_factor": 2.0}
#: lane -> (frames, priority, observation?)
LANES: dict[str, tuple[tuple[str, ...], zenoh.Priority, bool]] = {
    "command": (COMMAND_FRAMES, zenoh.Priority.REAL_TIME, False),
    "sensors": (SENSOR_FRAMES, zenoh.Priority.INTERACTIVE_HIGH, False),
    # one heartbeat lane per sender, so that every key has one publisher (access control)
    "heartbeat/plant": (("HeartbeatPlant",), zenoh.Priority.DATA_HIGH, False),
    "heartbeat/ecu": (("HeartbeatEcu",), zenoh.Priority.DATA_HIGH, False),
    "heartbeat/monitor": (("HeartbeatMonitor",), zenoh.Priority.DATA_HIGH, False),
    "estimates": (("EcuEstimatesA", "EcuEstimatesB"), zenoh.Priority.DATA, True),
    "truth": (("TruthA", "TruthB"), zenoh.Priority.DATA, True),
}
#: frame name -> its lane
LANE_OF = {frame: lane for lane, (frames, _, _) in LANES.items() for frame in frames}
#: The plant's and the ECU's heartbeats once more, for observers (the monitor), on lanes of
#: their own with DROP: a put of a control lane BLOCKs while any subscriber's queue is full, so
#: a starved monitor subscribed to the control heartbeats held the plant's loop up to 144 ms
#: (p99 of a stop, 10-minute Zenoh soak at load ≈ 7). Put at once, not batched (lifecycle).
OBSERVED_LANE = {
    "HeartbeatPlant": "observed/heartbeat/plant",
    "HeartbeatEcu": "observed/heartbeat/ecu",
}
#: Longest wait of an observation put for queue room before it is dropped, µs.
DROP_WAIT_US = 100
#: ``receive: channel``: how late a receive with a timeout may end (the wake-up timer's period).
CHANNEL_TICK_S = 0.005
#: ``receive: channel``: samples the control lane's FIFO channel holds (then Zenoh waits).
CHANNEL_CAPACITY = 4096
RECEIVE_MODES = ("callback", "channel")
_HEADER = struct.Struct("<HB")  # frame ID, length
_CONGESTION = {"block": zenoh.CongestionControl.BLOCK, "drop": zenoh.CongestionControl.DROP}
#: Environment variable naming a node's Zenoh configuration file (TLS certificates; written by
#: ``hil-bench certs``), used when the link's ``config_file`` setting is empty.
CONFIG_ENV = "HIL_BENCH_ZENOH_CONFIG"
_KEY_PREFIX = re.compile(r"^[^/*$?#\s]+(/[^/*$?#\s]+)*$")  # no wildcards, no empty chunks


def session_config(
    mode: str = "peer",
    listen: Sequence[str] = ("tcp/127.0.0.1:0",),
    connect: Sequence[str] = (),
    gossip: bool = True,
    extra: Mapping[str, Any] | None = None,
    config_file: str = "",
) -> zenoh.Config:
    """A Zenoh configuration with our defaults: multicast scouting off, explicit endpoints.

    ``config_file`` (JSON5, e.g. a node's from ``hil-bench certs``) is the base: its TLS and
    access-control sections stay, the mode, endpoints and scouting set here replace its own.
    ``extra`` maps configuration paths to JSON values, applied last (TLS, access control,
    e.g. ``{"transport/link/tls/root_ca_certificate": "ca.pem"}``).
    """
    conf = zenoh.Config.from_file(config_file) if config_file else zenoh.Config()
    conf.insert_json5("mode", json.dumps(mode))
    conf.insert_json5("listen/endpoints", json.dumps(list(listen) if mode != "client" else []))
    conf.insert_json5("connect/endpoints", json.dumps(list(connect)))
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("scouting/gossip/enabled", json.dumps(gossip))
    # a peer started before the one it connects to retries soon (the default waits ~1 s)
    conf.insert_json5("connect/retry", json.dumps(CONNECT_RETRY))
    # a DROP put (observation) waits at most this long for room in a full queue (default
    # 1 ms): a congested monitor costs the plant's loop at most 0.1 ms per observation batch
    conf.insert_json5(
        "transport/link/tx/queue/congestion_control/drop/wait_before_drop",
        json.dumps(DROP_WAIT_US),
    )
    for path, value in (extra or {}).items():
        conf.insert_json5(path, json.dumps(value))
    return conf


def open_router(listen: Sequence[str], extra: Mapping[str, Any] | None = None) -> zenoh.Session:
    """A Zenoh session in router mode (≈ 0.5 s to open), in place of ``zenohd`` on one host."""
    return zenoh.open(session_config("router", listen, (), gossip=True, extra=extra))


def pack_batch(frames: Sequence[Frame]) -> bytes:
    """One payload of frames: ``ID (uint16 LE), length (uint8), data`` each."""
    header = _HEADER.pack
    return b"".join(header(f.frame_id, len(f.data)) + f.data for f in frames)


def unpack_batch(payload: bytes) -> list[Frame] | None:
    """The frames of a payload, or None if it is not a well-formed batch."""
    out = []
    i, n, size = 0, len(payload), _HEADER.size
    while i < n:
        if i + size > n:
            return None
        frame_id, length = _HEADER.unpack_from(payload, i)
        i += size
        if i + length > n:
            return None
        out.append(Frame(frame_id, payload[i : i + length]))
        i += length
    return out


class ZenohLink(Link):
    """Zenoh link. Config keys: see DEFAULTS and docs/links.md."""

    kind: ClassVar[str] = "zenoh"
    DEFAULTS: ClassVar[dict[str, Any]] = {
        "mode": "peer",
        "listen": ["tcp/127.0.0.1:0"],
        "connect": [],
        "key_prefix": "hil/tudelft",
        "gossip": True,
        "congestion_control": "block",  # control lanes
        "observation_congestion_control": "drop",  # truth and estimates
        "observation_batch_s": 0.02,  # observation frames are put together this often
        "express": False,  # batching halves the cost of a put (docs/links.md); see bench links
        "zenoh": {},  # extra Zenoh config: path -> JSON value
        "config_file": "",  # base Zenoh config file (TLS); empty: $HIL_BENCH_ZENOH_CONFIG
        "receive": "callback",  # or "channel" (lockstep; module docstring)
    }

    def _check_config(self) -> None:
        cfg = self.config
        if cfg["mode"] not in MODES:
            raise LinkConfigError(
                "mode", f"one of {', '.join(MODES)}", repr(cfg["mode"]), self.source
            )
        if not _KEY_PREFIX.match(cfg["key_prefix"]):
            raise LinkConfigError(
                "key_prefix",
                "a key without wildcards or empty chunks (hil/tudelft)",
                repr(cfg["key_prefix"]),
                self.source,
            )
        for key in ("congestion_control", "observation_congestion_control"):
            if cfg[key] not in _CONGESTION:
                raise LinkConfigError(key, "block or drop", repr(cfg[key]), self.source)
        if cfg["observation_batch_s"] < 0:
            raise LinkConfigError(
                "observation_batch_s", "a time ≥ 0 s", repr(cfg["observation_batch_s"]), self.source
            )
        if cfg["mode"] == "client" and not cfg["connect"]:
            raise LinkConfigError("connect", "a router endpoint in client mode", "[]", self.source)
        if cfg["receive"] not in RECEIVE_MODES:
            raise LinkConfigError(
                "receive", " or ".join(RECEIVE_MODES), repr(cfg["receive"]), self.source
            )

    def key(self, lane: str) -> str:
        """The key expression of one lane (``sensors``, ``command``, ``truth``, ...)."""
        return f"{self.config['key_prefix']}/{lane}"

    def _open(self) -> None:
        cfg = self.config
        #: (payload, receive time) per sample, from Zenoh's threads; then its frames in order
        self._inbox: FrameQueue[tuple[bytes, int]] = FrameQueue()
        self._batch: deque[tuple[int, bytes, int]] = deque()
        self._publishers: dict[str, zenoh.Publisher] = {}
        self._subscribers: list[zenoh.Subscriber[None]] = []
        config_file = cfg["config_file"] or os.environ.get(CONFIG_ENV, "")
        if config_file and not os.path.isfile(config_file):
            raise LinkConfigError("config_file", "a Zenoh configuration file", config_file)
        self._held: list[Frame] = []  # observation frames waiting for their batch
        self._held_since = 0.0
        self._batch_s = float(cfg["observation_batch_s"])
        self._session: zenoh.Session | None = zenoh.open(
            session_config(
                cfg["mode"],
                cfg["listen"],
                cfg["connect"],
                cfg["gossip"],
                cfg["zenoh"],
                config_file,
            )
        )
        self._lane_by_id = {LAYOUTS[n].frame_id: lane for n, lane in LANE_OF.items()}
        self._observation_ids = frozenset(
            LAYOUTS[n].frame_id for n, lane in LANE_OF.items() if LANES[lane][2]
        )
        # an observer (no control frame in) reads the heartbeats on their observed lanes
        observer = not self.subscribe & {*SENSOR_FRAMES, *COMMAND_FRAMES}
        subscribed = {OBSERVED_LANE.get(n, LANE_OF[n]) if observer else LANE_OF[n]
                      for n in self.subscribe}  # fmt: skip
        #: frame ID -> the observed lane it is also put on
        self._observed_by_id = {
            LAYOUTS[n].frame_id: lane for n, lane in OBSERVED_LANE.items() if n in self.publish
        }
        for lane in self._observed_by_id.values():
            self._publishers[lane] = self._session.declare_publisher(
                self.key(lane),
                congestion_control=zenoh.CongestionControl.DROP,
                priority=zenoh.Priority.DATA,
                express=True,
                reliability=zenoh.Reliability.RELIABLE,
            )
        for lane in sorted({LANE_OF[n] for n in self.publish}):
            _, priority, observation = LANES[lane]
            congestion = cfg[
                "observation_congestion_control" if observation else "congestion_control"
            ]
            self._publishers[lane] = self._session.declare_publisher(
                self.key(lane),
                congestion_control=_CONGESTION[congestion],
                priority=priority,
                express=cfg["express"],
                reliability=zenoh.Reliability.RELIABLE,
            )
        #: the lanes this link reads
        self.subscribed_lanes = sorted(subscribed)
        lanes = list(self.subscribed_lanes)
        control = [lane for lane in lanes if lane in ("sensors", "command")]
        self._channel: zenoh.Subscriber[Any] | None = None
        self._wake: zenoh.Publisher | None = None
        self._ticker: threading.Thread | None = None
        self._stop_ticks = threading.Event()
        if cfg["receive"] == "channel" and len(control) == 1:
            key = self.key(control[0])
            lanes.remove(control[0])
            self._channel = self._session.declare_subscriber(
                key, zenoh.handlers.FifoChannel(CHANNEL_CAPACITY)
            )
            self._wake = self._session.declare_publisher(
                key, allowed_destination=zenoh.Locality.SESSION_LOCAL
            )
            self._ticker = threading.Thread(target=self._tick, name="zenoh-link-tick", daemon=True)
            self._ticker.start()
        for lane in lanes:
            self._subscribers.append(
                self._session.declare_subscriber(
                    self.key(lane), zenoh.handlers.Callback(self._on_sample, indirect=False)
                )
            )

    def _on_sample(self, sample: zenoh.Sample) -> None:
        # one put per sample, the rest on the node's thread: the callback holds the GIL for
        # as short as possible, so the woken node thread does not wait for it (issue 10)
        self._inbox.put((sample.payload.to_bytes(), time.monotonic_ns()))
        wake = self._wake
        if wake is not None:  # the node's thread may be blocked on the channel
            wake.put(b"")

    def _tick(self) -> None:
        """``receive: channel``: wake the channel now and then, so that timeouts hold."""
        wake = self._wake
        while wake is not None and not self._stop_ticks.wait(CHANNEL_TICK_S):
            wake.put(b"")

    def _close(self) -> None:
        ticker = getattr(self, "_ticker", None)
        if ticker is not None:
            self._stop_ticks.set()
            ticker.join()
            self._ticker = None
        # The wake publisher is left to session.close(): a callback's put may still be in flight
        # on it, and an undeclare beside that put aborts the process (PyO3 "Already borrowed",
        # SIGABRT: a Zenoh lockstep ECU died so at close). New callbacks see no publisher.
        self._wake = None
        for sub in getattr(self, "_subscribers", ()):
            sub.undeclare()
        if getattr(self, "_channel", None) is not None:
            self._channel.undeclare()  # type: ignore[union-attr]
            self._channel = None
        for pub in getattr(self, "_publishers", {}).values():
            pub.undeclare()
        self._subscribers = []
        self._publishers = {}
        session = getattr(self, "_session", None)
        if session is not None:
            session.close()
            self._session = None

    def _send_bytes(self, frames: Sequence[Frame]) -> None:
        lanes: dict[str, list[Frame]] = {}
        observation = self._observation_ids
        lane_by_id = self._lane_by_id
        for frame in frames:
            if frame.frame_id in observation:
                if not self._held:
                    self._held_since = time.monotonic()
                self._held.append(frame)
            else:
                lanes.setdefault(lane_by_id[frame.frame_id], []).append(frame)
                if frame.frame_id in self._observed_by_id:
                    lanes.setdefault(self._observed_by_id[frame.frame_id], []).append(frame)
        for lane, batch in lanes.items():  # in order of each lane's first frame
            self._publishers[lane].put(pack_batch(batch))
        if self._held and time.monotonic() - self._held_since >= self._batch_s:
            self._flush()

    def _flush(self) -> None:
        held, self._held = getattr(self, "_held", []), []
        if not held:
            return
        lanes: dict[str, list[Frame]] = {}
        for frame in held:
            lanes.setdefault(self._lane_by_id[frame.frame_id], []).append(frame)
        for lane, batch in lanes.items():
            self._publishers[lane].put(pack_batch(batch))

    def _recv_bytes(self, timeout_s: float) -> tuple[int, bytes, int] | None:
        batch = self._batch
        if batch:
            return batch.popleft()
        deadline = time.monotonic() + timeout_s
        wanted = self._subscribe_ids
        while True:
            got = self._next_sample(timeout_s)
            if got is None:
                return None
            payload, rx_ns = got
            frames = unpack_batch(payload)
            if frames is None:
                return -1, b"", rx_ns  # counted as corrupt
            batch.extend((i, d, rx_ns) for i, d in frames if i in wanted)
            if batch:
                return batch.popleft()
            timeout_s = deadline - time.monotonic()  # none of its frames is ours: wait on
            if timeout_s <= 0.0:
                return None

    def _next_sample(self, timeout_s: float) -> tuple[bytes, int] | None:
        """(payload, receive time) of the next sample within ``timeout_s``, or None."""
        channel = self._channel
        if channel is None:
            return self._inbox.get(timeout_s)
        deadline = time.monotonic() + timeout_s
        while True:
            sample = channel.try_recv()
            if sample is not None:
                payload = sample.payload.to_bytes()
                if payload:  # an empty one is a wake-up
                    return payload, time.monotonic_ns()
                continue
            got = self._inbox.get(0.0)  # the other lanes, after the channel's samples
            if got is not None:
                return got
            if time.monotonic() >= deadline:
                return None
            sample = channel.recv()  # a control sample, a wake-up or a tick
            payload = sample.payload.to_bytes()
            if payload:
                return payload, time.monotonic_ns()
