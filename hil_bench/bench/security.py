"""Cost of the authenticated brake command: µs per MAC and per secured frame, sender and receiver.

On recorded frames — the BrakeCommand frames of one second of 1 kHz commands, encoded by
the link codec — it times:

- ``mac_generate``: one truncated AES-128-CMAC (:class:`~hil_bench.security.mac.FrameMac`);
- ``mac_verify``: one MAC check (generate plus constant-time compare);
- ``hmac_sha256``: the standard library's HMAC-SHA256 of the same bytes, for the choice of
  primitive (docs/security.md);
- ``ecu_secure``: the ECU's work per period (freshness, MAC, cryptographic PDU, E2E CRC);
- ``plant_verify``: the plant's work per period (pair, rebuild the freshness value, verify).

The sum of the last two is what security adds to one control period. Medians over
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


_ROWS = (
    ("mac_generate", "AES-128-CMAC generate"),
    ("mac_verify", "AES-128-CMAC verify"),
    ("hmac_sha256", "HMAC-SHA256 (stdlib)"),
    ("ecu_secure", "ECU: secure one command"),
    ("plant_verify", "plant: pair and verify"),
    ("per_period", "per control period"),
)


def format_result(r: dict) -> str:
    lines = [
        f"{r['frames']} BrakeCommand frames, {r['repeats']} passes: µs per frame  median    min"
    ]
    for key, label in _ROWS:
        lines.append(f"  {label:<28} {r[f'us_{key}']:18.2f} {r[f'us_{key}_min']:6.2f}")
    lines.append(f"  median per period: {100 * r['budget_fraction']:.2f} % of the 1 ms period")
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
