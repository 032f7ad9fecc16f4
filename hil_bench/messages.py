"""The message table: every value that crosses the plant / ECU / monitor boundary, defined once.

Like PX4's uORB ``msg/`` files, each message is a slotted dataclass with units in its field
names. Messages are never changed after they are built, but they are not ``frozen``: a frozen
dataclass costs 0.2 µs per field to build (3.8 µs for 18 fields, against 0.47 plain), and the
plant and the ECU build several every 1 ms period. Sensor messages carry the plant time of the
physical event as capture-timer ticks (``t_ticks``; ``t_s = t_ticks * timer_tick_s``); values
are already quantised by the sensor model to the resolution of their frame field in
``hil_bench/io/hil_bench.dbc`` (the ``*_RESOLUTION`` constants below, checked against the DBC
in the tests), so encoding a message into a frame and decoding it again is lossless and every
transport gives the same bits.

Ground truth (:class:`Truth`) is published on its own channel for the monitor only; the ECU
never imports or subscribes to it.
"""

from __future__ import annotations

from dataclasses import dataclass

#: Capture-timer width: the edge timestamp wraps like a free-running 32-bit hardware timer.
TIMER_BITS = 32
#: Edge counter width: the encoder interface counts edges modulo 2**16.
EDGE_COUNT_BITS = 16
#: Resolution of the pressure sensor field (bar per LSB).
PRESSURE_RESOLUTION_BAR = 0.01
#: Resolution of the drum-speed sensor field (m/s per LSB).
DRUM_SPEED_RESOLUTION_MPS = 0.001
#: Resolution of the brake-command field (bar per LSB).
COMMAND_RESOLUTION_BAR = 0.01


@dataclass(slots=True)
class EncoderEdge:
    """One encoder edge as the capture unit latches it (the ECU's only view of the wheel)."""

    t_ticks: int  #: capture-timer value at the edge, modulo 2**TIMER_BITS
    count: int  #: edge counter after this edge, modulo 2**EDGE_COUNT_BITS


@dataclass(slots=True)
class PressureSample:
    """Brake-pressure sensor reading."""

    t_ticks: int  #: sample instant, capture-timer ticks modulo 2**TIMER_BITS
    pressure_bar: float  #: measured pressure, a multiple of PRESSURE_RESOLUTION_BAR
    valid: bool = True  #: False while the sensor reports no value (dropout)


@dataclass(slots=True)
class DrumSpeedSample:
    """Drum surface-speed sensor reading (the rig's measured v_x)."""

    t_ticks: int  #: sample instant, capture-timer ticks modulo 2**TIMER_BITS
    speed_mps: float  #: measured drum surface speed, a multiple of DRUM_SPEED_RESOLUTION_MPS
    valid: bool = True  #: False while the sensor reports no value (dropout)


@dataclass(slots=True)
class PeriodEnd:
    """Plant status closing control period ``step``: all of that period's sensor frames are out.

    In lockstep mode the ECU computes period ``step`` when it receives this marker.
    """

    step: int  #: index of the control period just completed (time ``(step + 1) * period``)
    t_ticks: int  #: plant time at the end of the period, capture-timer ticks
    watchdog: bool = False  #: True while the plant holds its safe pressure (stale commands)


@dataclass(slots=True)
class BrakeCommand:
    """The ECU's brake-pressure request for the control period after ``step``."""

    step: int  #: control period this command answers (the PeriodEnd it was computed from)
    pressure_cmd_bar: float  #: requested pressure, a multiple of COMMAND_RESOLUTION_BAR


@dataclass(slots=True)
class SensorFrame:
    """Everything the plant's sensors produced during one control period."""

    edges: tuple[EncoderEdge, ...]
    pressure: PressureSample
    drum_speed: DrumSpeedSample
    period_end: PeriodEnd


@dataclass(slots=True)
class EcuEstimates:
    """The ECU's estimates and decisions at the end of one control step (full float64 precision)."""

    step: int
    t_s: float
    omega_raw_radps: float  #: time-stamping alone
    alpha_raw_radps2: float
    omega_radps: float  #: compensated
    alpha_radps2: float
    z1_mps2: float  #: wheel acceleration offset R*alpha - dv_x/dt used by the observers
    xbs_switched_adaptive: float
    xbs_augmented_state: float
    theta_c: float  #: switched adaptive observer's estimate of c (plant convention: c = +c2)
    theta_d: float  #: ... and of d (plant convention: d = +c2*c3)
    pressure_cmd_bar: float
    abs_phase: int  #: controller phase (0 = inactive; controller-specific meaning otherwise)
    fault_flags: int = 0  #: bit set of detected faults (see hil_bench.faults)
    #: eigenvalues of the PE matrix M(t) = ∫_{t−T}^{t} ΨᵀΨ dτ of the switched adaptive observer
    pe_eig_min: float = 0.0
    pe_eig_max: float = 0.0
    #: the observer's estimate is inside its valid range (speed, edge period; not held, not
    #: just reset or restarted): the viewer hides or marks the rest
    xbs_switched_adaptive_valid: bool = False
    xbs_augmented_state_valid: bool = False


@dataclass(slots=True)
class Truth:
    """Plant ground truth at the end of a control period: for evaluation, never an ECU input."""

    step: int
    t_s: float
    vx_mps: float
    ax_mps2: float
    omega_radps: float
    alpha_radps2: float
    slip: float  #: lambda = (R*omega - v_x) / v_x, negative while braking
    mu: float  #: friction coefficient, negative while braking
    xbs: float  #: d mu / d lambda at the operating point
    pressure_bar: float  #: actual brake pressure
    brake_torque_nm: float
    distance_m: float  #: drum surface distance since the start
    wheel_angle_rad: float
