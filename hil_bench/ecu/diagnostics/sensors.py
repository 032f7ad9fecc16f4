"""Range, rate, noise and stuck checks of one scalar sensor (pressure, drum speed).

- range: the sensor's span, widened by its noise and resolution;
- rate: the physical rate bound (actuator rate limit, drum acceleration bound), +20 %;
- noise: a robust second-difference scale of the residual (value minus a model, or the value):
  median|Δ²x| = 0.6745·√6·σ for white noise, so σ̂ = median|Δ²x| / (0.6745·√6); the median
  of a window exceeds a limit exactly when more than half its values do, so the check keeps
  a running count of the window's values beyond the limit instead of sorting it;
- stuck: no change over as many samples as make a repeat of the nominal noise improbable
  (probability below 1e-9), away from the range's ends (a sensor may rest there).

The checks run once per sample and sensor: they are one plain-float kernel over the
monitor's state array (:func:`sample_check`, numba-compiled and cached; ``HIL_BENCH_JIT=0``
runs the same source as Python with the same bits), ≈ 0.5 µs a call where the Python method
cost ≈ 2 µs (``hil-bench bench ecu``, diagnostics).

References: Gustafsson, "Statistical signal processing approaches to fault detection", Annual
Reviews in Control 31(1), 2007 (robust scale by the median of differences).
"""

from __future__ import annotations

import math

import numpy as np

from hil_bench.ecu.diagnostics.state import ArrayChecked, loaded
from hil_bench.estimators.jit import at_warm_up, jit_enabled, kernel, python

_MEDIAN_ABS_D2 = 0.6745 * math.sqrt(6.0)  # median |x_k − 2x_{k−1} + x_{k−2}| / σ, white noise
_FALSE_STUCK = 1e-9  # probability that a healthy noisy sensor repeats itself long enough


def stuck_samples(sigma_lsb: float) -> int | None:
    """Repeats of one value that a healthy sensor with noise ``sigma_lsb`` (in LSB) makes with
    probability below 1e-9; None if the noise is too small to flicker."""
    if sigma_lsb < 0.5:
        return None
    worst = 0.0
    span = int(10 * sigma_lsb) + 2
    for i in range(11):  # worst alignment of the true value on the quantisation grid
        mu = i / 10.0
        p = 0.0
        for j in range(-span, span + 1):
            lo = (j - 0.5 - mu) / (sigma_lsb * math.sqrt(2.0))
            hi = (j + 0.5 - mu) / (sigma_lsb * math.sqrt(2.0))
            p += (0.5 * (math.erf(hi) - math.erf(lo))) ** 2
        worst = max(worst, p)
    return 1 + math.ceil(math.log(_FALSE_STUCK) / math.log(worst))


class SampleMonitor(ArrayChecked):
    """Range, rate, noise and stuck checks of one scalar sensor (module docstring)."""

    def __init__(
        self,
        lsb: float,
        sigma: float,
        noise_max: float,
        lo: float,
        hi: float,
        rate_max: float,
        period_s: float,
        window: int,
    ) -> None:
        self.lsb = lsb
        self.sigma = sigma
        self.noise_max = noise_max
        margin = 4 * sigma + 2 * lsb
        self.lo, self.hi = lo - margin, hi + margin
        self.edge_lo, self.edge_hi = lo + 3 * sigma + lsb, hi - 3 * sigma - lsb
        self.rate_max = rate_max
        self.period_s = period_s
        self.window = window
        c = np.zeros(C_SIZE)
        c[C_LO], c[C_HI] = self.lo, self.hi
        c[C_EDGE_LO], c[C_EDGE_HI] = self.edge_lo, self.edge_hi
        c[C_RATE_K] = 1.2 * rate_max  # the rate bound, +20 %
        c[C_NOISE] = 4 * math.sqrt(2.0) * sigma + 2 * lsb  # rate check: two noisy samples
        c[C_RATE_DT_MAX] = 5 * period_s
        c[C_GAP_MAX] = 1.5 * period_s
        c[C_NOISE_MAX] = noise_max
        c[C_WINDOW] = window
        self._c = c
        self.stuck_n = stuck_samples(sigma / lsb)
        self._s = np.zeros(S_RING + window)
        python(sample_reset)(self._s)  # no machine code loaded at construction

    @property
    def stuck_n(self) -> int | None:
        """Repeats of one value that make the sensor stuck (None: it cannot be judged)."""
        n = self._c[C_STUCK_N]
        return None if n < 0 else int(n)

    @stuck_n.setter
    def stuck_n(self, n: int | None) -> None:
        self._c[C_STUCK_N] = -1.0 if n is None else n

    @property
    def repeats(self) -> int:
        """Samples in a row equal to the one before."""
        return int(self._s[S_REPEATS])

    def reset(self) -> None:
        loaded(sample_reset)(self._s)  # the constructor's reset loads no machine code

    def check(self, t_s: float, value: float, residual: float) -> bool:
        """True if the sample is implausible. ``residual``: value minus a model (or value)."""
        return sample_check(self._s, self._c, t_s, value, residual)


# -- kernel --------------------------------------------------------------------------------
# The monitor's state (S_*) and constants (C_*), one float array each; the noise window is a
# ring of 0/1 flags from S_RING on.
(S_HAS_PREV, S_T_PREV, S_V_PREV, S_REPEATS, S_HELD, S_R1, S_R2, S_T_RES, S_NOISY_COUNT,
 S_NOISY_N, S_NOISY_AT, S_RING) = range(12)  # fmt: skip
(C_LO, C_HI, C_EDGE_LO, C_EDGE_HI, C_RATE_K, C_NOISE, C_RATE_DT_MAX, C_GAP_MAX, C_NOISE_MAX,
 C_WINDOW, C_STUCK_N, C_SIZE) = range(12)  # fmt: skip
_NO_TIME = -math.inf


def sample_reset(s: np.ndarray) -> None:
    """Forget every sample (no previous value, no residuals, an empty noise window)."""
    s[S_HAS_PREV] = 0.0
    s[S_T_PREV] = 0.0
    s[S_V_PREV] = 0.0
    s[S_REPEATS] = 0.0
    _clear_noise(s)


def _clear_noise(s: np.ndarray) -> None:
    s[S_HELD] = 0.0  # residuals held (up to two): r_{k-1} in S_R1, r_{k-2} in S_R2
    s[S_R1] = 0.0
    s[S_R2] = 0.0
    s[S_T_RES] = _NO_TIME  # time of the last residual
    s[S_NOISY_COUNT] = 0.0  # noisy flags in the window
    s[S_NOISY_N] = 0.0  # flags in the window
    s[S_NOISY_AT] = 0.0  # ring index of the oldest flag


def sample_check(s: np.ndarray, c: np.ndarray, t_s: float, value: float,
                 residual: float) -> bool:  # fmt: skip
    """One sample's range, rate, noise and stuck checks (module docstring); True: implausible."""
    if not (math.isfinite(value) and math.isfinite(residual)):
        sample_reset(s)
        return True
    bad = not (c[C_LO] <= value <= c[C_HI])
    if s[S_HAS_PREV] != 0.0:
        v_prev = s[S_V_PREV]
        dt = t_s - s[S_T_PREV]
        if 0 < dt <= c[C_RATE_DT_MAX]:  # rate: |Δv| ≤ 1.2 r_max dt + two samples' noise
            bad |= abs(value - v_prev) > c[C_RATE_K] * dt + c[C_NOISE]
        s[S_REPEATS] = s[S_REPEATS] + 1.0 if value == v_prev else 0.0
    s[S_HAS_PREV] = 1.0
    s[S_T_PREV] = t_s
    s[S_V_PREV] = value
    held = s[S_HELD]
    if held != 0.0 and not (0 < t_s - s[S_T_RES] <= c[C_GAP_MAX]):
        _clear_noise(s)  # residuals must be one period apart
        held = 0.0
    s[S_T_RES] = t_s
    if held < 2.0:
        s[S_HELD] = held + 1.0
    else:
        # σ̂ = |Δ²r| / (0.6745 √6) beyond noise_max: a noisy sample
        noisy = abs(residual - 2 * s[S_R1] + s[S_R2]) / _MEDIAN_ABS_D2 > c[C_NOISE_MAX]
        window = c[C_WINDOW]
        n = s[S_NOISY_N]
        at = s[S_NOISY_AT]
        if n == window:  # full: the oldest flag leaves
            s[S_NOISY_COUNT] -= s[S_RING + int(at)]
            s[S_RING + int(at)] = 1.0 if noisy else 0.0
            at += 1.0
            s[S_NOISY_AT] = 0.0 if at == window else at
        else:
            slot = at + n
            if slot >= window:
                slot -= window
            s[S_RING + int(slot)] = 1.0 if noisy else 0.0
            n += 1.0
            s[S_NOISY_N] = n
        if noisy:
            s[S_NOISY_COUNT] += 1.0
        if n > window // 2:
            # median(window)/K > limit ⇔ sorted(window)[n // 2] is beyond it ⇔ at least
            # n − n // 2 values are (the predicate is monotonic in the value)
            bad |= s[S_NOISY_COUNT] >= n - n // 2
    s[S_R2] = s[S_R1]
    s[S_R1] = residual
    stuck_n = c[C_STUCK_N]
    if stuck_n >= 0.0 and c[C_EDGE_LO] < value < c[C_EDGE_HI]:
        bad |= s[S_REPEATS] + 1.0 >= stuck_n
    return bad


#: True when the kernel is numba-compiled (cached on disk next to this module).
COMPILED = jit_enabled()
_clear_noise = kernel(_clear_noise)
sample_reset = kernel(sample_reset)
sample_check = kernel(sample_check)


@at_warm_up()
def _warm_up() -> None:
    """Both kernels on neutral inputs (:func:`~hil_bench.estimators.jit.warm_up`)."""
    s, c = np.zeros(S_RING + 2), np.zeros(C_SIZE)
    sample_reset(s)
    sample_check(s, c, 0.0, 0.0, 0.0)
