"""Secured frames: the cryptographic PDU beside an authentic frame, its sender and receiver.

AUTOSAR SecOC's "secured I-PDU collection" (SWS SecOC, SecOCSecuredPduCollection): the
authentic frame goes unchanged on its own ID, and a cryptographic PDU on the next ID carries
its freshness value and MAC plus a message link — the authentic frame's alive counter — that
pairs the two. Why separate and not a longer frame: the authentic frames, their codec and
every recording tool stay as they are (a run without security is byte for byte what it was),
and the cryptographic PDU is 8 bytes, so it fits classic CAN as well as CAN FD.

Layout of a cryptographic PDU (``hil_bench/io/hil_bench.dbc``; little endian like every
frame, E2E header as every frame):

====  ===========  =====================================================================
bits  signal       meaning
====  ===========  =====================================================================
0-7   crc          CRC-8 SAE J1850 over the data ID (this frame's ID) and bytes 1..7
8-11  counter      this frame's own 4-bit alive counter
12-15 link         the authentic frame's alive counter (message link)
16-31 freshness    low 16 bits of the complete freshness value (:mod:`.freshness`)
32-63 mac          truncated AES-128-CMAC, bytes 4..7 = MAC bytes 0..3 (:mod:`.mac`)
====  ===========  =====================================================================

The MAC covers the authentic frame's ID, all its bytes and the complete freshness value.
The receiver holds a secured authentic frame until its cryptographic PDU arrives (either may
come first over Zenoh, where they travel on two keys), then releases it or rejects it —
counting why and when. Pure: the caller passes the times; no I/O, no clock.
"""

from __future__ import annotations

import struct
from collections.abc import Mapping

from hil_bench.io.e2e import COUNTER_MODULO, frame_crc
from hil_bench.io.frame import Frame
from hil_bench.security.freshness import (
    DEFAULT_WINDOW,
    Freshness,
    FreshnessCounter,
    FreshnessVerifier,
    truncated,
)
from hil_bench.security.mac import MAC_BYTES, FrameMac
from hil_bench.security.report import Rejection, SecurityCounts

#: Authentic frame ID -> its cryptographic PDU's ID and name (as in hil_bench.dbc).
SECURED_FRAMES: Mapping[int, tuple[int, str]] = {
    0x080: (0x081, "BrakeCommandMac"),  # BrakeCommand
    0x181: (0x183, "HeartbeatEcuMac"),  # HeartbeatEcu
}
CRYPTO_IDS: Mapping[int, int] = {crypto: auth for auth, (crypto, _) in SECURED_FRAMES.items()}
CRYPTO_LENGTH = 8
_PDU = struct.Struct("<BBH4s")  # crc, counter | link << 4, freshness bits, MAC
#: Authentic frames of one ID held for their cryptographic PDU: an unpaired one is dropped
#: (and counted unauthorised) once this many later ones of that ID have arrived.
MAX_PENDING = 4


#: Heartbeats per control step the ECU's heartbeat counter leaves room for (2^10).
HEARTBEAT_SHIFT = 10


def freshness_floor(auth_id: int, step: int) -> int:
    """The counter floor of a secured frame sent after control step ``step`` (-1: none yet).

    Both counters follow the control step, so an ECU restarted in the middle of a stop
    resumes above every value it sent before without remembering any: a command's counter
    is the period it answers plus one; a heartbeat's is ``(step + 1) << HEARTBEAT_SHIFT``
    (then one more per heartbeat, up to 1024 per step before it runs ahead of the step).
    The plant passes the same function of its own step as the receiver's reference.
    """
    return step + 1 if auth_id == 0x080 else (step + 1) << HEARTBEAT_SHIFT


def encode_crypto_pdu(crypto_id: int, counter: int, link: int, fv_bits: int, mac: bytes) -> bytes:
    """The 8 bytes of a cryptographic PDU, E2E CRC included."""
    data = _PDU.pack(0, (counter & 0x0F) | ((link & 0x0F) << 4), fv_bits & 0xFFFF, mac)
    return bytes((frame_crc(crypto_id, data),)) + data[1:]


def decode_crypto_pdu(crypto_id: int, data: bytes) -> tuple[int, int, int, bytes] | None:
    """(counter, link, freshness bits, MAC) of a cryptographic PDU; None if its CRC fails."""
    if len(data) != CRYPTO_LENGTH or data[0] != frame_crc(crypto_id, data):
        return None
    return data[1] & 0x0F, data[1] >> 4, data[2] | (data[3] << 8), bytes(data[4:8])


def alive_counter(data: bytes) -> int:
    """The E2E alive counter of a frame (low nibble of byte 1)."""
    return data[1] & 0x0F if len(data) > 1 else 0


class SecuredSender:
    """Adds the cryptographic PDU to every secured frame a node sends."""

    def __init__(self, key: bytes, stop: int = 0) -> None:
        self._mac = FrameMac(key)
        self._fresh = {auth: FreshnessCounter(stop) for auth in SECURED_FRAMES}
        self._counter = dict.fromkeys(SECURED_FRAMES, 0)

    def begin_stop(self, stop: int) -> None:
        for fresh in self._fresh.values():
            fresh.begin_stop(stop)

    def protect(self, frame: Frame, floor: int = 0) -> Frame:
        """The cryptographic PDU of a secured authentic frame (``floor``: FreshnessCounter)."""
        auth_id, data = frame
        crypto_id, _ = SECURED_FRAMES[auth_id]
        fv = self._fresh[auth_id].next(floor)
        mac = self._mac.generate(auth_id, data, fv)
        counter = self._counter[auth_id]
        self._counter[auth_id] = (counter + 1) % COUNTER_MODULO
        return Frame(
            crypto_id,
            encode_crypto_pdu(crypto_id, counter, alive_counter(data), truncated(fv), mac),
        )

    def secure(self, frames: list[Frame], floor: int = 0) -> list[Frame]:
        """``frames`` with each secured one followed by its cryptographic PDU."""
        out: list[Frame] = []
        for frame in frames:
            out.append(frame)
            if frame.frame_id in SECURED_FRAMES:
                out.append(self.protect(frame, floor))
        return out


_AUTH_NAMES = {0x080: "BrakeCommand", 0x181: "HeartbeatEcu"}


class SecuredReceiver:
    """Pairs secured frames with their cryptographic PDUs, verifies, releases or rejects.

    ``push(frame, t_s)`` returns the frames to hand on: unsecured ones at once, a secured
    authentic frame once its cryptographic PDU verified; cryptographic PDUs never. Rejected
    frames are counted in ``counts`` with ``t_s`` — to the caller they are simply missing.
    ``windows`` maps an authentic frame ID to its acceptance window (default DEFAULT_WINDOW),
    for a frame type whose counter may jump further ahead of the reference.
    """

    def __init__(self, key: bytes, stop: int = 0, windows: Mapping[int, int] | None = None) -> None:
        windows = windows or {}
        self._mac = FrameMac(key)
        self._fresh = {
            auth: FreshnessVerifier(stop, windows.get(auth, DEFAULT_WINDOW))
            for auth in SECURED_FRAMES
        }
        self._auth: dict[int, dict[int, bytes]] = {auth: {} for auth in SECURED_FRAMES}
        #: PDUs waiting for their authentic frame: link -> (bytes, authentic arrivals then)
        self._crypto: dict[int, dict[int, tuple[bytes, int]]] = {
            auth: {} for auth in SECURED_FRAMES
        }
        self._arrivals = dict.fromkeys(SECURED_FRAMES, 0)  #: authentic frames seen per ID
        #: the previous stop's verifiers: its late frames are dropped, not counted as attacks
        self._previous: dict[int, FreshnessVerifier] | None = None
        self._windows = {auth: windows.get(auth, DEFAULT_WINDOW) for auth in SECURED_FRAMES}
        self._order: dict[int, list[int]] = {auth: [] for auth in SECURED_FRAMES}
        self._reference: dict[int, int | None] = dict.fromkeys(SECURED_FRAMES)
        self.counts = SecurityCounts()

    def begin_stop(self, stop: int) -> None:
        """A new stop: FVs of the stop before are *late* from now on (dropped, counted apart),
        any other stop's fail the MAC."""
        self._previous = self._fresh
        self._fresh = {
            auth: FreshnessVerifier(stop, self._windows[auth]) for auth in SECURED_FRAMES
        }
        for auth in SECURED_FRAMES:
            self._auth[auth].clear()
            self._crypto[auth].clear()
            self._order[auth].clear()
            self._reference[auth] = None
            self._arrivals[auth] = 0
        self.counts = SecurityCounts()  # each stop reports its own

    def expect(self, auth_id: int, counter: int | None) -> None:
        """The freshness counter the receiver expects next for ``auth_id`` (its reference)."""
        self._reference[auth_id] = counter

    def push(self, frame: Frame, t_s: float) -> list[Frame]:
        frame_id, data = frame
        if frame_id in SECURED_FRAMES:
            return self._push_authentic(frame_id, bytes(data), t_s)
        auth_id = CRYPTO_IDS.get(frame_id)
        if auth_id is None:
            return [frame]
        decoded = decode_crypto_pdu(frame_id, data)
        if decoded is None:
            self.counts.corrupt += 1
            return []
        _, link, fv_bits, mac = decoded
        pending = self._auth[auth_id].pop(link, None)
        if pending is None:
            self._crypto[auth_id][link] = (bytes(data), self._arrivals[auth_id])
            return []
        self._order[auth_id].remove(link)
        return self._verify(auth_id, pending, fv_bits, mac, t_s)

    def _push_authentic(self, auth_id: int, data: bytes, t_s: float) -> list[Frame]:
        link = alive_counter(data)
        crypto_id, _ = SECURED_FRAMES[auth_id]
        self._arrivals[auth_id] += 1
        waiting = self._crypto[auth_id]
        if waiting:  # a PDU whose frame never came (lost) must not pair with a later one
            arrivals = self._arrivals[auth_id]
            for old_link in [n for n, (_, at) in waiting.items() if arrivals - at > MAX_PENDING]:
                del waiting[old_link]
                self.counts.orphan_pdus += 1
        stored = waiting.pop(link, None)
        if stored is not None:
            crypto = stored[0]
            decoded = decode_crypto_pdu(crypto_id, crypto)
            assert decoded is not None  # checked when it arrived
            return self._verify(auth_id, data, decoded[2], decoded[3], t_s)
        pending, order = self._auth[auth_id], self._order[auth_id]
        if link in pending:  # a second frame with this link before any PDU: the first is orphaned
            order.remove(link)
            self.counts.reject(t_s, _AUTH_NAMES[auth_id], Rejection.UNAUTHORISED)
        pending[link] = data
        order.append(link)
        while len(order) > MAX_PENDING:
            pending.pop(order.pop(0))
            self.counts.reject(t_s, _AUTH_NAMES[auth_id], Rejection.UNAUTHORISED)
        return []

    def _verify(
        self, auth_id: int, data: bytes, fv_bits: int, mac: bytes, t_s: float
    ) -> list[Frame]:
        fresh = self._fresh[auth_id]
        fv, verdict = fresh.candidate(fv_bits, self._reference[auth_id])
        name = _AUTH_NAMES[auth_id]
        if verdict is not Freshness.FRESH:
            self.counts.reject(t_s, name, Rejection.FRESHNESS)
            return []
        if not self._mac.verify(auth_id, data, fv, mac[:MAC_BYTES]):
            if self._is_late(auth_id, data, fv_bits, mac):
                self.counts.late += 1  # the stop before's, e.g. its last heartbeat
                return []
            self.counts.reject(t_s, name, Rejection.MAC)
            return []
        fresh.accept(fv)
        self.counts.accepted += 1
        return [Frame(auth_id, data)]

    def _is_late(self, auth_id: int, data: bytes, fv_bits: int, mac: bytes) -> bool:
        """Whether the frame is a fresh one of the previous stop (sent before the receiver
        moved on): its MAC verifies with that stop's FV, newer than the latest accepted there."""
        if self._previous is None:
            return False
        fresh = self._previous[auth_id]
        fv, verdict = fresh.candidate(fv_bits)
        if verdict is not Freshness.FRESH or not self._mac.verify(auth_id, data, fv, mac):
            return False
        fresh.accept(fv)
        return True

    def flush(self, t_s: float) -> None:
        """End of stop: authentic frames still waiting for a PDU count as unauthorised."""
        for auth_id in SECURED_FRAMES:
            for _ in self._order[auth_id]:
                self.counts.reject(t_s, _AUTH_NAMES[auth_id], Rejection.UNAUTHORISED)
            self._auth[auth_id].clear()
            self._order[auth_id].clear()
            self._crypto[auth_id].clear()
