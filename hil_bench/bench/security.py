"""Cost of the authenticated brake command: µs per MAC and per secured frame, sender and receiver.

On recorded frames — the BrakeCommand frames of one second of 1 kHz commands, encoded by
the link codec — it times:

- ``mac_generate``: one truncated AES-128-CMAC (:class:`~hil_bench.security.mac.FrameMac`);
- ``mac_verify``: one MAC check (generate plus constant-time compare);
- ``hmac_sha256``: the standard library's HMAC-SHA256 of the same bytes, for the choice of
  primitive (docs/security.md);
- ``ecu_secure``: the ECU's work per period (freshness, MAC, cryptographic PDU, E2E CRC);
- ``plant_verify``: the plant's work per period (pair, rebuild the freshness value, verify).

The sum of the last two is what security adds to one control period. And in the node path
(:mod:`hil_bench.security.node_link`, as ``hil-bench plant`` / ``ecu`` run it), over a pair of
real inproc links: ``node_ecu_send`` the ECU's ``link.send(BrakeCommand)`` with the signing
stage minus without it, ``node_plant_recv`` the plant's receive of one command with the
SecOC check minus without it; their sum ``node_per_period`` is what authentication costs a
period in the nodes, link machinery included (wall time, and ``_cpu``: the process's CPU
time, which a crowded machine inflates far less). Medians over
``repeats`` passes; ``hil-bench bench security`` (once registered) or
``python -m hil_bench.bench.security`` prints it.
"""

from __future__ import annotations

import argparse
import hashlib
import hmac
import json
import statistics
import time
from collections.abc import Callable

from hil_bench.io.codec import FrameEncoder
from hil_bench.io.frame import Frame
from hil_bench.messages import BrakeCommand
from hil_bench.security.keys import generate_key
from hil_bench.security.mac import FrameMac
from hil_bench.security.secured_pdu import SecuredReceiver, SecuredSender

N_FRAMES = 1000  #: one second of commands at 1 kHz
CONTROL_PERIOD_US = 1000.0


def _commands() -> list[Frame]:
    enc = FrameEncoder()
    return [
        enc.encode(BrakeCommand(step=k, pressure_cmd_bar=round(0.01 * (k % 9000), 2)))[0]
        for k in range(N_FRAMES)
    ]


def _us(run: Callable[[], None], n: int, repeats: int) -> tuple[float, float]:
    """(median, min) µs per item of ``repeats`` passes; the min is the cost without the
    other processes' interference on a loaded machine, the median what a period sees."""
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter_ns()
        run()
        times.append((time.perf_counter_ns() - t0) / n / 1e3)
    return statistics.median(times), min(times)


def run_security_bench(repeats: int = 5) -> dict:
    """µs per operation (medians over ``repeats`` passes of N_FRAMES frames)."""
    if repeats < 1:
        raise ValueError(f"repeats must be >= 1, got {repeats!r}")
    key = generate_key()
    frames = _commands()
    mac = FrameMac(key)
    tags = [mac.generate(f.frame_id, f.data, k + 1) for k, f in enumerate(frames)]

    def generate() -> None:
        for k, f in enumerate(frames):
            mac.generate(f.frame_id, f.data, k + 1)

    def verify() -> None:
        for k, f in enumerate(frames):
            if not mac.verify(f.frame_id, f.data, k + 1, tags[k]):
                raise AssertionError("a valid MAC failed")

    def hmac_sha256() -> None:
        for k, f in enumerate(frames):
            msg = f.frame_id.to_bytes(2, "big") + f.data + (k + 1).to_bytes(8, "big")
            hmac.digest(key, msg, hashlib.sha256)

    secured: list[list[Frame]] = []

    def ecu_secure() -> None:
        sender = SecuredSender(key)
        secured.clear()
        for k, f in enumerate(frames):
            secured.append(sender.secure([f], floor=k + 1))

    ecu_secure()
    accepted = []

    def plant_verify() -> None:
        receiver = SecuredReceiver(key)
        for k, pair in enumerate(secured):
            receiver.expect(pair[0].frame_id, k + 1)
            for f in pair:
                receiver.push(f, 0.0)
        accepted.append(receiver.counts.accepted)

    result: dict = {"benchmark": "security", "frames": N_FRAMES, "repeats": repeats}
    result |= _node_path(key, repeats)
    for name, run in (
        ("mac_generate", generate),
        ("mac_verify", verify),
        ("hmac_sha256", hmac_sha256),
        ("ecu_secure", ecu_secure),
        ("plant_verify", plant_verify),
    ):
        result[f"us_{name}"], result[f"us_{name}_min"] = _us(run, N_FRAMES, repeats)
    if set(accepted) != {N_FRAMES}:
        raise AssertionError(f"the receiver accepted {accepted} of {N_FRAMES}")
    for suffix in ("", "_min"):
        per_period = result[f"us_ecu_secure{suffix}"] + result[f"us_plant_verify{suffix}"]
        result[f"us_per_period{suffix}"] = per_period
    result["budget_fraction"] = result["us_per_period"] / CONTROL_PERIOD_US
    return result


def _node_path(key: bytes, repeats: int) -> dict[str, float]:
    """µs per period the node path adds: signed send and verified receive, over inproc links."""
    commands = [
        BrakeCommand(step=k, pressure_cmd_bar=round(0.01 * (k % 9000), 2)) for k in range(N_FRAMES)
    ]
    out: dict[str, float] = {}
    for secured in (False, True):
        tag = "secured" if secured else "plain"
        sends, recvs = _time_links(key, secured, commands, repeats)
        cpu_sends, cpu_recvs = _time_links(key, secured, commands, repeats, time.process_time_ns)
        for side, times, cpu in (("ecu_send", sends, cpu_sends), ("plant_recv", recvs, cpu_recvs)):
            out[f"us_node_{side}_{tag}"] = statistics.median(times)
            out[f"us_node_{side}_{tag}_min"] = min(times)
            out[f"us_node_{side}_{tag}_cpu"] = statistics.median(cpu)
    for suffix in ("", "_min", "_cpu"):
        for side in ("ecu_send", "plant_recv"):
            out[f"us_node_{side}{suffix}"] = (
                out[f"us_node_{side}_secured{suffix}"] - out[f"us_node_{side}_plain{suffix}"]
            )
        out[f"us_node_per_period{suffix}"] = (
            out[f"us_node_ecu_send{suffix}"] + out[f"us_node_plant_recv{suffix}"]
        )
    return out


def _time_links(
    key: bytes,
    secured: bool,
    commands: list[BrakeCommand],
    repeats: int,
    clock: Callable[[], int] = time.perf_counter_ns,
) -> tuple[list[float], list[float]]:
    """µs per command of ``repeats`` passes: the ECU's send, then the plant's receive."""
    import uuid

    from hil_bench.io.link import open_link
    from hil_bench.security.node_link import EcuSecurity, PlantSecurity, link_frames

    channel = {"channel": f"bench-{uuid.uuid4().hex}"}
    extra = (link_frames("plant"), link_frames("ecu")) if secured else ({}, {})
    ecu_sec, plant_sec = EcuSecurity(key), PlantSecurity(key)
    sends: list[float] = []
    recvs: list[float] = []
    with (
        open_link("inproc", channel, role="plant", **extra[0]) as plant_link,
        open_link("inproc", channel, role="ecu", **extra[1]) as ecu_link,
    ):
        if secured:
            ecu_sec.install(ecu_link)
            plant_sec.install(plant_link)
            ecu_link.tx_filter = ecu_sec.tx(None)
        for stop in range(repeats):
            ecu_sec.enter_stop(stop)
            plant_sec.begin_stop(stop)
            t0 = clock()
            for k, command in enumerate(commands):
                ecu_sec.step = k
                ecu_link.send(command)
            t1 = clock()
            received = 0
            for k in range(len(commands)):
                plant_sec.expect_period(k)
                received += plant_link.recv(0.0) is not None
            t2 = clock()
            if received != len(commands):
                raise AssertionError(f"the plant received {received} of {len(commands)}")
            sends.append((t1 - t0) / len(commands) / 1e3)
            recvs.append((t2 - t1) / len(commands) / 1e3)
    return sends, recvs


_ROWS = (
    ("mac_generate", "AES-128-CMAC generate"),
    ("mac_verify", "AES-128-CMAC verify"),
    ("hmac_sha256", "HMAC-SHA256 (stdlib)"),
    ("ecu_secure", "ECU: secure one command"),
    ("plant_verify", "plant: pair and verify"),
    ("per_period", "per control period"),
    ("node_ecu_send", "node: ECU send, + signing"),
    ("node_plant_recv", "node: plant recv, + check"),
    ("node_per_period", "node path per period"),
)


def format_result(r: dict) -> str:
    lines = [
        f"{r['frames']} BrakeCommand frames, {r['repeats']} passes: µs per frame  median    min"
    ]
    for key, label in _ROWS:
        lines.append(f"  {label:<28} {r[f'us_{key}']:18.2f} {r[f'us_{key}_min']:6.2f}")
    lines.append(f"  median per period: {100 * r['budget_fraction']:.2f} % of the 1 ms period")
    node = r["us_node_per_period"] / CONTROL_PERIOD_US
    lines.append(f"  node path per period: {100 * node:.2f} % of the 1 ms period")
    lines.append(
        f"  node path per period in process CPU time (median): {r['us_node_per_period_cpu']:.2f} µs"
        f" (ECU {r['us_node_ecu_send_cpu']:.2f}, plant {r['us_node_plant_recv_cpu']:.2f}):"
        " what the nodes pay when other processes take the cores"
    )
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    result = run_security_bench(args.repeats)
    print(json.dumps(result, indent=2) if args.json else format_result(result))


if __name__ == "__main__":
    main()
