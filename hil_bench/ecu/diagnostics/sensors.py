"""Range, rate, noise and stuck checks of one scalar sensor (pressure, drum speed).

- range: the sensor's span, widened by its noise and resolution;
- rate: the physical rate bound (actuator rate limit, drum acceleration bound), +20 %;
- noise: a robust second-difference scale of the residual (value minus a model, or the value):
  median|Δ²x| = 0.6745·√6·σ for white noise, so σ̂ = median|Δ²x| / (0.6745·√6); the median
  of a window exceeds a limit exactly when more than half its values do, so the check keeps
  a running count of the window's values beyond the limit instead of sorting it;
- stuck: no change over as many samples as make a repeat of the nominal noise improbable
  (probability below 1e-9), away from the range's ends (a sensor may rest there).

References: Gustafsson, "Statistical signal processing approaches to fault detection", Annual
Reviews in Control 31(1), 2007 (robust scale by the median of differences).
"""

from __future__ import annotations

import math
from collections import deque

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


class SampleMonitor:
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
        self.stuck_n = stuck_samples(sigma / lsb)
        self._noise = 4 * math.sqrt(2.0) * sigma + 2 * lsb  # rate check: two noisy samples
        self._rate_k = 1.2 * rate_max  # the rate bound, +20 %
        self._rate_dt_max = 5 * period_s
        self._gap_max = 1.5 * period_s
        self._noisy_min = window // 2 + 1  # values the median needs before it is judged
        self.reset()

    def reset(self) -> None:
        self._t_prev: float | None = None  # the previous sample's time and value
        self._v_prev = 0.0
        self._clear_noise()
        self.repeats = 0

    def _clear_noise(self) -> None:
        self._r_held = 0  # residuals held (up to two): r_{k-2}, r_{k-1}, one period apart
        self._r2 = self._r1 = 0.0
        self._t_res = -math.inf  # time of the last residual
        self._noisy: deque[bool] = deque(maxlen=self.window)  # |Δ²r|/(0.6745√6) > noise_max
        self._noisy_count = 0

    def check(self, t_s: float, value: float, residual: float) -> bool:
        """True if the sample is implausible. ``residual``: value minus a model (or value)."""
        if not (_isfinite(value) and _isfinite(residual)):
            self.reset()
            return True
        bad = not (self.lo <= value <= self.hi)
        t_prev = self._t_prev
        if t_prev is not None:
            v_prev = self._v_prev
            dt = t_s - t_prev
            if 0 < dt <= self._rate_dt_max:
                bad |= abs(value - v_prev) > self._rate_k * dt + self._noise
            self.repeats = self.repeats + 1 if value == v_prev else 0
        self._t_prev, self._v_prev = t_s, value
        held = self._r_held
        if held and not (0 < t_s - self._t_res <= self._gap_max):
            self._clear_noise()
            held = 0
        self._t_res = t_s
        if held < 2:
            self._r_held = held + 1
        else:
            noisy = abs(residual - 2 * self._r1 + self._r2) / _MEDIAN_ABS_D2 > self.noise_max
            window = self._noisy
            if len(window) == self.window and window[0]:
                self._noisy_count -= 1
            window.append(noisy)
            self._noisy_count += noisy
            n = len(window)
            if n >= self._noisy_min:
                # median(window)/K > limit ⇔ sorted(window)[n // 2] is beyond it ⇔ at least
                # n − n // 2 values are (the predicate is monotonic in the value)
                bad |= self._noisy_count >= n - n // 2
        self._r2, self._r1 = self._r1, residual
        if self.stuck_n is not None and self.edge_lo < value < self.edge_hi:
            bad |= self.repeats + 1 >= self.stuck_n
        return bad


_isfinite = math.isfinite
