"""A point's expected cost, so the engines get the longest points first.

Points of one sweep can differ in length by two orders of magnitude (a stop on ice from 20 m/s
lasts ≈ 40 s of simulated time, on dry asphalt ≈ 2 s). Submitted in grid order, the long ones
may come last and leave the other workers idle at the end. Submitting the longest first
(Graham's LPT rule, SIAM J. Appl. Math. 17(2), 1969: makespan ≤ 4/3 − 1/(3m) of the optimum on
m workers) needs only an estimate that orders the points, not an accurate one.

The estimate is the simulated time: with an inertial drum and a brake controller, the ideal stop
time (DESIGN §5's ideal stop: the road's peak deceleration μ_peak·F_z/M_eq from the brake onset
to the stop speed, piecewise over μ-jumps), at most ``duration_s``; otherwise ``duration_s``.
A run's wall time is nearly proportional to its simulated time (one control period per step).
"""

from __future__ import annotations

from typing import Any

from hil_bench.plant.tyre import peak_mu


def expected_sim_s(scenario: Any) -> float:
    """Simulated seconds a point is expected to run (see the module docstring)."""
    rig, braking = scenario.rig, scenario.braking
    duration = float(scenario.duration_s)
    if rig.drum.mode != "inertial" or scenario.controller.type == "none":
        return duration
    g_eq = rig.wheel.vertical_load_n / rig.drum.equivalent_mass_kg
    segments = [(t, peak_mu(p) * g_eq) for t, p in scenario.road.segments()]
    t, v = braking.start_s, rig.drum.initial_speed_mps
    for i, (_, decel) in enumerate(segments):
        end = segments[i + 1][0] if i + 1 < len(segments) else float("inf")
        if end <= t:
            continue
        if decel <= 0.0:
            t = end
            continue
        t_stop = t + max(v - braking.stop_speed_mps, 0.0) / decel
        if t_stop <= end:
            return min(t_stop, duration)
        v -= decel * (end - t)
        t = end
    return duration
