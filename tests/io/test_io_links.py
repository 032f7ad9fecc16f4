"""The link interface with in-process transports (inproc, python-can virtual): round trips,
E2E accounting through a real transport, configuration errors, lazy imports."""

from __future__ import annotations

import json
import subprocess
import sys
import time
import uuid

import can
import pytest
from io_peer import assert_same_per_type, ecu_messages, flatten, plant_messages, same

from hil_bench.errors import InputError
from hil_bench.io.busload import classic_frame_bits
from hil_bench.io.codec import LAYOUTS, LAYOUTS_BY_ID
from hil_bench.io.heartbeat import Heartbeat
from hil_bench.io.link import LinkConfigError, open_link
from hil_bench.messages import BrakeCommand, EncoderEdge, Truth


def _configs(kind: str) -> dict:
    """Settings of a fresh channel (parallel tests never share one); ``can-fd``: CAN FD with
    edge batching on the main bus, ``can``: classic main bus, estimates on the monitor bus."""
    name = f"test-{uuid.uuid4().hex}"
    if kind == "inproc":
        return {"channel": name}
    cfg = {"interface": "virtual", "channel": name, "monitor_channel": name + "-monitor"}
    return {**cfg, "fd": kind == "can-fd"}


def _drain(link, timeout_s=0.2):
    out = []
    while (msg := link.recv(timeout_s)) is not None:
        out.append(msg)
    return out


@pytest.mark.parametrize("variant", ["inproc", "can", "can-fd"])
def test_every_message_round_trips_between_roles(variant):
    cfg = _configs(variant)
    kind = variant.split("-")[0]
    plant_msgs = plant_messages(seed=3, n_periods=12)
    with (
        open_link(kind, cfg, role="plant") as plant,
        open_link(kind, cfg, role="ecu") as ecu,
        open_link(kind, cfg, role="monitor") as monitor,
    ):
        plant.send(Heartbeat("plant", 2, 0))
        for msg in plant_msgs:
            plant.send(msg)
        ecu_got = _drain(ecu)
        ecu_msgs = [x for k in range(12) for x in ecu_messages(3, k)]
        for msg in ecu_msgs:
            ecu.send(msg)
        plant_got = _drain(plant)
        monitor_got = _drain(monitor)
        if kind == "can":
            # estimates are evaluation traffic: always on the monitor bus
            assert ecu.route["EcuEstimatesA"] == "monitor"
            assert monitor.route["TruthA"] == "monitor" and "TruthA" not in ecu.route
    sensor_side = [x for x in flatten(plant_msgs) if not isinstance(x, Truth)]
    assert ecu_got[0] == Heartbeat("plant", 2, 0)
    assert len(ecu_got[1:]) == len(sensor_side) and all(map(same, ecu_got[1:], sensor_side))
    commands = [x for x in ecu_msgs if isinstance(x, BrakeCommand)]
    assert len(plant_got) == len(commands) and all(map(same, plant_got, commands))
    expected_monitor = [Heartbeat("plant", 2, 0), *flatten(plant_msgs), *ecu_msgs]
    # two senders, and truth (and classic CAN's estimates) on the monitor bus: the order
    # holds within each message type
    assert_same_per_type(monitor_got, expected_monitor)
    for link in (plant, ecu, monitor):
        s = link.stats
        assert (s.lost, s.corrupt, s.duplicates, s.reordered) == (0, 0, 0, 0)
    assert not any(isinstance(x, Truth) for x in ecu_got)


@pytest.mark.parametrize("kind", ["inproc", "can"])
def test_injected_faults_are_counted(kind):
    """A skipped counter, a duplicate, a corrupted byte and a late frame, through the link."""
    cfg = _configs(kind)
    with (
        open_link(kind, cfg, publish=[EncoderEdge]) as tx,
        open_link(kind, cfg, subscribe=[EncoderEdge]) as rx,
    ):
        state = {"n": 0, "held": []}

        def faults(frames):
            state["n"] += 1
            n = state["n"]
            if n == 3:
                return []  # lost
            if n == 5:
                return frames + frames  # duplicated
            if n == 7:
                bad = bytearray(frames[0].data)
                bad[5] ^= 0x10
                return [(frames[0].frame_id, bytes(bad))]  # corrupted
            if n == 9:
                state["held"] = frames  # held back ...
                return []
            if n == 10:
                return frames + state["held"]  # ... and sent after the next one
            return frames

        tx.tx_filter = faults
        for k in range(12):
            tx.send(EncoderEdge(t_ticks=k, count=k))
        got = _drain(rx)
        s = rx.stats
    assert tx.stats.sent == 12
    assert [e.count for e in got] == [0, 1, 3, 4, 5, 7, 9, 8, 10, 11]
    assert (s.received, s.lost, s.duplicates, s.corrupt, s.reordered) == (10, 2, 1, 1, 1)


@pytest.mark.parametrize("kind", ["inproc", "can"])
def test_receive_filter_sits_between_transport_and_decoder(kind):
    """``rx_filter``: a frame it holds comes out with the next one, one it drops never reaches
    the decoder (to the E2E check it is lost), None passes the frame as it is."""
    cfg = _configs(kind)
    with (
        open_link(kind, cfg, publish=[EncoderEdge]) as tx,
        open_link(kind, cfg, subscribe=[EncoderEdge]) as rx,
    ):
        held = []

        def receive(frame):
            count = LAYOUTS["EncoderEdge"].unpack(frame.data)[1][0]
            if count == 2:
                held.append(frame)  # held until the next frame
                return []
            if count == 3:
                return [*held, frame]
            if count == 5:
                return []  # rejected
            return None

        rx.rx_filter = receive
        for k in range(8):
            tx.send(EncoderEdge(t_ticks=k, count=k))
        got = _drain(rx)
        s = rx.stats
    assert [e.count for e in got] == [0, 1, 2, 3, 4, 6, 7]
    assert (s.received, s.lost, s.corrupt) == (7, 1, 0)


def test_recv_timeout_is_bounded_and_poll_does_not_block():
    with open_link("inproc", _configs("inproc"), subscribe=[EncoderEdge]) as rx:
        t0 = time.monotonic()
        assert rx.recv(0.05) is None
        assert 0.04 <= time.monotonic() - t0 < 0.5
        t0 = time.monotonic()
        assert rx.recv(0.0) is None
        assert time.monotonic() - t0 < 0.05


def test_virtual_bus_garbage_is_counted_never_raised():
    cfg = _configs("can")
    edge_id = LAYOUTS["EncoderEdge"].frame_id
    with open_link("can", cfg, subscribe=[EncoderEdge]) as rx:
        raw = can.Bus(interface="virtual", channel=cfg["channel"])
        try:
            raw.send(
                can.Message(arbitration_id=edge_id, data=b"\x01\x02\x03", is_extended_id=False)
            )
            raw.send(can.Message(arbitration_id=edge_id, data=bytes(8), is_extended_id=False))
            raw.send(can.Message(arbitration_id=edge_id, data=bytes(8), is_extended_id=True))
            raw.send(
                can.Message(arbitration_id=edge_id, is_remote_frame=True, is_extended_id=False)
            )
            assert rx.recv(0.2) is None
        finally:
            raw.shutdown()
        assert rx.stats.corrupt == 2 and rx.stats.received == 0


def test_can_link_accounts_bus_time_per_frame():
    cfg = {**_configs("can"), "bitrate": 500_000, "fd": False}
    with (
        open_link("can", cfg, publish=[EncoderEdge]) as tx,
        open_link("can", cfg, subscribe=[EncoderEdge]) as rx,
    ):
        for k in range(10):
            tx.send(EncoderEdge(k, k))
        assert len(_drain(rx)) == 10
    assert tx.stats.wire_time_s == pytest.approx(10 * classic_frame_bits(8) / 500_000)
    assert rx.stats.wire_time_s == tx.stats.wire_time_s
    assert rx.stats.bus_load == pytest.approx(rx.stats.wire_time_s / rx.stats.elapsed_s)
    assert rx.stats.as_dict()["bus_load"] == rx.stats.bus_load


def test_link_lifecycle_and_misuse():
    link = open_link("inproc", _configs("inproc"), publish=[EncoderEdge])
    with pytest.raises(ValueError, match="does not publish"):
        link.send(BrakeCommand(0, 1.0))
    link.close()
    link.close()  # idempotent
    with pytest.raises(RuntimeError):
        link.send(EncoderEdge(0, 0))
    with pytest.raises(ValueError, match="both publish and subscribe"):
        open_link("inproc", publish=[EncoderEdge], subscribe=[EncoderEdge])
    with pytest.raises(ValueError, match="unknown role"):
        open_link("inproc", role="driver")


def test_unknown_transport_and_settings_are_input_errors():
    with pytest.raises(LinkConfigError) as err:
        open_link("carrier-pigeon")
    assert isinstance(err.value, InputError)
    assert "can, inproc, zenoh" in str(err.value) and "'carrier-pigeon'" in str(err.value)
    with pytest.raises(LinkConfigError, match=r"transport\.bitrat.*bitrate"):
        open_link("can", {"bitrat": 500_000}, role="plant")
    with pytest.raises(LinkConfigError, match=r"transport\.fd: expected bool"):
        open_link("can", {"fd": "yes"}, role="plant")
    with pytest.raises(LinkConfigError, match="EcuEstimatesA"):
        open_link("can", {"interface": "virtual", "fd": False}, role="ecu")
    with pytest.raises(LinkConfigError, match=r"transport\.mode"):
        open_link("zenoh", {"mode": "broker"}, role="ecu")
    with pytest.raises(LinkConfigError, match=r"my scenario\.yaml: transport\.listen"):
        open_link("zenoh", {"listen": "tcp/127.0.0.1:7447"}, role="ecu", source="my scenario.yaml")


def test_roles_keep_truth_from_the_ecu():
    with open_link("inproc", _configs("inproc"), role="ecu") as ecu:
        assert not {"TruthA", "TruthB"} & ecu.subscribe
        assert {"BrakeCommand", "EcuEstimatesA", "EcuEstimatesB"} <= ecu.publish
    with open_link("inproc", _configs("inproc"), role="monitor") as monitor:
        assert {"TruthA", "TruthB", "BrakeCommand", "PeriodEnd"} <= monitor.subscribe


def test_importing_the_package_imports_no_link_library():
    code = (
        "import sys, hil_bench, hil_bench.io, hil_bench.io.link, hil_bench.io.e2e, "
        "hil_bench.io.busload, hil_bench.io.heartbeat, hil_bench.io.stats, hil_bench.io.ports\n"
        "print(json.dumps([m in sys.modules for m in ('can', 'zenoh', 'cantools')]))"
    )
    out = subprocess.run(
        [sys.executable, "-c", "import json\n" + code],
        capture_output=True,
        text=True,
        timeout=30,
        check=True,
    )
    assert json.loads(out.stdout) == [False, False, False]
    code = (
        "import json, sys\nfrom hil_bench.io.link import open_link\n"
        "with open_link('inproc', role='plant'):\n    pass\n"
        "print(json.dumps('zenoh' in sys.modules))"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=30, check=True
    )
    assert json.loads(out.stdout) is False


def test_zenoh_sends_a_period_in_one_put_and_counts_garbage(tcp_port):
    """A period's frames (edges, pressure, drum speed, period marker) are one put on the
    sensors lane, each frame as DBC bytes behind (ID, length); garbage counts as corrupt."""
    import queue
    import struct

    import zenoh

    from hil_bench.io.codec import FrameEncoder
    from hil_bench.io.zenoh_link import session_config, unpack_batch
    from hil_bench.messages import DrumSpeedSample, PeriodEnd, PressureSample, SensorFrame

    endpoint = f"tcp/127.0.0.1:{tcp_port}"
    with open_link("zenoh", {"listen": [endpoint]}, subscribe=[EncoderEdge]) as rx:
        raw = zenoh.open(session_config("peer", [], [endpoint]))
        try:
            samples: queue.SimpleQueue[bytes] = queue.SimpleQueue()
            sub = raw.declare_subscriber(
                "hil/tudelft/sensors", lambda s: samples.put(s.payload.to_bytes())
            )
            # tx listens on an ephemeral loopback port: gossip connects the raw peer to it
            with open_link("zenoh", {"connect": [endpoint]}, role="plant") as tx:
                deadline = time.monotonic() + 5.0
                heard = False
                while not (heard and samples.qsize()) and time.monotonic() < deadline:
                    tx.send(EncoderEdge(0, 0))  # until both subscribers are known
                    heard = heard or rx.recv(0.01) is not None
                while rx.recv(0.05) is not None:
                    pass
                edges = tuple(EncoderEdge(t_ticks=k, count=k) for k in range(1, 4))
                period = SensorFrame(
                    edges, PressureSample(1, 1.0), DrumSpeedSample(1, 2.0), PeriodEnd(0, 1)
                )
                tx.send(period)
                assert [rx.recv(1.0) for _ in range(3)] == list(edges)
            while True:  # the warm-up puts (one edge each), then the whole period in one put
                payload = samples.get(timeout=2.0)
                if len(payload) != 3 + 8:
                    break
            frames = unpack_batch(payload)
            names = [LAYOUTS_BY_ID[f.frame_id].name for f in frames]
            assert names == ["EncoderEdge"] * 3 + [
                "PressureSensor",
                "DrumSpeed",
                "PeriodClock",
                "PeriodEnd",
            ]
            # the frames are the codec's bytes (counters aside: compare the signal bytes)
            reference = FrameEncoder().encode(period)
            assert [f.data[2:] for f in frames[3:]] == [f.data[2:] for f in reference[3:]]
            raw.put("hil/tudelft/sensors", b"\x00\x01\x02")  # not a whole batch
            bad = struct.pack("<HB", LAYOUTS["EncoderEdge"].frame_id, 8) + bytes(8)
            raw.put("hil/tudelft/sensors", bad + bad)  # two frames with bad CRCs
            assert rx.recv(0.5) is None
            assert rx.stats.corrupt == 3
            sub.undeclare()
        finally:
            raw.close()


@pytest.mark.parametrize("kind", ["can", "zenoh"])
def test_the_observer_gets_observation_and_lifecycle_but_no_control_frame(kind, tcp_port):
    """The monitor process's live path (role ``observer``): truth, estimates and the plant's
    and ECU's heartbeats; never a sensor frame or a command (on CAN it reads only the monitor
    bus, where the plant and the ECU repeat their heartbeats)."""
    if kind == "can":
        cfg = plant_cfg = _configs("can-fd")
    else:
        plant_cfg = {"listen": [f"tcp/127.0.0.1:{tcp_port}"]}
        cfg = {"connect": [f"tcp/127.0.0.1:{tcp_port}"]}
    plant_msgs = plant_messages(seed=5, n_periods=6)
    with (
        open_link(kind, plant_cfg, role="plant") as plant,
        open_link(kind, cfg, role="ecu") as ecu,
        open_link(kind, cfg, role="observer") as observer,
    ):
        if kind == "can":
            assert observer.route["HeartbeatPlant"] == "monitor"
            assert plant.also_on_monitor == {"HeartbeatPlant"}
            assert ecu.route["HeartbeatPlant"] == "main"
        else:  # the heartbeats' observed lanes (DROP): a stalled monitor never blocks them
            assert {"observed/heartbeat/plant", "observed/heartbeat/ecu"} <= set(
                observer.subscribed_lanes
            )
            assert "heartbeat/plant" not in observer.subscribed_lanes
            assert "heartbeat/plant" in ecu.subscribed_lanes
        deadline = time.monotonic() + 5.0
        while time.monotonic() < deadline:  # until the Zenoh peers have met
            plant.send(Heartbeat("plant", 1, 0))
            if isinstance(observer.recv(0.05), Heartbeat) and ecu.recv(0.05) is not None:
                break
        _drain(observer, 0.1), _drain(ecu, 0.1)
        plant.send(Heartbeat("plant", 2, 0))
        ecu.send(Heartbeat("ecu", 2, 0))
        for msg in plant_msgs:
            plant.send(msg)
        for k in range(6):
            for answer in ecu_messages(5, k):
                ecu.send(answer)
        plant.flush(), ecu.flush()
        got = _drain(observer, 0.3)
    assert got.count(Heartbeat("plant", 2, 0)) == got.count(Heartbeat("ecu", 2, 0)) == 1
    truth = [x for x in flatten(plant_msgs) if isinstance(x, Truth)]
    estimates = [x for k in range(6) for x in ecu_messages(5, k) if not isinstance(x, BrakeCommand)]
    observed = [x for x in got if not isinstance(x, Heartbeat)]
    assert len(observed) == len(truth) + len(estimates)  # nothing else: no control frame
    assert_same_per_type(observed, truth + estimates)
