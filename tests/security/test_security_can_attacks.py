"""Attacks on the secured brake command over a real CAN bus (python-can udp_multicast,
hop_limit 0, inside scripts/isolated): the ECU, the attacker and the receiver are separate
processes. The receiver — the plant's SecOC check, :class:`SecuredReceiver` — accepts every
command of the ECU, before and after the attacks (the second half from a restarted ECU
process), and rejects and counts every attempt with its time: a replay of a recorded candump
log by freshness, forged and bit-flipped MACs by the MAC, commands with no MAC as unauthorised.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import can
import pytest

from hil_bench.io.frame import Frame
from hil_bench.io.ports import free_port
from hil_bench.security.keys import KEY_ENV, read_key_file, write_key_file
from hil_bench.security.report import Rejection
from hil_bench.security.secured_pdu import SecuredReceiver

pytestmark = pytest.mark.multicast

ACTOR = Path(__file__).with_name("can_actor.py")
CHANNEL = "239.74.163.2"
N = 40  #: legitimate commands per ECU phase


class _Receiver:
    """The receiving end: every frame on the bus into the SecOC check and a candump log."""

    def __init__(self, port: int, key: bytes, log: Path) -> None:
        self.port = str(port)
        self.bus = can.Bus(
            interface="udp_multicast", channel=CHANNEL, port=port, hop_limit=0, fd=True,
            ignore_config=True,
        )  # fmt: skip
        self.check = SecuredReceiver(key)
        self.released: list[Frame] = []
        self.log = log
        self.t0 = time.monotonic()

    def run(self, *actor_args: str, env: dict[str, str], record: bool = False) -> str:
        """Start an actor, feed the check until it has exited and the bus is quiet."""
        proc = subprocess.Popen(
            [sys.executable, str(ACTOR), *actor_args], stdout=subprocess.PIPE,
            stderr=subprocess.PIPE, text=True, env=env,
        )  # fmt: skip
        writer = can.Logger(str(self.log)) if record else None
        quiet_since = None
        deadline = time.monotonic() + 60.0
        while time.monotonic() < deadline:
            msg = self.bus.recv(0.05)
            if msg is not None:
                quiet_since = None
                if writer is not None:
                    writer(msg)
                t_s = time.monotonic() - self.t0
                self.released += self.check.push(Frame(msg.arbitration_id, bytes(msg.data)), t_s)
            elif proc.poll() is not None:
                quiet_since = quiet_since or time.monotonic()
                if time.monotonic() - quiet_since > 0.3:
                    break
        if writer is not None:
            writer.stop()
        out, err = proc.communicate(timeout=10)
        assert proc.returncode == 0, err
        return out.strip()

    def close(self) -> None:
        self.bus.shutdown()


@pytest.fixture
def setup(tmp_path: Path):
    key_file = tmp_path / "rig.key"
    write_key_file(key_file)
    env = {**os.environ, KEY_ENV: str(key_file)}
    receiver = _Receiver(free_port("udp"), read_key_file(key_file), tmp_path / "bus.log")
    try:
        yield receiver, env
    finally:
        receiver.close()


@pytest.mark.parametrize(
    ("attack", "n", "reason", "expected"),
    [
        ("replay", 0, Rejection.FRESHNESS, N),  # every recorded command
        ("forge", 10, Rejection.MAC, 10),
        ("bitflip", 10, Rejection.MAC, 10),
        ("unsigned", 6, Rejection.UNAUTHORISED, 6),
    ],
)
def test_an_attack_on_the_bus_is_rejected_counted_and_timed(setup, attack, n, reason, expected):
    receiver, env = setup
    port = receiver.port
    assert receiver.run(port, "ecu", "0", str(N), env=env, record=True) == f"sent {2 * N}"
    before_attack_s = time.monotonic() - receiver.t0
    receiver.run(port, attack, str(receiver.log), str(n), env={**env, KEY_ENV: ""})
    receiver.run(port, "ecu", str(N), str(N), env=env)  # a restarted ECU process
    receiver.check.flush(time.monotonic() - receiver.t0)
    counts = receiver.check.counts
    assert counts.accepted == 2 * N
    steps = [int.from_bytes(f.data[2:6], "little") for f in receiver.released]
    assert steps == list(range(2 * N))  # exactly the ECU's commands, in order, nothing forged
    assert counts.rejected == {r: (expected if r is reason else 0) for r in Rejection}
    assert counts.first_rejected_s is not None and counts.first_rejected_s > before_attack_s
    assert all(a.frame == "BrakeCommand" and a.reason is reason for a in counts.attempts)
