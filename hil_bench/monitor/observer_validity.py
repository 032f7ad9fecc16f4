"""Where the XBS observers' estimates mean something, for showing them (Rerun), not scoring.

The Part I observers assume v_x bounded away from zero (Theorem 1, slides Part I): below
``min_speed_mps`` they freeze and hold their state, so the held value is no estimate. And the
ABS stop ends when v_x falls below ``braking.stop_speed_mps``: the brake is released at
a few m/s, the wheel spins up, λ̇ ≈ z1/v_x is large, and both observers swing far outside any
tyre's XBS (on the demo stop: 227 for the switched adaptive observer, ĉ to 342) in the last
tens of milliseconds before the run ends. Neither belongs in the comparison of Part I.

The ECU's trace carries no validity flag of its own (``EcuEstimates`` has no frozen or
restarted bit), so this is decided from the drum speed v_x of the monitor's truth — the ECU
freezes on its own filtered v_x, which trails it by about a control period — and the braking
window of the scenario.
"""

from __future__ import annotations

import numpy as np

from hil_bench.estimators.switched_adaptive import SwitchedAdaptiveParams

#: The observers' default freezing speed (``ecu.xbs_observer.min_speed_mps``).
DEFAULT_MIN_SPEED_MPS = SwitchedAdaptiveParams.min_speed_mps


def observers_valid(
    t_s: np.ndarray,
    vx_mps: np.ndarray,
    *,
    onset_s: float,
    stop_speed_mps: float,
    braking: bool = True,
    min_speed_mps: float = DEFAULT_MIN_SPEED_MPS,
) -> np.ndarray:
    """True where the observers run on their assumptions: v_x ≥ ``min_speed_mps`` (not
    frozen), and not after the stop (from the onset on, v_x below the stop speed) in a
    braking run. Before the onset the observers run at free rolling and are shown."""
    t = np.asarray(t_s, dtype=np.float64)
    vx = np.asarray(vx_mps, dtype=np.float64)
    valid = vx >= min_speed_mps
    if braking:
        valid &= ~((t >= onset_s) & (vx < stop_speed_mps))
    return valid
