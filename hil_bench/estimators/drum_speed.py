"""Drum speed and deceleration from the sampled drum-speed sensor.

The observers need v̇_x (z1 = R·ω̇ − v̇_x, slides Part I) but the rig measures only v_x, with
noise and 1 mm/s quantisation: differentiating samples at 1 kHz would amplify 0.01 m/s of noise
to ~10 m/s². A first-order least-squares fit over a sliding window (the Savitzky–Golay
first-order filter evaluated at the newest sample) gives the slope with noise gain
1/sqrt(Σ(t−t̄)²) instead; the braking deceleration is nearly constant, so its half-window
delay costs little. The weights are the closed form of the LS line (scipy's ``savgol_coeffs``
gives the same numbers, checked in the tests, but importing scipy.signal costs ~2 s at the
start of every process).

References: A. Savitzky, M. Golay (1964), Anal. Chem. 36(8).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np


def line_fit_weights(n: int, period_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Weights (slope, level at the newest sample) of the LS line through n equally spaced samples.

    slope = Σ (t_i − t̄) v_i / Σ (t_i − t̄)²; level(t_n) = v̄ + slope·(t_n − t̄).
    """
    t = np.arange(n) * period_s
    dev = t - t.mean()
    slope = dev / np.sum(dev * dev)
    level = 1.0 / n + slope * (t[-1] - t.mean())
    return slope, level


@dataclass(frozen=True)
class DrumSpeedParams:
    """Parameters of the drum-speed filter (scenario section ``ecu.drum_speed``)."""

    window_s: float = 0.04  #: length of the least-squares window
    period_s: float = 1e-3  #: sample period (the control period)

    def __post_init__(self) -> None:
        if not self.period_s > 0:
            raise ValueError(f"period_s must be > 0, got {self.period_s}")
        if not self.window_s >= 3 * self.period_s:
            raise ValueError(f"window_s must cover at least 3 samples, got {self.window_s}")


class DrumSpeed(NamedTuple):
    """The filter's output (a named tuple: built every period, cheaply)."""

    vx_mps: float  #: filtered speed at the latest sample
    vx_dot_mps2: float  #: slope of the window fit
    valid: bool  #: False until the window has filled


class DrumSpeedFilter:
    """Sliding first-order least-squares fit of the drum speed; missing samples hold the fit.

    Incremental: with the window's samples v_0 … v_{n−1} (oldest first), index centre
    c = (n−1)/2 and S0 = Σ v_i, S1 = Σ (i − c) v_i, the fit is
    slope = S1 / (T Σ(i − c)²), level(t_{n−1}) = S0/n + slope·c·T (the closed form of
    :func:`line_fit_weights`). Sliding the window by one sample v_new (dropping v_0):
    S0' = S0 − v_0 + v_new and S1' = S1 − S0 + (1 + c) v_0 + c v_new (each sample's index
    falls by one). Plain floats, O(1) per sample; the sums are recomputed from the window
    once per window length, so rounding cannot accumulate and a non-finite sample is
    forgotten when it leaves the window.
    """

    def __init__(self, params: DrumSpeedParams) -> None:
        self.params = params
        n = max(3, round(params.window_s / params.period_s) | 1)  # odd window length
        self._n = n
        self._c = (n - 1) / 2.0
        self._slope_den = params.period_s * (n * (n * n - 1) / 12.0)  # T Σ(i − c)²
        self._level_lead = self._c * params.period_s  # t_{n−1} − t̄
        self.reset()

    def reset(self) -> None:
        self._samples: deque[float] = deque(maxlen=self._n)
        self._s0 = 0.0  # Σ v_i
        self._s1 = 0.0  # Σ (i − c) v_i
        self._since_sum = 0  # slides since the sums were last recomputed
        self._last = DrumSpeed(0.0, 0.0, False)

    def _resum(self) -> None:
        c = self._c
        self._s0 = math.fsum(self._samples)
        self._s1 = math.fsum((i - c) * v for i, v in enumerate(self._samples))
        self._since_sum = 0

    def step(self, speed_mps: float | None) -> DrumSpeed:
        if speed_mps is None:  # dropout: keep the last fit rather than invent samples
            return self._last
        samples = self._samples
        if len(samples) < self._n:
            samples.append(speed_mps)
            if len(samples) < self._n:
                self._last = DrumSpeed(speed_mps, 0.0, False)
                return self._last
            self._resum()
        else:
            v0 = samples[0]
            samples.append(speed_mps)
            self._since_sum += 1
            if self._since_sum >= self._n:
                self._resum()
            else:
                c = self._c
                self._s1 += (1.0 + c) * v0 + c * speed_mps - self._s0
                self._s0 += speed_mps - v0
        slope = self._s1 / self._slope_den
        # a DrumSpeed built from a tuple: without NamedTuple.__new__'s Python-level call
        self._last = _new_speed(
            DrumSpeed, (self._s0 / self._n + slope * self._level_lead, slope, True)
        )
        return self._last


_new_speed = tuple.__new__
