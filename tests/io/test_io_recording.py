"""Recording with python-can's writers and tools, reading back with our reader, and
decoding our traffic with cantools' command line."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
import uuid
from collections import Counter

import pytest
from io_peer import ecu_messages, flatten, needs_multicast, plant_messages, same

from hil_bench.io.codec import DBC_PATH, LAYOUTS_BY_ID
from hil_bench.io.link import open_link
from hil_bench.io.recording import BusRecorder, read_log
from hil_bench.io.stats import LinkStats
from hil_bench.messages import BrakeCommand, EcuEstimates, EncoderEdge, Truth


def _record_run(path, n_periods=6, seed=5):
    """Plant and ECU over inproc; the plant's link records what it sends and receives."""
    channel = f"rec-{uuid.uuid4().hex}"
    with (
        BusRecorder(path) as recorder,
        open_link("inproc", {"channel": channel}, role="plant", recorder=recorder) as plant,
        open_link("inproc", {"channel": channel}, role="ecu") as ecu,
    ):
        for msg in plant_messages(seed, n_periods):
            plant.send(msg)
        while ecu.recv(0.0) is not None:
            pass
        for k in range(n_periods):
            for msg in ecu_messages(seed, k):
                ecu.send(msg)
        while plant.recv(0.0) is not None:
            pass
        frames = recorder.frames
    commands = [x for k in range(n_periods) for x in ecu_messages(seed, k)[:1]]
    return flatten(plant_messages(seed, n_periods)), commands, frames


@pytest.mark.parametrize("suffix", [".blf", ".asc", ".log"])
def test_recording_reads_back_as_the_same_messages(tmp_path, suffix):
    path = tmp_path / f"bus{suffix}"
    sent, commands, frames = _record_run(path)
    stats = LinkStats()
    got = [msg for _, msg in read_log(path, stats=stats)]
    assert stats.received == frames
    assert (stats.lost, stats.corrupt, stats.duplicates, stats.ignored) == (0, 0, 0, 0)
    plant_side = [x for x in got if not isinstance(x, BrakeCommand)]
    assert len(plant_side) == len(sent) and all(map(same, plant_side, sent))
    assert [x for x in got if isinstance(x, BrakeCommand)] == commands
    # a reader for the ECU only: no truth
    ecu_view = [msg for _, msg in read_log(path, subscribe=[EncoderEdge])]
    assert ecu_view == [x for x in sent if isinstance(x, EncoderEdge)]


def test_recording_keeps_what_went_on_the_wire(tmp_path):
    path = tmp_path / "faulty.log"
    channel = f"rec-{uuid.uuid4().hex}"
    with (
        BusRecorder(path) as recorder,
        open_link("inproc", {"channel": channel}, publish=[EncoderEdge], recorder=recorder) as tx,
    ):
        sent = iter(range(100))

        def corrupt_third(frames):
            if next(sent) == 2:
                return [(frames[0].frame_id, frames[0].data[:3] + b"\xff" + frames[0].data[4:])]
            return frames

        tx.tx_filter = corrupt_third
        for k in range(5):
            tx.send(EncoderEdge(k, k))
    stats = LinkStats()
    assert [e.count for _, e in read_log(path, stats=stats)] == [0, 1, 3, 4]
    assert stats.corrupt == 1 and stats.lost == 1


def test_recording_rejects_unknown_formats(tmp_path):
    with pytest.raises(ValueError, match=r"\.blf"):
        BusRecorder(tmp_path / "bus.pcap")
    with pytest.raises(FileNotFoundError):
        list(read_log(tmp_path / "missing.blf"))


def test_cantools_decodes_our_frames_from_a_candump_log(tmp_path):
    path = tmp_path / "bus.log"
    sent, _, _ = _record_run(path, n_periods=3)
    out = subprocess.run(
        [sys.executable, "-m", "cantools", "decode", "--no-strict", "-c", "-s", str(DBC_PATH)],
        stdin=path.open(),
        capture_output=True,
        text=True,
        timeout=60,
        check=True,
    ).stdout
    names = Counter(re.findall(r":: (\w+)\(", out))
    ids = Counter(int(m, 16) for m in re.findall(r"^\(\S+\) \S+ ([0-9A-F]+)#", out, re.M))
    assert names == Counter({LAYOUTS_BY_ID[i].name: n for i, n in ids.items()})
    assert names["TruthA"] == names["TruthB"] == names["BrakeCommand"] == 3
    truth = next(x for x in sent if isinstance(x, Truth))
    assert f"vx_mps: {truth.vx_mps!r} m/s" in out  # full float64 precision
    edge = next(x for x in sent if isinstance(x, EncoderEdge))
    assert f"count: {edge.count}, t_ticks: {edge.t_ticks} tick" in out


def _ctrl_c_as_at_a_terminal() -> None:
    """In the child before exec: Ctrl-C (SIGINT) stops the tool as at a terminal. A job a
    non-interactive shell starts with ``&`` ignores SIGINT, and a child inherits that."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


@needs_multicast
def test_python_can_logger_records_our_udp_multicast_traffic(tmp_path, udp_ports):
    """The documented third-party command records a run that our reader reproduces."""
    path = tmp_path / "bus.blf"
    logger = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "can.logger",
            "-i",
            "udp_multicast",
            "-c",
            "239.74.163.2",
            "--bus-kwargs",
            "hop_limit=0",
            f"port={udp_ports['port']}",
            "-f",
            str(path),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
        preexec_fn=_ctrl_c_as_at_a_terminal,
    )
    try:
        line = logger.stdout.readline()  # "Connected to UdpMulticastBus: ..."
        assert line.startswith("Connected to"), line + logger.stderr.read()
        with open_link("can", {**udp_ports, "fd": True}, role="ecu") as ecu:
            msgs = [x for k in range(20) for x in ecu_messages(9, k)]
            for msg in msgs:
                ecu.send(msg)
            time.sleep(0.5)
    finally:
        logger.send_signal(signal.SIGINT)
        logger.communicate(timeout=20)
    stats = LinkStats()
    got = [msg for _, msg in read_log(path, stats=stats)]
    on_main = [m for m in msgs if not isinstance(m, EcuEstimates)]  # estimates: monitor bus
    assert len(got) == len(on_main) and all(map(same, got, on_main))
    assert (stats.lost, stats.corrupt) == (0, 0)
    assert os.path.getsize(path) > 0
