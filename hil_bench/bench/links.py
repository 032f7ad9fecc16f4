"""The links' floor: one-way latency, throughput and loss across two processes, raw and ours.

In one run, with the same 8-byte payload (an encoded EncoderEdge frame) at each rate:

- raw python-can ``udp_multicast`` (``Bus.send`` / ``Bus.recv``, no codec, no checks);
- raw Zenoh publish/subscribe with the link's own settings (reliable,
  ``CongestionControl.BLOCK``, the link's ``express`` default and the sensor lane's
  priority; the receive time taken in the subscriber callback in Zenoh's own thread);
- hil-bench's ``can`` link (classic frames) and ``zenoh`` link: encode, E2E protect, send;
  receive, check, decode, with the receive queue of the link.

A sender process paces the messages on deadlines; a receiver process stamps each one with
``time.monotonic_ns`` — CLOCK_MONOTONIC is one clock for every process on Linux — so the
latency is receive time minus send time of the same sequence number. Then the CAN bus load
of the frame schedule (DESIGN §4) at 500 kbit/s and 1 Mbit/s for a given edge rate, and, with
``round_trip_periods``, the lockstep round trip over each link hop by hop
(:mod:`hil_bench.bench.round_trip`: plant → echo ECU → plant, nobody computing).

``python -m hil_bench.bench.links --duration 2`` (or ``hil-bench bench links``) prints it.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import math
import multiprocessing as mp
import statistics
import struct
import time
from typing import Any

from hil_bench.io.busload import schedule_load
from hil_bench.io.frame import fd_length
from hil_bench.io.frame_queue import FrameQueue
from hil_bench.io.ports import free_port

PATHS = ("raw can", "raw zenoh", "link can", "link zenoh")
_PROBE = 0xFFFFFFFF  # t_ticks of the start-up probes
_END = 0xFFFFFFFE  # t_ticks of the end markers
_EDGE_ID = 0x100
_TIMEOUT_S = 10.0


def _edge_frame(seq: int) -> bytes:
    from hil_bench.io.codec import LAYOUTS

    return LAYOUTS["EncoderEdge"].pack((seq & 0xFFFF, seq), seq % 16)


# -- the two processes ------------------------------------------------------------------------


class _RawCan:
    def __init__(self, cfg: dict[str, Any]) -> None:
        import can

        self._can = can
        self.bus = can.Bus(
            interface="udp_multicast",
            channel=cfg["channel"],
            port=cfg["port"],
            hop_limit=0,
            fd=False,
            ignore_config=True,
        )

    def send(self, seq: int, frame: bytes) -> None:
        self.bus.send(self._can.Message(arbitration_id=_EDGE_ID, data=frame, is_extended_id=False))

    def receive(self, timeout_s: float) -> tuple[int, int] | None:
        msg = self.bus.recv(timeout_s)
        if msg is None:
            return None
        return struct.unpack_from("<I", msg.data, 4)[0], time.monotonic_ns()

    def close(self) -> None:
        self.bus.shutdown()


class _RawZenoh:
    def __init__(self, cfg: dict[str, Any], sender: bool) -> None:
        import zenoh

        from hil_bench.io.zenoh_link import session_config

        endpoint = [f"tcp/127.0.0.1:{cfg['port']}"]
        self.session = zenoh.open(
            session_config("peer", [] if sender else endpoint, endpoint if sender else [])
        )
        from hil_bench.io.zenoh_link import LANES, ZenohLink

        key = "hil/bench/raw"
        self.inbox: FrameQueue[tuple[int, int]] = FrameQueue()
        if sender:  # the same settings as the link's sensor lane: a like-for-like floor
            self.pub = self.session.declare_publisher(
                key,
                congestion_control=zenoh.CongestionControl.BLOCK,
                priority=LANES["sensors"][1],
                express=ZenohLink.DEFAULTS["express"],
                reliability=zenoh.Reliability.RELIABLE,
            )
        else:

            def on_sample(sample: Any) -> None:
                rx_ns = time.monotonic_ns()
                self.inbox.put((struct.unpack_from("<I", bytes(sample.payload), 4)[0], rx_ns))

            self.sub = self.session.declare_subscriber(
                key, zenoh.handlers.Callback(on_sample, indirect=False)
            )

    def send(self, seq: int, frame: bytes) -> None:
        self.pub.put(frame)

    def receive(self, timeout_s: float) -> tuple[int, int] | None:
        return self.inbox.get(timeout_s)

    def close(self) -> None:
        self.session.close()


class _Link:
    def __init__(self, kind: str, cfg: dict[str, Any], sender: bool) -> None:
        from hil_bench.io.link import open_link
        from hil_bench.messages import EncoderEdge

        self._edge = EncoderEdge
        if kind == "can":
            settings = {"channel": cfg["channel"], "port": cfg["port"], "fd": False}
        else:
            endpoint = [f"tcp/127.0.0.1:{cfg['port']}"]
            settings = {"listen": [] if sender else endpoint, "connect": endpoint if sender else []}
            settings["key_prefix"] = "hil/bench"
        role = {"publish": [EncoderEdge]} if sender else {"subscribe": [EncoderEdge]}
        self.link = open_link(kind, settings, **role)

    def send(self, seq: int, frame: bytes) -> None:
        self.link.send(self._edge(t_ticks=seq, count=seq & 0xFFFF))

    def receive(self, timeout_s: float) -> tuple[int, int] | None:
        got = self.link.recv_timed(timeout_s)
        return None if got is None else (got[0].t_ticks, got[1])

    def close(self) -> None:
        self.link.close()


def _endpoint(path: str, cfg: dict[str, Any], sender: bool) -> Any:
    if path == "raw can":
        return _RawCan(cfg)
    if path == "raw zenoh":
        return _RawZenoh(cfg, sender)
    return _Link(path.split()[1], cfg, sender)


def _receiver(path: str, cfg: dict[str, Any], ready: Any, probed: Any, out: Any) -> None:
    ep = _endpoint(path, cfg, sender=False)
    rx: list[tuple[int, int]] = []
    try:
        ready.set()
        deadline = time.monotonic() + _TIMEOUT_S + cfg["duration_s"]
        while time.monotonic() < deadline:
            got = ep.receive(0.1)
            if got is None:
                continue
            if got[0] == _PROBE:
                probed.set()
            elif got[0] == _END:
                break
            else:
                rx.append(got)
        stats = ep.link.stats.as_dict() if isinstance(ep, _Link) else None
    finally:
        ep.close()
    out.put({"rx": rx, "stats": stats})


def _sender(path: str, cfg: dict[str, Any], ready: Any, probed: Any, out: Any) -> None:
    ready.wait(_TIMEOUT_S)
    ep = _endpoint(path, cfg, sender=True)
    tx: list[int] = []
    try:
        probe, end = _edge_frame(_PROBE), _edge_frame(_END)
        deadline = time.monotonic() + _TIMEOUT_S
        while not probed.is_set() and time.monotonic() < deadline:
            ep.send(_PROBE, probe)
            probed.wait(0.01)
        n = round(cfg["rate_hz"] * cfg["duration_s"])
        frames = [_edge_frame(seq) for seq in range(n)]
        period_ns = round(1e9 / cfg["rate_hz"])
        t0 = time.monotonic_ns() + 1_000_000
        for seq in range(n):
            due = t0 + seq * period_ns
            wait_ns = due - time.monotonic_ns()
            if wait_ns > 0:
                time.sleep(wait_ns * 1e-9)
            tx.append(time.monotonic_ns())
            ep.send(seq, frames[seq])
        for _ in range(5):
            ep.send(_END, end)
            time.sleep(0.01)
    finally:
        ep.close()
    out.put({"tx": tx})


_Round = tuple[list[int], list[tuple[int, int]], Any]  #: send times, (seq, receive time), stats


def _measure(path: str, rate_hz: float, duration_s: float) -> _Round:
    """One round of one path: sender and receiver processes; (send times, receipts, stats)."""
    ctx = mp.get_context("spawn")
    kind = "udp" if "can" in path else "tcp"
    cfg = {"channel": "239.74.163.2", "port": free_port(kind), "rate_hz": rate_hz}
    cfg["duration_s"] = duration_s
    ready, probed = ctx.Event(), ctx.Event()
    rx_q, tx_q = ctx.Queue(), ctx.Queue()
    receiver = ctx.Process(target=_receiver, args=(path, cfg, ready, probed, rx_q))
    sender = ctx.Process(target=_sender, args=(path, cfg, ready, probed, tx_q))
    receiver.start()
    sender.start()
    limit = duration_s + 3 * _TIMEOUT_S
    try:
        tx = tx_q.get(timeout=limit)["tx"]
        rx_result = rx_q.get(timeout=limit)
    finally:
        for proc in (sender, receiver):
            proc.join(timeout=5.0)
            if proc.is_alive():
                proc.kill()
                proc.join()
    return tx, rx_result["rx"], rx_result["stats"]


def _summarise(path: str, rate_hz: float, rounds: list[_Round]) -> dict[str, Any]:
    """Pool the rounds of one path: every message's latency, counts, throughput."""
    latencies_us: list[float] = []
    sent = received = 0
    span_s = 0.0
    for tx, rx, _ in rounds:
        seen: set[int] = set()
        for seq, rx_ns in rx:
            if 0 <= seq < len(tx) and seq not in seen:
                seen.add(seq)
                latencies_us.append((rx_ns - tx[seq]) * 1e-3)
        sent += len(tx)
        received += len(seen)
        span_s += (tx[-1] - tx[0]) * 1e-9 if len(tx) > 1 else 0.0
    latencies_us.sort()

    def pct(p: float) -> float:
        if not latencies_us:
            return math.nan
        return latencies_us[min(len(latencies_us) - 1, round(p / 100 * (len(latencies_us) - 1)))]

    return {
        "path": path,
        "rate_hz": rate_hz,
        "sent": sent,
        "received": received,
        "lost": sent - received,
        "throughput_hz": received / span_s if span_s > 0 else math.nan,
        "latency_us": {
            "p50": pct(50),
            "p99": pct(99),
            "max": latencies_us[-1] if latencies_us else math.nan,
            "mean": statistics.fmean(latencies_us) if latencies_us else math.nan,
        },
        "link_stats": [stats for _, _, stats in rounds] if rounds[0][2] is not None else None,
    }


# -- bus load of the frame schedule ------------------------------------------------------------


def schedule(
    edge_rate_hz: float, control_rate_hz: float, fd: bool, estimates: bool = False
) -> list[tuple[int, bool, float]]:
    """(data bytes, is_fd, frames/s) of the plant <-> ECU bus.

    Per control period: the edges (classic: one frame each; FD: EncoderEdgesFD frames of up
    to 10, the period's edges spread evenly), PressureSensor, DrumSpeed, PeriodClock,
    PeriodEnd and BrakeCommand; three heartbeats at 10 Hz; with ``estimates`` (FD only) the
    EcuEstimatesA/B frames too (on a classic bus they go to the monitor bus).
    """
    from hil_bench.io.codec import LAYOUTS

    def n(name: str) -> int:
        return LAYOUTS[name].length

    frames: list[tuple[int, bool, float]] = []
    if fd:
        per_period = edge_rate_hz / control_rate_hz
        low = math.floor(per_period)
        for count, weight in ((low, 1.0 - (per_period - low)), (low + 1, per_period - low)):
            full, rest = divmod(count, 10)
            if full:
                frames.append((64, True, weight * full * control_rate_hz))
            if rest:
                frames.append((fd_length(2 + 6 * rest), True, weight * control_rate_hz))
        if estimates:
            frames.append((n("EcuEstimatesA"), True, control_rate_hz))
            frames.append((n("EcuEstimatesB"), True, control_rate_hz))
    else:
        frames.append((n("EncoderEdge"), False, edge_rate_hz))
    for name in ("PressureSensor", "DrumSpeed", "PeriodClock", "PeriodEnd", "BrakeCommand"):
        frames.append((n(name), False, control_rate_hz))
    for name in ("HeartbeatPlant", "HeartbeatEcu", "HeartbeatMonitor"):
        frames.append((n(name), False, 10.0))
    return [f for f in frames if f[2] > 0]


def bus_loads(edge_rate_hz: float, control_rate_hz: float) -> list[dict[str, Any]]:
    """Loads at 500 kbit/s and 1 Mbit/s (CAN FD data phase at 4x the nominal bitrate)."""
    monitor = [(64, True, control_rate_hz), (48, True, control_rate_hz)]  # TruthA/B
    cases = [
        ("classic, 1 edge/frame", schedule(edge_rate_hz, control_rate_hz, False), False),
        ("FD, edges batched", schedule(edge_rate_hz, control_rate_hz, True), True),
        ("FD, batched + estimates", schedule(edge_rate_hz, control_rate_hz, True, True), True),
        ("monitor bus: truth", monitor, True),
        ("monitor bus: truth+estimates", monitor + monitor, True),
    ]
    rows = []
    for name, frames, fd in cases:
        for bitrate in (500_000, 1_000_000):
            data_bitrate = 4 * bitrate if fd else None
            rows.append(
                {
                    "schedule": name,
                    "bitrate": bitrate,
                    "data_bitrate": data_bitrate,
                    "frames_per_s": sum(rate for _, _, rate in frames),
                    "load_worst": schedule_load(frames, bitrate, data_bitrate, "worst"),
                    "load_unstuffed": schedule_load(frames, bitrate, data_bitrate, "none"),
                }
            )
    return rows


# -- the benchmark -----------------------------------------------------------------------------


def _msgpack_kind() -> str | None:
    """python-can's udp_multicast packs every frame with msgpack: which implementation."""
    if importlib.util.find_spec("msgpack") is None:
        return None
    import msgpack

    return "pure Python" if msgpack.Packer.__module__.endswith("fallback") else "C extension"


def run_links_bench(
    duration_s: float = 2.0,
    rates_hz: tuple[float, ...] = (1000.0, 3000.0),
    paths: tuple[str, ...] = PATHS,
    edge_rate_hz: float = 3000.0,
    control_rate_hz: float = 1000.0,
    rounds: int = 2,
    round_trip_periods: int = 2000,
) -> dict[str, Any]:
    """Measure every path at every rate for ``duration_s`` in total, in ``rounds`` rounds
    that alternate the paths (so that they share the machine's background load), then the
    bus loads. Paths over python-can's udp_multicast are skipped (and say so) when msgpack
    is not installed."""
    if duration_s <= 0 or not rates_hz or rounds < 1:
        raise ValueError("duration_s must be > 0, rates_hz not empty, rounds >= 1")
    unknown = set(paths) - set(PATHS)
    if unknown:
        raise ValueError(f"unknown paths {sorted(unknown)}; paths: {', '.join(PATHS)}")
    msgpack_kind = _msgpack_kind()
    skipped = sorted(p for p in paths if "can" in p and msgpack_kind is None)
    measured = [p for p in paths if p not in skipped]
    rows = []
    for rate in rates_hz:
        per_path: dict[str, list[_Round]] = {p: [] for p in measured}
        for _ in range(rounds):
            for path in measured:
                per_path[path].append(_measure(path, rate, duration_s / rounds))
        rows += [_summarise(path, rate, per_path[path]) for path in measured]
    from hil_bench.bench.round_trip import measure_round_trip

    kinds = [k for k in ("zenoh", "can") if any(k in p for p in measured)]
    round_trips = [measure_round_trip(k, round_trip_periods) for k in kinds if round_trip_periods]
    return {
        "round_trip": round_trips,
        "duration_s": duration_s,
        "rounds": rounds,
        "payload_bytes": 8,
        "msgpack": msgpack_kind,
        "skipped": skipped,
        "latency": rows,
        "edge_rate_hz": edge_rate_hz,
        "control_rate_hz": control_rate_hz,
        "bus_load": bus_loads(edge_rate_hz, control_rate_hz),
    }


def format_result(result: dict[str, Any]) -> str:
    """The result as two plain-text tables."""
    lines = [
        f"one-way latency, {result['payload_bytes']}-byte frames, {result['duration_s']:g} s "
        f"per row in {result['rounds']} rounds (python-can msgpack: "
        f"{result['msgpack'] or 'missing'})",
        f"{'path':<12}{'rate/Hz':>8}{'sent':>7}{'recv':>7}{'lost':>6}{'thru/Hz':>9}"
        f"{'p50/us':>9}{'p99/us':>9}{'max/us':>9}",
    ]
    for r in result["latency"]:
        lat = r["latency_us"]
        lines.append(
            f"{r['path']:<12}{r['rate_hz']:>8.0f}{r['sent']:>7}{r['received']:>7}{r['lost']:>6}"
            f"{r['throughput_hz']:>9.0f}{lat['p50']:>9.0f}{lat['p99']:>9.0f}{lat['max']:>9.0f}"
        )
    if result["skipped"]:
        lines.append(f"skipped (msgpack not installed): {', '.join(result['skipped'])}")
    lines += [
        "",
        f"CAN bus load at {result['edge_rate_hz']:g} edges/s, "
        f"{result['control_rate_hz']:g} Hz control (worst-case stuffing / none)",
        f"{'schedule':<30}{'bit/s':>10}{'data bit/s':>11}{'frames/s':>10}{'worst':>8}{'none':>8}",
    ]
    for r in result["bus_load"]:
        data = f"{r['data_bitrate']:.0f}" if r["data_bitrate"] else "-"
        lines.append(
            f"{r['schedule']:<30}{r['bitrate']:>10}{data:>11}{r['frames_per_s']:>10.0f}"
            f"{r['load_worst']:>8.1%}{r['load_unstuffed']:>8.1%}"
        )
    if result.get("round_trip"):
        from hil_bench.bench.round_trip import format_round_trip

        lines += ["", format_round_trip(result["round_trip"])]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="hil-bench link floor benchmark")
    parser.add_argument("--duration", type=float, default=2.0, help="seconds per row")
    parser.add_argument("--rates", type=float, nargs="+", default=[1000.0, 3000.0])
    parser.add_argument("--paths", nargs="+", default=list(PATHS), choices=PATHS)
    parser.add_argument("--edge-rate", type=float, default=3000.0)
    parser.add_argument("--rounds", type=int, default=2, help="rounds alternating the paths")
    parser.add_argument(
        "--round-trip-periods", type=int, default=2000, help="lockstep round trip (0: skip)"
    )
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    result = run_links_bench(
        args.duration,
        tuple(args.rates),
        tuple(args.paths),
        edge_rate_hz=args.edge_rate,
        rounds=args.rounds,
        round_trip_periods=args.round_trip_periods,
    )
    print(json.dumps(result, indent=2) if args.json else format_result(result))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
