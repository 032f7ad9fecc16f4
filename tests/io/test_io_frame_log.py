"""A node's frame record: what a link sends goes in once, comes back byte for byte, and
several records merge in time order into a BLF file that read_log decodes like a live link."""

from __future__ import annotations

import uuid

from hil_bench.io.codec import FrameEncoder
from hil_bench.io.frame_log import FrameLog, load_log, merge_logs, merge_records, read_record
from hil_bench.io.link import open_link
from hil_bench.io.recording import BusRecorder, read_log
from hil_bench.messages import (
    BrakeCommand,
    DrumSpeedSample,
    EncoderEdge,
    PeriodEnd,
    PressureSample,
    SensorFrame,
)


def _period(k: int) -> SensorFrame:
    edges = tuple(EncoderEdge(t_ticks=1000 * k + j, count=3 * k + j) for j in range(3))
    return SensorFrame(
        edges, PressureSample(1000 * k, 0.01 * k), DrumSpeedSample(1000 * k, 0.001 * k),
        PeriodEnd(k, 1000 * k + 999),
    )  # fmt: skip


def test_a_link_records_what_it_sends_once_and_it_loads_back(tmp_path):
    channel = {"channel": f"log-{uuid.uuid4().hex}"}
    log = FrameLog()
    with (
        open_link("inproc", channel, role="plant") as plant,
        open_link("inproc", channel, role="ecu") as ecu,
    ):
        plant.recorder = log
        for k in range(5):
            plant.send(_period(k))
        plant.send_frames([])
        while ecu.recv(0.05) is not None:  # receiving records nothing
            pass
        ecu.send(BrakeCommand(step=0, pressure_cmd_bar=1.0))
        while plant.recv(0.05) is not None:
            pass
    reference = FrameEncoder().encode
    expected = [f for k in range(5) for f in reference(_period(k))]
    path = log.save(tmp_path / "plant_frames.npz")
    got = load_log(path)
    assert [(i, d) for _, i, d, _ in got] == [(f.frame_id, f.data) for f in expected]
    assert all(not fd for *_, fd in got)  # classic frames on inproc's default schedule
    times = [t for t, *_ in got]
    assert times == sorted(times)


def test_records_merge_in_time_order_into_a_readable_blf(tmp_path):
    a, b = FrameLog(), FrameLog()
    enc = FrameEncoder()
    for k in range(4):  # interleaved senders with explicit time stamps
        for f in enc.encode(_period(k)):
            a.record(f.frame_id, f.data, False, rx=False, timestamp_s=10.0 + k)
        (cmd,) = enc.encode(BrakeCommand(step=k, pressure_cmd_bar=0.5 * k))
        b.record(cmd.frame_id, cmd.data, False, rx=False, timestamp_s=10.5 + k)
    b.record(0x80, b"ignored", False, rx=True)  # a received frame is not kept
    logs = [load_log(a.save(tmp_path / "a.npz")), load_log(b.save(tmp_path / "b.npz"))]
    merged = list(merge_logs(logs))
    assert [t for t, *_ in merged] == sorted(t for log in logs for t, *_ in log)
    records = [read_record(tmp_path / "a.npz"), read_record(tmp_path / "b.npz")]
    assert list(merge_records(records)) == merged  # the column-wise merge gives the same
    assert len(merged) == len(a) + len(b) == 4 * 7 + 4
    with BusRecorder(tmp_path / "bus.blf") as rec:
        for t_ns, frame_id, data, fd in merged:
            rec.record(frame_id, data, fd, rx=False, timestamp_s=t_ns * 1e-9)
    msgs = [m for _, m in read_log(tmp_path / "bus.blf")]
    commands = [m for m in msgs if isinstance(m, BrakeCommand)]
    assert commands == [BrakeCommand(step=k, pressure_cmd_bar=0.5 * k) for k in range(4)]
    assert [m for m in msgs if isinstance(m, PeriodEnd)] == [
        _period(k).period_end for k in range(4)
    ]
