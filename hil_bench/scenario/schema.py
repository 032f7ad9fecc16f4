"""The scenario schema (DESIGN §6): one pydantic model per mapping of the file.

Units are in the key names (``_s``, ``_mps``, ``_bar``, ...). Every rig key is required here:
the loader fills whatever the file leaves out from ``rig.preset`` before validation, so a
validated :class:`Scenario` holds every value the plant uses. ``docs/scenarios.md`` is
generated from these models (``python -m hil_bench.scenario.docs``).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import (
    AfterValidator,
    BeforeValidator,
    Field,
    PrivateAttr,
    create_model,
    model_validator,
)

from hil_bench.plant.tyre import ROAD_PRESETS, BurckhardtParams, RoadSchedule
from hil_bench.scenario.base import (
    Bool,
    Float,
    Int,
    Section,
    Str,
    invalid,
    number,
    one_of,
    plain,
    point_shape,
    show,
    shown_with_kind,
    time_series,
)
from hil_bench.scenario.faults import AnyFault, BrokenTooth, ExtraEdges
from hil_bench.scenario.limits import (
    COMMAND_FIELD_MAX_BAR,
    DRUM_SPEED_FIELD_MAX_MPS,
    MAX_CONTROL_RATE_HZ,
    MAX_DURATION_S,
    MAX_EDGES_PER_PERIOD,
    MAX_SEED,
    MAX_SUBSTEPS_PER_PERIOD,
    MAX_SUBSTEPS_RUN,
    MAX_TRACE_BYTES,
    MIN_CONTROL_RATE_HZ,
    PRESSURE_FIELD_MAX_BAR,
    SLIP_SPEED_FLOOR_MPS,
    TRACE_COLUMNS,
    edge_rate_hz,
    n_periods,
    substeps_per_period,
    trace_bytes,
)

#: Names accepted by ``road.surface`` (the plant's Burckhardt presets).
SURFACES: tuple[str, ...] = tuple(ROAD_PRESETS)
SurfaceName = Literal[SURFACES]  # type: ignore[valid-type]

#: Rig preset used when ``rig.preset`` is not given.
DEFAULT_RIG_PRESET = "tudelft"
CONTROLLER_TYPES = ("five_phase", "xbs_hybrid", "slip_truth", "pressure_profile", "none")

# --- rig -----------------------------------------------------------------------------------


class Wheel(Section):
    """The braked wheel."""

    inertia_kgm2: Float = Field(
        ge=0.05,
        le=100.0,
        description="I: wheel, hub and brake disc inertia (a car wheel ≈ 1, a truck wheel ≈ 20)",
    )
    radius_m: Float = Field(
        ge=0.1, le=1.0, description="R: effective rolling radius (car ≈ 0.3, truck ≈ 0.5)"
    )
    vertical_load_n: Float = Field(
        ge=100.0,
        le=100_000.0,
        description="F_z: load pressing the tyre on the drum (10 kg to 10 t on one wheel)",
    )


class Drum(Section):
    """The drum, the rig's road: a flywheel or a motor-driven speed reference."""

    mode: Literal["inertial", "speed_profile"] = Field(
        description="inertial: a flywheel, M_eq dv_x/dt = F_x; speed_profile: v_x(t) imposed"
    )
    equivalent_mass_kg: Float = Field(
        ge=10.0,
        le=100_000.0,
        description="M_eq: drum inertia as an equivalent quarter-car mass (inertial; a car ≈ 350)",
    )
    initial_speed_mps: Float = Field(
        ge=0.0,
        le=DRUM_SPEED_FIELD_MAX_MPS,
        description="v_x at t = 0 (inertial); at most what the DrumSpeed frame field holds",
    )
    profile_mps: time_series(  # type: ignore[valid-type]
        "v_mps", 0.0, DRUM_SPEED_FIELD_MAX_MPS, MAX_DURATION_S
    ) = Field(
        description="[[t_s, v_mps], ...] speed points, times strictly increasing in "
        f"[0, {number(MAX_DURATION_S)}] s, speeds in [0, {number(DRUM_SPEED_FIELD_MAX_MPS)}] m/s "
        "(the DrumSpeed frame field); held before the first and after the last point "
        "(speed_profile)"
    )
    profile_interpolation: Literal["linear", "smooth"] = Field(
        description="linear: piecewise linear; smooth: C1 monotone cubic through the points"
    )


class Brake(Section):
    """The hydraulic brake actuator: delay, first-order lag, rate limit, saturation."""

    gain_nm_per_bar: Float = Field(
        ge=0.1,
        le=1000.0,
        description="γ_b: brake torque per unit pressure (a car ≈ 20, a truck ≈ 200)",
    )
    delay_s: Float = Field(
        ge=0.0, le=0.1, description="pure delay of the pressure command (hydraulics: ms)"
    )
    time_constant_s: Float = Field(
        ge=1.0e-3,
        le=1.0,
        description="first-order lag of the pressure (hydraulics: 5–50 ms); at least half a "
        "control period, so the plant's integration step can follow it",
    )
    max_pressure_bar: Float = Field(
        ge=1.0,
        le=PRESSURE_FIELD_MAX_BAR,
        description="P_max: saturation; at most what the PressureSensor frame field measures",
    )
    max_rate_bar_per_s: Float = Field(
        ge=10.0, le=100_000.0, description="rate limit |dP/dt| (ABS valves: 10³–10⁴ bar/s)"
    )


#: Largest harmonic amplitude: 50 mrad, thirty times a bad eccentricity (1.5 mrad).
MAX_HARMONIC_RAD = 0.05
#: Largest Σ k |A_k|: the angle map φ + f(φ) then has a slope ≥ 0.5, so harmonics alone never
#: bring two edges closer than half their nominal spacing.
MAX_HARMONIC_SLOPE = 0.5
#: Largest pitch error std as a fraction of the edge spacing 2π/E (a 10σ margin per edge pair).
MAX_PITCH_ERROR_FRACTION = 0.05

Harmonic = tuple[
    Annotated[Int, Field(ge=1, le=1000)],
    Annotated[Float, Field(ge=-MAX_HARMONIC_RAD, le=MAX_HARMONIC_RAD)],
    Annotated[Float, Field(ge=-2 * math.pi, le=2 * math.pi)],
]


def _distinct_orders(harmonics: list[tuple[int, float, float]]) -> list[tuple[int, float, float]]:
    seen: set[int] = set()
    for i, (k, _, _) in enumerate(harmonics):
        if k in seen:
            raise invalid("each harmonic order k at most once", f"k = {k} again", at=(i, 0))
        seen.add(k)
    slope = sum(k * abs(a) for k, a, _ in harmonics)
    if slope > MAX_HARMONIC_SLOPE:
        raise invalid(
            f"Σ k·|amplitude| ≤ {number(MAX_HARMONIC_SLOPE)} (edges keep their order)",
            f"{slope:g}",
        )
    return harmonics


class Encoder(Section):
    """The wheel encoder (code wheel with angle errors) and its capture timer."""

    teeth: Int = Field(
        ge=4,
        le=4096,
        description="N: teeth of the code wheel (ABS tone wheels 40–100); at least 4 for the "
        "ECU's speed estimator, at most 4096 (see Limits: edges per control period)",
    )
    edges: Literal["rising", "both"] = Field(
        description="rising: one edge per tooth; both: rising and falling (2N per revolution)"
    )
    timer_tick_s: Float = Field(
        ge=1.0e-9,
        le=1.0e-4,
        description="capture-timer tick (1 GHz to 10 kHz timers); edge times are floored to it",
    )
    harmonics_rad: Annotated[
        list[Harmonic],
        BeforeValidator(point_shape("k", "amplitude_rad", "phase_rad")),
        AfterValidator(_distinct_orders),
    ] = Field(
        description="[[k, amplitude_rad, phase_rad], ...]: angle error f(φ) += A sin(kφ + phase); "
        "k = 1 eccentricity, k = 2 tilt; k integer in [1, 1000], each k at most once; "
        f"|A| ≤ {number(MAX_HARMONIC_RAD)} rad, |phase| ≤ 2π; Σ k·|A| ≤ "
        f"{number(MAX_HARMONIC_SLOPE)} (the edges keep their order)"
    )
    pitch_error_std_rad: Float = Field(
        ge=0.0,
        le=0.01,
        description="std of the random per-tooth pitch error (drawn from the seed); at most "
        f"{number(MAX_PITCH_ERROR_FRACTION)} of the edge spacing 2π/E",
    )
    pulse_width_error: Float = Field(
        gt=-0.5,
        lt=0.5,
        description="duty-cycle error: falling edges shift by this fraction of the tooth pitch "
        "(edges: both)",
        json_schema_extra={"unit": "tooth pitch"},
    )

    @model_validator(mode="after")
    def _pitch_error_small(self) -> Encoder:
        spacing = 2 * math.pi / (self.teeth * (2 if self.edges == "both" else 1))
        limit = MAX_PITCH_ERROR_FRACTION * spacing
        if self.pitch_error_std_rad > limit:
            raise invalid(
                f"a std ≤ {limit:.3g} rad ({number(MAX_PITCH_ERROR_FRACTION)} of the edge spacing "
                f"2π/{self.teeth * (2 if self.edges == 'both' else 1)}: edges keep their order)",
                show(self.pitch_error_std_rad),
                at=("pitch_error_std_rad",),
            )
        return self


class Sensors(Section):
    """Noise of the pressure and drum-speed sensors (before quantisation to the frame field)."""

    pressure_noise_std_bar: Float = Field(
        ge=0.0, le=10.0, description="pressure sensor noise std (sensors: ≈ 0.1 % of 300 bar)"
    )
    drum_speed_noise_std_mps: Float = Field(
        ge=0.0, le=1.0, description="drum-speed sensor noise std"
    )


class Rig(Section):
    """The emulated rig. ``preset`` supplies every value; any key given overrides it."""

    preset: Str = Field(
        default=DEFAULT_RIG_PRESET, description="rig preset the other keys default to"
    )
    wheel: Wheel
    drum: Drum
    brake: Brake
    encoder: Encoder
    sensors: Sensors


# --- road ----------------------------------------------------------------------------------


class Burckhardt(Section):
    """Explicit Burckhardt coefficients: μ_B(κ) = c1 (1 − exp(−c2 κ)) − c3 κ."""

    c1: Float = Field(
        gt=0.0, le=2.0, description="friction level (the peak is below c1; dry asphalt 1.28)"
    )
    c2: Float = Field(
        gt=0.0, le=1000.0, description="shape: the initial slope is c1 c2 − c3 (ice 306)"
    )
    c3: Float = Field(ge=0.0, le=2.0, description="linear decrease at large slip")

    @model_validator(mode="after")
    def _positive_stiffness(self) -> Burckhardt:
        if self.c1 * self.c2 <= self.c3:
            raise invalid(
                f"c3 < c1·c2 = {self.c1 * self.c2:g} (a curve that rises from zero slip)",
                show(self.c3),
                at=("c3",),
            )
        return self

    def params(self) -> BurckhardtParams:
        return BurckhardtParams(self.c1, self.c2, self.c3)


class _RoadSurface(Section):
    """A road given by a preset name or by explicit coefficients: exactly one of the two."""

    surface: SurfaceName | None = Field(  # type: ignore[valid-type]
        default=None, description="a road surface preset (see Road surfaces)"
    )
    burckhardt: Burckhardt | None = Field(default=None, description="explicit coefficients")

    @model_validator(mode="after")
    def _exactly_one(self) -> _RoadSurface:
        if (self.surface is None) == (self.burckhardt is None):
            found = "both" if self.surface is not None else "neither"
            raise invalid("exactly one of surface or burckhardt", found)
        return self

    def params(self) -> BurckhardtParams:
        """The Burckhardt coefficients of this road."""
        return ROAD_PRESETS[self.surface] if self.burckhardt is None else self.burckhardt.params()


class RoadChange(_RoadSurface):
    """A μ-jump: the road under the tyre changes at ``at_s``."""

    at_s: Float = Field(ge=0.0, description="plant time of the change")


class Road(_RoadSurface):
    """The road (drum surface) at t = 0 and its changes."""

    changes: list[RoadChange] = Field(
        default_factory=list, description="μ-jumps, at_s strictly increasing"
    )

    @model_validator(mode="after")
    def _changes_in_order(self) -> Road:
        for i in range(1, len(self.changes)):
            before, at = self.changes[i - 1].at_s, self.changes[i].at_s
            if at <= before:
                raise invalid(
                    f"a time > {number(before)} s (changes in time order)",
                    show(at),
                    at=("changes", i, "at_s"),
                )
        return self

    def segments(self) -> list[tuple[float, BurckhardtParams]]:
        """``[(from_s, params), ...]``: the road in force from each time on, from t = 0."""
        return [(0.0, self.params())] + [(c.at_s, c.params()) for c in self.changes]

    def schedule(self) -> RoadSchedule:
        """The plant's road schedule: this road from t = 0, then each change."""
        return RoadSchedule(self.params(), [(c.at_s, c.params()) for c in self.changes])


# --- braking, controller, ECU --------------------------------------------------------------


class Braking(Section):
    """When braking starts and when the stop is over."""

    start_s: Float = Field(
        default=0.2, ge=0.0, description="brake onset (the controller acts from here)"
    )
    stop_speed_mps: Float = Field(
        default=3.0,
        ge=SLIP_SPEED_FLOOR_MPS,
        le=DRUM_SPEED_FIELD_MAX_MPS,
        description="the stop is over (and ABS stops regulating) below this drum speed; at least "
        "the plant's slip floor (below it the slip is regularised)",
    )


def _yaml_true(value: Any) -> Any:
    """``signals: true`` is a YAML boolean; read it as the name ``true``."""
    return "true" if value is True else value


class Controller(Section):
    """What commands the brake pressure."""

    type: Literal[CONTROLLER_TYPES] = Field(  # type: ignore[valid-type]
        description="five_phase: hybrid ABS on wheel-acceleration thresholds; xbs_hybrid: ABS "
        "on the XBS estimate; slip_truth: slip control given truth (upper bound); "
        "pressure_profile: open loop through profile_bar; none: no brake"
    )
    signals: Annotated[Literal["estimated", "true"], BeforeValidator(_yaml_true)] = Field(
        default="estimated",
        description="estimated: the ECU's estimates; true: plant truth (research mode)",
    )
    rate_hz: Float = Field(
        default=1000.0,
        ge=MIN_CONTROL_RATE_HZ,
        le=MAX_CONTROL_RATE_HZ,
        description="control rate (ECU period 1/rate_hz; ABS ECUs: 100 Hz – 10 kHz)",
    )
    profile_bar: (
        time_series("bar", 0.0, COMMAND_FIELD_MAX_BAR, MAX_DURATION_S)  # type: ignore[valid-type]
        | None
    ) = Field(
        default=None,
        description="[[t_s, bar], ...] pressure points (pressure_profile; required there), "
        "linear in between, held before the first and after the last point; pressures in "
        "[0, rig.brake.max_pressure_bar]",
    )
    params: dict[Str, Any] = Field(
        default_factory=dict, description="parameters of the controller type (see its module)"
    )

    @model_validator(mode="after")
    def _profile_given(self) -> Controller:
        if self.type == "pressure_profile" and self.profile_bar is None:
            raise invalid(
                "a pressure profile [[t_s, bar], ...] (required by type pressure_profile)",
                "nothing",
                at=("profile_bar",),
            )
        return self


def _nominal_of(section: type[Section]) -> type[Section]:
    """``section`` with every key optional: null (not given) means the rig's value."""
    fields: dict[str, Any] = {
        name: (
            (
                Annotated[(field.annotation, *field.metadata)]  # type: ignore[misc]
                if field.metadata
                else field.annotation
            )
            | None,
            Field(
                default=None,
                description=f"nominal {field.description} (not given: the rig's value)",
                json_schema_extra=field.json_schema_extra,
            ),
        )
        for name, field in section.model_fields.items()
    }
    doc = f"The ECU's nominal value of each key of ``rig.{section.__name__.lower()}``."
    return create_model(f"Nominal{section.__name__}", __base__=Section, __doc__=doc, **fields)


NominalWheel = _nominal_of(Wheel)
NominalBrake = _nominal_of(Brake)
NominalEncoder = _nominal_of(Encoder)
NominalSensors = _nominal_of(Sensors)


class NominalRig(Section):
    """All the ECU, its estimators and its diagnostics know of the rig (DESIGN §10): each key
    defaults to the resolved ``rig``; a key given here models a calibration mismatch (the plant
    runs on ``rig``)."""

    wheel: NominalWheel = Field(default_factory=NominalWheel, description="nominal wheel")  # type: ignore[valid-type]
    brake: NominalBrake = Field(default_factory=NominalBrake, description="nominal brake")  # type: ignore[valid-type]
    encoder: NominalEncoder = Field(  # type: ignore[valid-type]
        default_factory=NominalEncoder, description="nominal encoder"
    )
    sensors: NominalSensors = Field(  # type: ignore[valid-type]
        default_factory=NominalSensors, description="nominal sensor noise levels"
    )

    def resolve(self, rig: Rig) -> Rig:
        """``rig`` with the keys given here replaced: the rig as the ECU knows it."""
        update = {}
        for name in ("wheel", "brake", "encoder", "sensors"):
            given = getattr(self, name).model_dump(exclude_none=True)
            if given:
                update[name] = getattr(rig, name).model_copy(update=given)
        return rig.model_copy(update=update)


class Ecu(Section):
    """Parameters of the ECU's estimators (each module documents its own keys)."""

    nominal: NominalRig = Field(
        default_factory=NominalRig,
        description="the rig as the ECU knows it (calibration); default: the resolved rig",
    )

    wheel_speed: dict[Str, Any] = Field(
        default_factory=dict,
        description="wheel speed and acceleration estimator (Part II; keys in "
        "docs/estimators_wheel_speed.md); `method` defaults to `model_aided` when the "
        "controller brakes (not `none`), else `compensated`",
    )
    xbs_observer: dict[Str, Any] = Field(default_factory=dict, description="XBS observers (Part I)")


# --- transport -----------------------------------------------------------------------------

_ENDPOINT = re.compile(r"^[a-z][a-z0-9-]*/\S+$")
_KEY_EXPR = re.compile(r"^[^/*$?#\s]+(/[^/*$?#\s]+)*$")


def _endpoints(value: list[str]) -> list[str]:
    for i, endpoint in enumerate(value):
        if not _ENDPOINT.match(endpoint):
            raise invalid(
                "a Zenoh endpoint <protocol>/<address> (tcp/127.0.0.1:7447)",
                show(endpoint),
                at=(i,),
            )
    return value


def _key_prefix(value: str) -> str:
    if not _KEY_EXPR.match(value):
        raise invalid("a Zenoh key without wildcards or empty chunks (hil/tudelft)", show(value))
    return value


Endpoints = Annotated[list[Str], AfterValidator(_endpoints)]


class Zenoh(Section):
    """The Zenoh link: sessions on loopback, multicast scouting off (DESIGN §4, §8)."""

    mode: Literal["peer", "client", "router"] = Field(default="peer", description="session mode")
    listen: Endpoints = Field(
        default_factory=lambda: ["tcp/127.0.0.1:7447"],
        description="endpoints the listening session (the plant, or the router) opens",
    )
    connect: Endpoints = Field(
        default_factory=lambda: ["tcp/127.0.0.1:7447"],
        description="endpoints the other sessions connect to",
    )
    key_prefix: Annotated[Str, AfterValidator(_key_prefix)] = Field(
        default="hil/tudelft", description="key of each frame type: <key_prefix>/<frame>"
    )


#: Channel used when ``can.interface`` is udp_multicast and no channel is given.
UDP_MULTICAST_CHANNEL = "239.74.163.2"


_INTERFACE = re.compile(r"^[a-z][a-z0-9_]*$")


def _interface(value: str) -> str:
    if not _INTERFACE.match(value):
        raise invalid(
            "a python-can interface name (udp_multicast, socketcan, virtual, ...)", show(value)
        )
    return value


class Can(Section):
    """The CAN link through python-can."""

    interface: Annotated[Str, AfterValidator(_interface)] = Field(
        default="udp_multicast",
        description="python-can interface: udp_multicast, socketcan, virtual, ...",
    )
    channel: Str = Field(
        description="python-can channel: the multicast group (udp_multicast), vcan0 "
        "(socketcan), ...",
        json_schema_extra={
            "default": f"`{UDP_MULTICAST_CHANNEL}` (udp_multicast), **required** otherwise"
        },
    )
    bitrate: Int = Field(
        default=1_000_000,
        ge=10_000,
        le=1_000_000,
        description="nominal bit rate (classic CAN: 10 kbit/s to 1 Mbit/s)",
        json_schema_extra={"unit": "bit/s"},
    )
    fd: Bool = Field(
        default=True,
        description="CAN FD frames (up to 64 bytes; edges batched). Classic CAN cannot carry the "
        "1 kHz schedule: 106 % bus load at 1 Mbit/s (docs/links.md)",
    )
    port: Int = Field(
        default=43113, ge=1, le=65535, description="UDP port of the multicast group (udp_multicast)"
    )
    hop_limit: Int = Field(
        default=0, ge=0, le=255, description="multicast TTL (udp_multicast); 0 stays on this host"
    )

    @model_validator(mode="before")
    @classmethod
    def _default_channel(cls, data: Any) -> Any:
        if (
            isinstance(data, dict)
            and "channel" not in data
            and data.get("interface", "udp_multicast") == "udp_multicast"
        ):
            return {**data, "channel": UDP_MULTICAST_CHANNEL}
        return data


class Transport(Section):
    """How plant, ECU and monitor exchange frames, and how time advances."""

    kind: Literal["inproc", "zenoh", "can"] = Field(default="inproc", description="the link")
    mode: Literal["fast", "lockstep", "realtime"] = Field(
        description="fast: as fast as possible (inproc only); lockstep: the plant waits for "
        "each period's command; realtime: paced by the wall clock",
        json_schema_extra={"default": "`fast` (inproc), `lockstep` (zenoh, can)"},
    )
    priority: Int = Field(
        default=50,  # node_process.LOOP_PRIORITY
        ge=0,
        le=99,
        description="realtime mode: the plant's and the ECU's Linux SCHED_FIFO priority (the "
        "loop; the monitor stays at normal priority); 0: normal scheduling. Refused without "
        "the privilege (CAP_SYS_NICE): the node warns and runs at normal priority "
        "(summary.json nodes.*.scheduler)",
    )
    zenoh: Zenoh = Field(default_factory=Zenoh, description="Zenoh settings (kind: zenoh)")
    can: Can = Field(default_factory=Can, description="CAN settings (kind: can)")

    @model_validator(mode="before")
    @classmethod
    def _default_mode(cls, data: Any) -> Any:
        if isinstance(data, dict) and "mode" not in data:
            return {
                **data,
                "mode": "fast" if data.get("kind", "inproc") == "inproc" else "lockstep",
            }
        return data

    @model_validator(mode="after")
    def _fast_inproc(self) -> Transport:
        if self.mode == "fast" and self.kind != "inproc":
            raise invalid(
                f"lockstep or realtime (fast needs kind inproc, kind is {self.kind})",
                show(self.mode),
                at=("mode",),
            )
        return self


class Security(Section):
    """Authenticated commands (AUTOSAR SecOC style, docs/security.md)."""

    authenticate: Bool | None = Field(
        default=None,
        description="the ECU signs each brake command and its heartbeat (AES-128-CMAC, "
        "freshness); the plant applies only verified commands. null: on unless every endpoint "
        "of the link stays on this host (Zenoh on loopback, CAN udp_multicast with hop_limit 0, "
        "virtual or vcan), i.e. off on loopback runs. Needs a key: hil-bench run and soak make "
        "one per run; hil-bench plant / ecu read --key-file or HIL_BENCH_KEY_FILE",
        json_schema_extra={"default": "null (off on loopback runs)"},
    )


# --- checks --------------------------------------------------------------------------------


@dataclass(frozen=True)
class CheckSpec:
    """A known check: the unit and the allowed range of its limit, and what it bounds."""

    unit: str
    low: float
    high: float | None
    bounds: str  #: the quantity, with its summary.json field in parentheses


#: Known checks. ``_min``: the run's value ≥ limit passes; ``_max``: value ≤ limit passes
#: (evaluated by :mod:`hil_bench.monitor.checks`).
CHECKS: dict[str, CheckSpec] = {
    "efficiency_min": CheckSpec(
        "1", 0.0, 1.0, "stopping efficiency ideal_distance_m / distance_m (stop.efficiency)"
    ),
    "wheel_lock_s_max": CheckSpec(
        "s", 0.0, None, "time with R·ω < 0.1·v_x during the stop (stop.wheel_lock_s)"
    ),
    "omega_rmse_max": CheckSpec(
        "rad/s", 0.0, None, "RMSE of the compensated ω estimate (estimation.omega_rmse)"
    ),
    "alpha_rmse_max": CheckSpec(
        "rad/s²", 0.0, None, "RMSE of the compensated α estimate (estimation.alpha_rmse)"
    ),
    "xbs_rmse_max": CheckSpec(
        "1", 0.0, None, "RMSE of the switched adaptive XBS estimate (estimation.xbs_rmse)"
    ),
    "friction_utilisation_min": CheckSpec(
        "1", 0.0, 1.0, "mean |μ| / μ_peak over the stop (stop.friction_utilisation)"
    ),
    "lost_frames_max": CheckSpec("frames", 0.0, None, "frames lost on the links (transport.lost)"),
    "deadline_misses_max": CheckSpec(
        "periods", 0.0, None, "control deadlines missed (timing.deadline_misses)"
    ),
    "fault_detect_s_max": CheckSpec(
        "s", 0.0, None, "worst time from a fault's start to its detection (faults[].detected_s)"
    ),
}


def _checks(value: Any) -> Any:
    if not isinstance(value, dict):
        return value  # the dict type reports it
    for name, limit in value.items():
        if name not in CHECKS:
            raise invalid(
                f"{one_of(list(CHECKS))} (known checks)", f"unknown check {show(name)}", at=(name,)
            )
        if isinstance(limit, bool) or not isinstance(limit, (int, float)):
            raise invalid("a number (the check's limit)", shown_with_kind(limit), at=(name,))
        low, high = CHECKS[name].low, CHECKS[name].high
        if not (low <= limit and (high is None or limit <= high)):
            bounds = f"a limit ≥ {number(low)}" + ("" if high is None else f" and ≤ {number(high)}")
            raise invalid(bounds, show(limit), at=(name,))
    return value


# --- the scenario --------------------------------------------------------------------------


_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")


def _scenario_name(value: str) -> str:
    if not _NAME.match(value):
        raise invalid(
            "a name of letters, digits, '_', '.', '-' (not starting with '_', '.', '-')",
            show(value),
        )
    return value


class Scenario(Section):
    """A scenario file, fully resolved (rig preset merged, defaults filled)."""

    name: Annotated[Str, AfterValidator(_scenario_name)] = Field(
        description="scenario name (letters, digits, _ . -); names the run"
    )
    description: Str = Field(default="", description="one line for people")
    duration_s: Float = Field(
        gt=0.0,
        le=MAX_DURATION_S,
        description="simulated time limit; a stop also ends below braking.stop_speed_mps (the "
        "run's traces must also fit in memory, see Limits)",
    )
    seed: Int = Field(
        default=0, ge=0, le=MAX_SEED, description="seed of every random generator of the run"
    )
    rig: Rig = Field(description="the emulated rig")
    road: Road = Field(
        default_factory=lambda: Road(surface="dry_asphalt"), description="the road (drum surface)"
    )
    braking: Braking = Field(default_factory=Braking, description="brake onset and stop speed")
    controller: Controller = Field(description="what commands the brake")
    ecu: Ecu = Field(default_factory=Ecu, description="ECU estimator parameters")
    transport: Transport = Field(default_factory=Transport, description="links and time")
    security: Security = Field(
        default_factory=Security, description="authenticated commands (docs/security.md)"
    )
    faults: list[AnyFault] = Field(  # type: ignore[valid-type]
        default_factory=list, description="emulated faults (see Faults)"
    )
    checks: Annotated[dict[Str, Float], BeforeValidator(_checks)] = Field(
        default_factory=dict, description="name: limit; each becomes a pass/fail and a JUnit case"
    )

    _source_path: Path | None = PrivateAttr(default=None)

    @model_validator(mode="after")
    def _consistent(self) -> Scenario:
        if self.braking.start_s >= self.duration_s:
            raise invalid(
                f"a time < duration_s ({number(self.duration_s)} s)",
                show(self.braking.start_s),
                at=("braking", "start_s"),
            )
        for i, change in enumerate(self.road.changes):
            if change.at_s >= self.duration_s:
                raise invalid(
                    f"a time < duration_s ({number(self.duration_s)} s)",
                    show(change.at_s),
                    at=("road", "changes", i, "at_s"),
                )
        teeth = self.rig.encoder.teeth
        for i, fault in enumerate(self.faults):
            if fault.start_s >= self.duration_s:
                raise invalid(
                    f"a time < duration_s ({number(self.duration_s)} s)",
                    show(fault.start_s),
                    at=("faults", i, "start_s"),
                )
            if isinstance(fault, BrokenTooth) and fault.tooth >= teeth:
                raise invalid(
                    f"a tooth index 0 … {teeth - 1} (rig.encoder.teeth is {teeth})",
                    show(fault.tooth),
                    at=("faults", i, "tooth"),
                )
        self._check_rates()
        self._check_cost()
        return self

    def _check_rates(self) -> None:
        """Keys bounding each other: brake lag and control period, pressure profile and P_max."""
        period = 1.0 / self.controller.rate_hz
        brake = self.rig.brake
        if brake.time_constant_s < period / 2:
            raise invalid(
                f"a time constant ≥ half the control period ({period / 2:g} s at "
                f"controller.rate_hz {number(self.controller.rate_hz)}: the plant's step)",
                show(brake.time_constant_s),
                at=("rig", "brake", "time_constant_s"),
            )
        for i, (_, bar) in enumerate(self.controller.profile_bar or ()):
            if bar > brake.max_pressure_bar:
                raise invalid(
                    "a pressure ≤ rig.brake.max_pressure_bar "
                    f"({number(brake.max_pressure_bar)} bar)",
                    show(bar),
                    at=("controller", "profile_bar", i, 1),
                )

    def _check_cost(self) -> None:
        """What the run will hold and compute: edges per period, trace memory, plant substeps."""
        rig, rate = self.rig, self.controller.rate_hz
        period = 1.0 / rate
        drum = rig.drum
        inertial = drum.mode == "inertial"
        v_max = drum.initial_speed_mps if inertial else max(v for _, v in drum.profile_mps)
        per_rev = rig.encoder.teeth * (2 if rig.encoder.edges == "both" else 1)
        edges_hz = edge_rate_hz(v_max, rig.wheel.radius_m, per_rev)
        edges_hz += sum(f.rate_hz for f in self.faults if isinstance(f, ExtraEdges))
        if edges_hz * period > MAX_EDGES_PER_PERIOD:
            raise invalid(
                f"at most {MAX_EDGES_PER_PERIOD} encoder edges per control period (the 16-bit "
                "counter must not wrap within one): edges per revolution × v_max / (2π R) "
                "(+ extra_edges rates) / controller.rate_hz",
                f"{edges_hz * period:.0f} edges per period",
                at=("rig", "encoder", "teeth"),
            )
        periods = n_periods(self.duration_s, rate)
        memory = trace_bytes(periods, edges_hz * self.duration_s)
        if memory > MAX_TRACE_BYTES:
            raise invalid(
                f"a run whose traces fit in {MAX_TRACE_BYTES >> 20} MiB (duration_s × "
                f"controller.rate_hz × {TRACE_COLUMNS} columns, plus the encoder edges)",
                f"{number(self.duration_s)} s at {number(rate)} Hz and {edges_hz:.0f} edges/s: "
                f"≈ {memory / 2**20:.0f} MiB",
                at=("duration_s",),
            )
        c1c2 = max(p.c1 * p.c2 for _, p in self.road.segments())
        wheel = rig.wheel
        mass = drum.equivalent_mass_kg if inertial else None
        per_period = substeps_per_period(
            wheel.vertical_load_n, wheel.radius_m, wheel.inertia_kgm2, mass, c1c2, period
        )
        if per_period > MAX_SUBSTEPS_PER_PERIOD:
            raise invalid(
                f"slip dynamics the plant integrates in ≤ {MAX_SUBSTEPS_PER_PERIOD} RK4 steps per "
                "control period (F_z (R²/I + 1/M_eq) c1 c2 / v_min / rate_hz / 0.5, the "
                "road's largest c1 c2)",
                f"{per_period:.3g} steps (F_z {number(wheel.vertical_load_n)} N, R "
                f"{number(wheel.radius_m)} m, I {number(wheel.inertia_kgm2)} kg m², c1 c2 "
                f"{c1c2:.4g})",
                at=("rig", "wheel"),
            )
        total = per_period * periods
        if total > MAX_SUBSTEPS_RUN:
            raise invalid(
                f"a run of at most {MAX_SUBSTEPS_RUN:.0e} plant RK4 steps (duration_s × "
                "controller.rate_hz × steps per period at the slip floor)",
                f"{total:.3g} ({periods} periods × {per_period:.3g})",
                at=("duration_s",),
            )

    @property
    def source_path(self) -> Path | None:
        """The file this scenario was loaded from (None if built in memory)."""
        return self._source_path

    def to_dict(self) -> dict[str, Any]:
        """The fully resolved scenario as plain YAML-safe data (lists, not tuples).

        Loading it again gives an equal scenario; the runner writes it as
        ``resolved_scenario.yaml`` into the run folder.
        """
        return plain(self.model_dump(mode="python"))
