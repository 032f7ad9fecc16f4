"""The plant-side sensor fault injector: encoder, pressure and drum-speed faults on sensor frames.

:class:`SensorFaultInjector` transforms each control period's :class:`SensorFrame` between the
plant's sensor models and the link. It keeps the frames lossless on the wire: timestamps stay
whole capture-timer ticks, counters wrap at ``2**EDGE_COUNT_BITS``, and injected sample values
are clipped to the sensor's range (when given) and rounded to the DBC resolution like the
sensor models round (``round(v / res) * res``). Outside every fault's window a frame passes
unchanged, bit for bit.

The counter model is in :mod:`hil_bench.faults.encoder_faults`: the injector keeps the
faulty sensor's own edge counter, which follows the plant's counter except where an edge was
suppressed (no step), inserted (+1) or counted backwards (−1), so the offsets persist as they
would on real hardware.
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Sequence
from dataclasses import replace

from hil_bench.clock import EDGE_COUNT_MODULUS as _COUNT_MOD
from hil_bench.clock import TIMER_MODULUS as _TIMER_MOD
from hil_bench.clock import TickUnwrapper, signed_diff
from hil_bench.faults.encoder_faults import (
    BrokenTooth,
    DirectionGlitch,
    EdgeJitter,
    EdgeRemoval,
    EncoderDropout,
    EncoderFault,
    ExtraEdges,
    MissingEdges,
)
from hil_bench.faults.sample_faults import (
    SampleFault,
    SensorBias,
    SensorDrift,
    SensorDropout,
    SensorNoise,
    SensorStuck,
)
from hil_bench.faults.spec import FaultSpec, check_params, fault_rng
from hil_bench.messages import (
    DRUM_SPEED_RESOLUTION_MPS,
    EDGE_COUNT_BITS,
    PRESSURE_RESOLUTION_BAR,
    TIMER_BITS,
    DrumSpeedSample,
    EncoderEdge,
    PressureSample,
    SensorFrame,
)

ENCODER_FAULTS: dict[str, type[EncoderFault]] = {
    "missing_edges": MissingEdges,
    "extra_edges": ExtraEdges,
    "edge_jitter": EdgeJitter,
    "encoder_dropout": EncoderDropout,
    "broken_tooth": BrokenTooth,
    "direction_glitch": DirectionGlitch,
}
SAMPLE_FAULTS: dict[str, type[SampleFault]] = {
    "sensor_noise": SensorNoise,
    "sensor_bias": SensorBias,
    "sensor_drift": SensorDrift,
    "sensor_stuck": SensorStuck,
    "sensor_dropout": SensorDropout,
}


class SensorFaultInjector:
    """The sensor faults of one run, as a pure seeded step object.

    ``specs`` may hold faults of every family: only encoder and sensor kinds are used. Each
    fault draws from its own generator, seeded from ``(seed, position in specs)``.
    ``teeth`` and ``edges_per_tooth`` (1: rising edges, 2: both) locate a broken tooth;
    ``control_period_s`` bounds the first period's window for glitch edges. ``*_range``
    are the sensors' measuring ranges (readings saturate there), None for no limit.
    """

    def __init__(
        self,
        specs: Sequence[FaultSpec],
        timer_tick_s: float,
        seed: int,
        *,
        teeth: int,
        control_period_s: float,
        edges_per_tooth: int = 1,
        pressure_range_bar: tuple[float, float] | None = None,
        drum_speed_range_mps: tuple[float, float] | None = None,
    ) -> None:
        if teeth < 1 or edges_per_tooth not in (1, 2):
            raise ValueError(f"teeth >= 1 and edges_per_tooth 1|2, got {teeth}, {edges_per_tooth}")
        if not (timer_tick_s > 0 and control_period_s > 0):
            raise ValueError("timer_tick_s and control_period_s must be > 0")
        kinds = ENCODER_FAULTS | SAMPLE_FAULTS
        self._specs = [(i, s) for i, s in enumerate(specs) if s.kind in kinds]
        for _, spec in self._specs:
            check_params(spec, kinds[spec.kind].PARAMS)
        self.timer_tick_s = timer_tick_s
        self.control_period_s = control_period_s
        self.teeth = teeth
        self.edges_per_tooth = edges_per_tooth
        self._seed = seed
        self._ranges = {"pressure": pressure_range_bar, "drum_speed": drum_speed_range_mps}
        self.reset()

    def reset(self) -> None:
        enc: list[EncoderFault] = []
        samples: list[SampleFault] = []
        for i, s in self._specs:
            rng = fault_rng(self._seed, i)
            if s.kind in ENCODER_FAULTS:
                enc.append(ENCODER_FAULTS[s.kind](s, rng, self.teeth, self.edges_per_tooth))
            else:
                samples.append(SAMPLE_FAULTS[s.kind](s, rng))
        self._removals = [f for f in enc if isinstance(f, EdgeRemoval)]
        self._extras = [f for f in enc if isinstance(f, ExtraEdges)]
        self._directions = [f for f in enc if isinstance(f, DirectionGlitch)]
        self._jitters = [f for f in enc if isinstance(f, EdgeJitter)]
        self._encoder = bool(enc)
        samples.sort(key=lambda f: f.ORDER)  # stable: list order within a kind
        self._chains = {
            name: [f for f in samples if f.sensor == name] for name in ("pressure", "drum_speed")
        }
        self._t_prev_s: float | None = None
        self._physical: int | None = None  # plant counter after the last physical edge
        self._output: int | None = None  # faulty sensor's counter (unwrapped)
        self._last_tick: int | None = None  # timestamp of the last edge delivered
        self._index = TickUnwrapper(EDGE_COUNT_BITS)

    def apply(self, frame: SensorFrame, t_s: float) -> SensorFrame:
        """The frame as the faulty sensors deliver it; ``t_s`` is the plant time at the
        period's end (the instant of ``frame.period_end.t_ticks``)."""
        # the frame covers one period: glitches come from its part after the previous frame
        t0_s = t_s - self.control_period_s
        if self._t_prev_s is not None:
            t0_s = max(t0_s, self._t_prev_s)
        self._t_prev_s = t_s
        pe = frame.period_end.t_ticks
        edges = self._edges(frame.edges, pe, t0_s, t_s) if self._encoder else frame.edges
        pressure = self._sample(frame.pressure, "pressure", pe, t_s)
        drum = self._sample(frame.drum_speed, "drum_speed", pe, t_s)
        if edges is frame.edges and pressure is frame.pressure and drum is frame.drum_speed:
            return frame
        return SensorFrame(edges, pressure, drum, frame.period_end)

    # -- encoder -------------------------------------------------------------------------

    def _edges(
        self, edges: tuple[EncoderEdge, ...], pe: int, t0_s: float, t_s: float
    ) -> tuple[EncoderEdge, ...]:
        tick = self.timer_tick_s
        physical = []
        for e in edges:
            rel = signed_diff(e.t_ticks, pe, TIMER_BITS)  # ticks before the period's end
            physical.append((t_s + rel * tick, rel, e.count))
        glitches = []
        for f in self._extras:
            for tg in f.insert(t0_s, t_s):
                glitches.append((tg, math.floor((tg - t_s) / tick), None))
        merged = heapq.merge(physical, sorted(glitches), key=lambda ev: ev[0])
        out: list[list] = []  # [rel_ticks, t_s, count]
        for t, rel, count in merged:
            if count is not None:
                step = self._step_physical(count)
                index = self._index(count)
                if any([f.removes(t, index) for f in self._removals]):
                    continue  # never produced: the counter does not step
            else:
                if self._output is None:
                    self._output = self._physical if self._physical is not None else 0
                step = 1
            if any([f.reverses(t) for f in self._directions]):
                step = -step
            self._output += step
            out.append([rel, t, self._output % _COUNT_MOD])
        self._jitter(out, pe)
        if out:
            self._last_tick = (pe + out[-1][0]) % _TIMER_MOD
        result = tuple(EncoderEdge((pe + rel) % _TIMER_MOD, c) for rel, _, c in out)
        return edges if result == edges else result

    def _step_physical(self, count: int) -> int:
        """Advance the plant counter to ``count``; the physical step (1 for a clean stream)."""
        step = 1 if self._physical is None else signed_diff(count, self._physical, EDGE_COUNT_BITS)
        self._physical = count
        if self._output is None:
            self._output = count - step  # the counter before this edge
        return step

    def _jitter(self, out: list[list], pe: int) -> None:
        if not self._jitters or not out:
            return
        shifts = [sum(f.shift_s(t) for f in self._jitters) for _, t, _ in out]
        if not any(shifts):
            return
        lo = -math.inf
        if self._last_tick is not None:
            lo = signed_diff(self._last_tick, pe, TIMER_BITS)
        # the counter steps at the shifted instants: times re-sorted, counts keep their order
        moved = sorted(
            rel + round(s / self.timer_tick_s) for (rel, _, _), s in zip(out, shifts, strict=True)
        )
        for ev, rel in zip(out, moved, strict=True):
            ev[0] = int(min(max(rel, lo), 0))

    # -- samples -------------------------------------------------------------------------

    def _sample(
        self, sample: PressureSample | DrumSpeedSample, name: str, pe: int, t_s: float
    ) -> PressureSample | DrumSpeedSample:
        chain = self._chains[name]
        if not chain:
            return sample
        t = t_s + signed_diff(sample.t_ticks, pe, TIMER_BITS) * self.timer_tick_s
        if not any(f.spec.active(t) for f in chain):
            return sample
        attr, res = (
            ("pressure_bar", PRESSURE_RESOLUTION_BAR)
            if name == "pressure"
            else ("speed_mps", DRUM_SPEED_RESOLUTION_MPS)
        )
        value, valid = getattr(sample, attr), sample.valid
        for f in chain:
            value, valid = f.apply(value, valid, t)
        limits = self._ranges[name]
        if limits is not None and math.isfinite(value):
            value = min(max(value, limits[0]), limits[1])
        if math.isfinite(value / res):
            value = round(value / res) * res  # the sensor's quantisation (lossless frames)
        return replace(sample, **{attr: value, "valid": valid})
