"""Authentication in the nodes: the same bits with and without it, inproc and over the links;
keys for the node processes; the plant's report reaching the ECU. Inside ``scripts/isolated``.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from hil_bench.cli.main import main
from hil_bench.io.link import open_link
from hil_bench.messages import BrakeCommand
from hil_bench.security.keys import KEY_ENV, generate_key
from hil_bench.security.node_link import decode_status, encode_status, link_frames, secure_pair

#: --isolate: ports of its own (make test runs these beside other tests)
SHORT = ["--set", "duration_s=0.6", "--quiet", "--isolate"]
AUTH = ["--set", "security.authenticate=true"]
TRACES = ("truth.csv", "ecu.csv", "edges.csv")


@pytest.fixture(scope="module")
def inproc_plain(tmp_path_factory, scenarios_dir):
    out = tmp_path_factory.mktemp("plain")
    main(["run", str(scenarios_dir / "abs_dry_asphalt.yaml"), "--out", str(out), *SHORT])
    return out


@pytest.fixture(scope="module")
def inproc_secured(tmp_path_factory, scenarios_dir):
    out = tmp_path_factory.mktemp("secured")
    main(["run", str(scenarios_dir / "abs_dry_asphalt.yaml"), "--out", str(out), *SHORT, *AUTH])
    return out


def test_an_authenticated_inproc_run_is_the_unauthenticated_one_and_says_so(
    inproc_plain, inproc_secured
):
    for name in TRACES:
        assert (inproc_secured / name).read_bytes() == (inproc_plain / name).read_bytes(), name
    plain = json.loads((inproc_plain / "summary.json").read_text())
    secured = json.loads((inproc_secured / "summary.json").read_text())
    assert plain["security"]["commands_authenticated"] is False
    security = secured["security"]
    assert security["commands_authenticated"] is True
    assert security["rejected"] == {"mac": 0, "freshness": 0, "unauthorised": 0}
    assert security["first_rejected_s"] is None
    assert security["accepted"] == secured["steps"]  # every command, verified
    assert secured["stop"] == plain["stop"] and secured["estimation"] == plain["estimation"]


CAN = pytest.param("can", marks=pytest.mark.multicast)


@pytest.mark.network
@pytest.mark.parametrize("transport", ["zenoh", CAN])
def test_authenticated_lockstep_reproduces_authenticated_inproc(
    transport, inproc_secured, tmp_path, scenarios_dir
):
    out = tmp_path / transport
    args = ["--transport", transport, "--mode", "lockstep", "--out", str(out), *SHORT, *AUTH]
    main(["run", str(scenarios_dir / "abs_dry_asphalt.yaml"), *args])
    for name in TRACES:
        assert (out / name).read_bytes() == (inproc_secured / name).read_bytes(), name
    summary = json.loads((out / "summary.json").read_text())
    security = summary["security"]
    assert security["commands_authenticated"] is True and security["node"] == "plant"
    assert sum(security["rejected"].values()) == 0 and security["late"] == 0
    assert security["accepted"] >= summary["steps"]  # the commands and the ECU's heartbeats
    ecu = summary["nodes"]["ecu"]["security"]
    assert ecu["signed_pdus"] >= security["accepted"]
    assert ecu["plant_report"] == {"mac": 0, "freshness": 0, "unauthorised": 0}
    assert summary["timing"]["lockstep_timeouts"] == 0
    assert summary["transport"]["lost"] == 0 and summary["transport"]["corrupt"] == 0
    assert not (out / ".secoc.key").exists()  # the run's ephemeral key is gone


def test_a_node_without_a_key_exits_2_and_says_how_to_make_one(tmp_path, scenarios_dir):
    env = {k: v for k, v in os.environ.items() if k != KEY_ENV}
    for node in ("plant", "ecu"):
        result = subprocess.run(
            [sys.executable, "-m", "hil_bench", node, str(scenarios_dir / "abs_dry_asphalt.yaml"),
             "--transport", "can", "--out", str(tmp_path / node), *AUTH],
            capture_output=True, text=True, env=env, timeout=300,
        )  # fmt: skip
        assert result.returncode == 2, result.stderr
        assert "--key-file" in result.stderr and "hil-bench keygen" in result.stderr


def test_the_plant_reports_rejections_to_the_ecu():
    """A forged command on an inproc pair: the plant rejects it, its SecurityStatus frame goes
    with the next sensor frames, and the ECU's diagnostics input gets the increment."""
    from hil_bench.messages import SensorFrame

    key = generate_key()
    channel = {"channel": "test-report"}
    with (
        open_link("inproc", channel, role="plant", **link_frames("plant")) as plant_link,
        open_link("inproc", channel, role="ecu", **link_frames("ecu")) as ecu_link,
        open_link("inproc", channel, publish=["BrakeCommand"]) as forger,
    ):
        plant, ecu = secure_pair(key, plant_link, ecu_link, None, None)
        ecu.step = 0
        ecu_link.send(BrakeCommand(step=0, pressure_cmd_bar=10.0))
        forger.send(BrakeCommand(step=1, pressure_cmd_bar=150.0))  # no PDU at all
        plant.expect_period(0)
        plant.t_s = 0.001
        got = [plant_link.recv(0.0) for _ in range(3)]
        assert [m.pressure_cmd_bar for m in got if isinstance(m, BrakeCommand)] == [10.0]
        plant.end_stop()  # the unsigned one waits for a PDU until the end of the stop
        assert plant.counts() == (0, 0, 1)
        frame = _sensor_frame()
        assert isinstance(frame, SensorFrame)
        plant_link.send(frame)
        while ecu_link.recv(0.0) is not None:
            pass
        assert ecu.plant_report == {"mac": 0, "freshness": 0, "unauthorised": 1}
        assert ecu.new_rejections() == 1 and ecu.new_rejections() == 0
        report = plant.report()
        assert report["attempts"] == [
            {"t_s": 0.001, "frame": "BrakeCommand", "reason": "unauthorised"}
        ]


def test_the_status_frame_round_trips_and_saturates():
    frame = encode_status((3, 70_000, 0), counter=5)
    assert decode_status(frame) == (3, 0xFFFF, 0)
    broken = type(frame)(frame.frame_id, bytes([frame.data[0] ^ 1]) + frame.data[1:])
    assert decode_status(broken) is None


def _sensor_frame():
    from hil_bench.messages import DrumSpeedSample, PeriodEnd, PressureSample, SensorFrame

    return SensorFrame(
        edges=(),
        pressure=PressureSample(t_ticks=1000, pressure_bar=0.0, valid=True),
        drum_speed=DrumSpeedSample(t_ticks=1000, speed_mps=25.0, valid=True),
        period_end=PeriodEnd(step=0, t_ticks=1000, watchdog=False),
    )
