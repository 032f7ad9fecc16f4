"""Stable endpoints: the defaults are used, a second bench on them is refused (exit 2, a clear
message, nothing started), and ``--isolate`` runs beside it on ports of its own, unmixed.

The "other bench" is a real ``hil-bench plant`` process on the default endpoints, waiting for
its ECU (it listens on ``tcp/127.0.0.1:7447`` over Zenoh and beacons its heartbeat every 20 ms
over CAN). Default endpoints are shared by everything on a host's loopback, so these tests run
only inside a fresh network namespace (``scripts/isolated``, as ``make test`` does).
"""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from hil_bench.cli.main import main
from hil_bench.io.ports import bound_endpoint, isolated_overrides

IN_NETNS = os.environ.get("HIL_BENCH_NETNS") == "1"
pytestmark = [
    pytest.mark.network,
    pytest.mark.serial,
    pytest.mark.skipif(not IN_NETNS, reason="default endpoints: only inside scripts/isolated"),
]
WAIT_S = 60.0
#: Start-up of the other bench (two processes importing numpy, scipy, numba, cantools): ~20 s
#: at a load average of 15 on the shared 2-core VM, more at times.
START_S = 180.0
SHORT = ["--set", "duration_s=0.4", "--quiet"]


def _hil_bench(*args: str) -> list[str]:
    return [sys.executable, "-m", "hil_bench", *args]


def _zenoh_listening() -> bool:
    with socket.socket() as sock:
        return sock.connect_ex(("127.0.0.1", 7447)) == 0


def _can_plant_beaconing() -> bool:
    import can

    with can.Bus(interface="udp_multicast", channel="239.74.163.2", hop_limit=0, fd=True) as bus:
        deadline = time.monotonic() + 1.0
        while time.monotonic() < deadline:
            msg = bus.recv(0.2)
            if msg is not None and msg.arbitration_id == 0x180:  # HeartbeatPlant
                return True
    return False


@pytest.fixture(scope="module", params=["zenoh", pytest.param("can", marks=pytest.mark.multicast)])
def other_bench(request, tmp_path_factory, scenarios_dir):
    """Another bench on the default endpoints of ``request.param``: a plant and an ECU in
    realtime, in a stop long enough to outlast the tests (killed at the end)."""
    transport = request.param
    scenario = str(scenarios_dir / "abs_dry_asphalt.yaml")
    out = tmp_path_factory.mktemp(f"other_{transport}")
    common = ["--transport", transport, "--mode", "realtime", "--out", str(out),
              "--set", "duration_s=300", "--set", "braking.start_s=290"]  # fmt: skip
    nodes = []
    for node in ("ecu", "plant"):
        err = (out / f"{node}.err").open("wb")
        nodes.append(
            subprocess.Popen(
                _hil_bench(node, scenario, *common), stdout=subprocess.DEVNULL, stderr=err
            )
        )
    ready = _zenoh_listening if transport == "zenoh" else _can_plant_beaconing
    try:
        deadline = time.monotonic() + START_S
        while not ready():
            for node in nodes:
                assert node.poll() is None, (out / "plant.err").read_text()
            assert time.monotonic() < deadline, "the other bench never came up"
            time.sleep(0.1)
        yield transport, scenario
    finally:
        for node in nodes:
            node.kill()
            node.wait()


def test_a_second_bench_on_the_same_endpoints_is_refused(other_bench, tmp_path, capsys):
    transport, scenario = other_bench
    out = tmp_path / "second"
    args = ["--transport", transport, "--mode", "lockstep", "--out", str(out), *SHORT]
    assert main(["run", scenario, *args]) == 2
    err = capsys.readouterr().err
    assert "--isolate" in err and "another bench" in err
    if transport == "zenoh":
        assert "tcp/127.0.0.1:7447 already bound" in err and "transport.zenoh.listen" in err
    else:
        assert "another bench's" in err and "239.74.163.2:43113" in err
    assert not any(out.glob("*.log")), "no node was started"
    # the soak, and a plant started by hand, refuse too
    soak = tmp_path / "soak"
    assert main(["soak", "--duration", "5", "--transport", transport, "--out", str(soak)]) == 2
    assert "another bench" in capsys.readouterr().err
    # the plant's own check (``hil-bench plant`` started by hand), in process: a subprocess
    # spends 40-130 s in imports and validation at this VM's load before it gets there
    assert main(["plant", scenario, "--transport", transport, "--out", str(tmp_path / "p")]) == 2
    assert "another bench" in capsys.readouterr().err


def test_isolated_run_beside_another_bench_is_not_mixed_in(other_bench, tmp_path):
    """``--isolate``: free ports; the run completes beside the waiting plant, and its ECU
    computes exactly the inproc run's estimates (nothing of the other plant reached it)."""
    transport, scenario = other_bench
    ref, out = tmp_path / "inproc", tmp_path / "isolated"
    main(["run", scenario, "--out", str(ref), *SHORT])
    code = main(["run", scenario, "--transport", transport, "--mode", "lockstep", "--isolate",
                 "--out", str(out), *SHORT])  # fmt: skip
    assert code in (0, 1)
    for name in ("truth.csv", "ecu.csv", "edges.csv"):
        assert (out / name).read_bytes() == (ref / name).read_bytes(), name
    import yaml

    resolved = yaml.safe_load((out / "resolved_scenario.yaml").read_text())["transport"]
    moved = resolved["zenoh"]["listen"][0] if transport == "zenoh" else resolved["can"]["port"]
    assert moved not in ("tcp/127.0.0.1:7447", 43113)  # on ports of its own


def test_isolated_overrides_move_only_what_a_free_port_can_replace():
    peer = {"kind": "zenoh", "zenoh": {"mode": "peer", "listen": ["tcp/127.0.0.1:7447"],
                                       "connect": ["tcp/127.0.0.1:7447"]}}  # fmt: skip
    listen, connect = isolated_overrides(peer)
    assert listen.startswith("transport.zenoh.listen=") and "7447" not in listen
    assert listen.split("=", 1)[1] == connect.split("=", 1)[1]
    router = {"kind": "zenoh", "zenoh": {"mode": "client", "connect": ["tcp/10.0.0.1:7447"]}}
    assert isolated_overrides(router) == []
    can = {"kind": "can", "can": {"interface": "udp_multicast", "port": 43113}}
    (port,) = isolated_overrides(can)
    assert port.startswith("transport.can.port=") and port != "transport.can.port=43113"
    assert isolated_overrides({"kind": "can", "can": {"interface": "socketcan"}}) == []


def test_bound_endpoint_sees_a_listener_not_a_closed_connection():
    with socket.socket() as server:
        server.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # as Zenoh's (tokio) does
        server.bind(("127.0.0.1", 0))
        server.listen()
        port = server.getsockname()[1]
        endpoint = f"tcp/127.0.0.1:{port}"
        with socket.create_connection(("127.0.0.1", port)) as client:
            conn, _ = server.accept()
            conn.close()  # the server side closes first: its end lingers in TIME_WAIT
            client.recv(1)
        assert bound_endpoint([endpoint]) == endpoint
    assert bound_endpoint([endpoint]) is None
    assert bound_endpoint(["tcp/127.0.0.1:0", "unixsock-stream//tmp/x"]) is None


def test_default_endpoints_are_documented():
    """The defaults the code uses are the ones docs/links.md gives the tools."""
    from hil_bench.scenario.schema import Can, Zenoh

    docs = (Path(__file__).resolve().parents[2] / "docs" / "links.md").read_text()
    z, c = Zenoh(), Can()
    assert z.listen == z.connect == ["tcp/127.0.0.1:7447"] and z.key_prefix == "hil/tudelft"
    assert (c.channel, c.port, c.fd, c.hop_limit) == ("239.74.163.2", 43113, True, 0)
    for text in ("`tcp/127.0.0.1:7447`", "`hil/tudelft`", "`239.74.163.2`, port 43113",
                 "-c 239.74.163.2 --bus-kwargs hop_limit=0 --fd"):  # fmt: skip
        assert text in docs, text
