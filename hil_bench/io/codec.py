"""The frame codec: every :mod:`hil_bench.messages` dataclass to CAN frames and back.

All byte packing of hil-bench lives in this module. The DBC ``hil_bench.dbc`` next to it is
the single source of truth: at import, cantools reads it and a ``struct``-based packer is
derived for every frame from the signals' start bits, lengths, signedness, scales and
offsets (:class:`FrameLayout`). The tests check this fast codec against cantools' own
encode/decode for every frame.

Mapping of messages to frames (DBC signal names are the dataclass field names):

=================  =====================================================================
message            frames
=================  =====================================================================
BrakeCommand       BrakeCommand
EncoderEdge        EncoderEdge (classic, one edge) or EncoderEdgesFD (CAN FD, <= 10 edges)
PressureSample     PressureSensor
DrumSpeedSample    DrumSpeed
PeriodEnd          PeriodClock (t_ticks, watchdog, step mod 2**16) then PeriodEnd (step)
Heartbeat          HeartbeatPlant / HeartbeatEcu / HeartbeatMonitor (by node)
EcuEstimates       EcuEstimatesA then EcuEstimatesB (IEEE doubles, CAN FD)
Truth              TruthA then TruthB (IEEE doubles, CAN FD)
SensorFrame        its edges, pressure, drum speed, then the period end (send side only)
=================  =====================================================================

A message split over two frames is rebuilt when its second part arrives with a matching
step; an unmatched part is dropped (its partner's loss is counted by the alive counters).
Values are converted as cantools does (``raw = round((value - offset) / scale)``,
``value = raw * scale + offset``), so a value that is a multiple of the resolution decodes
to the same float.
"""

from __future__ import annotations

import operator
import struct
import typing
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import cantools

from hil_bench.io.e2e import COUNTER_MODULO, AliveCounterCheck, Verdict, frame_crc
from hil_bench.io.frame import FD_LENGTHS, Frame, fd_length
from hil_bench.io.heartbeat import NODES, Heartbeat
from hil_bench.io.stats import LinkStats
from hil_bench.messages import (
    BrakeCommand,
    DrumSpeedSample,
    EcuEstimates,
    EncoderEdge,
    PeriodEnd,
    PressureSample,
    SensorFrame,
    Truth,
)

DBC_PATH = Path(__file__).with_name("hil_bench.dbc")

EDGE_BATCH_FRAME = "EncoderEdgesFD"
_E2E_SIGNALS = ("crc", "counter")
_STRUCT_CODES = {
    (8, False, False): "B",
    (16, False, False): "H",
    (32, False, False): "I",
    (64, False, False): "Q",
    (8, True, False): "b",
    (16, True, False): "h",
    (32, True, False): "i",
    (64, True, False): "q",
    (32, True, True): "f",
    (64, True, True): "d",
}

Message = Any  #: any dataclass of hil_bench.messages, or a Heartbeat


@dataclass(frozen=True, slots=True)
class SignalLayout:
    """One signal as the DBC defines it."""

    name: str
    start: int  #: bit position of the least significant bit (little endian)
    length: int
    is_signed: bool
    is_float: bool
    scale: float
    offset: float
    unit: str

    @property
    def is_identity(self) -> bool:
        return self.scale == 1 and self.offset == 0


class FrameLayout:
    """A ``struct``-based packer for one DBC frame, derived from the cantools definition.

    Byte-aligned 8/16/32/64-bit signals become one struct field each; signals inside one
    byte share a ``B`` field and are masked and shifted. Byte 0 must be the 8-bit ``crc``
    and bits 8..11 the ``counter`` (the E2E header). ``pack`` takes the physical values of
    :attr:`signal_names` in order; ``unpack`` returns them in the same order.
    """

    def __init__(self, message: cantools.database.Message) -> None:
        self.name: str = message.name
        self.frame_id: int = message.frame_id
        self.length: int = message.length
        self.is_fd: bool = bool(message.is_fd)
        self.senders: tuple[str, ...] = tuple(message.senders)
        if message.is_extended_frame or message.is_multiplexed():
            raise ValueError(f"{self.name}: only standard-ID, non-multiplexed frames supported")
        signals = []
        for s in message.signals:
            if s.byte_order != "little_endian":
                raise ValueError(f"{self.name}.{s.name}: only little-endian signals supported")
            signals.append(
                SignalLayout(
                    s.name,
                    s.start,
                    s.length,
                    bool(s.is_signed),
                    bool(s.is_float),
                    s.scale,
                    s.offset,
                    s.unit or "",
                )
            )
        by_name = {s.name: s for s in signals}
        crc, counter = by_name.get("crc"), by_name.get("counter")
        if crc is None or (crc.start, crc.length) != (0, 8):
            raise ValueError(f"{self.name}: byte 0 must be the 8-bit signal 'crc'")
        if counter is None or (counter.start, counter.length) != (8, 4):
            raise ValueError(f"{self.name}: bits 8..11 must be the 4-bit signal 'counter'")
        self.signals: tuple[SignalLayout, ...] = tuple(signals)
        #: payload signals (all but crc and counter), in DBC order
        self.signal_names: tuple[str, ...] = tuple(
            s.name for s in signals if s.name not in _E2E_SIGNALS
        )
        self._build(by_name)

    def _build(self, by_name: dict[str, SignalLayout]) -> None:
        index = {name: i for i, name in enumerate(("counter", *self.signal_names))}
        occupied: dict[int, list[SignalLayout]] = {}
        aligned: dict[int, SignalLayout] = {}
        for s in by_name.values():
            if s.name == "crc":
                continue
            code = _STRUCT_CODES.get((s.length, s.is_signed, s.is_float))
            if s.start % 8 == 0 and code is not None:
                aligned[s.start // 8] = s
            elif s.is_float or s.is_signed or s.start // 8 != (s.start + s.length - 1) // 8:
                raise ValueError(f"{self.name}.{s.name}: unsupported layout for the fast codec")
            else:
                occupied.setdefault(s.start // 8, []).append(s)
        fmt = ["<B"]  # byte 0: crc
        # per struct field: the index of its value, or ((value index, shift, mask), ...)
        plan: list[int | tuple[tuple[int, int, int], ...]] = []
        pos = 1
        while pos < self.length:
            if pos in aligned:
                s = aligned[pos]
                fmt.append(_STRUCT_CODES[(s.length, s.is_signed, s.is_float)])
                plan.append(index[s.name])
                pos += s.length // 8
            elif pos in occupied:
                bits = tuple(
                    (index[s.name], s.start % 8, (1 << s.length) - 1) for s in occupied.pop(pos)
                )
                fmt.append("B")
                plan.append(bits)
                pos += 1
            else:
                fmt.append("x")
                pos += 1
        if occupied or pos != self.length:
            raise ValueError(f"{self.name}: signals overlap or exceed the frame length")
        self._struct = struct.Struct("".join(fmt))
        self._plan = tuple(plan)
        self._n_values = len(index)
        #: (value index, scale, offset) of the scaled integer signals
        self._scaled = tuple(
            (index[s.name], s.scale, s.offset)
            for s in (by_name[n] for n in self.signal_names)
            if not (s.is_identity or s.is_float)
        )

    def pack(
        self, values: Sequence[float | int], counter: int, data_id: int | None = None
    ) -> bytes:
        """The frame bytes (full DBC length) with counter and CRC filled in.

        Raises ValueError when a value does not fit its signal (range, type, NaN for an
        integer signal).
        """
        if len(values) != self._n_values - 1:
            raise ValueError(
                f"{self.name}: expected {self._n_values - 1} values, got {len(values)}"
            )
        raw = [counter, *values]
        try:
            for i, scale, offset in self._scaled:
                raw[i] = round((raw[i] - offset) / scale)
            items = [0]
            for p in self._plan:
                if p.__class__ is int:
                    items.append(raw[p])
                else:
                    word = 0
                    for i, shift, mask in p:
                        v = raw[i]
                        if v & ~mask:
                            raise OverflowError(
                                f"raw value {v} does not fit {mask.bit_length()} bits"
                            )
                        word |= v << shift
                    items.append(word)
            data = bytearray(self._struct.pack(*items))
        except (struct.error, TypeError, ValueError, OverflowError) as exc:
            names = ", ".join(f"{n}={v!r}" for n, v in zip(self.signal_names, values, strict=True))
            raise ValueError(f"{self.name}: cannot encode ({names}): {exc}") from None
        data[0] = frame_crc(self.frame_id if data_id is None else data_id, data)
        return bytes(data)

    def unpack(self, data: bytes | bytearray) -> tuple[int, list[float | int]]:
        """(counter, physical values of :attr:`signal_names`) of a frame of full DBC length."""
        items = self._struct.unpack(data)
        raw: list[float | int] = [0] * self._n_values
        k = 1
        for p in self._plan:
            item = items[k]
            k += 1
            if p.__class__ is int:
                raw[p] = item
            else:
                for i, shift, mask in p:
                    raw[i] = (item >> shift) & mask
        for i, scale, offset in self._scaled:
            raw[i] = raw[i] * scale + offset
        return int(raw[0]), raw[1:]


DATABASE = cantools.database.load_file(str(DBC_PATH))
LAYOUTS: dict[str, FrameLayout] = {m.name: FrameLayout(m) for m in DATABASE.messages}
LAYOUTS_BY_ID: dict[int, FrameLayout] = {f.frame_id: f for f in LAYOUTS.values()}

#: message type -> its frames in sending order (the heartbeat's frame depends on the node)
MESSAGE_FRAMES: dict[type, tuple[str, ...]] = {
    BrakeCommand: ("BrakeCommand",),
    EncoderEdge: ("EncoderEdge", EDGE_BATCH_FRAME),
    PressureSample: ("PressureSensor",),
    DrumSpeedSample: ("DrumSpeed",),
    PeriodEnd: ("PeriodClock", "PeriodEnd"),
    Heartbeat: ("HeartbeatPlant", "HeartbeatEcu", "HeartbeatMonitor"),
    EcuEstimates: ("EcuEstimatesA", "EcuEstimatesB"),
    Truth: ("TruthA", "TruthB"),
}
HEARTBEAT_FRAMES = dict(zip(NODES, MESSAGE_FRAMES[Heartbeat], strict=True))
_SPLIT_MESSAGES: dict[type, tuple[str, str]] = {
    PeriodEnd: ("PeriodClock", "PeriodEnd"),
    EcuEstimates: ("EcuEstimatesA", "EcuEstimatesB"),
    Truth: ("TruthA", "TruthB"),
}
_EDGE_SLOTS = sum(1 for n in LAYOUTS[EDGE_BATCH_FRAME].signal_names if n.startswith("count_"))
_EDGE_HEADER_BYTES = 2
_EDGE_SLOT_BYTES = 6


def _bool_fields(cls: type) -> frozenset[str]:
    hints = typing.get_type_hints(cls)
    return frozenset(f.name for f in fields(cls) if hints[f.name] is bool)


def _check_mapping() -> None:
    """Every dataclass field travels in its frames and every payload signal has a field."""
    derived = {"step_lo", "n_edges"}
    for cls, names in MESSAGE_FRAMES.items():
        if cls is EncoderEdge:
            continue
        field_names = {f.name for f in fields(cls)} - ({"node"} if cls is Heartbeat else set())
        for name in names:
            extra = set(LAYOUTS[name].signal_names) - field_names - derived
            if extra:
                raise ValueError(f"DBC frame {name} has signals without a field: {sorted(extra)}")
        covered = set().union(*(LAYOUTS[n].signal_names for n in names))
        if field_names - covered:
            missing = sorted(field_names - covered)
            raise ValueError(f"fields of {cls.__name__} missing from the DBC: {missing}")


_check_mapping()
_BOOLS = {cls: _bool_fields(cls) for cls in MESSAGE_FRAMES}


def _getter(cls: type, layout: FrameLayout) -> tuple[Any, tuple[int, ...]]:
    """The frame's signal values of a message in one call, and the positions of its booleans."""
    names = layout.signal_names
    get = operator.attrgetter(*names) if len(names) > 1 else lambda m: (getattr(m, names[0]),)
    return get, tuple(i for i, n in enumerate(names) if n in _BOOLS[cls])


#: (message type, frame name) -> (getter of the frame's values, positions of booleans)
_GETTERS = {
    (cls, name): _getter(cls, LAYOUTS[name])
    for cls, names in MESSAGE_FRAMES.items()
    if cls is not EncoderEdge
    for name in names
}
_FRAME_MESSAGE = {name: cls for cls, names in MESSAGE_FRAMES.items() for name in names}


def frame_names(items: Iterable[type | str]) -> frozenset[str]:
    """Frame names of message types and/or frame names (e.g. ``[Truth, "HeartbeatEcu"]``)."""
    out: set[str] = set()
    for item in items:
        if isinstance(item, str):
            if item not in LAYOUTS:
                raise ValueError(f"unknown frame {item!r}; frames: {', '.join(LAYOUTS)}")
            out.add(item)
        elif item is SensorFrame:
            out.update(("EncoderEdge", EDGE_BATCH_FRAME, "PressureSensor", "DrumSpeed"))
            out.update(MESSAGE_FRAMES[PeriodEnd])
        elif item in MESSAGE_FRAMES:
            out.update(MESSAGE_FRAMES[item])
        else:
            raise ValueError(f"{item!r} is not a message type carried by the links")
    return frozenset(out)


def message_type(frame_name: str) -> type:
    """The message type a frame carries (``EncoderEdgesFD`` -> EncoderEdge)."""
    return _FRAME_MESSAGE[frame_name]


class FrameEncoder:
    """Sender side: messages to frames, with one alive counter per frame ID.

    ``edge_batching`` selects EncoderEdgesFD frames (CAN FD) for the encoder edges instead
    of one classic EncoderEdge frame per edge.
    """

    def __init__(self, edge_batching: bool = False) -> None:
        self.edge_batching = edge_batching
        self._counters: dict[int, int] = {}

    def reset(self) -> None:
        self._counters.clear()

    def _frame(self, layout: FrameLayout, values: Sequence[float | int]) -> Frame:
        counter = self._counters.get(layout.frame_id, 0)
        data = layout.pack(values, counter)
        self._counters[layout.frame_id] = (counter + 1) % COUNTER_MODULO
        return Frame(layout.frame_id, data)

    def encode(self, msg: Message) -> list[Frame]:
        """The frames of one message (a SensorFrame gives all of its period's frames)."""
        cls = type(msg)
        if cls is EncoderEdge:
            return self.encode_edges((msg,))
        if cls is SensorFrame:
            out = self.encode_edges(msg.edges)
            out += self.encode(msg.pressure)
            out += self.encode(msg.drum_speed)
            out += self.encode(msg.period_end)
            return out
        if cls is Heartbeat:
            if msg.node not in HEARTBEAT_FRAMES:
                raise ValueError(f"heartbeat node {msg.node!r}; expected one of {NODES}")
            names: tuple[str, ...] = (HEARTBEAT_FRAMES[msg.node],)
        elif cls is PeriodEnd:
            clock = LAYOUTS["PeriodClock"]
            step_lo = msg.step & 0xFFFF
            return [
                self._frame(clock, (int(msg.watchdog), msg.t_ticks, step_lo)),
                self._frame(LAYOUTS["PeriodEnd"], (msg.step,)),
            ]
        else:
            names = MESSAGE_FRAMES.get(cls, ())
            if not names:
                raise ValueError(f"{cls.__name__} is not a message type carried by the links")
        out = []
        for name in names:
            layout = LAYOUTS[name]
            get, bools = _GETTERS[cls, name]
            values = list(get(msg))
            for j in bools:
                values[j] = int(values[j])
            out.append(self._frame(layout, values))
        return out

    def encode_edges(self, edges: Sequence[EncoderEdge]) -> list[Frame]:
        """Encoder edges: one classic frame each, or EncoderEdgesFD frames of up to 10."""
        if not self.edge_batching:
            layout = LAYOUTS["EncoderEdge"]
            return [self._frame(layout, (e.count, e.t_ticks)) for e in edges]
        layout = LAYOUTS[EDGE_BATCH_FRAME]
        out = []
        for first in range(0, len(edges), _EDGE_SLOTS):
            batch = edges[first : first + _EDGE_SLOTS]
            values: list[int] = [len(batch)]
            for e in batch:
                values += (e.count, e.t_ticks)
            values += [0] * (2 * (_EDGE_SLOTS - len(batch)))
            counter = self._counters.get(layout.frame_id, 0)
            length = fd_length(_EDGE_HEADER_BYTES + _EDGE_SLOT_BYTES * len(batch))
            full = layout.pack(values, counter)
            data = bytearray(full[:length])
            data[0] = frame_crc(layout.frame_id, data)
            self._counters[layout.frame_id] = (counter + 1) % COUNTER_MODULO
            out.append(Frame(layout.frame_id, bytes(data)))
        return out


class FrameDecoder:
    """Receiver side: frames to messages, with the E2E checks and the accounting.

    Frames of IDs outside ``frame_ids`` (default: every DBC frame) are counted as ignored.
    A frame with a bad CRC, a wrong length or impossible content is counted as corrupt and
    dropped; the alive counter then sorts the rest into in-order, reordered (delivered),
    duplicate (dropped) or resync. ``decode`` never raises on input bytes.
    """

    def __init__(self, frame_ids: Iterable[int] | None = None, stats: LinkStats | None = None):
        ids = set(LAYOUTS_BY_ID) if frame_ids is None else set(frame_ids)
        self.stats = stats if stats is not None else LinkStats()
        # frames that carry no message (the SecOC PDUs and report, docs/security.md) are ignored
        self._layouts = {
            i: LAYOUTS_BY_ID[i]
            for i in ids
            if i in LAYOUTS_BY_ID and LAYOUTS_BY_ID[i].name in _FRAME_MESSAGE
        }
        self._checks: dict[int, AliveCounterCheck] = {i: AliveCounterCheck() for i in self._layouts}
        self._pending: dict[str, list[float | int]] = {}  # first part of split messages
        self._builders = _BUILDERS

    def reset(self) -> None:
        for check in self._checks.values():
            check.reset()
        self._pending.clear()

    def decode(self, frame_id: int, data: bytes) -> list[Message]:
        """The messages completed by this frame (none, one, or several edges)."""
        stats = self.stats
        layout = self._layouts.get(frame_id)
        if layout is None:
            stats.ignored += 1
            return []
        data = bytes(data)
        n = len(data)
        if layout.name == EDGE_BATCH_FRAME:
            if n not in FD_LENGTHS or not _EDGE_HEADER_BYTES + _EDGE_SLOT_BYTES <= n <= 64:
                stats.corrupt += 1
                return []
        elif n != layout.length:
            stats.corrupt += 1
            return []
        if frame_crc(frame_id, data) != data[0]:
            stats.corrupt += 1
            return []
        if n < layout.length:
            counter, values = layout.unpack(data + bytes(layout.length - n))
        else:
            counter, values = layout.unpack(data)
        if layout.name == EDGE_BATCH_FRAME:
            n_edges = int(values[0])
            if n_edges == 0 or _EDGE_HEADER_BYTES + _EDGE_SLOT_BYTES * n_edges > n:
                stats.corrupt += 1
                return []
        verdict, lost = self._checks[frame_id].check(counter, data)
        if verdict is Verdict.DUPLICATE:
            stats.duplicates += 1
            return []
        stats.received += 1
        stats.received_by_frame[layout.name] += 1
        stats.bytes_received += n
        stats.lost += lost
        if lost:
            stats.lost_by_frame[layout.name] += lost
        if verdict is Verdict.REORDERED:
            stats.reordered += 1
        elif verdict is Verdict.RESYNC:
            stats.resyncs += 1
        return self._messages(layout, values)

    def _messages(self, layout: FrameLayout, values: list[float | int]) -> list[Message]:
        name = layout.name
        if name == "EncoderEdge":
            return [EncoderEdge(t_ticks=values[1], count=values[0])]
        if name == EDGE_BATCH_FRAME:
            n_edges = int(values[0])
            return [
                EncoderEdge(t_ticks=values[2 + 2 * k], count=values[1 + 2 * k])
                for k in range(n_edges)
            ]
        cls = _FRAME_MESSAGE[name]
        if cls is Heartbeat:
            node = NODES[MESSAGE_FRAMES[Heartbeat].index(name)]
            return [Heartbeat(node=node, state=values[0], step=values[1])]
        parts = _SPLIT_MESSAGES.get(cls)
        if parts is None:
            return [self._builders[cls](values)]
        first, second = LAYOUTS[parts[0]], LAYOUTS[parts[1]]
        if name == first.name:
            self._pending[name] = values
            return []
        head = self._pending.pop(first.name, None)
        if head is None or not _parts_match(first, head, second, values):
            return []
        return [self._builders[cls](head + values)]


class _Builder:
    """One message type from the values of its frames, in their order (fields by position).

    The field of each position is found once, here, not per frame: a frame's value per
    dataclass field (a later frame's where both carry it, ``step``), booleans as ``bool``.
    """

    __slots__ = ("_bools", "_cls", "_positions")

    def __init__(self, cls: type, layouts: Sequence[FrameLayout]) -> None:
        names = [n for layout in layouts for n in layout.signal_names]
        last = {n: i for i, n in enumerate(names)}
        field_names = [f.name for f in fields(cls)]
        self._cls = cls
        self._positions = tuple(last[f] for f in field_names)
        self._bools = tuple(j for j, f in enumerate(field_names) if f in _BOOLS[cls])

    def __call__(self, values: list[float | int]) -> Message:
        args = [values[i] for i in self._positions]
        for j in self._bools:
            args[j] = bool(args[j])
        return self._cls(*args)


#: message type -> its builder (the types decoded from their DBC signals alone)
_BUILDERS = {
    cls: _Builder(cls, [LAYOUTS[n] for n in names])
    for cls, names in MESSAGE_FRAMES.items()
    if cls not in (EncoderEdge, Heartbeat)
}


def _parts_match(
    first: FrameLayout, head: list[float | int], second: FrameLayout, tail: list[float | int]
) -> bool:
    """Whether the two parts of a split message belong to the same step."""
    step = tail[second.signal_names.index("step")]
    if "step_lo" in first.signal_names:
        return head[first.signal_names.index("step_lo")] == int(step) & 0xFFFF
    return head[first.signal_names.index("step")] == step
