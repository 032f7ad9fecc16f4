"""One CAN frame as the links move it: an 11-bit ID and its data bytes."""

from __future__ import annotations

from typing import NamedTuple

#: The control path's frames by direction (DBC names): what the plant's sensors send each
#: period (the Zenoh ``sensors`` lane, the soak's frame accounting) and the ECU's command.
SENSOR_FRAMES = (
    "EncoderEdge",
    "EncoderEdgesFD",
    "PressureSensor",
    "DrumSpeed",
    "PeriodClock",
    "PeriodEnd",
    "SecurityStatus",  # the plant's SecOC report, sent only when authenticating
)
#: The ECU's control frames to the plant; the SecOC PDUs (docs/security.md) only when
#: authenticating — the heartbeat's PDU too, so that each Zenoh lane keeps one sender.
COMMAND_FRAMES = ("BrakeCommand", "BrakeCommandMac", "HeartbeatEcuMac")

#: Data lengths a CAN FD frame can have (ISO 11898-1:2015 DLC table).
FD_LENGTHS = (0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64)


class Frame(NamedTuple):
    """One frame on the wire."""

    frame_id: int
    data: bytes


def fd_length(n_bytes: int) -> int:
    """The smallest CAN FD data length holding ``n_bytes``."""
    for length in FD_LENGTHS:
        if length >= n_bytes:
            return length
    raise ValueError(f"{n_bytes} bytes do not fit in a CAN FD frame (max 64)")
