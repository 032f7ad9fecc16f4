"""Attacks on the live nodes: ``hil-bench run`` (plant, ECU, monitor as processes, lockstep over
CAN udp_multicast with hop_limit 0, authentication on, an ephemeral key of the run) while an
attacker process on the same bus, without the key, replays, forges or bit-flips brake commands.

Each attack: the stop goes on and ends safely — the wheel locks no longer than in the clean
run —, every attempt is rejected by the plant's SecOC check and counted in
``summary.json.security`` with its plant time, after the attack began; nothing forged is
applied (the forged commands ask for full pressure). A rogue ECU with another key is refused
altogether: the plant's watchdog holds the safe pressure, so the brake is never applied.
Inside ``scripts/isolated``.
"""

from __future__ import annotations

import csv
import json
import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import can
import pytest
import yaml

from hil_bench.cli.main import main
from hil_bench.faults.flags import FLAG_BITS
from hil_bench.security.keys import KEY_ENV, write_key_file

#: three node processes start per test: slow on a crowded machine, hence the longer timeout
pytestmark = [
    pytest.mark.network,
    pytest.mark.multicast,
    pytest.mark.serial,
    pytest.mark.timeout(900),
]

ACTOR = Path(__file__).with_name("can_actor.py")
COMMAND_ID, MAC_ID, PERIOD_END_ID = 0x080, 0x081, 0x121
PERIOD_S = 1e-3
#: Commands recorded before the attack (after the brake onset at 0.2 s).
RECORDED = 30
#: Forged frames are put this many periods ahead of the recorded stream: fresh, within the
#: plant's acceptance window (1024), so only the MAC can give them away — and still ahead of
#: the genuine stream, which a lockstep plant runs faster than the attacker's 1 frame per ms.
AHEAD = 800
#: 1.5 s of the stop (braking from 0.2 s): long enough to attack mid-braking, short enough to
#: keep each run brief; the stop need not end (its efficiency check may fail: exit 1).
SECURE = ["--set", "security.authenticate=true", "--set", "duration_s=1.5", "--quiet"]
#: Bound of every wait: generous, a crowded CI machine starts a node in tens of seconds.
TIMEOUT_S = 300.0


def _run_cmd(scenario: Path, out: Path, *extra: str) -> list[str]:
    return [
        sys.executable, "-m", "hil_bench", "run", str(scenario), "--transport", "can",
        "--mode", "lockstep", "--out", str(out), "--isolate", *SECURE, *extra,
    ]  # fmt: skip


@pytest.fixture(scope="module")
def clean_run(tmp_path_factory, scenarios_dir) -> dict:
    """The stop without an attack (fast inproc, authenticated: the same bits as lockstep)."""
    out = tmp_path_factory.mktemp("clean")
    main(["run", str(scenarios_dir / "abs_dry_asphalt.yaml"), "--out", str(out), *SECURE])
    return json.loads((out / "summary.json").read_text())


def _wait_for(path: Path, proc: subprocess.Popen, timeout_s: float = TIMEOUT_S) -> None:
    deadline = time.monotonic() + timeout_s
    while not path.exists():
        assert proc.poll() is None, "the run ended before it started"
        assert time.monotonic() < deadline, f"no {path.name}"
        time.sleep(0.02)


def _record_commands(port: int, log: Path, n: int, after_step: int) -> int:
    """Tap the bus, write ``n`` command pairs after ``after_step`` to a candump log; returns
    the plant step (period) last seen, i.e. the plant's clock when the attack starts."""
    filters = [{"can_id": i, "can_mask": 0x7FF} for i in (COMMAND_ID, MAC_ID, PERIOD_END_ID)]
    bus = can.Bus(
        interface="udp_multicast", channel="239.74.163.2", port=port, hop_limit=0, fd=True,
        can_filters=filters, ignore_config=True,
    )  # fmt: skip
    with socket.socket(fileno=os.dup(bus.fileno())) as sock:  # room for the sensor bursts
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 << 20)
    writer = can.Logger(str(log))
    step, pairs = -1, 0
    command: can.Message | None = None
    deadline = time.monotonic() + TIMEOUT_S
    try:
        while pairs < n and time.monotonic() < deadline:
            msg = bus.recv(0.1)
            if msg is None:
                continue
            if msg.arbitration_id == PERIOD_END_ID:
                step = int.from_bytes(bytes(msg.data)[2:6], "little")
            elif msg.arbitration_id == COMMAND_ID:
                command = msg
            elif step >= after_step and command is not None:
                if msg.data[1] >> 4 == command.data[1] & 0x0F:  # the PDU's link: a whole pair
                    writer(command)
                    writer(msg)
                    pairs += 1
                command = None
    finally:
        writer.stop()
        bus.shutdown()
    assert pairs == n, f"recorded {pairs} of {n} command pairs"
    return step


def _attacked_run(scenario: Path, out: Path, attack: str, n: int) -> tuple[dict, float]:
    """The run with one attack on its bus; returns its summary and the attack's plant time."""
    out.mkdir()
    proc = subprocess.Popen(_run_cmd(scenario, out), stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        # the nodes' logs appear when they start: the run's own scenario file is written then
        _wait_for(out / "plant.log", proc)
        port = yaml.safe_load((out / "resolved_scenario.yaml").read_text())["transport"]["can"][
            "port"
        ]
        log = out.parent / f"{attack}.log"  # the attacker's copy, outside the run folder
        # the attacker has the bus, not the key; started now, it attacks when told
        env = {**os.environ, KEY_ENV: "", "CAN_ACTOR_WAIT": "1"}
        actor = subprocess.Popen(
            [sys.executable, str(ACTOR), str(port), attack, str(log), str(n), str(AHEAD)],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
            env=env,
        )  # fmt: skip
        try:
            assert actor.stdout is not None and actor.stdin is not None
            assert actor.stdout.readline().strip() == "ready"
            step = _record_commands(port, log, RECORDED, after_step=250)
            attack_s = (step + 1) * PERIOD_S
            actor.stdin.write("go\n")
            actor.stdin.flush()
            actor_out, actor_err = actor.communicate(timeout=TIMEOUT_S)
        finally:
            if actor.poll() is None:
                actor.kill()
                actor.wait()
        assert actor.returncode == 0, actor_err
        assert actor_out.strip().startswith("sent")
        _, err = proc.communicate(timeout=TIMEOUT_S)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode in (0, 1), err.decode()  # 1: a check failed, the summary says which
    assert not (out / ".secoc.key").exists()  # the run's key is gone with the run
    return json.loads((out / "summary.json").read_text()), attack_s


@pytest.mark.parametrize(
    ("attack", "n", "reason", "at_least"),
    [
        ("replay", 0, "freshness", RECORDED),  # every recorded command, again
        ("forge", 20, "mac", 20),  # full pressure, fresh freshness values, random MACs
        ("bitflip", 20, "mac", 20),  # the last recorded pair, freshness advanced, a MAC bit off
    ],
)
def test_an_attack_on_the_live_plant_is_rejected_counted_and_safe(
    attack, n, reason, at_least, clean_run, scenarios_dir, tmp_path
):
    summary, attack_s = _attacked_run(
        scenarios_dir / "abs_dry_asphalt.yaml", tmp_path / "run", attack, n
    )
    security = summary["security"]
    assert security["commands_authenticated"] is True and security["node"] == "plant"
    # an attack frame that lands between a genuine command and its PDU (same message link)
    # displaces it: then that pair counts as mac + unauthorised instead — seen up to 4 times in
    # 30 (the replay, 1 run in 3 at load 1), allowed 6
    assert security["rejected"][reason] >= at_least - 6
    assert at_least <= sum(security["rejected"].values()) <= at_least + 8
    assert security["first_rejected_s"] >= attack_s - 0.01
    attempts = [a for a in security["attempts"] if a["reason"] == reason]
    assert len(attempts) >= at_least - 6 and all(a["frame"] == "BrakeCommand" for a in attempts)
    assert all(a["t_s"] >= attack_s - 0.01 for a in security["attempts"])
    # the stop went on safely: every period ran, no wheel lock caused by the attack
    assert summary["steps"] == clean_run["steps"]
    assert summary["stop"]["wheel_lock_s"] <= clean_run["stop"]["wheel_lock_s"] + 0.005
    ecu_seen = summary["nodes"]["ecu"]["security"]["plant_report"]
    assert ecu_seen[reason] >= 1  # the ECU heard the plant's report (SecurityStatus frame)
    # ... and its diagnostics flagged it (COMMAND_REJECTED), never before the attack
    flagged = [
        float(r["t_s"])
        for r in csv.DictReader((tmp_path / "run" / "ecu.csv").open())
        if int(float(r["fault_flags"] or 0)) & FLAG_BITS.COMMAND_REJECTED
    ]
    assert flagged and min(flagged) >= attack_s - 0.01


def test_a_rogue_ecu_with_another_key_is_refused_and_the_watchdog_holds(scenarios_dir, tmp_path):
    """Plant and monitor with the rig key, an ECU with another: every command is rejected by
    its MAC, so the plant behaves as with no ECU — the watchdog's safe pressure, no braking.

    Realtime: the plant cannot wait for an ECU whose heartbeats it rejects (lockstep would
    refuse to start the stop: no valid ECU heartbeat), so it runs paced by the clock and the
    rogue ECU joins by the plant's beacon, as a restarted ECU does.
    """
    scenario = scenarios_dir / "abs_dry_asphalt.yaml"
    rig_key, rogue_key = tmp_path / "rig.key", tmp_path / "rogue.key"
    write_key_file(rig_key)
    write_key_file(rogue_key)
    out = tmp_path / "run"
    out.mkdir()
    port = _free_udp_port()
    sets = [
        "--set", "security.authenticate=true", "--set", "duration_s=0.6",
        "--set", "transport.kind=can", "--set", "transport.mode=realtime",
        "--set", f"transport.can.port={port}",
    ]  # fmt: skip
    node = [sys.executable, "-m", "hil_bench"]
    procs = [
        subprocess.Popen([*node, "monitor", str(scenario), "--out", str(out), *sets]),
        subprocess.Popen(
            [*node, "ecu", str(scenario), "--out", str(out), *sets, "--key-file", str(rogue_key)]
        ),
        subprocess.Popen(
            [*node, "plant", str(scenario), "--out", str(out), *sets, "--wait-for", "monitor"],
            env={**os.environ, KEY_ENV: str(rig_key)},
        ),
    ]
    try:
        assert procs[2].wait(timeout=TIMEOUT_S) == 0
        procs[0].wait(timeout=TIMEOUT_S)
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
            p.wait()
    summary = json.loads((out / "summary.json").read_text())
    security = summary["security"]
    assert security["accepted"] == 0
    assert security["by_frame"]["BrakeCommand"]["mac"] >= 50  # what the rogue ECU sent
    assert security["rejected"]["freshness"] == 0
    assert security["first_rejected_s"] is not None
    assert summary["nodes"]["plant"]["watchdog_periods"] >= summary["steps"] - 25  # after 20 ms
    truth = (out / "truth.csv").read_text().splitlines()
    pressure = [float(row.split(",")[7]) for row in truth[1:]]
    assert max(pressure) == 0.0  # no forged (nor any) command reached the brake


def _free_udp_port() -> int:
    from hil_bench.io.ports import free_port

    return free_port("udp")
