"""SecOC on a node's link: the ECU signs, the plant verifies and reports (docs/security.md).

The pure cores (:class:`~hil_bench.security.secured_pdu.SecuredSender` and
:class:`~hil_bench.security.secured_pdu.SecuredReceiver`) know nothing of links; this module
puts them on one, for the plant and the ECU nodes and for the inproc links of ``fast`` runs:

- **send side**: a stage of the link's transmit filter (``Link.tx_filter``). The ECU's stage
  adds the cryptographic PDU after each BrakeCommand and HeartbeatEcu *before* the scenario's
  link faults (:class:`TxChain`), so a fault acts on the wire, PDUs included; the plant's adds
  its :data:`STATUS_FRAME` report when its counts changed. What a stage adds is not counted in
  the link's ``sent`` (the application did not send it) — the same holds on receipt — so the
  link's frame accounting stays that of the authentic frames; its bus time is counted.
- **receive side**: the link's receive filter (``Link.rx_filter``, symmetric to ``tx_filter``)
  sits between the transport and the link's E2E decoder. The plant's filter is the
  SecuredReceiver: a secured frame reaches the decoder only once verified; a rejected one never
  does — to the plant it is simply missing, so its watchdog applies (stale command → safe
  pressure). The ECU's filter takes the plant's report out of the stream.

The plant's report to the ECU (:data:`STATUS_FRAME`, ``SecurityStatus`` in the DBC): the
rejections of this stop by reason, sent with the next sensor frames whenever a count changed
(nothing is sent while nothing is rejected, so a clean run's traffic is unchanged). A status
frame rather than a bit of PeriodClock: the counts (not only "something happened") reach the
ECU, the sensor frames and their codec stay as they are, and a report costs a frame only
when there is something to report.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from typing import Any

from hil_bench.io.busload import frame_time_s
from hil_bench.io.e2e import COUNTER_MODULO, frame_crc
from hil_bench.io.frame import Frame
from hil_bench.security.report import Rejection, SecurityCounts
from hil_bench.security.secured_pdu import (
    CRYPTO_IDS,
    SECURED_FRAMES,
    SecuredReceiver,
    SecuredSender,
    freshness_floor,
)

BRAKE_COMMAND_ID = 0x080
HEARTBEAT_ECU_ID = 0x181
STATUS_FRAME = "SecurityStatus"
#: Frames each node publishes / subscribes to besides its role's, when authenticating.
PUBLISH = {"plant": (STATUS_FRAME,), "ecu": ("BrakeCommandMac", "HeartbeatEcuMac")}
SUBSCRIBE = {"plant": ("BrakeCommandMac", "HeartbeatEcuMac"), "ecu": (STATUS_FRAME,)}
#: Saturation of the status frame's 16-bit counts.
_STATUS_MAX = 0xFFFF

TxStage = Callable[[list[Frame]], Iterable[Frame]]


def link_frames(node: str) -> dict[str, tuple[str, ...]]:
    """``open_link`` keyword arguments adding the secured frames of ``node`` (plant, ecu)."""
    return {"publish": PUBLISH.get(node, ()), "subscribe": SUBSCRIBE.get(node, ())}


class TxChain:
    """Transmit stages applied in order (None stages are skipped): a link's ``tx_filter``."""

    def __init__(self, *stages: TxStage | None) -> None:
        self.stages = tuple(s for s in stages if s is not None)

    def __call__(self, frames: list[Frame]) -> list[Frame]:
        for stage in self.stages:
            frames = list(stage(frames))
        return frames


def _account_wire(link: Any, frames: Sequence[Frame]) -> None:
    """Add the bus time of frames the link's own accounting does not see (CAN links)."""
    timing = link.timing
    if timing is None or not frames:
        return
    stats = link.stats
    fd_ids = link._fd_ids
    for frame_id, data in frames:
        stats.wire_time_s += frame_time_s(len(data), frame_id in fd_ids, timing[0], timing[1])


def encode_status(counts: Sequence[int], counter: int) -> Frame:
    """The plant's report frame: rejections (mac, freshness, unauthorised), saturating."""
    from hil_bench.io.codec import LAYOUTS

    layout = LAYOUTS[STATUS_FRAME]
    values = [min(int(n), _STATUS_MAX) for n in counts]
    return Frame(layout.frame_id, layout.pack(values, counter))


def decode_status(frame: Frame) -> tuple[int, int, int] | None:
    """(mac, freshness, unauthorised) of a report frame; None if its length or CRC is wrong."""
    from hil_bench.io.codec import LAYOUTS

    layout = LAYOUTS[STATUS_FRAME]
    data = frame.data
    if len(data) != layout.length or data[0] != frame_crc(frame.frame_id, data):
        return None
    _, values = layout.unpack(data)
    mac, fresh, unauth = (int(v) for v in values)
    return mac, fresh, unauth


class PlantSecurity:
    """The plant's side: verify the ECU's secured frames, count rejections, report them.

    Per stop: :meth:`begin_stop`, then before each period :meth:`expect_period` (the
    freshness references) and ``t_s`` (plant time, the clock of ``first_rejected_s``),
    :meth:`end_stop` at the end; :meth:`report` is the stop's ``summary.json.security``.
    """

    def __init__(self, key: bytes) -> None:
        self.receiver = SecuredReceiver(key)
        self.t_s = 0.0
        #: rejections before the stop's periods (its handshake), by reason
        self.handshake: dict[str, int] = {r.value: 0 for r in Rejection}
        self._sent: tuple[int, int, int] = (0, 0, 0)
        self._counter = 0
        self._status_id: int | None = None

    def install(self, link: Any) -> None:
        """Verify what ``link`` receives; the link's transmit filter is set by :meth:`tx`."""
        from hil_bench.io.codec import LAYOUTS

        self._status_id = LAYOUTS[STATUS_FRAME].frame_id
        self._link = link
        link.rx_filter = self._receive

    def _receive(self, frame: Frame) -> list[Frame] | None:
        if frame.frame_id in SECURED_FRAMES or frame.frame_id in CRYPTO_IDS:
            if frame.frame_id in CRYPTO_IDS:
                _account_wire(self._link, (frame,))
            return self.receiver.push(frame, self.t_s)
        return None

    def begin_stop(self, stop: int) -> None:
        self.receiver.begin_stop(stop)
        self._sent = (0, 0, 0)
        self.t_s = 0.0
        self.handshake: dict[str, int] = {r.value: 0 for r in Rejection}

    def start_periods(self) -> None:
        """The handshake is over, the stop's periods begin: what was rejected before (e.g. an
        ECU heartbeat whose PDU a Zenoh lane dropped while the sessions were still matching
        their subscribers — the two travel on two keys) is reported apart, as ``handshake``;
        the stop's counts start from zero. The freshness state carries on."""
        receiver = self.receiver
        receiver.flush(self.t_s)  # unpaired handshake frames count as its unauthorised
        self.handshake = {r.value: n for r, n in receiver.counts.rejected.items()}
        accepted = receiver.counts.accepted
        receiver.counts = SecurityCounts()
        receiver.counts.accepted = accepted

    def expect_period(self, k: int) -> None:
        """Period ``k`` is next: its command's counter and the ECU's heartbeat after it."""
        self.receiver.expect(BRAKE_COMMAND_ID, freshness_floor(BRAKE_COMMAND_ID, k))
        self.receiver.expect(HEARTBEAT_ECU_ID, freshness_floor(HEARTBEAT_ECU_ID, k))

    def end_stop(self) -> None:
        self.receiver.flush(self.t_s)

    def counts(self) -> tuple[int, int, int]:
        rejected = self.receiver.counts.rejected
        return (
            rejected[Rejection.MAC],
            rejected[Rejection.FRESHNESS],
            rejected[Rejection.UNAUTHORISED],
        )

    def tx(self, faults: Any | None) -> TxChain:
        """The link's transmit filter: the scenario's link faults, then the report frame."""

        def with_status(frames: list[Frame]) -> list[Frame]:
            now = self.counts()
            if now == self._sent:
                return frames
            self._sent = now
            status = encode_status(now, self._counter)
            self._counter = (self._counter + 1) % COUNTER_MODULO
            _account_wire(self._link, (status,))
            return [*frames, status]

        # faults first: the report is the bench's diagnostics, exempt like the heartbeats
        return TxChain(faults, with_status)

    def report(self) -> dict[str, Any]:
        return self.receiver.counts.report("plant") | {"handshake_rejected": dict(self.handshake)}


class EcuSecurity:
    """The ECU's side: sign every BrakeCommand and HeartbeatEcu, read the plant's report.

    The node sets ``step`` to the control step it is sending for (-1 before its first) and
    calls :meth:`enter_stop` when it joins a stop; the freshness counters follow the step
    (:func:`~hil_bench.security.secured_pdu.freshness_floor`), so a restarted ECU process
    resumes above everything it sent before.
    """

    def __init__(self, key: bytes) -> None:
        self.sender = SecuredSender(key)
        self.step = -1
        self.stop: int | None = None
        self.signed = 0
        #: the plant's latest report of this stop: mac, freshness, unauthorised
        self.plant_report = {r.value: 0 for r in Rejection}
        self.first_report_step: int | None = None
        self._reported_total = 0
        self._taken_total = 0

    def enter_stop(self, stop: int) -> None:
        """Sign for ``stop`` from now on (counters restart only when the stop changes)."""
        if stop != self.stop:
            self.sender.begin_stop(stop)
            self.stop = stop
            self.step = -1
            self.plant_report = {r.value: 0 for r in Rejection}
            self.first_report_step = None
            self._reported_total = self._taken_total = 0

    def install(self, link: Any) -> None:
        from hil_bench.io.codec import LAYOUTS

        self._status_id = LAYOUTS[STATUS_FRAME].frame_id
        self._link = link
        link.rx_filter = self._receive

    def _receive(self, frame: Frame) -> list[Frame] | None:
        if frame.frame_id != self._status_id:
            return None
        _account_wire(self._link, (frame,))
        counts = decode_status(frame)
        if counts is not None:
            self.plant_report = dict(zip((r.value for r in Rejection), counts, strict=True))
            self._reported_total = sum(counts)
            if self.first_report_step is None and self._reported_total:
                self.first_report_step = self.step
        return []

    def new_rejections(self) -> int:
        """Rejections the plant reported since the last call (the diagnostics' input)."""
        new = max(self._reported_total - self._taken_total, 0)
        self._taken_total = self._reported_total
        return new

    def sign(self, frames: list[Frame]) -> list[Frame]:
        """The transmit stage: each secured frame followed by its cryptographic PDU."""
        out: list[Frame] = []
        added: list[Frame] = []
        for frame in frames:
            out.append(frame)
            if frame.frame_id in SECURED_FRAMES:
                step = self.step if frame.frame_id == HEARTBEAT_ECU_ID else max(self.step, 0)
                pdu = self.sender.protect(frame, freshness_floor(frame.frame_id, step))
                out.append(pdu)
                added.append(pdu)
        if added:
            self.signed += len(added)
            _account_wire(self._link, added)
        return out

    def tx(self, faults: Any | None) -> TxChain:
        """The link's transmit filter: sign, then the scenario's link faults."""
        return TxChain(self.sign, faults)

    def report(self) -> dict[str, Any]:
        """What the ECU saw of the plant's security report (``nodes.ecu.security``)."""
        return {
            "signed_pdus": self.signed,
            "plant_report": dict(self.plant_report),
            "first_report_step": self.first_report_step,
        }


def secure_pair(
    key: bytes, plant_link: Any, ecu_link: Any, sensors: Any | None, commands: Any | None
) -> tuple[PlantSecurity, EcuSecurity]:
    """Both ends of a stop (stop 0) on a pair of in-process links, each link's transmit chain
    ending in the scenario's link faults (``sensors``, ``commands``; None without)."""
    plant, ecu = PlantSecurity(key), EcuSecurity(key)
    plant.install(plant_link)
    ecu.install(ecu_link)
    plant.begin_stop(0)
    ecu.enter_stop(0)
    plant_link.tx_filter = plant.tx(sensors)
    ecu_link.tx_filter = ecu.tx(commands)
    return plant, ecu
