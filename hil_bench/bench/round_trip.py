"""The lockstep link floor: one period's round trip plant → ECU → plant with nobody computing.

A plant process sends each period what the plant sends (the default stop's sensor frame and
truth, from the real plant model) and waits for the answer; an echo ECU process answers each
period marker at once with a brake command and an estimates message (observation), as the
ECU does but without ``Ecu.step``. Both use the nodes' links (roles ``plant`` / ``ecu``, the
same settings as ``hil-bench run``), so this is what the links cost a lockstep period:
``1 / (round trip + Ecu.step + plant step)`` is the best real-time factor lockstep can reach.

Per period the echo stamps when the marker reached its transport and its main thread, and
when its answer was handed to the link; the plant stamps its send and the command's arrival
at its transport and main thread (``time.monotonic_ns``: one clock for the processes of a
host). ``hil-bench bench links`` prints the hops' p50 / p99.
"""

from __future__ import annotations

import multiprocessing as mp
import time
from typing import Any

import numpy as np

from hil_bench.io.ports import free_port

#: The hops of one round trip, from the plant's send to the command in its main thread.
HOPS = (
    "plant send → ECU transport",
    "ECU transport → main thread",
    "ECU main thread → answer sent",
    "ECU answer → plant transport",
    "plant transport → main thread",
)
_TIMEOUT_S = 10.0


def _link_config(kind: str, node: str, port: int) -> dict[str, Any]:
    if kind == "zenoh":
        from hil_bench.io.zenoh_link import ZenohLink

        plant = f"tcp/127.0.0.1:{port}"
        cfg: dict[str, Any] = {"listen": [plant], "connect": []}
        if node != "plant":
            cfg = {"listen": ["tcp/127.0.0.1:0"], "connect": [plant]}
        if "receive" in ZenohLink.DEFAULTS:  # lockstep's setting (hil_bench.runner.link_setup)
            cfg["receive"] = "channel"
        return cfg
    return {"channel": "239.74.163.2", "port": port, "hop_limit": 0}


def _echo(kind: str, port: int, periods: int, ready: Any, out: Any) -> None:
    """The ECU side: answer each period marker with its command and estimates."""
    from hil_bench.io.heartbeat import Heartbeat, NodeState
    from hil_bench.io.link import open_link
    from hil_bench.messages import BrakeCommand, EcuEstimates, PeriodEnd

    stamps = np.zeros((periods, 3), dtype=np.int64)
    with open_link(kind, _link_config(kind, "ecu", port), role="ecu") as link:
        ready.set()
        deadline = time.monotonic() + _TIMEOUT_S
        done = 0
        while done < periods and time.monotonic() < deadline:
            got = link.recv_timed(0.02 if done == 0 else 0.1)
            if got is None:
                continue
            msg, rx_ns = got
            if isinstance(msg, Heartbeat) and msg.node == "plant":
                link.send(Heartbeat("ecu", int(NodeState.ACTIVE), 0))  # I hear you
                continue
            if not isinstance(msg, PeriodEnd):
                continue
            taken = time.monotonic_ns()
            k = msg.step
            estimates = EcuEstimates(k, (k + 1) * 1e-3, *([0.0] * 9), 0.0, 0)
            link.send(BrakeCommand(step=k, pressure_cmd_bar=0.0))
            answered = time.monotonic_ns()
            link.send(estimates)
            if 0 <= k < periods:
                stamps[k] = (rx_ns, taken, answered)
            done = k + 1
            deadline = time.monotonic() + _TIMEOUT_S
    out.put(stamps)


def _plant(kind: str, port: int, periods: int, ready: Any, out: Any) -> None:
    """The plant side: the real plant's frames, one period at a time, waiting for each answer."""
    from hil_bench.bench.closed_loop import SCENARIO
    from hil_bench.io.heartbeat import Heartbeat, NodeState
    from hil_bench.io.link import open_link
    from hil_bench.messages import BrakeCommand
    from hil_bench.runner.assemble import Assembly
    from hil_bench.scenario.load import load_scenario

    plant = Assembly.from_scenario(load_scenario(SCENARIO, [])).plant
    messages = [plant.step(None) for _ in range(periods)]
    stamps = np.zeros((periods, 3), dtype=np.int64)
    ready.wait(_TIMEOUT_S)
    with open_link(kind, _link_config(kind, "plant", port), role="plant") as link:
        deadline = time.monotonic() + _TIMEOUT_S
        while time.monotonic() < deadline:  # the echo answers our heartbeat: it hears us
            link.send(Heartbeat("plant", int(NodeState.ACTIVE), 0))
            got = link.recv(0.02)
            if isinstance(got, Heartbeat) and got.node == "ecu":
                break
        time.sleep(0.1)
        while link.recv(0.0) is not None:
            pass
        for k, (frame, truth) in enumerate(messages):
            sent = time.monotonic_ns()
            link.send_many((frame, truth))
            deadline = time.monotonic() + 2.0
            while (left := deadline - time.monotonic()) > 0:
                got = link.recv_timed(left)
                if got is not None and isinstance(got[0], BrakeCommand) and got[0].step == k:
                    stamps[k] = (sent, got[1], time.monotonic_ns())
                    break
            else:
                break  # the echo is gone: what was measured so far
    out.put(stamps)


def measure_round_trip(kind: str, periods: int = 2000) -> dict[str, Any]:
    """One lockstep round trip per period over link ``kind``: each hop's p50 / p99 in µs."""
    ctx = mp.get_context("spawn")
    port = free_port("tcp" if kind == "zenoh" else "udp")
    ready = ctx.Event()
    echo_q, plant_q = ctx.Queue(), ctx.Queue()
    echo = ctx.Process(target=_echo, args=(kind, port, periods, ready, echo_q))
    plant = ctx.Process(target=_plant, args=(kind, port, periods, ready, plant_q))
    echo.start()
    plant.start()
    try:
        p = plant_q.get(timeout=periods * 2.0 + 3 * _TIMEOUT_S)
        e = echo_q.get(timeout=3 * _TIMEOUT_S)
    finally:
        for proc in (plant, echo):
            proc.join(timeout=5.0)
            if proc.is_alive():
                proc.kill()
                proc.join()
    ok = (p[:, 1] > 0) & (e[:, 0] > 0)
    if not ok.any():
        raise RuntimeError(f"lockstep round trip over {kind}: no period was answered")
    instants = np.column_stack([p[:, 0], e[:, 0], e[:, 1], e[:, 2], p[:, 1], p[:, 2]])[ok]
    hops_us = np.diff(instants, axis=1) * 1e-3
    total_us = (instants[:, -1] - instants[:, 0]) * 1e-3
    rows = [_row(hop, col) for hop, col in zip(HOPS, hops_us.T, strict=True)]
    rows.append(_row("round trip", total_us))
    return {"link": kind, "periods": periods, "answered": int(ok.sum()), "hops": rows}


def _row(hop: str, samples_us: np.ndarray) -> dict[str, Any]:
    return {
        "hop": hop,
        "p50_us": float(np.percentile(samples_us, 50)),
        "p99_us": float(np.percentile(samples_us, 99)),
        "mean_us": float(samples_us.mean()),
    }


def format_round_trip(results: list[dict[str, Any]]) -> str:
    lines = ["lockstep round trip (plant → echo ECU → plant, nobody computing), µs:"]
    for r in results:
        head = f"  {r['link']} ({r['answered']} of {r['periods']} periods answered)"
        lines.append(f"{head:<44}{'p50':>8}{'p99':>8}")
        for h in r["hops"]:
            lines.append(f"    {h['hop']:<40}{h['p50_us']:>8.1f}{h['p99_us']:>8.1f}")
    return "\n".join(lines)


if __name__ == "__main__":
    import sys

    kinds = sys.argv[1:] or ["zenoh", "can"]
    print(format_round_trip([measure_round_trip(k) for k in kinds]))
