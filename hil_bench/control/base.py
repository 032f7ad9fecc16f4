"""What every ABS controller consumes and produces, and the pieces they share.

A controller is a pure step object: ``reset()`` and ``step(inp, dt_s) -> ControlOutput``; no
I/O, no clock (time arrives in ``inp.t_s``). Signals are SI except the pressures, which are in
bar because the brake command frame is. Phase 0 means inactive (not braking, or below the stop
speed): the command is then 0 bar (brakes released), as real ABS stops regulating near
standstill where the slip is singular (DESIGN §2).
"""

from __future__ import annotations

import math
from typing import NamedTuple, Protocol

#: Phase reported by every controller while it does not regulate.
PHASE_INACTIVE = 0


class ControlInput(NamedTuple):
    """The ECU's view at one control instant (estimates, or truth when ``signals: true``).

    Immutable like the other messages, but a named tuple: built every control period, it costs
    0.5 µs where a frozen dataclass costs 6 (``hil-bench bench ecu``, glue)."""

    t_s: float  #: plant time of this control instant
    omega_radps: float  #: wheel angular speed
    alpha_radps2: float  #: wheel angular acceleration
    z1_mps2: float  #: wheel acceleration offset R·α − v̇_x; NaN when not available
    vx_mps: float  #: drum (vehicle) speed
    vx_dot_mps2: float  #: drum acceleration
    pressure_bar: float  #: measured brake pressure
    xbs: float | None  #: XBS estimate (or truth); None when no observer runs
    slip: float | None  #: true slip λ (< 0 braking), only for slip_truth; None otherwise
    braking: bool  #: the driver brakes (scenario braking window)
    #: the slip the ECU computes from its own ω̂ and v_x, (R ω̂ − v_x)/v_x (truth in the
    #: ``signals: true`` mode); None when it has none
    slip_est: float | None = None


class ControlOutput(NamedTuple):
    """A controller's answer for one period."""

    pressure_cmd_bar: float  #: brake pressure request, in [0, max_pressure_bar]
    phase: int  #: controller phase (0 = inactive; meaning documented per controller)


class Controller(Protocol):
    def reset(self) -> None: ...
    def step(self, inp: ControlInput, dt_s: float) -> ControlOutput: ...


def is_active(inp: ControlInput, stop_speed_mps: float) -> bool:
    """Regulate only while braking and above the stop speed."""
    return inp.braking and math.isfinite(inp.vx_mps) and inp.vx_mps >= stop_speed_mps


def check_positive(owner: str, **values: float) -> None:
    """Raise ValueError naming ``owner.key`` for any value that is not a finite number > 0."""
    for name, value in values.items():
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
            raise ValueError(f"{owner}.{name} must be a finite number > 0, got {value!r}")


def clamp(value: float, low: float, high: float) -> float:
    return min(high, max(low, value))
