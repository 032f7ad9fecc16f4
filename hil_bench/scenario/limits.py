"""The limits a scenario must keep: what the frames can carry, what physics makes sense, what a
run may cost.

Three kinds of limit, each with its reason (``docs/scenarios.md`` lists them all, generated
from this module and the schema):

- **Frame fields** (``hil_bench/io/hil_bench.dbc``): a sensor reads at most what its field holds
  (pressure: 16-bit signed × 0.01 bar, so ≤ 327.67 bar; drum speed: 16-bit unsigned × 1 mm/s,
  so ≤ 65.535 m/s; the command: 16-bit unsigned × 0.01 bar). The maximum pressure of the brake
  must be measurable, the drum speed must be representable. A test checks these numbers
  against the DBC through cantools.
- **Physics**: each key's range in the schema (``Field(ge=..., le=...)``), chosen around real
  rigs with a wide margin (the reason is in the field's description).
- **Cost**: a run keeps its traces in memory (one row of truth and one of ECU estimates per
  control period, one entry per encoder edge) and integrates the slip dynamics with enough RK4
  substeps to stay stable (``hil_bench/plant/plant.py``, ``_STIFF_STEP``). Both are estimated
  here from the scenario alone, before anything is built, and bounded.
"""

from __future__ import annotations

import math
from dataclasses import fields

from hil_bench.messages import (
    COMMAND_RESOLUTION_BAR,
    DRUM_SPEED_RESOLUTION_MPS,
    EDGE_COUNT_BITS,
    PRESSURE_RESOLUTION_BAR,
    EcuEstimates,
    Truth,
)

# --- frame fields (DBC) --------------------------------------------------------------------

#: PressureSensor.pressure_bar: 16-bit signed raw value × 0.01 bar.
PRESSURE_FIELD_MAX_BAR = (2**15 - 1) * PRESSURE_RESOLUTION_BAR
#: DrumSpeed.speed_mps: 16-bit unsigned raw value × 0.001 m/s.
DRUM_SPEED_FIELD_MAX_MPS = (2**16 - 1) * DRUM_SPEED_RESOLUTION_MPS
#: BrakeCommand.pressure_cmd_bar: 16-bit unsigned raw value × 0.01 bar.
COMMAND_FIELD_MAX_BAR = (2**16 - 1) * COMMAND_RESOLUTION_BAR
#: Edges the 16-bit edge counter may advance within one control period and still be unwrapped
#: without ambiguity (half its range).
MAX_EDGES_PER_PERIOD = 2 ** (EDGE_COUNT_BITS - 1) - 1

# --- physics ---------------------------------------------------------------------------------

#: Simulated time of one run: a stop lasts seconds; an hour is far beyond any rig test.
MAX_DURATION_S = 3600.0
#: Control rates of ABS ECUs: 100 Hz (the drum-speed filter needs 3 samples in its 40 ms
#: window) to 10 kHz.
MIN_CONTROL_RATE_HZ = 100.0
MAX_CONTROL_RATE_HZ = 10_000.0
#: Below this drum speed the plant regularises the slip (``WheelParams.slip_speed_floor_mps``):
#: a stop speed below it would ask ABS to regulate a slip that is not defined.
SLIP_SPEED_FLOOR_MPS = 0.5
#: Largest seed: a signed 64-bit integer (sweep result columns, other tools' generators).
MAX_SEED = 2**63 - 1

# --- cost ------------------------------------------------------------------------------------

#: Columns of one control period in memory: a Truth and an EcuEstimates row.
TRACE_COLUMNS = len(fields(Truth)) + len(fields(EcuEstimates))
#: Bytes per value held while the run is recorded and its outputs are written (Python floats in
#: the row objects, then numpy columns and CSV text): measured 2.1 kB per period of 30 values
#: (tracemalloc peak of a 2000-period run, then ``Monitor.finish``).
BYTES_PER_VALUE = 75
#: Bytes per recorded encoder edge (two list entries and a float object, then two columns).
BYTES_PER_EDGE = 100
#: Largest estimated memory of a run's traces.
MAX_TRACE_BYTES = 1 << 30
#: RK4 substeps the plant may need per control period at the slip floor (a period then costs
#: ≈ 20 ms of CPU: the run would be far slower than real time).
MAX_SUBSTEPS_PER_PERIOD = 10_000
#: RK4 substeps of a whole run at that estimate (≈ 2 µs each: about 7 minutes of CPU).
MAX_SUBSTEPS_RUN = 2.0e8
#: Largest slip-mode rate per RK4 step (hil_bench/plant/plant.py ``_STIFF_STEP``).
STIFF_STEP = 0.5


def n_periods(duration_s: float, rate_hz: float) -> int:
    """Control periods of a run (the runner's ``n_steps``)."""
    return math.ceil(duration_s * rate_hz - 1e-9)


def edge_rate_hz(max_speed_mps: float, radius_m: float, edges_per_rev: int) -> float:
    """Encoder edges per second of a wheel rolling freely at the drum's highest speed."""
    return max_speed_mps / (2.0 * math.pi * radius_m) * edges_per_rev


def trace_bytes(periods: int, edges: float) -> float:
    """Estimated memory of a run's traces (see :data:`BYTES_PER_VALUE`)."""
    return periods * TRACE_COLUMNS * BYTES_PER_VALUE + edges * BYTES_PER_EDGE


def substeps_per_period(
    vertical_load_n: float,
    radius_m: float,
    inertia_kgm2: float,
    equivalent_mass_kg: float | None,
    c1c2: float,
    period_s: float,
) -> float:
    """RK4 substeps the plant takes per period at the slip floor (its stiffest point).

    The slip mode's rate is F_z c1 c2 (R²/I + 1/M_eq) / v (linearisation of the wheel and drum
    equations at free rolling, hil_bench/plant/plant.py); the plant keeps rate · h ≤ 0.5.
    """
    inv_m = 0.0 if equivalent_mass_kg is None else 1.0 / equivalent_mass_kg
    rate = vertical_load_n * (radius_m**2 / inertia_kgm2 + inv_m) * c1c2 / SLIP_SPEED_FLOOR_MPS
    return period_s * rate / STIFF_STEP
