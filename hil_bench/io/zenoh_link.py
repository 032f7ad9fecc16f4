"""The ``zenoh`` transport: Eclipse Zenoh 1.x publish/subscribe, one key per frame type.

Keys are ``<key_prefix>/<frame>`` (``hil/tudelft/EncoderEdge``, ``hil/tudelft/TruthA``, ...);
the payload is the encoded frame, the same bytes as on CAN. One ``send`` call that produces
several frames of one fixed-length type in a row (the edges of a period) publishes them in
one put, concatenated; the subscriber splits them by the frame length from the DBC.
EncoderEdgesFD frames have a variable length and go one per put.

Defaults (DESIGN §4, §8): peer mode, listening on loopback only, multicast scouting off,
reliable delivery with ``CongestionControl.BLOCK`` on every stream (the monitor's metrics
need every frame), express (no batching delay). Priorities follow the CAN IDs: commands
``REAL_TIME``, sensor frames ``INTERACTIVE_HIGH`` (one priority, so that a period's frames
keep their order), heartbeats ``DATA_HIGH``, estimates and truth ``DATA``.
"""

from __future__ import annotations

import json
import os
import queue
import re
import time
from collections.abc import Mapping, Sequence
from typing import Any, ClassVar

import zenoh

from hil_bench.io.codec import EDGE_BATCH_FRAME, LAYOUTS
from hil_bench.io.frame import Frame
from hil_bench.io.link import Link, LinkConfigError

MODES = ("peer", "client", "router")
CONNECT_RETRY = {"period_init_ms": 50, "period_max_ms": 1000, "period_increase_factor": 2.0}
_PRIORITY = {
    "BrakeCommand": zenoh.Priority.REAL_TIME,
    "HeartbeatPlant": zenoh.Priority.DATA_HIGH,
    "HeartbeatEcu": zenoh.Priority.DATA_HIGH,
    "HeartbeatMonitor": zenoh.Priority.DATA_HIGH,
    "EcuEstimatesA": zenoh.Priority.DATA,
    "EcuEstimatesB": zenoh.Priority.DATA,
    "TruthA": zenoh.Priority.DATA,
    "TruthB": zenoh.Priority.DATA,
}
_SENSOR_PRIORITY = zenoh.Priority.INTERACTIVE_HIGH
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
    for path, value in (extra or {}).items():
        conf.insert_json5(path, json.dumps(value))
    return conf


def open_router(listen: Sequence[str], extra: Mapping[str, Any] | None = None) -> zenoh.Session:
    """A Zenoh session in router mode (≈ 0.5 s to open), in place of ``zenohd`` on one host."""
    return zenoh.open(session_config("router", listen, (), gossip=True, extra=extra))


class ZenohLink(Link):
    """Zenoh link. Config keys: see DEFAULTS and docs/links.md."""

    kind: ClassVar[str] = "zenoh"
    DEFAULTS: ClassVar[dict[str, Any]] = {
        "mode": "peer",
        "listen": ["tcp/127.0.0.1:0"],
        "connect": [],
        "key_prefix": "hil/tudelft",
        "gossip": True,
        "congestion_control": "block",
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
        if cfg["congestion_control"] not in _CONGESTION:
            raise LinkConfigError(
                "congestion_control", "block or drop", repr(cfg["congestion_control"]), self.source
            )
        if cfg["mode"] == "client" and not cfg["connect"]:
            raise LinkConfigError("connect", "a router endpoint in client mode", "[]", self.source)

    def key(self, frame_name: str) -> str:
        """The key expression of one frame type."""
        return f"{self.config['key_prefix']}/{frame_name}"

    def _open(self) -> None:
        cfg = self.config
        self._inbox: queue.SimpleQueue[tuple[int, bytes, int]] = queue.SimpleQueue()
        self._publishers: dict[int, zenoh.Publisher] = {}
        self._subscribers: list[zenoh.Subscriber[None]] = []
        config_file = cfg["config_file"] or os.environ.get(CONFIG_ENV, "")
        if config_file and not os.path.isfile(config_file):
            raise LinkConfigError("config_file", "a Zenoh configuration file", config_file)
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
        congestion = _CONGESTION[cfg["congestion_control"]]
        for name in sorted(self.publish):
            layout = LAYOUTS[name]
            self._publishers[layout.frame_id] = self._session.declare_publisher(
                self.key(name),
                congestion_control=congestion,
                priority=_PRIORITY.get(name, _SENSOR_PRIORITY),
                express=cfg["express"],
                reliability=zenoh.Reliability.RELIABLE,
            )
        for name in sorted(self.subscribe):
            self._subscribers.append(
                self._session.declare_subscriber(
                    self.key(name), zenoh.handlers.Callback(self._callback(name), indirect=False)
                )
            )
        self._fixed_length = {
            f.frame_id: f.length for f in LAYOUTS.values() if f.name != EDGE_BATCH_FRAME
        }

    def _callback(self, name: str) -> Any:
        layout = LAYOUTS[name]
        frame_id = layout.frame_id
        length = 0 if name == EDGE_BATCH_FRAME else layout.length
        inbox = self._inbox

        def on_sample(sample: zenoh.Sample) -> None:
            now = time.monotonic_ns()
            payload = sample.payload.to_bytes()
            if length and payload and len(payload) % length == 0:
                for start in range(0, len(payload), length):
                    inbox.put((frame_id, payload[start : start + length], now))
            else:  # one frame, or garbage that the decoder will count as corrupt
                inbox.put((frame_id, payload, now))

        return on_sample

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
        publishers = self._publishers
        fixed = self._fixed_length
        i, n = 0, len(frames)
        while i < n:
            frame_id, data = frames[i]
            j = i + 1
            if frame_id in fixed:
                while j < n and frames[j].frame_id == frame_id:
                    j += 1
                if j > i + 1:
                    data = b"".join(f.data for f in frames[i:j])
            publishers[frame_id].put(data)
            i = j

    def _recv_bytes(self, timeout_s: float) -> tuple[int, bytes, int] | None:
        try:
            if timeout_s <= 0.0:
                return self._inbox.get_nowait()
            return self._inbox.get(timeout=timeout_s)
        except queue.Empty:
            return None
