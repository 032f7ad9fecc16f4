"""The expected simulated time that orders the points (longest first)."""

from __future__ import annotations

import math

from hil_bench.scenario.load import load_scenario
from hil_bench.sweep.cost import expected_sim_s


def _mu_peak(c1: float, c2: float, c3: float) -> float:
    """Burckhardt peak μ_B(κ*) with κ* = ln(c1 c2 / c3) / c2 (DESIGN §2), by hand."""
    kappa = math.log(c1 * c2 / c3) / c2
    return c1 * (1 - math.exp(-c2 * kappa)) - c3 * kappa


def test_ideal_stop_time_on_one_road(scenarios_dir):
    scenario = load_scenario(scenarios_dir / "abs_dry_asphalt.yaml", ["duration_s=60"])
    decel = _mu_peak(1.2801, 23.99, 0.52) * 3000 / 350  # F_z / M_eq of the tudelft rig
    assert math.isclose(expected_sim_s(scenario), 0.2 + (25.0 - 3.0) / decel, rel_tol=1e-12)


def test_capped_by_duration_and_piecewise_over_a_mu_jump(scenarios_dir):
    short = load_scenario(scenarios_dir / "abs_dry_asphalt.yaml", ["duration_s=1.0"])
    assert expected_sim_s(short) == 1.0
    jump = ["duration_s=60", "road.changes=[{at_s: 1.0, surface: snow}]"]
    scenario = load_scenario(scenarios_dir / "abs_dry_asphalt.yaml", jump)
    dry = _mu_peak(1.2801, 23.99, 0.52) * 3000 / 350
    snow = _mu_peak(0.1946, 94.129, 0.0646) * 3000 / 350
    v_at_jump = 25.0 - dry * (1.0 - 0.2)
    assert math.isclose(expected_sim_s(scenario), 1.0 + (v_at_jump - 3.0) / snow, rel_tol=1e-12)


def test_ice_is_longer_than_dry(scenarios_dir):
    path = scenarios_dir / "abs_dry_asphalt.yaml"
    ice = load_scenario(path, ["duration_s=60", "road.surface=ice"])
    dry = load_scenario(path, ["duration_s=60"])
    assert expected_sim_s(ice) > 10 * expected_sim_s(dry)
