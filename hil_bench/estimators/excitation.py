"""Persistency of excitation of the XBS observer's regressor, reported as the slides do.

The slides plot the eigenvalues of

    M(t) = ∫_{t−T}^{t} Ψ(τ, u(τ), y(τ))ᵀ Ψ(τ, u(τ), y(τ)) dτ

during an ABS stop: Ψ is persistently exciting when the smallest eigenvalue stays bounded away
from zero over windows of length T. The integral is a rectangle rule over the control periods
(Ψ is sampled once per period, by the observer, at the period's end); the window slides by
whole periods. The 2×2 symmetric eigenvalues are computed in closed form.

References: slides Part I ("Dwell time and PE during ABS braking"); Q. Zhang (2002).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

Matrix2 = tuple[tuple[float, float], tuple[float, float]]


@dataclass(frozen=True)
class ExcitationParams:
    """Window of the PE report (scenario section ``ecu.excitation``)."""

    window_s: float = 0.2  #: T
    period_s: float = 1.0e-3  #: control period (one Ψ per period)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.period_s) and self.period_s > 0):
            raise ValueError(f"excitation.period_s must be > 0, got {self.period_s!r}")
        if not (math.isfinite(self.window_s) and self.window_s >= self.period_s):
            raise ValueError(
                f"excitation.window_s must be >= period_s = {self.period_s}, got {self.window_s!r}"
            )


class ExcitationMonitor:
    """Sliding-window M(t) of ΨᵀΨ; ``push`` once per control period, O(1) per push.

    The three distinct entries of M are running sums: each push adds the new period's ΨᵀΨ·dt
    and subtracts the one leaving the window. Subtracting does not undo an addition exactly,
    so the sums are rebuilt from the window's terms once per window length (amortised O(1));
    the drift is bounded by the rounding of one window's sums — a rank-deficient Ψ still gives
    λ_min at rounding level (tested against numpy).
    """

    def __init__(self, params: ExcitationParams) -> None:
        self.params = params
        self._n = max(1, round(params.window_s / params.period_s))
        self.reset()

    def reset(self) -> None:
        # ΨᵀΨ·dt per period as its three distinct entries (m11, m12, m22)
        self._terms: deque[tuple[float, float, float]] = deque()
        self._m11 = self._m12 = self._m22 = 0.0
        self._until_resum = self._n

    def push(self, psi: Matrix2, dt_s: float | None = None) -> None:
        """Add Ψ of one period (``dt_s`` defaults to the configured period)."""
        dt = self.params.period_s if dt_s is None else dt_s
        (p11, p12), (p21, p22) = psi
        term = (
            (p11 * p11 + p21 * p21) * dt,
            (p11 * p12 + p21 * p22) * dt,
            (p12 * p12 + p22 * p22) * dt,
        )
        terms = self._terms
        terms.append(term)
        self._m11 += term[0]
        self._m12 += term[1]
        self._m22 += term[2]
        if len(terms) > self._n:
            old = terms.popleft()
            self._m11 -= old[0]
            self._m12 -= old[1]
            self._m22 -= old[2]
        self._until_resum -= 1
        if self._until_resum <= 0:  # rebuild the sums: no drift from running subtractions
            self._until_resum = self._n
            m11 = m12 = m22 = 0.0
            for a, b, c in terms:
                m11 += a
                m12 += b
                m22 += c
            self._m11, self._m12, self._m22 = m11, m12, m22

    def matrix(self) -> Matrix2:
        """M(t) = Σ ΨᵀΨ·dt over the last window (rectangle rule of ∫_{t−T}^{t} ΨᵀΨ dτ)."""
        return ((self._m11, self._m12), (self._m12, self._m22))

    def eigenvalues(self) -> tuple[float, float]:
        """(λ_min, λ_max) of M(t), closed form for a symmetric 2×2 (λ_min clamped at 0: M ⪰ 0)."""
        m11, m12, m22 = self._m11, self._m12, self._m22
        mean = (m11 + m22) / 2
        radius = math.hypot((m11 - m22) / 2, m12)
        low = mean - radius
        return (0.0 if low < 0.0 else low, mean + radius)  # max(low, 0) without the call

    @property
    def full(self) -> bool:
        """True once a whole window has been pushed."""
        return len(self._terms) == self._n
