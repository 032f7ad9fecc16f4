"""From the flags of each step to what the ECU should do: hold times, freeze, reset, fallback.

- a flag stays *active* for ``hold_s`` after it was last raised;
- the XBS observers are frozen while an encoder anomaly (anything but edges lost on the link,
  whose counts are right) or a fault of their other inputs (u = Ṗ_b, v_x, v̇_x, their timing)
  is active; a freeze of at least ``observer_reset_after_s`` re-initialises them when it ends;
- the ABS falls back to its safe pressure for ``fallback_hold_s`` after a fault that leaves it
  without a trustworthy wheel motion, drum speed or loop timing, or after ``encoder_burst``
  encoder anomalies within ``hold_s``.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

from hil_bench.ecu.diagnostics.config import DiagnosticsConfig
from hil_bench.faults.flags import FLAG_BITS as F
from hil_bench.faults.flags import FaultFlag

_EPS_S = 1e-9  # time comparisons: plant times are sums of float periods

#: the ABS cannot regulate without a trustworthy wheel motion, drum speed and loop timing
FALLBACK = (
    F.ENCODER_DROPOUT | F.EDGE_JITTER | F.STALE_INPUT | F.CLOCK_JUMP | F.DRUM_SPEED_DROPOUT
    | F.DRUM_SPEED_IMPLAUSIBLE | F.LINK_DELAY
)  # fmt: skip
#: while the drum stand-in drives v_x the drum-speed sample is unused: its implausibility is none
#: of the loop's business (:mod:`.drum_standin`)
FALLBACK_DRUM_STOOD_IN = FALLBACK & ~F.DRUM_SPEED_IMPLAUSIBLE
#: inputs of the XBS observers besides the encoder: u = Ṗ_b, v_x, v̇_x, and their timing
OBSERVER_INPUTS = (
    F.PRESSURE_IMPLAUSIBLE | F.PRESSURE_DROPOUT | F.DRUM_SPEED_IMPLAUSIBLE
    | F.DRUM_SPEED_DROPOUT | F.STALE_INPUT | F.CLOCK_JUMP | F.LINK_DELAY
)  # fmt: skip
#: encoder trouble that makes the wheel's motion untrustworthy (lost edges keep their counts)
ENCODER_TROUBLE = F.ENCODER & ~F.EDGE_GAP


@dataclass(frozen=True)
class Degradation:
    """What the ECU should do about what it saw (recommendations; the ECU acts on them)."""

    #: hold the XBS observers' states and adaptation: z1, u or v_x is unreliable (level)
    freeze_observers: bool = False
    #: re-initialise the XBS observers: a long freeze has just ended (pulse)
    reset_observers: bool = False
    #: leave closed-loop regulation for the safe pressure strategy (level)
    abs_fallback: bool = False


#: every Degradation there is, by (freeze, reset, fallback): built once, shared (frozen)
_DEGRADATIONS = {
    (f, r, a): Degradation(f, r, a) for f in (False, True) for r in (False, True)
    for a in (False, True)
}  # fmt: skip


class Diagnosis:
    """One step's diagnosis. The flags are kept as plain ints (``flag_bits``, ``active_bits``:
    what the ECU's hot path reads); ``flags`` and ``active`` give them as :class:`FaultFlag`."""

    __slots__ = ("active_bits", "degraded", "flag_bits")

    def __init__(self, flag_bits: int, active_bits: int, degraded: Degradation) -> None:
        self.flag_bits = flag_bits  #: raised in this step (what a FaultLog reads)
        self.active_bits = active_bits  #: raised within the last ``hold_s``
        self.degraded = degraded

    @property
    def flags(self) -> FaultFlag:
        return FaultFlag(self.flag_bits)

    @property
    def active(self) -> FaultFlag:
        return FaultFlag(self.active_bits)

    def __repr__(self) -> str:
        return f"Diagnosis(flags={self.flags!r}, active={self.active!r}, {self.degraded!r})"


#: the diagnosis of a step with nothing raised, held or pending (shared: never mutated)
_ALL_CLEAR = Diagnosis(0, 0, _DEGRADATIONS[False, False, False])


class DegradationPolicy:
    """Hold times and the degradation they imply (module docstring)."""

    def __init__(self, cfg: DiagnosticsConfig) -> None:
        self.cfg = cfg
        self._hold = cfg.hold_s - _EPS_S
        self._fallback_hold = cfg.fallback_hold_s - _EPS_S
        self._reset_after = cfg.observer_reset_after_s - _EPS_S
        self.reset()

    def reset(self) -> None:
        self._raised: dict[int, float] = {}  # flag bit -> last time raised (expired: removed)
        self._anomalies: deque[float] = deque()  # times of recent encoder anomalies
        self._fallback_s = -math.inf
        self._freeze_since: float | None = None

    def held(self, t_s: float) -> int:
        """The flags raised within ``hold_s`` before ``t_s``."""
        raised = self._raised
        if not raised:
            return 0  # nothing raised recently: the common case
        held = 0
        for bit, t_raised in raised.items():
            if t_s - t_raised < self._hold:
                held |= bit
        return held

    def step(self, t_s: float, flags: int, anomaly: bool, drum_stood_in: bool = False) -> Diagnosis:
        """Raise ``flags`` at ``t_s``; ``anomaly``: the encoder stream broke in this step;
        ``drum_stood_in``: the loop's v_x comes from the momentum balance, not the drum-speed
        sample (:mod:`.drum_standin`), so an implausible sample needs no fallback."""
        raised = self._raised
        quiet = not (flags or anomaly or raised or self._anomalies)
        if quiet and self._freeze_since is None and t_s - self._fallback_s >= self._fallback_hold:
            return _ALL_CLEAR  # nothing raised, held or pending: the common case
        bits = flags
        while bits:
            bit = bits & -bits  # lowest set bit
            raised[bit] = t_s
            bits ^= bit
        held = 0
        for bit, t_raised in list(raised.items()):
            if t_s - t_raised < self._hold:
                held |= bit
            elif t_raised <= t_s:  # expired for good (plant time only goes forward here)
                del raised[bit]
        anomalies = self._anomalies
        if anomaly:
            anomalies.append(t_s)
        while anomalies and t_s - anomalies[0] >= self._hold:
            anomalies.popleft()
        fallback_bits = FALLBACK_DRUM_STOOD_IN if drum_stood_in else FALLBACK
        if flags & fallback_bits or len(anomalies) >= self.cfg.encoder_burst:
            self._fallback_s = t_s
        freeze = bool(held & ENCODER_TROUBLE) or bool(anomalies) or bool(held & OBSERVER_INPUTS)
        reset = False
        if freeze and self._freeze_since is None:
            self._freeze_since = t_s
        elif not freeze and self._freeze_since is not None:
            reset = t_s - self._freeze_since >= self._reset_after
            self._freeze_since = None
        fallback = t_s - self._fallback_s < self._fallback_hold
        return Diagnosis(flags, held, _DEGRADATIONS[freeze, reset, fallback])
