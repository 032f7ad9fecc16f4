"""The ECU's period assembly on its own clock: ticks, late markers, reorders across frame types.

The references are written out by hand from the plant's sending order (edges, pressure, drum
speed, marker; a period's samples and marker stamped at its end) and its time stamps
(``Plant.step``: floor((k + 1) T / tick)).
"""

from __future__ import annotations

import pytest

from hil_bench.ecu.inbox import PeriodInbox, period_end_ticks
from hil_bench.faults.link_faults import LinkFaultInjector
from hil_bench.faults.spec import FaultSpec
from hil_bench.io.codec import FrameEncoder
from hil_bench.messages import DrumSpeedSample, EncoderEdge, PeriodEnd, PressureSample
from hil_bench.runner.lockstep import MarkerShadow
from hil_bench.runner.pacing import StepClock

T = 0.001
TICK = 1e-6


def _period(k: int, edge_offsets_us=(300, 700)) -> list:
    end = (k + 1) * 1000
    edges = [EncoderEdge(count=2 * k + i, t_ticks=end - 1000 + o) for i, o in
             enumerate(edge_offsets_us)]  # fmt: skip
    return [*edges, PressureSample(end, 10.0), DrumSpeedSample(end, 20.0), PeriodEnd(k, end)]


def _inbox() -> PeriodInbox:
    return PeriodInbox(control_period_s=T, timer_tick_s=TICK)


def test_the_ecu_clock_stamps_a_period_as_the_plant_does():
    assert period_end_ticks(0, T, TICK) == 1000
    assert period_end_ticks(4_294_966, T, TICK) == (4_294_967 * 1000) % (1 << 32)  # wraps


def test_marker_computes_its_period_and_a_tick_after_it_computes_nothing():
    inbox = _inbox()
    out = [p for m in _period(0) for p in inbox.push(m)]
    assert len(out) == 1 and out[0].on_time and len(out[0].edges) == 2
    assert inbox.tick(0) == [] and inbox.ticks == 0


def test_a_tick_runs_a_period_whose_marker_never_came_with_what_did_arrive():
    inbox = _inbox()
    for m in _period(0):
        inbox.push(m)
    for m in _period(1)[:2]:  # two edges of period 1, then nothing (bus-off)
        assert inbox.push(m) == []
    (p1,) = inbox.tick(1)
    assert not p1.on_time and len(p1.edges) == 2 and p1.pressure is None
    assert p1.end == PeriodEnd(1, 2000, False)
    (p2,) = inbox.tick(2)
    assert p2.edges == () and p2.pressure is None and p2.drum_speed is None
    assert inbox.last_step == 2 and inbox.ticks == 2


def test_a_delayed_marker_is_late_and_its_samples_join_the_next_step():
    inbox = _inbox()
    for m in _period(0):
        inbox.push(m)
    inbox.tick(1)
    inbox.tick(2)
    late = [p for m in _period(1) for p in inbox.push(m)]  # period 1 arrives after tick 2
    assert late == [] and inbox.late_markers == 1
    (p3,) = inbox.tick(3)
    assert p3.pressure == PressureSample(2000, 10.0)  # stamped two periods before the step
    assert p3.end.t_ticks == 4000 and p3.reordered == 0  # delay keeps the order


def test_late_watchdog_bit_still_reaches_the_ecu():
    inbox = _inbox()
    inbox.tick(0)
    inbox.push(PeriodEnd(0, 1000, True))
    (p,) = inbox.tick(1)
    assert p.end.watchdog


@pytest.mark.parametrize(
    ("order", "reordered"),
    [
        ([0, 1, 2, 3, 4], 0),  # edge, edge, pressure, drum, marker
        ([0, 1, 3, 2, 4], 1),  # pressure behind drum speed (same instant, wrong place)
        ([0, 1, 2, 4, 3], 1),  # drum speed behind the marker
        ([0, 2, 1, 3, 4], 0),  # an edge behind the pressure sample: the encoder check's business
    ],
)
def test_samples_out_of_the_sending_order_are_counted(order, reordered):
    inbox = _inbox()
    msgs = _period(0)
    out = [p for i in order for p in inbox.push(msgs[i])]
    out += inbox.tick(1)  # a sample behind the marker is counted in the next step
    assert inbox.reordered == reordered
    assert sum(p.reordered for p in out) == reordered


def test_a_held_sample_behind_the_next_period_is_a_reorder():
    inbox = _inbox()
    p0, p1 = _period(0), _period(1)
    for m in [*p0[:2], p0[3], p0[4], *p1[:2], p0[2], *p1[2:]]:  # pressure 0 held a period back
        inbox.push(m)
    assert inbox.reordered == 1
    inbox = _inbox()
    for m in [*p0, *p1]:
        inbox.push(m)
    assert inbox.reordered == 0


def test_a_restarted_plant_starts_the_clock_over_and_is_not_a_reorder():
    inbox = _inbox()
    for k in range(480, 501):
        inbox.tick(k)
    for m in _period(500):
        inbox.push(m)
    # time back by 500 periods: a restart (the diagnostics' CLOCK_JUMP), not late markers
    out = [p for m in _period(0) for p in inbox.push(m)]
    assert [p.end.step for p in out] == [0] and inbox.restarts == 1
    assert inbox.reordered == 0 and inbox.late_markers == 1  # period 500's own marker


def test_after_a_stall_the_backlog_of_markers_is_late_not_a_restart():
    """Both processes stalled 60 ms (a VM pause): the ECU's clock resumes first and leaps to
    the newest overdue period; the plant's backlog of markers then arrives. Each is late —
    none starts the clock over, and no period is computed twice."""
    inbox = _inbox()
    steps = [p.end.step for k in range(10) for m in _period(k) for p in inbox.push(m)]
    steps += [p.end.step for p in inbox.tick(70)]  # the stall: 60 periods overdue at once
    for k in range(10, 75):
        steps += [p.end.step for m in _period(k) for p in inbox.push(m)]
    assert inbox.restarts == 0
    assert len(steps) == len(set(steps)) == 10 + 1 + 4  # 0–9, 70 on the clock, 71–74
    assert inbox.late_markers == 61  # 10–70


def test_the_marker_shadow_agrees_with_the_receiver_under_reorder_and_loss():
    """Which markers the ECU's decoder completes, decided on the sender's side from the wire."""
    from hil_bench.io.codec import FrameDecoder

    specs = [
        FaultSpec("frame_reorder", 0.0, None, {"probability": 0.3}),
        FaultSpec("frame_loss", 0.0, None, {"probability": 0.1}),
    ]
    injector = LinkFaultInjector(specs, seed=3)
    encoder, shadow, receiver = FrameEncoder(), MarkerShadow(), FrameDecoder()
    from hil_bench.messages import SensorFrame

    shadowed, received = set(), set()
    for k in range(400):
        m = _period(k)
        frame = SensorFrame(tuple(m[:2]), m[2], m[3], m[4])
        wire = injector.process(k * T, encoder.encode(frame))
        shadowed |= shadow.delivered(wire)
        for fid, data in wire:
            received |= {x.step for x in receiver.decode(fid, data) if isinstance(x, PeriodEnd)}
    assert shadowed == received
    assert 100 < len(received) < 390  # both faults hit markers


def test_step_clock_says_which_period_is_overdue():
    clock = StepClock(T, grace_s=0.002)
    assert clock.overdue(10**9) is None
    clock.t0_ns = 0
    assert clock.overdue(2_999_999) is None  # period 0 ends at 1 ms, overdue from 3 ms
    assert clock.overdue(3_000_000) == 0
    assert clock.overdue(7_500_000) == 4
    assert clock.wait_s(3_000_000, last_step=0) == pytest.approx(0.001)
