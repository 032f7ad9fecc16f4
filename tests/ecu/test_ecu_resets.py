"""Resets that skip work (issue 10.3) leave a check exactly as a fresh one.

- ``DrumMomentum.reset`` returns at once when nothing was recorded since the last reset (most
  periods of a slow wheel call it again): after a stream and a reset, the same stream gives the
  same flags and balance, bit for bit, as on a freshly built check, and a reset of a reset
  check leaves it as it is.
- ``jit.loaded_or_python``: a kernel's Python source before its machine code is loaded (construction
  loads none), the kernel itself after; both give the same bits.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

from hil_bench.ecu.diagnostics import DiagnosticsConfig
from hil_bench.ecu.diagnostics.drum_model import DrumMomentum
from hil_bench.estimators import jit

TICK_S, PERIOD_S = 1e-6, 1e-3
CFG = DiagnosticsConfig(
    pressure_noise_std_bar=0.05, drum_speed_noise_std_mps=0.01, drum_equivalent_mass_kg=350.0
)
EDGES_PER_REV = 48
DTHETA = 2 * math.pi / EDGES_PER_REV


def _stream(n_periods: int, drift_mps2: float) -> list[tuple]:
    """Per period: (t_s, now ticks, v, p_bar, accepted edges so far) of a braked wheel at about
    60 rad/s (an edge every ≈ 1.7 ms) on a drum decelerating at 8 m/s², the drum sensor
    sensor drifting at ``drift_mps2`` from 150 ms."""
    out, edges, theta, count = [], deque(maxlen=20), 0.0, 0
    omega, v = 60.0, 18.0
    for k in range(1, n_periods + 1):
        t = k * PERIOD_S
        omega -= 8.0 / 0.3 * PERIOD_S
        v -= 8.0 * PERIOD_S
        theta += omega * PERIOD_S
        while (count + 1) * DTHETA <= theta:  # the edges of this period, at their times
            count += 1
            t_edge = t - (theta - count * DTHETA) / omega
            edges.append((round(t_edge / TICK_S), count))
        measured = v + drift_mps2 * max(0.0, t - 0.15)  # the drift from 150 ms
        out.append((t, round(t / TICK_S), measured, 40.0 + 5 * math.sin(30 * t), deque(edges)))
    return out


def _run(check: DrumMomentum, stream: list[tuple]) -> list[tuple[int, float | None]]:
    return [(check.check(t, now, v, p, edges, DTHETA), check._r) for t, now, v, p, edges in stream]


def _state(check: DrumMomentum, trend: bool = True) -> dict:
    """Everything the check keeps (deques as lists, the trend's arrays as bytes; ``trend``
    False: without them — the trend's reset marks its reference "none" and leaves the slots
    behind that mark as they were, where a new one has zeros)."""
    state = {
        k: (list(v) if isinstance(v, deque) else v)
        for k, v in vars(check).items()
        if k not in ("trend", "cfg")
    }
    if trend:
        state["trend"] = (check.trend._s.tobytes(), check.trend._c.tobytes())
    return state


def test_a_reset_drum_momentum_check_runs_as_a_fresh_one():
    stream = _stream(400, drift_mps2=4.0)
    fresh_out = _run(DrumMomentum(CFG, TICK_S, PERIOD_S), stream)
    assert any(flag for flag, _ in fresh_out)  # the drift is seen: the stream exercises it
    assert sum(r is not None for _, r in fresh_out) > 100
    used = DrumMomentum(CFG, TICK_S, PERIOD_S)
    _run(used, _stream(250, drift_mps2=-6.0))
    used.reset()
    assert _state(used, trend=False) == _state(DrumMomentum(CFG, TICK_S, PERIOD_S), trend=False)
    again = _state(used)
    used.reset()  # nothing recorded since: nothing changes
    assert _state(used) == again
    assert _run(used, stream) == fresh_out


def test_loaded_gives_the_python_source_until_the_kernel_is_loaded():
    def twice(x: float) -> float:
        return 2.0 * x

    assert jit.loaded_or_python(twice) is twice  # not a kernel (numba off): itself
    if not jit.jit_enabled():
        return
    from numba import njit

    k = njit(twice)  # not cached: a fresh dispatcher with nothing loaded
    assert jit.loaded_or_python(k) is jit.python(k) and not k.signatures  # nothing loaded by asking
    assert (
        jit.loaded_or_python(k)(1.5) == 3.0 and not k.signatures
    )  # the source ran, not the kernel
    assert k(1.5) == 3.0
    assert jit.loaded_or_python(k) is k
    np.testing.assert_array_equal(jit.loaded_or_python(k)(0.1), jit.python(k)(0.1))
