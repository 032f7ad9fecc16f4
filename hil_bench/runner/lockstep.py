"""The lockstep protocol across link faults: one ECU step per plant period, whatever the link does.

In lockstep the plant owns time: the ECU's notion of time is the period index. Each period the
plant puts its sensor frames on the wire (after its link faults) and waits for the ECU's
answer to that period — the command, or the ECU's ``COMMAND_WITHHELD`` heartbeat when its own
link faults withheld the command. When the plant's link faults kept the period's marker from
reaching the ECU (dropped, corrupted, delayed, held back, split by a reorder, bus-off), the
plant announces the period on the heartbeat (:data:`PERIOD_WITHHELD`, step = the period
index): heartbeats are the bench's lifecycle traffic, exempt from link faults, and stand for
the ECU's own timer here. The ECU then runs that period on its clock with what did arrive
(``PeriodInbox.tick``), so its inputs go stale on time and nothing waits for a frame that
cannot come. Whether the marker got through is decided from the frames on the wire alone
(:class:`MarkerShadow`), never from timing, so a run repeats to the last bit.
"""

from __future__ import annotations

from collections.abc import Iterable

from hil_bench.io.frame import Frame
from hil_bench.io.heartbeat import NodeState
from hil_bench.messages import PeriodEnd

#: From the plant, in lockstep: the marker of period ``step`` did not reach the ECU intact —
#: run the period on your clock. (The heartbeat's "my frame for ``step`` was withheld" state,
#: which the ECU sends for its command.)
PERIOD_WITHHELD = NodeState.COMMAND_WITHHELD


class MarkerShadow:
    """The ECU's decoding of the period markers, replayed on the frames the plant put on the wire.

    The receiver rebuilds a marker from its two frames (PeriodClock, PeriodEnd) with the E2E
    checks of the same :class:`~hil_bench.io.codec.FrameDecoder`: running one on the plant's
    side over the same frames in the same order tells exactly which markers the ECU gets.
    """

    def __init__(self) -> None:
        from hil_bench.io.codec import LAYOUTS, FrameDecoder

        ids = {LAYOUTS[n].frame_id for n in ("PeriodClock", "PeriodEnd")}
        self._ids = frozenset(ids)
        self._decoder = FrameDecoder(ids)

    def delivered(self, wire: Iterable[Frame]) -> set[int]:
        """Steps of the markers these frames (in wire order) complete at the receiver."""
        steps: set[int] = set()
        for frame_id, data in wire:
            if frame_id in self._ids:
                for msg in self._decoder.decode(frame_id, data):
                    if isinstance(msg, PeriodEnd):
                        steps.add(msg.step)
        return steps
