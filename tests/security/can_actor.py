"""A separate process on the CAN bus (python-can udp_multicast, hop_limit 0) of the attack tests.

``python can_actor.py PORT ecu FIRST N``: the ECU side — N secured BrakeCommands for steps
FIRST.. (each followed by its cryptographic PDU), the key from ``HIL_BENCH_KEY_FILE``.
``python can_actor.py PORT ATTACK LOG N [AHEAD]``, the attacker, who has the bus but not the
key and read LOG (a candump .log of the traffic so far, python-can's format); AHEAD (default 0)
puts forged freshness values that many counts past the last recorded one — against a live ECU,
whose stream has moved on while the attacker prepared, so that the forgery is fresh and only
its MAC can give it away:

- ``replay``: sends the recorded frames again, as recorded;
- ``forge``: N BrakeCommands of full pressure for the next steps, each with a cryptographic PDU
  of the next freshness value and a random MAC (CRC right: it is not a secret);
- ``bitflip``: the last recorded pair N times, freshness advanced to the next values and one
  bit of the MAC flipped (CRC fixed);
- ``unsigned``: N BrakeCommands of full pressure with no cryptographic PDU.

Prints ``sent K`` (frames). With ``CAN_ACTOR_WAIT=1`` it prints ``ready`` once on the bus and
waits for a line on stdin before it reads LOG and attacks (a live target does not wait for the
attacker's start-up).
"""

from __future__ import annotations

import os
import sys
import time

import can

from hil_bench.io.codec import FrameEncoder
from hil_bench.io.e2e import frame_crc
from hil_bench.io.frame import Frame
from hil_bench.messages import BrakeCommand
from hil_bench.security.keys import find_key
from hil_bench.security.secured_pdu import SecuredSender, decode_crypto_pdu, encode_crypto_pdu

CHANNEL = "239.74.163.2"
COMMAND_ID, MAC_ID = 0x080, 0x081


def _bus(port: int) -> can.BusABC:
    return can.Bus(
        interface="udp_multicast", channel=CHANNEL, port=port, hop_limit=0, fd=True,
        ignore_config=True,
    )  # fmt: skip


def _send(bus: can.BusABC, frames: list[Frame]) -> None:
    for frame_id, data in frames:
        bus.send(can.Message(arbitration_id=frame_id, data=data, is_extended_id=False))
        time.sleep(0.001)


def _ecu(bus: can.BusABC, first: int, n: int) -> int:
    sender, enc = SecuredSender(find_key(None)), FrameEncoder()
    frames: list[Frame] = []
    for k in range(first, first + n):
        command = enc.encode(BrakeCommand(step=k, pressure_cmd_bar=20.0))
        frames += sender.secure(command, floor=k + 1)
    _send(bus, frames)
    return len(frames)


def _recorded(log: str) -> list[Frame]:
    return [Frame(m.arbitration_id, bytes(m.data)) for m in can.LogReader(log)]


def _last_pair(frames: list[Frame]) -> tuple[Frame, Frame]:
    macs = [f for f in frames if f.frame_id == MAC_ID]
    commands = [f for f in frames if f.frame_id == COMMAND_ID]
    return commands[-1], macs[-1]


def _attack(bus: can.BusABC, attack: str, log: str, n: int, ahead: int = 0) -> int:
    recorded = _recorded(log)
    if attack == "replay":
        _send(bus, recorded)
        return len(recorded)
    command, pdu = _last_pair(recorded)
    step = int.from_bytes(command.data[2:6], "little")
    counter, _link, fv_bits, mac = decode_crypto_pdu(MAC_ID, pdu.data)  # type: ignore[misc]
    enc = FrameEncoder()
    frames: list[Frame] = []
    for i in range(1, n + 1):
        if attack == "bitflip":
            auth = command
            flipped = bytearray(mac)
            flipped[i % 4] ^= 1 << (i % 8)
            tag = bytes(flipped)
        else:
            (auth,) = enc.encode(BrakeCommand(step=step + ahead + i, pressure_cmd_bar=150.0))
            tag = os.urandom(4)
        frames.append(auth)
        if attack != "unsigned":
            link = auth.data[1] & 0x0F
            frames.append(
                Frame(
                    MAC_ID, encode_crypto_pdu(MAC_ID, counter + i, link, fv_bits + ahead + i, tag)
                )
            )
    assert all(f.data[0] == frame_crc(f.frame_id, f.data) for f in frames)  # a careful forger
    _send(bus, frames)
    return len(frames)


if __name__ == "__main__":
    port, role, *args = sys.argv[1:]
    with _bus(int(port)) as bus:
        time.sleep(0.2)  # the receiver has joined the group
        if os.environ.get("CAN_ACTOR_WAIT"):  # started early: attack on the line "go"
            print("ready", flush=True)
            sys.stdin.readline()
        if role == "ecu":
            sent = _ecu(bus, int(args[0]), int(args[1]))
        else:
            sent = _attack(bus, role, args[0], *map(int, args[1:]))
        time.sleep(0.1)
    print(f"sent {sent}", flush=True)
