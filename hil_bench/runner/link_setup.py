"""From the scenario's ``transport`` section to the link settings of each node, and back out.

Zenoh (peer mode, scouting off): the plant listens on ``transport.zenoh.listen``; the ECU and
the monitor listen on their own loopback endpoint and connect to ``transport.zenoh.connect``
(the plant's, or a router's in client mode); in lockstep the nodes receive their control lane
through a Zenoh channel (``receive: channel``, :mod:`hil_bench.io.zenoh_link`). CAN: every node
opens the same bus.
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

from hil_bench.faults.link_faults import LinkFaultInjector
from hil_bench.io.frame import Frame
from hil_bench.io.frame_log import FrameLog
from hil_bench.io.heartbeat import Heartbeat, NodeState
from hil_bench.io.link import Link, open_link
from hil_bench.messages import Truth
from hil_bench.scenario.schema import Scenario

#: Period of the start-up heartbeats, s.
HEARTBEAT_PERIOD_S = 0.02


def link_config(scenario: Scenario, node: str) -> dict[str, Any]:
    """The ``open_link`` settings of ``node`` (plant, ecu, monitor) for the scenario's link."""
    transport = scenario.transport
    if transport.kind == "zenoh":
        z = transport.zenoh
        cfg: dict[str, Any] = {"mode": z.mode, "key_prefix": z.key_prefix}
        if z.mode == "client" or node != "plant":
            cfg |= {"connect": list(z.connect), "listen": ["tcp/127.0.0.1:0"]}
        else:
            cfg |= {"listen": list(z.listen), "connect": []}
        if z.mode == "client":
            cfg["listen"] = []
        if transport.mode == "lockstep":  # the node thread waits in Zenoh's channel (no GIL hop)
            cfg["receive"] = "channel"
        return cfg
    if transport.kind == "can":
        c = transport.can
        cfg = {"interface": c.interface, "channel": c.channel, "bitrate": c.bitrate, "fd": c.fd}
        if c.interface == "udp_multicast":
            cfg |= {"hop_limit": c.hop_limit, "port": c.port}
        return cfg
    return {}


def open_node_link(scenario: Scenario, node: str, **kwargs: Any) -> Link:
    from hil_bench.security.policy import authenticates

    if authenticates(scenario):  # the SecOC PDUs and the plant's report (docs/security.md)
        from hil_bench.security.node_link import link_frames

        extra = link_frames(node)
        kwargs["publish"] = (*kwargs.get("publish", ()), *extra["publish"])
        kwargs["subscribe"] = (*kwargs.get("subscribe", ()), *extra["subscribe"])
    return open_link(
        scenario.transport.kind,
        link_config(scenario, node),
        role=node,
        source=f"{scenario.source_path or scenario.name}",
        **kwargs,
    )


def send_heartbeat(link: Link, node: str, state: NodeState, step: int = 0) -> None:
    link.send(Heartbeat(node=node, state=int(state), step=step))


def write_node_stats(run_dir: Path | None, node: str, stats: dict[str, Any]) -> None:
    """Each process leaves its timing and link counts in the run folder for the monitor."""
    if run_dir is None:
        return
    run_dir.mkdir(parents=True, exist_ok=True)
    tmp = run_dir / f".{node}_stats.json.tmp"
    tmp.write_text(json.dumps(stats, indent=2))
    tmp.replace(run_dir / f"{node}_stats.json")


def frame_log_path(run_dir: Path, node: str) -> Path:
    """Where a node leaves the record of the frames it sent in one stop."""
    return run_dir / f"{node}_frames.npz"


def write_frame_log(run_dir: Path | None, node: str, record: FrameLog) -> None:
    """Save a node's frame record into the run folder (before its stats file: the monitor
    takes the stats file as the sign that the record is complete)."""
    if run_dir is not None:
        run_dir.mkdir(parents=True, exist_ok=True)
        record.save(frame_log_path(run_dir, node))


def read_node_stats(run_dir: Path, node: str, timeout_s: float) -> dict[str, Any] | None:
    """Wait up to ``timeout_s`` for a node's stats file (written when it exits)."""
    path = run_dir / f"{node}_stats.json"
    deadline = time.monotonic() + timeout_s
    while True:
        if path.exists():
            return json.loads(path.read_text())
        if time.monotonic() >= deadline:
            return None
        time.sleep(0.02)


def write_clock(run_dir: Path | None, t0_ns: int) -> None:
    """Realtime plant: publish its time origin (``time.monotonic_ns`` at plant time 0).

    On one host ``CLOCK_MONOTONIC`` is shared by all processes, so the ECU turns plant
    time stamps into wall instants and measures the age of each event it receives.
    """
    write_node_stats(run_dir, "plant_clock", {"t0_monotonic_ns": t0_ns})


def read_clock(run_dir: Path | None) -> int | None:
    if run_dir is None:
        return None
    stats = read_node_stats(run_dir, "plant_clock", timeout_s=0.0)
    return None if stats is None else int(stats["t0_monotonic_ns"])


class LinkFaultFilter:
    """A link's transmit filter running the scenario's link faults on the control frames.

    Truth, estimates and heartbeats are the bench's own evaluation and lifecycle traffic, not
    the device under test's bus: they pass untouched. ``t_s`` is advanced by the node each
    period (plant time of the frames being sent).
    """

    def __init__(self, injector: LinkFaultInjector) -> None:
        from hil_bench.io.codec import LAYOUTS, frame_names
        from hil_bench.messages import EcuEstimates

        # the heartbeat's SecOC PDU and the plant's SecOC report travel like heartbeats
        exempt = frame_names((Truth, EcuEstimates, Heartbeat, "HeartbeatEcuMac", "SecurityStatus"))
        self._exempt = frozenset(LAYOUTS[n].frame_id for n in exempt)
        self.injector = injector
        self.t_s = 0.0
        #: IDs of the last call's frames that did not go on the wire as given (dropped, held,
        #: corrupted): lockstep does not wait for an answer that cannot come
        self.altered: frozenset[int] = frozenset()
        #: when a list: every faulted frame that went on the wire, in order (lockstep's shadow)
        self.wire_sink: list[Frame] | None = None

    def __call__(self, frames: list[Frame]) -> list[Frame]:
        passed = [f for f in frames if f.frame_id in self._exempt]
        faulted = [f for f in frames if f.frame_id not in self._exempt]
        wire = self.injector.process(self.t_s, faulted)
        if self.wire_sink is not None:
            self.wire_sink += wire
        if faulted:
            out = set(wire)
            self.altered = frozenset(f.frame_id for f in faulted if f not in out)
        else:
            self.altered = frozenset()
        return passed + wire

    def withheld(self, frame_names: tuple[str, ...]) -> bool:
        """Whether any of these frames of the last call did not go out as given."""
        from hil_bench.io.codec import LAYOUTS

        return any(LAYOUTS[n].frame_id in self.altered for n in frame_names)


def link_fault_filter(scenario: Scenario, direction: str) -> LinkFaultFilter | None:
    """The filter of ``direction`` (``sensors``: plant → ECU, ``commands``: ECU → plant)."""
    from hil_bench.faults.link_faults import LINK_FAULTS
    from hil_bench.runner.plant_parts import fault_specs

    specs = fault_specs(scenario)
    if not any(s.kind in LINK_FAULTS for s in specs):
        return None
    seed = 2 * scenario.seed + (1 if direction == "sensors" else 2)  # one stream per direction
    return LinkFaultFilter(LinkFaultInjector(specs, seed))


class LinkEvents:
    """Increments of a link's E2E counters since the last call (the ECU diagnostics' input).

    Counted from the moment it is made (a stop's start), and without the heartbeats' losses:
    those are the bench's lifecycle traffic, not the ECU's inputs — a Zenoh subscriber may miss
    the first heartbeats while its routes form, which would otherwise flag the first step.
    """

    KEYS = ("lost", "resyncs", "corrupt", "duplicates", "reordered")
    LIFECYCLE_FRAMES = ("HeartbeatPlant", "HeartbeatEcu", "HeartbeatMonitor")

    def __init__(self, link: Link) -> None:
        self.link = link
        self._last = self._now()

    def _now(self) -> dict[str, int]:
        stats = self.link.stats
        now = {k: getattr(stats, k) for k in self.KEYS}
        now["lost"] -= sum(stats.lost_by_frame.get(n, 0) for n in self.LIFECYCLE_FRAMES)
        return now

    def __call__(self) -> dict[str, int]:
        now = self._now()
        delta = {k: now[k] - self._last[k] for k in self.KEYS}
        self._last = now
        return delta


def link_delta(now: dict[str, Any], before: dict[str, Any]) -> dict[str, Any]:
    """A long-lived link's counters over one stop (bus load from the stop's own wire time)."""
    out: dict[str, Any] = {}
    for k, v in now.items():
        if isinstance(v, dict):
            out[k] = {n: c - before.get(k, {}).get(n, 0) for n, c in v.items()}
        elif isinstance(v, (int, float)) and not isinstance(v, bool) and k != "bus_load":
            out[k] = v - (before.get(k) or 0)
        else:
            out[k] = v
    wire, elapsed = out.get("wire_time_s"), out.get("elapsed_s")
    out["bus_load"] = wire / elapsed if wire is not None and elapsed else None
    return out
