"""Test helper: deterministic message sequences, and a plant peer to run in another process.

``python tests/io/io_peer.py KIND CONFIG_JSON N_PERIODS SEED`` opens a plant link, waits
for the ECU's heartbeat, sends N_PERIODS periods (SensorFrame, Truth, heartbeat), collects
the ECU's brake commands, and prints one JSON line: whether they equal the expected ones,
and the link's statistics.
"""

from __future__ import annotations

import importlib.util
import json
import math
import os
import random
import struct
import sys
import time
from dataclasses import fields
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from hil_bench.io.heartbeat import Heartbeat, NodeState
from hil_bench.messages import (
    BrakeCommand,
    DrumSpeedSample,
    EcuEstimates,
    EncoderEdge,
    PeriodEnd,
    PressureSample,
    SensorFrame,
    Truth,
)

TIMEOUT_S = 10.0
IN_NETNS = os.environ.get("HIL_BENCH_NETNS") == "1"
HAVE_MSGPACK = importlib.util.find_spec("msgpack") is not None


def needs_multicast(test: Any) -> Any:
    """udp_multicast joins a multicast group: only inside scripts/isolated (DESIGN §8); and
    python-can needs msgpack for it (its "multicast" extra)."""
    import pytest

    needs_msgpack = pytest.mark.skipif(
        not HAVE_MSGPACK, reason="udp_multicast needs msgpack (python-can[multicast])"
    )
    return pytest.mark.multicast(needs_msgpack(test))  # the netns guard: tests/conftest.py


_SPECIAL = (math.nan, math.inf, -math.inf, -0.0, 5e-324, 1.7976931348623157e308)


def _float(rng: random.Random) -> float:
    if rng.random() < 0.1:
        return rng.choice(_SPECIAL)
    return rng.uniform(-1e4, 1e4)


def plant_messages(seed: int, n_periods: int) -> list[Any]:
    """SensorFrame and Truth of each period (0..12 edges, values at the field limits too)."""
    rng = random.Random(seed)
    out: list[Any] = []
    for k in range(n_periods):
        t = rng.randrange(2**32)
        edges = tuple(
            EncoderEdge(t_ticks=(t + 100 * j) % 2**32, count=rng.randrange(2**16))
            for j in range(rng.randrange(13))
        )
        pressure = PressureSample(t, rng.randrange(-(2**15), 2**15) * 0.01, rng.random() < 0.9)
        drum = DrumSpeedSample(t, rng.randrange(2**16) * 0.001, rng.random() < 0.9)
        end = PeriodEnd(step=k, t_ticks=t, watchdog=rng.random() < 0.2)
        out.append(SensorFrame(edges, pressure, drum, end))
        out.append(Truth(k, *(_float(rng) for _ in range(12))))
    return out


def ecu_messages(seed: int, step: int) -> list[Any]:
    """The ECU's answer to period ``step``: a command and its estimates."""
    rng = random.Random(seed * 1_000_003 + step)
    cmd = BrakeCommand(step, rng.randrange(2**16) * 0.01)
    est = EcuEstimates(
        step, *(_float(rng) for _ in range(11)), rng.randrange(256), rng.randrange(2**32)
    )
    return [cmd, est]


def _bits(value: Any) -> Any:
    return struct.pack("<d", value) if isinstance(value, float) else value


def same(a: Any, b: Any) -> bool:
    """Equal type and fields, floats compared bit for bit (NaN, -0.0)."""
    if type(a) is not type(b):
        return False
    return all(
        _bits(getattr(a, f.name)) == _bits(getattr(b, f.name))
        if not isinstance(getattr(a, f.name), tuple)
        else len(getattr(a, f.name)) == len(getattr(b, f.name))
        and all(same(x, y) for x, y in zip(getattr(a, f.name), getattr(b, f.name), strict=True))
        for f in fields(a)
    )


def flatten(messages: list[Any]) -> list[Any]:
    """Messages as the receiver sees them (a SensorFrame arrives as its parts)."""
    out: list[Any] = []
    for m in messages:
        if isinstance(m, SensorFrame):
            out += [*m.edges, m.pressure, m.drum_speed, m.period_end]
        else:
            out.append(m)
    return out


def run_plant(kind: str, config: dict[str, Any], n_periods: int, seed: int) -> dict[str, Any]:
    from hil_bench.io.link import open_link

    with open_link(kind, config, role="plant") as link:
        deadline = time.monotonic() + TIMEOUT_S
        peers: set[str] = set()  # start once the ECU and the monitor both hear us
        while len(peers) < 2 and time.monotonic() < deadline:
            link.send(Heartbeat("plant", NodeState.INACTIVE, 0))
            end = time.monotonic() + 0.02
            while (msg := link.recv(max(end - time.monotonic(), 0.0))) is not None:
                if isinstance(msg, Heartbeat):
                    peers.add(msg.node)
        ready = len(peers) == 2
        expected = [m for k in range(n_periods) for m in ecu_messages(seed, k)[:1]]
        got: list[Any] = []
        for out in plant_messages(seed, n_periods):  # a period, then what has come back
            link.send(out)
            while (msg := link.recv(0.0)) is not None:
                if isinstance(msg, BrakeCommand):
                    got.append(msg)
        while len(got) < n_periods and time.monotonic() < deadline:
            msg = link.recv(0.05)
            if isinstance(msg, BrakeCommand):
                got.append(msg)
        link.send(Heartbeat("plant", NodeState.FINALIZED, n_periods))
        ok = len(got) == len(expected) and all(map(same, got, expected))
        return {"ready": ready, "commands_ok": ok, "commands": len(got), **link.stats.as_dict()}


def serve_ecu(ecu: Any, monitor: Any, seed: int) -> tuple[list[Any], list[Any]]:
    """The other side of :func:`run_plant`: answer the handshake, then each PeriodEnd with a
    command and estimates, until the plant says it is done. Returns what the ECU and the
    monitor received (heartbeats left out)."""
    got_ecu: list[Any] = []
    got_monitor: list[Any] = []
    deadline = time.monotonic() + TIMEOUT_S
    finished = False
    while not finished and time.monotonic() < deadline:
        msg = ecu.recv(0.005)
        if isinstance(msg, Heartbeat):
            finished = msg.state == NodeState.FINALIZED
            if msg.state == NodeState.INACTIVE:
                ecu.send(Heartbeat("ecu", NodeState.ACTIVE, 0))
        elif msg is not None:
            got_ecu.append(msg)
            if isinstance(msg, PeriodEnd):
                for answer in ecu_messages(seed, msg.step):
                    ecu.send(answer)
        while (x := monitor.recv(0.0)) is not None:
            got_monitor.append(x)
            if isinstance(x, Heartbeat) and x.state == NodeState.INACTIVE:
                monitor.send(Heartbeat("monitor", NodeState.ACTIVE, 0))
    ecu.flush()  # the observation frames a link holds for its next batch, as a node's stop end
    while (x := monitor.recv(0.3)) is not None:
        got_monitor.append(x)
    return got_ecu, [x for x in got_monitor if not isinstance(x, Heartbeat)]


def check_exchange(got_ecu: list[Any], got_monitor: list[Any], n_periods: int, seed: int) -> None:
    """Assert that the ECU and the monitor received exactly what was sent: the ECU in the
    plant's order; the monitor in order per message type (it hears two senders, Zenoh
    priorities and the truth bus interleave them differently)."""
    plant_side = flatten(plant_messages(seed, n_periods))
    sensors = [x for x in plant_side if not isinstance(x, Truth)]
    assert len(got_ecu) == len(sensors) and all(map(same, got_ecu, sensors))
    sent = plant_side + [x for k in range(n_periods) for x in ecu_messages(seed, k)]
    assert_same_per_type(got_monitor, sent)


def assert_same_per_type(got_all: list[Any], sent: list[Any]) -> None:
    """The same messages, in order within each message type."""
    assert {type(x) for x in got_all} <= {type(x) for x in sent}
    for cls in {type(x) for x in sent}:
        got = [x for x in got_all if type(x) is cls]
        want = [x for x in sent if type(x) is cls]
        bad = [i for i, (x, y) in enumerate(zip(got, want, strict=False)) if not same(x, y)]
        assert len(got) == len(want) and not bad, (cls.__name__, len(got), len(want), bad[:3])


def start_plant(kind: str, config: dict[str, Any], n_periods: int, seed: int) -> Any:
    """Start :func:`run_plant` in another process; returns the Popen."""
    import subprocess

    return subprocess.Popen(
        [sys.executable, __file__, kind, json.dumps(config), str(n_periods), str(seed)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def plant_result(proc: Any) -> dict[str, Any]:
    out, err = proc.communicate(timeout=TIMEOUT_S + 10)
    assert proc.returncode == 0, err
    result: dict[str, Any] = json.loads(out.strip().splitlines()[-1])
    return result


if __name__ == "__main__":
    kind_arg, config_arg, n_arg, seed_arg = sys.argv[1:5]
    result = run_plant(kind_arg, json.loads(config_arg), int(n_arg), int(seed_arg))
    print(json.dumps(result), flush=True)
