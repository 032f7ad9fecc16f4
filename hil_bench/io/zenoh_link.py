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

Defaults (DESIGN §4, §8): peer mode, listening on loopback only, multicast scouting off.
"""

from __future__ import annotations

import json
import os
import re
import struct
import time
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

    def key(self, lane: str) -> str:
        """The key expression of one lane (``sensors``, ``command``, ``truth``, ...)."""
        return f"{self.config['key_prefix']}/{lane}"

    def _open(self) -> None:
        cfg = self.config
        self._inbox: FrameQueue[tuple[int, bytes, int]] = FrameQueue()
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
        for lane in self.subscribed_lanes:
            self._subscribers.append(
                self._session.declare_subscriber(
                    self.key(lane), zenoh.handlers.Callback(self._on_sample, indirect=False)
                )
            )

    def _on_sample(self, sample: zenoh.Sample) -> None:
        now = time.monotonic_ns()
        frames = unpack_batch(sample.payload.to_bytes())
        put = self._inbox.put
        if frames is None:
            put((-1, b"", now))  # counted as corrupt
            return
        wanted = self._subscribe_ids
        for frame_id, data in frames:
            if frame_id in wanted:
                put((frame_id, data, now))

    def _close(self) -> None:
        for sub in getattr(self, "_subscribers", ()):
            sub.undeclare()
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
        return self._inbox.get(timeout_s)
