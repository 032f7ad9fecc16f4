"""The ECU's fault flags (``EcuEstimates.fault_flags``) and which flags detect which fault kind."""

from __future__ import annotations

from enum import IntFlag
from types import SimpleNamespace


class FaultFlag(IntFlag):
    """What the ECU's diagnostics saw in one control step (see ``docs/faults.md``)."""

    NONE = 0
    EDGE_GAP = 1 << 0  #: count jump > 1, or an interval longer than the dynamics allow
    EXTRA_EDGE = (
        1 << 1
    )  #: an interval shorter than the dynamics allow, or a count that did not step
    EDGE_JITTER = 1 << 2  #: third difference of edge times beyond encoder errors + physics
    ENCODER_DROPOUT = 1 << 3  #: no edge although the wheel cannot have stopped turning
    DIRECTION_GLITCH = 1 << 4  #: the edge counter stepped backwards
    PRESSURE_IMPLAUSIBLE = 1 << 5  #: range, rate, residual to the actuator model, noise, stuck
    DRUM_SPEED_IMPLAUSIBLE = 1 << 6  #: range, rate, wheel/drum consistency, noise, stuck
    PRESSURE_DROPOUT = 1 << 7  #: the pressure sensor reports no value (invalid sample)
    DRUM_SPEED_DROPOUT = 1 << 8  #: the drum-speed sensor reports no value
    LINK_LOSS = 1 << 9  #: the link counted lost frames
    LINK_CORRUPT = 1 << 10  #: the link counted frames failing the E2E checksum
    LINK_DUPLICATE = 1 << 11  #: the link counted duplicated frames (or an edge came twice)
    LINK_REORDER = 1 << 12  #: the link counted reordered frames (or an edge came out of order)
    LINK_DELAY = 1 << 13  #: samples older than the delay limit, or the link counted late frames
    STALE_INPUT = 1 << 14  #: no sensor sample for longer than the stale limit
    PLANT_WATCHDOG = 1 << 15  #: the plant reports it holds its safe pressure (commands stale)
    CLOCK_JUMP = 1 << 16  #: plant time went backwards or edges lie in the future (a restart)
    #: the plant reports commands it rejected (MAC or freshness; its SecurityStatus frame)
    COMMAND_REJECTED = 1 << 17
    #: the drum speed leaves the wheel's momentum balance (a slow drift or a bias): reported;
    #: the ABS keeps regulating (the fallback costs more than the drift, docs/faults.md)
    DRUM_SPEED_DRIFT = 1 << 18

    SENSOR_DROPOUT = PRESSURE_DROPOUT | DRUM_SPEED_DROPOUT
    ENCODER = EDGE_GAP | EXTRA_EDGE | EDGE_JITTER | ENCODER_DROPOUT | DIRECTION_GLITCH
    LINK = LINK_LOSS | LINK_CORRUPT | LINK_DUPLICATE | LINK_REORDER | LINK_DELAY


#: the flag bits as plain ints, for per-period code (IntFlag arithmetic costs ~1 µs an operation)
FLAG_BITS = SimpleNamespace(**{name: int(flag) for name, flag in FaultFlag.__members__.items()})

_F = FaultFlag
_SENSOR_FLAGS = {
    "pressure": (_F.PRESSURE_IMPLAUSIBLE, _F.PRESSURE_DROPOUT),
    "drum_speed": (_F.DRUM_SPEED_IMPLAUSIBLE | _F.DRUM_SPEED_DRIFT, _F.DRUM_SPEED_DROPOUT),
}
_KIND_FLAGS: dict[str, FaultFlag] = {
    "missing_edges": _F.EDGE_GAP,
    "extra_edges": _F.EXTRA_EDGE,
    # a large timestamp shift looks like a short interval followed by a long one
    "edge_jitter": _F.EDGE_JITTER | _F.EXTRA_EDGE | _F.EDGE_GAP,
    "encoder_dropout": _F.ENCODER_DROPOUT | _F.EDGE_GAP,
    "broken_tooth": _F.EDGE_GAP,
    "direction_glitch": _F.DIRECTION_GLITCH,
    "frame_loss": _F.LINK_LOSS,
    "frame_burst_loss": _F.LINK_LOSS,
    "frame_delay": _F.LINK_DELAY | _F.STALE_INPUT,
    "frame_duplicate": _F.LINK_DUPLICATE,
    "frame_reorder": _F.LINK_REORDER,
    "frame_corrupt": _F.LINK_CORRUPT,
    "bus_off": _F.LINK_LOSS | _F.STALE_INPUT,
    # a restarted plant: time jumps back and inputs go stale; a restarted ECU: the plant's watchdog
    "process_restart": _F.CLOCK_JUMP | _F.STALE_INPUT | _F.PLANT_WATCHDOG | _F.LINK_LOSS,
}


def detector_mask(kind: str, params: dict | None = None) -> FaultFlag:
    """The flags that count as a detection of a fault of ``kind`` (with its ``params``)."""
    if kind.startswith("sensor_"):
        implausible, dropout = _SENSOR_FLAGS[(params or {})["sensor"]]
        return dropout if kind == "sensor_dropout" else implausible
    return _KIND_FLAGS[kind]
