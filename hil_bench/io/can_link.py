"""The ``can`` transport: python-can, any interface; ``udp_multicast`` by default.

Two buses. The main bus (``channel``) carries the plant <-> ECU traffic. The monitor bus
(``monitor_channel``, always CAN FD) carries ground truth, and the ECU's estimates when the
main bus is classic CAN (their IEEE doubles need FD frames). For ``udp_multicast`` the
monitor bus defaults to group 239.74.163.3 on port ``port + 1``: the ECU never subscribes to
it, and its own port matters because a Linux UDP socket receives every group joined on its
port. Elsewhere (``virtual``, ``socketcan``, ...) the monitor bus is the main bus unless
``monitor_channel`` names another one (e.g. ``vcan1``); then only the ID filters keep truth
from the ECU.

``udp_multicast`` delivers every datagram to every member of the group on the host,
including the sender itself: a link drops the frames it publishes when they come back (one
sender per CAN ID), and python-can's filters drop the IDs it does not subscribe to.
"""

from __future__ import annotations

import os
import socket
import time
from collections.abc import Sequence
from typing import Any, ClassVar

import can

from hil_bench.io.codec import EDGE_BATCH_FRAME, LAYOUTS, frame_names
from hil_bench.io.frame import Frame
from hil_bench.io.frame_queue import FrameQueue
from hil_bench.io.link import Link, LinkConfigError
from hil_bench.messages import BrakeCommand, EcuEstimates, SensorFrame, Truth

#: the monitor bus of udp_multicast: its own group (and port: ``port + 1``)
UDP_MONITOR_CHANNEL = "239.74.163.3"
#: The bench's evaluation traffic: the monitor bus whenever there is one, so the main bus
#: carries only the control loop (75 % worst-case load at 1 Mbit/s FD, docs/links.md).
_TRUTH_FRAMES = frame_names((Truth, EcuEstimates))
#: Lifecycle frames the plant and the ECU also send on a separate monitor bus, so that an
#: observer (the monitor process) never reads the main bus: its udp_multicast socket would
#: otherwise receive and unpack every control frame only to filter it out.
_OBSERVED_HEARTBEATS = frozenset({"HeartbeatPlant", "HeartbeatEcu"})
_CONTROL_FRAMES = frame_names((SensorFrame, BrakeCommand))
_MASK_11BIT = 0x7FF


class CanLink(Link):
    """python-can link. Config keys: see DEFAULTS and docs/links.md."""

    kind: ClassVar[str] = "can"
    DEFAULTS: ClassVar[dict[str, Any]] = {
        "interface": "udp_multicast",
        "channel": "239.74.163.2",
        "port": 43113,  # udp_multicast only
        "hop_limit": 0,  # udp_multicast only: TTL 0, nothing leaves the host
        "receive_buffer_bytes": 4 << 20,  # udp_multicast only: SO_RCVBUF (capped by rmem_max)
        "monitor_channel": None,  # None: UDP_MONITOR_CHANNEL on udp_multicast, else the main bus
        "monitor_port": None,  # udp_multicast only; None: port + 1
        "bitrate": 1_000_000,
        "data_bitrate": 4_000_000,
        "fd": False,
        "edge_batching": None,  # None: same as fd
        "bus_kwargs": {},  # passed through to can.Bus
    }

    def _check_config(self) -> None:
        cfg = self.config
        if cfg["monitor_channel"] is not None and not isinstance(cfg["monitor_channel"], str):
            raise LinkConfigError(
                "monitor_channel",
                "a channel name or null",
                repr(cfg["monitor_channel"]),
                self.source,
            )
        port = cfg["monitor_port"]
        if port is not None and (not isinstance(port, int) or isinstance(port, bool)):
            raise LinkConfigError("monitor_port", "a port number or null", repr(port), self.source)
        if cfg["edge_batching"] is not None and not isinstance(cfg["edge_batching"], bool):
            raise LinkConfigError(
                "edge_batching", "true, false or null", repr(cfg["edge_batching"]), self.source
            )
        if cfg["edge_batching"] and not cfg["fd"]:
            raise LinkConfigError("edge_batching", "false when fd is false", "true", self.source)
        for key in ("bitrate", "data_bitrate"):
            if cfg[key] <= 0:
                raise LinkConfigError(
                    key, "a positive bitrate in bit/s", repr(cfg[key]), self.source
                )
        udp = cfg["interface"] == "udp_multicast"
        if cfg["monitor_channel"] is None and udp:
            cfg["monitor_channel"] = UDP_MONITOR_CHANNEL
        if cfg["monitor_port"] is None:
            cfg["monitor_port"] = cfg["port"] + 1
        monitor = cfg["monitor_channel"]
        separate = monitor is not None and (
            (monitor, cfg["monitor_port"]) != (cfg["channel"], cfg["port"])
            if udp
            else monitor != cfg["channel"]
        )
        #: frame name -> "main" or "monitor" (the bus it travels on)
        self.route: dict[str, str] = {}
        #: frames published on the monitor bus as well (lifecycle, for the observer)
        self.also_on_monitor: frozenset[str] = frozenset()
        observer = separate and not (self.subscribe & _CONTROL_FRAMES)
        need_fd = []
        for name in sorted(self.publish | self.subscribe):
            fd_only = LAYOUTS[name].is_fd and name != EDGE_BATCH_FRAME
            evaluation = name in _TRUTH_FRAMES or (fd_only and not cfg["fd"])
            observed = observer and name in self.subscribe and name in _OBSERVED_HEARTBEATS
            if separate and (evaluation or observed):
                self.route[name] = "monitor"
            else:
                self.route[name] = "main"
                if fd_only and not cfg["fd"]:
                    need_fd.append(name)
        if separate:
            self.also_on_monitor = frozenset(self.publish & _OBSERVED_HEARTBEATS)
        if need_fd:
            raise LinkConfigError(
                "fd",
                f"true (frames {', '.join(need_fd)} need CAN FD), or a separate monitor_channel",
                "false",
                self.source,
            )

    @property
    def timing(self) -> tuple[float, float]:
        return float(self.config["bitrate"]), float(self.config["data_bitrate"])

    @property
    def edge_batching(self) -> bool:
        batching = self.config["edge_batching"]
        return bool(self.config["fd"] if batching is None else batching)

    def _make_bus(self, channel: str, port: int, fd: bool, frame_ids: set[int]) -> can.BusABC:
        cfg = self.config
        kwargs = dict(cfg["bus_kwargs"])
        if cfg["interface"] == "udp_multicast":
            kwargs.setdefault("port", port)
            kwargs.setdefault("hop_limit", cfg["hop_limit"])
        else:
            kwargs.setdefault("bitrate", cfg["bitrate"])
            if fd:
                kwargs.setdefault("data_bitrate", cfg["data_bitrate"])
        filters = [
            {"can_id": i, "can_mask": _MASK_11BIT, "extended": False} for i in sorted(frame_ids)
        ]
        bus = can.Bus(
            interface=cfg["interface"],
            channel=channel,
            fd=fd,
            can_filters=filters or None,
            ignore_config=True,
            **kwargs,
        )
        self._buses.append(bus)
        if cfg["interface"] == "udp_multicast" and cfg["receive_buffer_bytes"] > 0 and frame_ids:
            # the group loops every frame back to its sender: room for a burst of our own
            # frames and the others' (the default buffer holds about 200 datagrams)
            with socket.socket(fileno=os.dup(bus.fileno())) as sock:
                sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, cfg["receive_buffer_bytes"])
        return bus

    def _open(self) -> None:
        cfg = self.config
        self._buses: list[can.BusABC] = []
        self._notifier: can.Notifier | None = None
        self._inbox: FrameQueue[tuple[can.Message | None, int]] = FrameQueue()
        self._rx_bus: can.BusABC | None = None
        buses = {
            "main": (cfg["channel"], cfg["port"], cfg["fd"]),
            "monitor": (cfg["monitor_channel"], cfg["monitor_port"], True),
        }
        groups: list[tuple[str, int, bool, set[int], set[int]]] = []  # channel, port, fd, pub, sub
        for bus_name, (channel, port, fd) in buses.items():
            names = {n for n, b in self.route.items() if b == bus_name}
            if bus_name == "monitor":
                names |= self.also_on_monitor
            pub = {LAYOUTS[n].frame_id for n in names & self.publish}
            sub = {LAYOUTS[n].frame_id for n in names & self.subscribe}
            if pub or sub or (bus_name == "main" and not self.route):
                groups.append((channel, port, fd, pub, sub))
        self._tx_bus: dict[int, list[can.BusABC]] = {}
        rx_buses = []
        for channel, port, fd, pub, sub in groups:
            bus = self._make_bus(channel, port, fd, sub)
            for frame_id in pub:
                self._tx_bus.setdefault(frame_id, []).append(bus)
            if sub:
                rx_buses.append(bus)
        if len(rx_buses) == 1:
            self._rx_bus = rx_buses[0]
        elif rx_buses:
            self._notifier = can.Notifier(rx_buses, [_Inbox(self._inbox)], timeout=0.02)
        self._bitrate_switch = cfg["data_bitrate"] > cfg["bitrate"]
        self._fd_by_id = {f.frame_id: f.is_fd for f in LAYOUTS.values()}

    def _close(self) -> None:
        notifier = getattr(self, "_notifier", None)
        if notifier is not None:
            notifier.stop(timeout=1.0)
            self._notifier = None
        for bus in getattr(self, "_buses", ()):
            bus.shutdown()
        self._buses = []

    def _send_bytes(self, frames: Sequence[Frame]) -> None:
        brs = self._bitrate_switch
        for frame_id, data in frames:
            fd = self._fd_by_id[frame_id]
            msg = can.Message(
                arbitration_id=frame_id,
                is_extended_id=False,
                data=data,
                is_fd=fd,
                bitrate_switch=fd and brs,
            )
            for bus in self._tx_bus[frame_id]:
                bus.send(msg)

    def _recv_bytes(self, timeout_s: float) -> tuple[int, bytes, int] | None:
        deadline = time.monotonic() + timeout_s
        while True:
            remaining = max(deadline - time.monotonic(), 0.0)
            if self._rx_bus is not None:
                try:
                    msg = self._rx_bus.recv(remaining)
                except can.CanOperationError:  # e.g. a datagram that is not a packed frame
                    return -1, b"", time.monotonic_ns()
                rx_ns = time.monotonic_ns()
            elif self._notifier is not None:
                got = self._inbox.get(remaining)
                if got is None:
                    return None
                msg, rx_ns = got
                if msg is None:
                    return -1, b"", rx_ns
            else:
                if remaining > 0.0:
                    time.sleep(remaining)
                return None
            if msg is None:
                return None
            if msg.is_error_frame or msg.is_remote_frame or msg.is_extended_id:
                continue  # not ours; python-can's filters let some through
            return msg.arbitration_id, bytes(msg.data), rx_ns


class _Inbox(can.Listener):
    """Collects frames from several buses (a can.Notifier thread per bus)."""

    def __init__(self, inbox: FrameQueue[tuple[can.Message | None, int]]) -> None:
        self._inbox = inbox

    def on_message_received(self, msg: can.Message) -> None:
        self._inbox.put((msg, time.monotonic_ns()))

    def on_error(self, exc: Exception) -> None:
        self._inbox.put((None, time.monotonic_ns()))
