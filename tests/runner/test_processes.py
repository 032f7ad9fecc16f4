"""Plant, ECU and monitor as real processes over real links on loopback (DESIGN §1, §4).

Lockstep over Zenoh and over CAN (python-can udp_multicast, hop_limit 0) must reproduce the
inproc run to the last bit; realtime runs report their timing; the plant's watchdog takes
over when the ECU falls silent. Run inside ``scripts/isolated`` (a fresh network namespace).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time

import pytest

from hil_bench.cli.main import main

pytestmark = pytest.mark.network

#: every run on free ports of its own (--isolate): the default endpoints are tests/runner/
#: test_endpoints.py's
SHORT = ["--set", "duration_s=0.6", "--quiet", "--isolate"]


@pytest.fixture(scope="module")
def inproc_run(tmp_path_factory, scenarios_dir):
    out = tmp_path_factory.mktemp("inproc")
    main(["run", str(scenarios_dir / "abs_dry_asphalt.yaml"), "--out", str(out), *SHORT])
    return out


CAN = pytest.param("can", marks=pytest.mark.multicast)


@pytest.mark.parametrize("transport", ["zenoh", CAN])
def test_lockstep_reproduces_inproc_bit_for_bit(transport, inproc_run, tmp_path, scenarios_dir):
    out = tmp_path / transport
    code = main(
        [
            "run",
            str(scenarios_dir / "abs_dry_asphalt.yaml"),
            "--transport",
            transport,
            "--mode",
            "lockstep",
            "--out",
            str(out),
            *SHORT,
        ]
    )
    ref = json.loads((inproc_run / "summary.json").read_text())
    got = json.loads((out / "summary.json").read_text())
    assert code == (0 if got["passed"] else 1)
    assert got["transport"]["kind"] == transport and got["mode"] == "lockstep"
    assert got["estimation"] == ref["estimation"]
    assert got["stop"] == ref["stop"]
    for name in ("truth.csv", "ecu.csv", "edges.csv"):
        assert (out / name).read_bytes() == (inproc_run / name).read_bytes(), name
    link = got["transport"]
    assert link["lost"] == 0 and link["corrupt"] == 0 and link["duplicates"] == 0
    assert link["received"] > 0 and link["sent"] > 0
    assert got["timing"]["realtime_factor"] > 0
    assert got["timing"]["lockstep_timeouts"] == 0


@pytest.mark.multicast
def test_replay_of_the_recorded_bus_reproduces_the_estimates(tmp_path, scenarios_dir, inproc_run):
    run = tmp_path / "can"
    scenario = str(scenarios_dir / "abs_dry_asphalt.yaml")
    main(["run", scenario, "--transport", "can", "--out", str(run), *SHORT])
    assert (run / "bus.blf").stat().st_size > 0
    out = tmp_path / "replay"
    code = main(
        [
            "replay",
            str(run / "bus.blf"),
            "--scenario",
            scenario,
            "--out",
            str(out),
            "--set",
            "duration_s=0.6",
        ]
    )
    assert code in (0, 1)
    rep = json.loads((out / "summary.json").read_text())["replay"]
    assert rep["identical"] and rep["periods_replayed"] == 600
    assert (out / "ecu.csv").read_bytes() == (inproc_run / "ecu.csv").read_bytes()
    # a changed estimator is replayed too, and differs
    out2 = tmp_path / "replay2"
    main(
        [
            "replay",
            str(run / "bus.blf"),
            "--scenario",
            scenario,
            "--out",
            str(out2),
            "--set",
            "duration_s=0.6",
            "--set",
            "ecu.wheel_speed.fit_events=12",
        ]
    )
    rep2 = json.loads((out2 / "summary.json").read_text())["replay"]
    assert not rep2["identical"] and rep2["max_abs_diff"]["alpha_radps2"] > 0


def test_replay_bad_input_exits_2(tmp_path, scenarios_dir, capsys):
    scenario = str(scenarios_dir / "abs_dry_asphalt.yaml")
    assert (
        main(
            [
                "replay",
                str(tmp_path / "none.blf"),
                "--scenario",
                scenario,
                "--out",
                str(tmp_path / "o"),
            ]
        )
        == 2
    )
    bad = tmp_path / "x.txt"
    bad.write_text("hello")
    assert main(["replay", str(bad), "--scenario", scenario, "--out", str(tmp_path / "o")]) == 2
    assert ".blf" in capsys.readouterr().err


@pytest.mark.serial
def test_realtime_over_zenoh_reports_timing(tmp_path, scenarios_dir):
    out = tmp_path / "rt"
    main(
        [
            "run",
            str(scenarios_dir / "abs_dry_asphalt.yaml"),
            "--transport",
            "zenoh",
            "--mode",
            "realtime",
            "--out",
            str(out),
            *SHORT,
        ]
    )
    summary = json.loads((out / "summary.json").read_text())
    timing = summary["timing"]
    assert timing["realtime_factor"] > 0  # how close to 1: `hil-bench bench closed-loop`
    # the loop at transport.priority's SCHED_FIFO 50 where the machine allows it (node_process.py)
    permitted = (
        subprocess.run(
            [
                sys.executable,
                "-c",
                "import os; os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(1))",
            ]
        ).returncode
        == 0
    )
    cpus = sorted(os.sched_getaffinity(0))
    for node, cpu in (("plant", cpus[-1]), ("ecu", cpus[-2] if len(cpus) > 1 else None)):
        expected = (
            "other" if not permitted else "fifo 50" + (f" cpu {cpu}" if len(cpus) > 1 else "")
        )
        assert summary["nodes"][node]["scheduler"] == expected
    for key in ("loop_lateness_ms", "event_latency_ms", "command_round_trip_ms"):
        assert timing[key]["p50"] is not None and timing[key]["max"] >= timing[key]["p50"]
    assert timing["deadline_misses"] is not None


@pytest.mark.serial
@pytest.mark.multicast
def test_plant_watchdog_takes_over_from_a_silenced_ecu(tmp_path, scenarios_dir):
    """Realtime plant + ECU over CAN; the ECU is killed mid-stop: safe pressure, flagged."""
    from hil_bench.io.ports import free_port

    scenario = str(scenarios_dir / "abs_dry_asphalt.yaml")
    port = free_port("udp")
    common = [
        "--transport",
        "can",
        "--mode",
        "realtime",
        "--set",
        f"transport.can.port={port}",
        "--set",
        "duration_s=1.5",
        "--out",
        str(tmp_path),
    ]
    ecu = subprocess.Popen(
        [sys.executable, "-m", "hil_bench", "ecu", scenario, *common],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
    )
    plant = subprocess.Popen(
        [sys.executable, "-m", "hil_bench", "plant", scenario, *common],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
    )
    try:
        deadline = time.monotonic() + 30
        while not (tmp_path / "plant_clock_stats.json").exists():
            assert time.monotonic() < deadline, "plant never started"
            time.sleep(0.05)
        time.sleep(0.6)
        ecu.kill()
        out, _ = plant.communicate(timeout=60)
    finally:
        for p in (ecu, plant):
            if p.poll() is None:
                p.kill()
            p.wait()
    assert plant.returncode == 0, out.decode()
    stats = json.loads((tmp_path / "plant_stats.json").read_text())
    # killed after ~0.6 s of a 1.5 s run, watchdog after 20 ms: most of the rest is watchdog
    assert stats["watchdog_periods"] > 300
    assert stats["rejected_commands"] == 0


def test_monitor_process_streams_to_a_rerun_recording(tmp_path, scenarios_dir):
    import csv

    from hil_bench.monitor.rerun_read import read_rrd

    out = tmp_path / "rr"
    main(["run", str(scenarios_dir / "abs_dry_asphalt.yaml"), "--transport", "zenoh",
          "--out", str(out), "--rerun", "save", *SHORT])  # fmt: skip
    rows = list(csv.DictReader((out / "truth.csv").open()))
    contents = read_rrd(out / "run.rrd")
    expected = {"/speeds/vx_mps", "/wheel_accel/alpha_radps2", "/slip/slip", "/mu/mu"}
    assert expected <= set(contents.scalars)
    t_ns, values = contents.scalars["/speeds/vx_mps"]
    assert len(t_ns) == len(rows)  # streamed in batches, nothing lost or repeated
    assert float(values[-1]) == float(rows[-1]["vx_mps"])
    assert any("xbs" in name for name in contents.scalars)


def test_services_as_plain_processes_through_a_router(tmp_path, scenarios_dir, inproc_run):
    """docker-compose's topology without Docker: a Zenoh router (a Python session in router
    mode) and the three nodes as clients of it, in lockstep: the same bits as inproc."""
    from hil_bench.io.ports import free_port
    from hil_bench.io.zenoh_link import open_router

    endpoint = f"tcp/127.0.0.1:{free_port('tcp')}"
    router = open_router([endpoint])
    try:
        out = tmp_path / "router"
        client = ["--set", "transport.zenoh.mode=client"]
        client += ["--set", f"transport.zenoh.connect=[{endpoint}]"]
        main(["run", str(scenarios_dir / "abs_dry_asphalt.yaml"), "--transport", "zenoh",
              "--mode", "lockstep", *client, "--out", str(out), *SHORT])  # fmt: skip
    finally:
        router.close()
    assert (out / "ecu.csv").read_bytes() == (inproc_run / "ecu.csv").read_bytes()
    assert json.loads((out / "summary.json").read_text())["transport"]["lost"] == 0


@pytest.mark.serial
def test_ecu_restart_fault_in_a_realtime_run(tmp_path, scenarios_dir):
    """process_restart: the supervisor kills the ECU mid-stop; the plant's watchdog holds the safe
    pressure, the new ECU joins the stop in progress and detects the restart."""
    out = tmp_path / "restart"
    # 8 s: the new ECU has 7 s to start (its imports, at normal priority, took over 4 s on a
    # machine loaded by other sessions) while the realtime plant holds its schedule
    main(["run", str(scenarios_dir / "faults_ecu_restart.yaml"), "--out", str(out),
          "--quiet", "--isolate", "--set", "duration_s=8"])  # fmt: skip
    summary = json.loads((out / "summary.json").read_text())
    (fault,) = summary["faults"]
    assert fault["kind"] == "process_restart"
    assert fault["detected_s"] is not None and fault["detected_s"] > fault["start_s"]
    assert summary["nodes"]["plant"]["watchdog_periods"] > 20
    assert summary["stop"]["wheel_lock_s"] is not None


def test_lockstep_with_link_faults_does_not_wait_for_withheld_frames(tmp_path, scenarios_dir):
    """Lost period markers and commands (frame_loss on both directions): the lockstep plant goes
    on at once — no 2 s timeouts — and still computes the inproc run's truth and estimates (the
    ECU's view of the pressure sensor is what reached it, so that column may differ)."""
    import csv

    scenario = str(scenarios_dir / "faults_link_frame_loss.yaml")
    short = ["--set", "duration_s=1.4", "--quiet", "--isolate"]
    ref, out = tmp_path / "inproc", tmp_path / "zenoh"
    main(["run", scenario, "--out", str(ref), *short])
    main(["run", scenario, "--transport", "zenoh", "--mode", "lockstep", "--out", str(out),
          *short])  # fmt: skip
    assert (out / "truth.csv").read_bytes() == (ref / "truth.csv").read_bytes()

    def estimates(path):
        rows = list(csv.DictReader((path / "ecu.csv").open()))
        return [{k: v for k, v in r.items() if k != "pressure_meas_bar"} for r in rows]

    assert estimates(out) == estimates(ref)
    plant = json.loads((out / "summary.json").read_text())["nodes"]["plant"]
    injected = json.loads((out / "summary.json").read_text())["transport"]["injected"]
    assert injected["sensors"]["dropped"] > 0 and injected["commands"]["dropped"] > 0
    assert plant["lockstep_timeouts"] == 0
    assert plant["lockstep_skipped"] > 0


def test_run_folder_is_assembled_from_the_nodes_records(tmp_path, scenarios_dir):
    """The monitor's live path carries observation only; the run folder comes from the plant's
    and the ECU's frame records, complete whatever the live path dropped."""
    from hil_bench.io.frame_log import load_log
    from hil_bench.io.recording import read_log

    out = tmp_path / "rec"
    main(["run", str(scenarios_dir / "abs_dry_asphalt.yaml"), "--transport", "zenoh",
          "--mode", "lockstep", "--out", str(out), *SHORT])  # fmt: skip
    summary = json.loads((out / "summary.json").read_text())
    obs = summary["observation"]
    assert obs["records"] == ["plant", "ecu"]
    assert obs["truth_rows"] == obs["ecu_rows"] == obs["periods"] == summary["steps"] == 600
    assert obs["rows_from_live"] == {"truth": 0, "ecu": 0}
    assert obs["live_truth_rows"] + obs["live_truth_dropped"] == 600
    assert obs["live_ecu_rows"] + obs["live_ecu_dropped"] == 600
    # no control frame reached the monitor live: observation and heartbeats only
    live = summary["transport"]["observation_live"]
    assert live["received"] <= 4 * 600 + 100  # TruthA/B, EcuEstimatesA/B per period
    # bus.blf holds every frame of both records
    n_records = sum(len(load_log(out / f"{n}_frames.npz")) for n in ("plant", "ecu"))
    assert sum(1 for _ in read_log(out / "bus.blf")) > 0
    import can

    with can.LogReader(str(out / "bus.blf")) as reader:
        assert sum(1 for _ in reader) == n_records
