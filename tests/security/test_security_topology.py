"""The deployed topology as processes on loopback with real certificates: a Zenoh router with
mutual TLS and access control (router.json5 of ``hil-bench certs``), the monitor, the ECU and
the plant as separate ``hil-bench`` node processes in client mode, each with its own
certificate (``HIL_BENCH_ZENOH_CONFIG``) — while intruders holding valid certificates flood the
keys they do not own. The stop is the inproc stop to the last bit: nothing the intruders put
reached a node."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from hil_bench.cli.main import main
from hil_bench.io.codec import FrameEncoder
from hil_bench.io.zenoh_link import CONFIG_ENV, pack_batch
from hil_bench.messages import BrakeCommand

SHORT = ["--set", "duration_s=0.6", "--quiet"]
NODE_TIMEOUT_S = 300.0


def _node(node: str, rig, scenario: Path, out: Path, *extra: str) -> subprocess.Popen[bytes]:
    cmd = [sys.executable, "-m", "hil_bench", node, str(scenario), "--transport", "zenoh",
           "--mode", "lockstep", "--set", "transport.zenoh.mode=client",
           "--set", f"transport.zenoh.connect=[{rig.endpoint}]", "--set", "duration_s=0.6",
           "--out", str(out), *extra]  # fmt: skip
    env = os.environ | {CONFIG_ENV: str(rig.config(node))}
    log = (out / f"{node}.test.log").open("wb")
    return subprocess.Popen(cmd, env=env, stdout=log, stderr=subprocess.STDOUT)


def test_a_stop_through_the_secured_router_is_the_inproc_stop_despite_intruders(
    rig, router, start_actor, tmp_path, scenarios_dir
):
    scenario = scenarios_dir / "abs_dry_asphalt.yaml"
    ref = tmp_path / "inproc"
    main(["run", str(scenario), "--out", str(ref), *SHORT])
    out = tmp_path / "tls"
    out.mkdir()
    full_brake = FrameEncoder().encode(BrakeCommand(step=100, pressure_cmd_bar=150.0))[0]
    intruders = [
        start_actor("flood", str(rig.config(who)), f"hil/tudelft/{key}", payload)
        for who, key, payload in (
            ("plant", "command", pack_batch([full_brake]).hex()),
            ("monitor", "command", pack_batch([full_brake]).hex()),
            ("ecu", "sensors", "00" * 8),
        )
    ]
    nodes = []
    try:
        for p in intruders:
            assert p.stdout is not None and p.stdout.readline().strip() == "flooding"
        nodes = [_node("monitor", rig, scenario, out), _node("ecu", rig, scenario, out)]
        nodes.append(_node("plant", rig, scenario, out, "--wait-for", "ecu,monitor"))
        codes = [p.wait(timeout=NODE_TIMEOUT_S) for p in reversed(nodes)]
    finally:
        for p in nodes:
            if p.poll() is None:
                p.kill()
                p.wait()
        sent = []
        for p in intruders:
            tail, _ = p.communicate(input="", timeout=30)
            sent.append(int(tail.split()[-1]))
    logs = {p.args[3]: (out / f"{p.args[3]}.test.log").read_text() for p in nodes}
    assert codes[0] == 0 and codes[1] == 0, logs  # plant, ecu
    assert codes[2] in (0, 1), logs  # monitor: 1 = a check failed, the summary says so
    assert all(n > 100 for n in sent), sent  # the intruders were at it the whole stop
    for name in ("truth.csv", "ecu.csv", "edges.csv"):
        assert (out / name).read_bytes() == (ref / name).read_bytes(), name
