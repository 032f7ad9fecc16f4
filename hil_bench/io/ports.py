"""Loopback ports: free ones on request (``--isolate``), and whether someone already holds the
configured ones (the scenario-level check is :mod:`hil_bench.runner.endpoints`).

By default ``run``, ``soak`` and the nodes use the scenario's endpoints — python-can's
udp_multicast group ``239.74.163.2`` port 43113 (CAN FD), Zenoh ``tcp/127.0.0.1:7447`` with the
key prefix ``hil/tudelft`` — so third-party tools know where the traffic is. ``--isolate``
moves a run to free ports of its own (tests, parallel sweeps). A second bench on endpoints in
use is refused before any node starts (exit 2), never mixed in:

- Zenoh peer mode: the plant's listen endpoint is already bound (a TCP/UDP bind with
  ``SO_REUSEADDR`` fails only on a live listener, not on a closed connection's TIME_WAIT);
- CAN, and Zenoh through a router: heartbeats or per-period frames of another bench seen during
  ``PROBE_S`` of listening (the nodes beacon every 20 ms while they wait, and a running plant
  sends a period marker every control period).
"""

from __future__ import annotations

import json
import socket
import time
from collections.abc import Iterable
from typing import Any, Literal

#: How long the start-up probe listens for another bench's frames, s (a waiting node sends a
#: heartbeat every 20 ms; a running plant a period marker every period).
PROBE_S = 0.3
#: Frames that betray a bench on the bus: every node's heartbeat, and what a running plant
#: sends every period — its pressure sample and its period marker (PeriodClock + PeriodEnd:
#: one message, rebuilt from both frames).
PLANT_FRAMES = ("HeartbeatPlant", "PressureSensor", "PeriodClock", "PeriodEnd")
BENCH_FRAMES = ("HeartbeatEcu", "HeartbeatMonitor", *PLANT_FRAMES)


def free_port(kind: Literal["tcp", "udp"] = "tcp", host: str = "127.0.0.1") -> int:
    """A port the kernel just reported free on ``host`` (free now; taken by whoever binds first)."""
    sock_type = socket.SOCK_STREAM if kind == "tcp" else socket.SOCK_DGRAM
    with socket.socket(socket.AF_INET, sock_type) as sock:
        sock.bind((host, 0))
        port: int = sock.getsockname()[1]
    return port


def isolated_transport(transport: dict[str, Any]) -> dict[str, Any]:
    """The ``transport`` section (as in ``Scenario.to_dict()``) with loopback ports of this run's
    own: the Zenoh peers' endpoint, or the udp_multicast port (its monitor bus follows at
    ``port + 1``). A router (client mode) or another CAN interface is left as configured."""
    transport = json.loads(json.dumps(transport))
    if transport["kind"] == "zenoh" and transport["zenoh"]["mode"] == "peer":
        endpoint = f"tcp/127.0.0.1:{free_port('tcp')}"
        transport["zenoh"]["listen"] = [endpoint]
        transport["zenoh"]["connect"] = [endpoint]
    elif transport["kind"] == "can" and transport["can"]["interface"] == "udp_multicast":
        transport["can"]["port"] = free_port("udp")
    return transport


def isolated_overrides(transport: dict[str, Any]) -> list[str]:
    """``--set`` overrides that move a run to free ports (:func:`isolated_transport`)."""
    moved = isolated_transport(transport)
    if moved["kind"] == "zenoh" and moved["zenoh"] != transport["zenoh"]:
        z = moved["zenoh"]
        return [
            f"transport.zenoh.listen={json.dumps(z['listen'])}",
            f"transport.zenoh.connect={json.dumps(z['connect'])}",
        ]
    if moved["kind"] == "can" and moved["can"] != transport["can"]:
        return [f"transport.can.port={moved['can']['port']}"]
    return []


def bound_endpoint(endpoints: Iterable[str]) -> str | None:
    """The first of these Zenoh endpoints (``tcp/host:port``, ``tls/...``, ``udp/...``,
    ``quic/...``) that a live socket already holds, else None. Port 0 and other protocols
    are never "in use"."""
    for endpoint in endpoints:
        proto, _, address = endpoint.partition("/")
        address = address.split("#", 1)[0]  # zenoh endpoint metadata / config
        host, _, port_text = address.rpartition(":")
        if proto not in ("tcp", "tls", "udp", "quic") or not port_text.isdigit():
            continue
        port = int(port_text)
        if port == 0:
            continue
        kind = socket.SOCK_STREAM if proto in ("tcp", "tls") else socket.SOCK_DGRAM
        family = socket.AF_INET6 if host.startswith("[") else socket.AF_INET
        with socket.socket(family, kind) as sock:
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            try:
                sock.bind((host.strip("[]"), port))
            except OSError:
                return endpoint
    return None


def bench_frames_seen(
    kind: str,
    config: dict[str, Any],
    frames: tuple[str, ...] = BENCH_FRAMES,
    probe_s: float = PROBE_S,
) -> str | None:
    """Listen ``probe_s`` on a link for ``frames``; the name of the first one seen, else None."""
    from hil_bench.io.link import open_link

    with open_link(kind, config, subscribe=frames, source="endpoint probe") as link:
        deadline = time.monotonic() + probe_s
        while (left := deadline - time.monotonic()) > 0:
            msg = link.recv(left)
            if msg is not None:
                node = getattr(msg, "node", None)
                return f"{node} heartbeat" if node else type(msg).__name__
    return None
