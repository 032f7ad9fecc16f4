"""Brake-pressure and drum-speed sensors: Gaussian noise, then quantisation at the source.

Each sensor reads the true value at the end of a control period, adds white Gaussian noise of
the configured standard deviation (its own seeded stream), and quantises to the resolution of
its frame field (``hil_bench.messages``): ``n = round(x / res)``, clamped to the field's raw
range ``0 <= n <= n_max`` (after rounding, so the value never rounds past the field limit; a
real sensor saturates at its full scale), value ``n * res``. The value is the integer times the
resolution, so encoding it into the DBC field (integer raw value, that scale) and decoding
gives back the same float, bit for bit (DESIGN §1).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hil_bench.messages import DRUM_SPEED_RESOLUTION_MPS, PRESSURE_RESOLUTION_BAR
from hil_bench.plant.validation import is_finite_number

#: Largest raw value of each field (hil_bench/io/hil_bench.dbc; checked in the tests):
#: PressureSensor.pressure_bar is 16-bit signed, DrumSpeed.speed_mps 16-bit unsigned.
PRESSURE_RAW_MAX = 2**15 - 1
DRUM_SPEED_RAW_MAX = 2**16 - 1
_BLOCK = 1024  # normal deviates drawn per refill: a numpy call per sample would cost ~1 us


@dataclass(frozen=True, slots=True)
class SensorParams:
    """Noise of the rig's sensors (units in the names)."""

    pressure_noise_std_bar: float = 0.0
    drum_speed_noise_std_mps: float = 0.0

    def __post_init__(self) -> None:
        for name in ("pressure_noise_std_bar", "drum_speed_noise_std_mps"):
            value = getattr(self, name)
            if not is_finite_number(value) or value < 0.0:
                raise ValueError(f"sensors {name} must be a finite number >= 0, got {value!r}")


def quantise(value: float, resolution: float, raw_max: int | None = None) -> float:
    """The multiple ``n * resolution`` nearest to ``value`` with ``0 <= n <= raw_max``.

    ``min(max(round(value / resolution), 0), raw_max) * resolution``: an integer times the
    resolution, clamped after rounding so it stays inside the frame field.
    """
    n = round(value / resolution)
    if raw_max is not None and n > raw_max:
        n = raw_max
    return (n if n > 0 else 0) * resolution


class _NoiseStream:
    """Seeded N(0, std^2) deviates, drawn from numpy in blocks."""

    def __init__(self, std: float, seed: np.random.SeedSequence) -> None:
        self._std = std
        self._seed = seed
        self._rng = np.random.default_rng(seed)
        self._buffer: list[float] = []
        self._index = 0

    def reset(self) -> None:
        self._rng = np.random.default_rng(self._seed)
        self._buffer = []
        self._index = 0

    def draw(self) -> float:
        if self._std == 0.0:
            return 0.0
        if self._index >= len(self._buffer):
            self._buffer = (self._rng.standard_normal(_BLOCK) * self._std).tolist()
            self._index = 0
        value = self._buffer[self._index]
        self._index += 1
        return value


class Sensors:
    """The pressure sensor and the drum-speed sensor of the rig."""

    def __init__(
        self,
        params: SensorParams,
        pressure_seed: np.random.SeedSequence,
        drum_speed_seed: np.random.SeedSequence,
    ) -> None:
        self.params = params
        self._pressure_noise = _NoiseStream(params.pressure_noise_std_bar, pressure_seed)
        self._speed_noise = _NoiseStream(params.drum_speed_noise_std_mps, drum_speed_seed)

    def reset(self) -> None:
        self._pressure_noise.reset()
        self._speed_noise.reset()

    def read_pressure_bar(self, true_pressure_bar: float) -> float:
        return quantise(
            true_pressure_bar + self._pressure_noise.draw(),
            PRESSURE_RESOLUTION_BAR,
            PRESSURE_RAW_MAX,
        )

    def read_drum_speed_mps(self, true_speed_mps: float) -> float:
        return quantise(
            true_speed_mps + self._speed_noise.draw(), DRUM_SPEED_RESOLUTION_MPS, DRUM_SPEED_RAW_MAX
        )
