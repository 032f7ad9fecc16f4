"""The DBC and the codec: the fast struct codec against cantools, lossless round trips,
E2E accounting, and garbage input."""

from __future__ import annotations

import itertools
import struct
import timeit
import typing

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from io_peer import flatten, same

from hil_bench import messages as m
from hil_bench.io import codec
from hil_bench.io.codec import DATABASE, LAYOUTS, FrameDecoder, FrameEncoder
from hil_bench.io.heartbeat import NODES, Heartbeat
from hil_bench.io.stats import LinkStats

FAST = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])

u32 = st.integers(0, 2**32 - 1)
f64 = st.floats(allow_nan=True, allow_infinity=True)
edges = st.builds(m.EncoderEdge, t_ticks=u32, count=st.integers(0, 2**16 - 1))
pressure = st.builds(
    m.PressureSample,
    u32,
    st.integers(-(2**15), 2**15 - 1).map(lambda r: r * m.PRESSURE_RESOLUTION_BAR),
    st.booleans(),
)
drum = st.builds(
    m.DrumSpeedSample,
    u32,
    st.integers(0, 2**16 - 1).map(lambda r: r * m.DRUM_SPEED_RESOLUTION_MPS),
    st.booleans(),
)
period_end = st.builds(m.PeriodEnd, step=u32, t_ticks=u32, watchdog=st.booleans())
command = st.builds(
    m.BrakeCommand, u32, st.integers(0, 2**16 - 1).map(lambda r: r * m.COMMAND_RESOLUTION_BAR)
)
heartbeat = st.builds(Heartbeat, st.sampled_from(NODES), st.integers(0, 15), u32)
estimates = st.builds(
    m.EcuEstimates, u32, *([f64] * 11), st.integers(0, 255), st.integers(0, 2**32 - 1)
)
truth = st.builds(m.Truth, u32, *([f64] * 12))
sensor_frame = st.builds(
    m.SensorFrame, st.lists(edges, max_size=25).map(tuple), pressure, drum, period_end
)
any_message = st.one_of(
    edges, pressure, drum, period_end, command, heartbeat, estimates, truth, sensor_frame
)


# -- the DBC -----------------------------------------------------------------------------


def _signal(frame: str, name: str):
    return DATABASE.get_message_by_name(frame).get_signal_by_name(name)


def test_message_constants_equal_the_dbc():
    assert _signal("PressureSensor", "pressure_bar").scale == m.PRESSURE_RESOLUTION_BAR
    assert _signal("DrumSpeed", "speed_mps").scale == m.DRUM_SPEED_RESOLUTION_MPS
    assert _signal("BrakeCommand", "pressure_cmd_bar").scale == m.COMMAND_RESOLUTION_BAR
    timers = [s for msg in DATABASE.messages for s in msg.signals if s.name.startswith("t_ticks")]
    counts = [
        s
        for msg in DATABASE.messages
        for s in msg.signals
        if s.name == "count" or s.name.startswith("count_")
    ]
    assert len(timers) == 14 and len(counts) == 11  # 4 frames + 10 FD edge slots; 1 + 10
    assert {s.length for s in timers} == {m.TIMER_BITS}
    assert {s.length for s in counts} == {m.EDGE_COUNT_BITS}
    assert all(not s.is_signed and s.scale == 1 for s in timers + counts)


def test_ids_give_commands_priority_and_truth_last():
    ids = {msg.name: msg.frame_id for msg in DATABASE.messages}
    assert len(set(ids.values())) == len(ids) and max(ids.values()) < 0x800
    sensors = ["EncoderEdge", "EncoderEdgesFD", "PressureSensor", "DrumSpeed"]
    period = ["PeriodClock", "PeriodEnd", "SecurityStatus"]  # the plant's SecOC report last
    heartbeats = ["HeartbeatPlant", "HeartbeatEcu", "HeartbeatMonitor", "HeartbeatEcuMac"]
    command = ["BrakeCommand", "BrakeCommandMac"]  # its SecOC PDU right behind it
    tiers = [command, sensors, period, heartbeats, ["EcuEstimatesA", "EcuEstimatesB"]]
    tiers.append(["TruthA", "TruthB"])
    assert sorted(ids) == sorted(n for tier in tiers for n in tier)
    for higher, lower in itertools.pairwise(tiers):
        assert max(ids[n] for n in higher) < min(ids[n] for n in lower)
    assert ids["PeriodClock"] < ids["PeriodEnd"]  # the pair keeps its order on a busy bus


def test_every_frame_has_the_e2e_header_and_fd_only_where_needed():
    for msg in DATABASE.messages:
        crc, counter = msg.get_signal_by_name("crc"), msg.get_signal_by_name("counter")
        assert (crc.start, crc.length, counter.start, counter.length) == (0, 8, 8, 4)
        assert msg.is_fd == (msg.length > 8)
    doubles = [s for msg in DATABASE.messages for s in msg.signals if s.is_float]
    assert doubles and all(s.length == 64 for s in doubles)
    for cls, frames in (
        (m.Truth, ("TruthA", "TruthB")),
        (m.EcuEstimates, ("EcuEstimatesA", "EcuEstimatesB")),
    ):
        float_fields = {f for f, t in typing.get_type_hints(cls).items() if t is float}
        carried = {
            s.name for n in frames for s in DATABASE.get_message_by_name(n).signals if s.is_float
        }
        assert carried == float_fields  # full precision for every float of the monitor's data
    fd = {msg.name for msg in DATABASE.messages if msg.is_fd}
    assert fd == {"EncoderEdgesFD", "EcuEstimatesA", "EcuEstimatesB", "TruthA", "TruthB"}


# -- the fast codec against cantools ----------------------------------------------------------


def _signal_values(layout: codec.FrameLayout):
    """A strategy of valid physical values for every payload signal of a frame."""
    parts = []
    for name in layout.signal_names:
        s = next(x for x in layout.signals if x.name == name)
        if s.is_float:
            parts.append(f64)
        elif name == "n_edges":
            parts.append(st.integers(0, 10))
        else:
            lo, hi = (
                (-(2 ** (s.length - 1)), 2 ** (s.length - 1) - 1)
                if s.is_signed
                else (0, 2**s.length - 1)
            )
            ints = st.integers(lo, hi)
            parts.append(ints if s.is_identity else ints.map(lambda r, s=s: r * s.scale + s.offset))
    return st.tuples(*parts)


def _bits(v):
    return struct.pack("<d", v) if isinstance(v, float) else v


@pytest.mark.parametrize("name", sorted(LAYOUTS))
@FAST
@given(data=st.data())
def test_fast_codec_is_bit_identical_to_cantools(name, data):
    layout = LAYOUTS[name]
    cantools_msg = DATABASE.get_message_by_name(name)
    values = data.draw(_signal_values(layout))
    counter = data.draw(st.integers(0, 15))
    frame = layout.pack(values, counter)
    assert len(frame) == layout.length
    signals = dict(zip(layout.signal_names, values, strict=True))
    reference = cantools_msg.encode({"crc": frame[0], "counter": counter, **signals})
    assert reference == frame
    decoded = cantools_msg.decode(frame, decode_choices=False)
    got_counter, got = layout.unpack(frame)
    assert got_counter == counter == decoded["counter"]
    assert [_bits(v) for v in got] == [_bits(decoded[n]) for n in layout.signal_names]
    assert [_bits(v) for v in got] == [_bits(v) for v in values]  # lossless


def test_fast_codec_is_faster_than_cantools():
    layout = LAYOUTS["EncoderEdge"]
    ref = DATABASE.get_message_by_name("EncoderEdge")
    frame = layout.pack((123, 456789), 3)
    signals = {"crc": frame[0], "counter": 3, "count": 123, "t_ticks": 456789}
    fast = min(timeit.repeat(lambda: layout.unpack(layout.pack((123, 456789), 3)), number=2000))
    slow = min(timeit.repeat(lambda: ref.decode(ref.encode(signals)), number=2000))
    assert fast * 1.5 < slow, (fast, slow)


# -- messages <-> frames -----------------------------------------------------------------------


@FAST
@given(msgs=st.lists(any_message, min_size=1, max_size=8), batching=st.booleans())
def test_every_message_round_trips_losslessly(msgs, batching):
    enc, dec = FrameEncoder(edge_batching=batching), FrameDecoder()
    out = []
    for msg in msgs:
        for frame in enc.encode(msg):
            out += dec.decode(*frame)
    expected = flatten(msgs)
    assert len(out) == len(expected) and all(map(same, out, expected))
    s = dec.stats
    assert (s.lost, s.corrupt, s.duplicates, s.reordered, s.ignored) == (0, 0, 0, 0, 0)


def test_edge_batches_use_the_smallest_fd_length():
    enc = FrameEncoder(edge_batching=True)
    edges_ = [m.EncoderEdge(t_ticks=i, count=i) for i in range(23)]
    frames = enc.encode_edges(edges_)
    assert [len(f.data) for f in frames] == [64, 64, 20]  # 2 + 6*10 -> 64; 2 + 6*3 = 20
    dec = FrameDecoder()
    assert [e for f in frames for e in dec.decode(*f)] == edges_
    assert FrameEncoder(edge_batching=True).encode_edges([]) == []


def test_out_of_range_values_raise_value_error():
    enc = FrameEncoder()
    bad = [
        m.PressureSample(0, float("nan")),
        m.PressureSample(0, 400.0),
        m.BrakeCommand(0, -0.01),
        m.BrakeCommand(2**32, 1.0),
        m.EncoderEdge(t_ticks=1.5, count=0),  # type: ignore[arg-type]
        Heartbeat("plant", 16, 0),
        Heartbeat("wheel", 0, 0),
        m.EcuEstimates(0, *([0.0] * 11), abs_phase=256),
    ]
    for msg in bad:
        with pytest.raises(ValueError):
            enc.encode(msg)
    with pytest.raises(ValueError):
        enc.encode("not a message")


# -- receiver checks ---------------------------------------------------------------------------


def _frames(msg, n=1, batching=False):
    enc = FrameEncoder(edge_batching=batching)
    return [f for _ in range(n) for f in enc.encode(msg)]


def test_every_single_bit_error_is_caught():
    samples = [
        m.EncoderEdge(5, 6),
        m.PeriodEnd(7, 8, True),
        m.Truth(1, *([1.5] * 12)),
        m.SensorFrame(
            (m.EncoderEdge(1, 2),),
            m.PressureSample(1, 2.0),
            m.DrumSpeedSample(1, 3.0),
            m.PeriodEnd(1, 1),
        ),
    ]
    for msg in samples:
        for frame_id, data in _frames(msg, batching=True):
            for bit in range(8 * len(data)):
                bad = bytearray(data)
                bad[bit // 8] ^= 1 << (bit % 8)
                dec = FrameDecoder()
                assert dec.decode(frame_id, bytes(bad)) == []
                assert dec.stats.corrupt == 1 and dec.stats.received == 0


def test_lost_duplicated_and_reordered_frames_are_counted():
    frames = _frames(m.EncoderEdge(1, 1), n=6)
    dec = FrameDecoder()
    order = [0, 1, 1, 3, 2, 5]  # duplicate of 1, 2 late, 4 lost
    got = [msg for i in order for msg in dec.decode(*frames[i])]
    s = dec.stats
    assert (s.received, s.duplicates, s.reordered, s.lost) == (5, 1, 1, 1)
    assert len(got) == 5


def test_split_message_needs_both_parts_of_the_same_step():
    enc, dec = FrameEncoder(), FrameDecoder()
    t0, t1 = (m.Truth(k, *([float(k)] * 12)) for k in (10, 11))
    b0 = enc.encode(t0)[1]
    a1, b1 = enc.encode(t1)
    assert dec.decode(*b0) == []  # its first part was lost
    assert dec.decode(*a1) == []
    assert dec.decode(*b1) == [t1]
    # PeriodEnd pairs on step mod 2**16: a clock of another step does not complete it
    end_70000 = enc.encode(m.PeriodEnd(step=70000, t_ticks=5))[1]
    clock_70001 = enc.encode(m.PeriodEnd(step=70001, t_ticks=6))[0]
    assert dec.decode(*clock_70001) == [] and dec.decode(*end_70000) == []
    clock, end = enc.encode(m.PeriodEnd(step=70002, t_ticks=7))
    assert dec.decode(*clock) == [] and dec.decode(*end) == [m.PeriodEnd(70002, 7)]
    # skipped: TruthA 10 and PeriodClock 70000 before their stream's first frame (not
    # detectable), PeriodEnd 70001 between two received ones (counted)
    assert dec.stats.corrupt == 0 and dec.stats.lost == 1


@settings(max_examples=400, deadline=None)
@given(
    frame_id=st.one_of(st.sampled_from(sorted(codec.LAYOUTS_BY_ID)), st.integers(-5, 0x900)),
    data=st.binary(max_size=70),
)
def test_garbage_never_raises_and_every_frame_is_accounted(frame_id, data):
    stats = LinkStats()
    dec = FrameDecoder(stats=stats)
    dec.decode(frame_id, data)
    assert stats.received + stats.corrupt + stats.duplicates + stats.ignored == 1


@FAST
@given(data=st.binary(min_size=64, max_size=64))
def test_garbage_with_a_valid_crc_is_still_checked(data):
    """Random FD edge frames made CRC-valid: impossible edge counts are corrupt, not a crash."""
    layout = LAYOUTS["EncoderEdgesFD"]
    frame = bytearray(data)
    frame[0] = codec.frame_crc(layout.frame_id, frame)
    dec = FrameDecoder()
    out = dec.decode(layout.frame_id, bytes(frame))
    n_edges = frame[1] >> 4
    if 1 <= n_edges <= 10:
        assert len(out) == n_edges and dec.stats.received == 1
    else:
        assert out == [] and dec.stats.corrupt == 1


def test_decoder_ignores_frames_it_does_not_subscribe():
    dec = FrameDecoder(frame_ids=[LAYOUTS["BrakeCommand"].frame_id])
    (edge,) = _frames(m.EncoderEdge(1, 1))
    assert dec.decode(*edge) == [] and dec.stats.ignored == 1
