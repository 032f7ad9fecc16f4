"""Secured frames: the cryptographic PDU against the DBC (cantools), pairing, and each rejection."""

from __future__ import annotations

import cantools
import pytest

from hil_bench.io.codec import DBC_PATH, LAYOUTS, FrameEncoder
from hil_bench.io.e2e import frame_crc
from hil_bench.io.frame import Frame
from hil_bench.io.heartbeat import Heartbeat
from hil_bench.messages import BrakeCommand
from hil_bench.security.freshness import truncated
from hil_bench.security.mac import FrameMac
from hil_bench.security.report import Rejection
from hil_bench.security.secured_pdu import (
    CRYPTO_IDS,
    SECURED_FRAMES,
    SecuredReceiver,
    SecuredSender,
    decode_crypto_pdu,
    freshness_floor,
)

SECOC_DBC = DBC_PATH  # the SecOC frames are hil_bench.dbc's
KEY = bytes(range(16))


def _commands(n: int, first_step: int = 0) -> list[Frame]:
    enc = FrameEncoder()
    return [
        f
        for k in range(first_step, first_step + n)
        for f in enc.encode(BrakeCommand(step=k, pressure_cmd_bar=10.0 + k % 100))
    ]


def _secure(sender: SecuredSender, frames: list[Frame]) -> list[Frame]:
    out = []
    for f in frames:
        step = int.from_bytes(f.data[2:6], "little")
        out += sender.secure([f], floor=step + 1)
    return out


def _deliver(receiver: SecuredReceiver, frames: list[Frame], t_s: float = 0.0) -> list[Frame]:
    return [g for f in frames for g in receiver.push(f, t_s)]


def test_the_cryptographic_pdus_are_the_dbcs_and_follow_their_authentic_frames():
    db = cantools.database.load_file(SECOC_DBC)
    for auth_id, (crypto_id, name) in SECURED_FRAMES.items():
        message = db.get_message_by_frame_id(crypto_id)
        assert message.name == name and message.length == 8
        assert name == LAYOUTS_NAME[auth_id] + "Mac"
        assert LAYOUTS[name].frame_id == crypto_id  # one DBC: the codec knows the frame
    sender = SecuredSender(KEY)
    auth = _commands(1, first_step=41)[0]
    crypto = sender.protect(auth, floor=42)
    decoded = db.decode_message(crypto.frame_id, crypto.data)
    fv = (0 << 40) | 42
    assert decoded["crc"] == frame_crc(crypto.frame_id, crypto.data)
    assert decoded["link"] == auth.data[1] & 0x0F
    assert decoded["freshness"] == truncated(fv)
    expected_mac = FrameMac(KEY).generate(auth.frame_id, auth.data, fv)
    assert decoded["mac"].to_bytes(4, "little") == expected_mac  # bytes 4..7 = MAC bytes 0..3


LAYOUTS_NAME = {layout.frame_id: name for name, layout in LAYOUTS.items()}


def test_a_secured_stream_passes_whole_in_order_and_with_pdus_first():
    frames = _secure(SecuredSender(KEY), _commands(40))
    rx = SecuredReceiver(KEY)
    assert _deliver(rx, frames) == [f for f in frames if f.frame_id not in CRYPTO_IDS]
    # over Zenoh the PDU may overtake its frame: swap every pair
    swapped = [g for i in range(0, len(frames), 2) for g in (frames[i + 1], frames[i])]
    rx = SecuredReceiver(KEY)
    assert _deliver(rx, swapped) == [f for f in frames if f.frame_id not in CRYPTO_IDS]
    assert rx.counts.accepted == 40 and sum(rx.counts.rejected.values()) == 0


def test_unsecured_frames_pass_untouched():
    hb = FrameEncoder().encode(Heartbeat(node="plant", state=2, step=0))
    rx = SecuredReceiver(KEY)
    assert _deliver(rx, hb) == hb


def test_a_replay_is_rejected_by_freshness_with_its_time():
    frames = _secure(SecuredSender(KEY), _commands(20))
    rx = SecuredReceiver(KEY)
    _deliver(rx, frames, t_s=1.0)
    assert _deliver(rx, frames[:10], t_s=2.5) == []
    assert rx.counts.rejected[Rejection.FRESHNESS] == 5
    assert rx.counts.first_rejected_s == 2.5
    assert rx.counts.as_summary()["rejected"] == {"mac": 0, "freshness": 5, "unauthorised": 0}


def test_a_forged_command_with_a_wrong_mac_is_rejected():
    good = _secure(SecuredSender(KEY), _commands(3))
    forged = _secure(SecuredSender(bytes(16)), _commands(1, first_step=3))  # not the rig key
    rx = SecuredReceiver(KEY)
    assert len(_deliver(rx, good + forged)) == 3
    assert rx.counts.rejected[Rejection.MAC] == 1


@pytest.mark.parametrize("bit", [0, 7, 13, 31])
def test_a_bit_flipped_mac_is_rejected_and_a_broken_crc_is_only_corrupt(bit):
    auth, crypto = _secure(SecuredSender(KEY), _commands(1))
    data = bytearray(crypto.data)
    data[4 + bit // 8] ^= 1 << (bit % 8)
    rx = SecuredReceiver(KEY)
    assert _deliver(rx, [auth, Frame(crypto.frame_id, bytes(data))]) == []
    assert rx.counts.corrupt == 1 and sum(rx.counts.rejected.values()) == 0  # CRC caught it
    data[0] = frame_crc(crypto.frame_id, bytes(data))  # an attacker fixes the CRC (not secret)
    rx = SecuredReceiver(KEY)
    assert _deliver(rx, [auth, Frame(crypto.frame_id, bytes(data))]) == []
    assert rx.counts.rejected[Rejection.MAC] == 1


def test_a_command_without_its_pdu_is_unauthorised():
    frames = _secure(SecuredSender(KEY), _commands(10))
    unsigned = _commands(6, first_step=10)
    rx = SecuredReceiver(KEY)
    assert len(_deliver(rx, frames + unsigned)) == 10
    rx.flush(t_s=9.0)
    assert rx.counts.rejected[Rejection.UNAUTHORISED] == 6


def test_a_frame_of_an_earlier_stop_fails_its_mac():
    sender = SecuredSender(KEY, stop=0)
    old = _secure(sender, _commands(5))
    rx = SecuredReceiver(KEY, stop=1)
    assert _deliver(rx, old) == []
    assert rx.counts.rejected[Rejection.MAC] == 5


def test_a_restarted_sender_resumes_through_the_receivers_reference():
    rx = SecuredReceiver(KEY)
    _deliver(rx, _secure(SecuredSender(KEY), _commands(10)))
    late = _secure(SecuredSender(KEY), _commands(5, first_step=5000))  # a new ECU process
    assert _deliver(rx, late) == []  # 5000 periods ahead: beyond the window
    rx = SecuredReceiver(KEY)
    _deliver(rx, _secure(SecuredSender(KEY), _commands(10)))
    rx.expect(0x080, 5001)  # the plant knows which period the next command answers
    assert len(_deliver(rx, late)) == 5


def test_decode_refuses_a_wrong_length_or_crc():
    crypto = SecuredSender(KEY).protect(_commands(1)[0])
    assert decode_crypto_pdu(crypto.frame_id, crypto.data) is not None
    assert decode_crypto_pdu(crypto.frame_id, crypto.data[:7]) is None
    assert decode_crypto_pdu(crypto.frame_id + 1, crypto.data) is None


def test_each_secured_frame_has_its_own_window():
    enc = FrameEncoder()
    beat = enc.encode(Heartbeat(node="ecu", state=2, step=0))
    sender = SecuredSender(KEY)
    first = sender.secure(beat, floor=1_000)
    later = sender.secure(beat, floor=21_000)  # 20,000 counts ahead
    narrow, wide = SecuredReceiver(KEY), SecuredReceiver(KEY, windows={0x181: 30_000})
    for rx in (narrow, wide):
        _deliver(rx, first)
    assert _deliver(narrow, later) == [] and narrow.counts.rejected[Rejection.FRESHNESS] == 1
    assert _deliver(wide, later) == beat


def test_heartbeats_and_commands_survive_a_long_start_and_an_ecu_restart():
    # 1500 start-up heartbeats before the first step (30 s at 20 ms), then a command and a
    # heartbeat per step; at step 300 the ECU process restarts (a new sender, no memory)
    enc = FrameEncoder()
    rx = SecuredReceiver(KEY)
    sender = SecuredSender(KEY)
    released = []

    def period(k: int, sender: SecuredSender, last: int) -> None:
        for auth_id in (0x080, 0x181):
            rx.expect(auth_id, freshness_floor(auth_id, k - 1))  # the plant's reference
        beat = enc.encode(Heartbeat(node="ecu", state=2, step=max(last, 0)))
        released.extend(_deliver(rx, sender.secure(beat, floor=freshness_floor(0x181, last))))
        command = enc.encode(BrakeCommand(step=k, pressure_cmd_bar=1.0))
        released.extend(_deliver(rx, sender.secure(command, floor=freshness_floor(0x080, k))))

    for _ in range(1500):
        beat = enc.encode(Heartbeat(node="ecu", state=1, step=0))
        rx.expect(0x181, freshness_floor(0x181, -1))
        released.extend(_deliver(rx, sender.secure(beat, floor=freshness_floor(0x181, -1))))
    for k in range(300):
        period(k, sender, k - 1)
    restarted = SecuredSender(KEY)
    for k in range(300 + 700, 300 + 800):  # 700 periods without an ECU
        period(k, restarted, k - 1)
    assert len(released) == 1500 + 2 * 300 + 2 * 100
    assert sum(rx.counts.rejected.values()) == 0


def test_a_late_frame_of_the_previous_stop_is_dropped_not_counted_as_an_attack():
    sender = SecuredSender(KEY, stop=0)
    rx = SecuredReceiver(KEY, stop=0)
    assert len(_deliver(rx, _secure(sender, _commands(5)))) == 5
    last = _secure(sender, _commands(1, first_step=5))  # sent in stop 0, arrives after the switch
    rx.begin_stop(1)
    assert _deliver(rx, last) == []
    assert rx.counts.late == 1 and sum(rx.counts.rejected.values()) == 0
    assert _deliver(rx, last) == []  # the same again is no longer fresh in stop 0: an attack
    assert rx.counts.rejected[Rejection.MAC] == 1


def test_a_pdu_whose_frame_was_lost_never_pairs_with_a_later_frame():
    frames = _secure(SecuredSender(KEY), _commands(40))
    lost = frames[2 * 3]  # command 3 lost on the wire, its PDU arrives
    stream = [f for f in frames if f is not lost]
    rx = SecuredReceiver(KEY)
    released = _deliver(rx, stream)
    # command 19 has command 3's message link (16 counts on): it still verifies with its own PDU
    assert len(released) == 39 and sum(rx.counts.rejected.values()) == 0
    assert rx.counts.orphan_pdus == 1
