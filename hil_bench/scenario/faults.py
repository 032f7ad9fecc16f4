"""The ``faults:`` list of a scenario (DESIGN §7): one model per fault kind.

Every fault is active from ``start_s`` to ``end_s`` (plant time; ``end_s`` omitted = until the
end of the run). A sensor fault's ``std`` / ``bias`` / ``rate_per_s`` are in the unit of the
sensor it acts on: bar for ``pressure``, m/s for ``drum_speed``. Unknown kinds and unknown
parameters are errors. The list is a tagged union on ``kind``.
"""

from __future__ import annotations

from typing import Annotated, ClassVar, Literal, Union

from pydantic import Field, model_validator

from hil_bench.scenario.base import Float, Int, Section, invalid, number, show
from hil_bench.scenario.limits import (
    DRUM_SPEED_FIELD_MAX_MPS,
    MAX_DURATION_S,
    MAX_EDGES_PER_PERIOD,
    PRESSURE_FIELD_MAX_BAR,
)

Probability = Annotated[Float, Field(ge=0.0, le=1.0, description="probability per edge or frame")]
SensorName = Literal["pressure", "drum_speed"]
#: Unit of a sensor fault's magnitude, by sensor.
SENSOR_UNITS = {"pressure": "bar", "drum_speed": "m/s"}
SENSOR_UNIT = "bar (pressure) or m/s (drum_speed)"
#: Full scale of each sensor: what its frame field holds (a reading saturates there).
SENSOR_FULL_SCALE = {"pressure": PRESSURE_FIELD_MAX_BAR, "drum_speed": DRUM_SPEED_FIELD_MAX_MPS}


class Fault(Section):
    """Common keys of every fault."""

    family: ClassVar[str]
    kind: str
    start_s: Float = Field(ge=0.0, description="plant time the fault starts")
    end_s: Float | None = Field(
        default=None, description="plant time the fault ends (null: until the end of the run)"
    )

    @model_validator(mode="after")
    def _end_after_start(self) -> Fault:
        if self.end_s is not None and self.end_s <= self.start_s:
            raise invalid(f"a time > start_s ({self.start_s} s)", show(self.end_s), at=("end_s",))
        return self


# --- encoder -------------------------------------------------------------------------------


class MissingEdges(Fault):
    """Each encoder edge is dropped with the given probability."""

    family = "encoder"
    kind: Literal["missing_edges"]
    probability: Probability


class ExtraEdges(Fault):
    """Spurious glitch edges are inserted at random instants (a Poisson process)."""

    family = "encoder"
    kind: Literal["extra_edges"]
    rate_hz: Float = Field(
        gt=0.0, le=100_000.0, description="mean rate of the extra edges (EMI: up to 100 kHz)"
    )


class EdgeJitter(Fault):
    """Each edge instant is shifted by Gaussian jitter N(0, std_s²)."""

    family = "encoder"
    kind: Literal["edge_jitter"]
    std_s: Float = Field(
        ge=0.0, le=1.0e-3, description="standard deviation of the timestamp jitter (≤ 1 ms)"
    )


class EncoderDropout(Fault):
    """No encoder edges at all (cable break)."""

    family = "encoder"
    kind: Literal["encoder_dropout"]


class BrokenTooth(Fault):
    """One tooth produces no edge: one edge missing every revolution."""

    family = "encoder"
    kind: Literal["broken_tooth"]
    tooth: Int = Field(ge=0, description="index of the broken tooth, 0 … teeth − 1")


class DirectionGlitch(Fault):
    """The edge counter counts the given number of edges backwards, once, at ``start_s``."""

    family = "encoder"
    kind: Literal["direction_glitch"]
    edges: Int = Field(
        ge=1,
        le=MAX_EDGES_PER_PERIOD,
        description="number of edges counted in the wrong direction (less than half the "
        "16-bit counter)",
    )


# --- pressure and drum-speed sensors -------------------------------------------------------


class _SensorFault(Fault):
    """A fault on one sensor; its magnitudes are bounded by the sensor's full scale."""

    #: magnitude keys of the kind → the multiple of the full scale they may reach (per s: drift)
    magnitudes: ClassVar[tuple[str, ...]] = ()

    @model_validator(mode="after")
    def _within_full_scale(self) -> _SensorFault:
        full = SENSOR_FULL_SCALE[self.sensor]  # type: ignore[attr-defined]
        unit = SENSOR_UNITS[self.sensor]  # type: ignore[attr-defined]
        for key in self.magnitudes:
            value = getattr(self, key)
            if abs(value) > full:
                raise invalid(
                    f"|{key}| ≤ {number(full)} {unit} (the {self.sensor} sensor's full scale, "  # type: ignore[attr-defined]
                    "its frame field)",
                    show(value),
                    at=(key,),
                )
        return self


class SensorNoise(_SensorFault):
    """A burst of extra Gaussian noise on a sensor."""

    family = "sensor"
    kind: Literal["sensor_noise"]
    sensor: SensorName
    magnitudes = ("std",)
    std: Float = Field(
        ge=0.0, description="noise standard deviation", json_schema_extra={"unit": SENSOR_UNIT}
    )


class SensorBias(_SensorFault):
    """A constant offset added to a sensor's reading (the reading saturates at its full scale)."""

    family = "sensor"
    kind: Literal["sensor_bias"]
    sensor: SensorName
    magnitudes = ("bias",)
    bias: Float = Field(description="offset", json_schema_extra={"unit": SENSOR_UNIT})


class SensorDrift(_SensorFault):
    """An offset growing linearly from zero at ``start_s`` (saturating at the full scale)."""

    family = "sensor"
    kind: Literal["sensor_drift"]
    sensor: SensorName
    magnitudes = ("rate_per_s",)
    rate_per_s: Float = Field(
        description="drift rate", json_schema_extra={"unit": SENSOR_UNIT + " per s"}
    )


class SensorStuck(Fault):
    """The reading freezes at its first sample in the fault window."""

    family = "sensor"
    kind: Literal["sensor_stuck"]
    sensor: SensorName


class SensorDropout(Fault):
    """The sensor reports no value (its frames are marked invalid)."""

    family = "sensor"
    kind: Literal["sensor_dropout"]
    sensor: SensorName


# --- links ---------------------------------------------------------------------------------


class FrameLoss(Fault):
    """Each frame is lost with the given probability."""

    family = "link"
    kind: Literal["frame_loss"]
    probability: Probability


class FrameBurstLoss(Fault):
    """Bursts of consecutive lost frames, at a regular interval."""

    family = "link"
    kind: Literal["frame_burst_loss"]
    burst_frames: Int = Field(ge=1, le=1_000_000, description="consecutive frames lost per burst")
    every_s: Float = Field(
        ge=1.0e-4,
        le=MAX_DURATION_S,
        description="interval between the starts of two bursts (at least the shortest control "
        "period)",
    )


class FrameDelay(Fault):
    """Frames are delivered late: ``delay_s`` plus a uniform spread of ± ``jitter_s`` (≥ 0)."""

    family = "link"
    kind: Literal["frame_delay"]
    delay_s: Float = Field(ge=0.0, le=1.0, description="added delay (≤ 1 s)")
    jitter_s: Float = Field(
        default=0.0,
        ge=0.0,
        le=1.0,
        description="half-width of the uniform spread of the delay (≤ 1 s)",
    )


class FrameDuplicate(Fault):
    """Each frame is delivered twice with the given probability."""

    family = "link"
    kind: Literal["frame_duplicate"]
    probability: Probability


class FrameReorder(Fault):
    """Each frame is held back behind the next one with the given probability."""

    family = "link"
    kind: Literal["frame_reorder"]
    probability: Probability


class FrameCorrupt(Fault):
    """Each frame gets a flipped payload bit with the given probability (checksum catches it)."""

    family = "link"
    kind: Literal["frame_corrupt"]
    probability: Probability


class BusOff(Fault):
    """No frame passes while the fault is active (bus-off); the bus recovers at ``end_s``."""

    family = "link"
    kind: Literal["bus_off"]


# --- processes -----------------------------------------------------------------------------


class ProcessRestart(Fault):
    """A process is killed at ``start_s`` and restarted (at ``end_s`` if given, else at once)."""

    family = "process"
    kind: Literal["process_restart"]
    process: Literal["plant", "ecu"]


#: Every fault model, in catalogue order.
FAULT_MODELS: tuple[type[Fault], ...] = (
    MissingEdges,
    ExtraEdges,
    EdgeJitter,
    EncoderDropout,
    BrokenTooth,
    DirectionGlitch,
    SensorNoise,
    SensorBias,
    SensorDrift,
    SensorStuck,
    SensorDropout,
    FrameLoss,
    FrameBurstLoss,
    FrameDelay,
    FrameDuplicate,
    FrameReorder,
    FrameCorrupt,
    BusOff,
    ProcessRestart,
)


def fault_kind(model: type[Fault]) -> str:
    """The ``kind`` value of a fault model."""
    (kind,) = model.model_fields["kind"].annotation.__args__  # type: ignore[union-attr]
    return str(kind)


#: kind → fault model.
FAULT_KINDS: dict[str, type[Fault]] = {fault_kind(m): m for m in FAULT_MODELS}

#: One entry of ``faults:``: the model is chosen by ``kind``.
AnyFault = Annotated[Union[FAULT_MODELS], Field(discriminator="kind")]  # noqa: UP007
