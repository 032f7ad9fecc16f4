"""Heartbeat: each process's liveness and lifecycle state, one frame per node.

Kept here (not in :mod:`hil_bench.messages`) because it describes the processes on the link,
not the rig; the lifecycle states are those of ros2_control's hardware components, plus an
error state.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum

#: The nodes that send a heartbeat; each has its own frame (one sender per CAN ID).
NODES = ("plant", "ecu", "monitor")


class NodeState(IntEnum):
    """Lifecycle state carried in the heartbeat (4-bit field)."""

    UNCONFIGURED = 0
    INACTIVE = 1
    ACTIVE = 2
    FINALIZED = 3
    ERROR = 4
    #: lockstep only: the ECU computed period ``step`` but its command did not go on the wire
    #: intact (an injected link fault dropped, held or corrupted it) — the plant goes on at once
    COMMAND_WITHHELD = 5


@dataclass(frozen=True, slots=True)
class Heartbeat:
    """A node's periodic "I am alive" frame."""

    node: str  #: one of NODES
    state: int  #: a NodeState value
    step: int  #: last control period the node completed (0 before the first)
