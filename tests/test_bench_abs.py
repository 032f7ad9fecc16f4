"""The ABS bench (hil_bench/bench/abs.py): its metrics on hand-made cases, and its code path on
one short μ-jump run (wet → dry at 1.5 s, cut at 1.8 s)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from hil_bench.bench.abs import (
    MISMATCH_FACTORS,
    MISMATCH_KEYS,
    PLOTS,
    ROW_KEYS,
    Case,
    bench_cases,
    best_shift,
    fit_window_s,
    format_mismatch_table,
    format_table,
    mismatch_cases,
    post_jump_mae,
    reconvergence_time_s,
    run_abs_bench,
)
from hil_bench.scenario.load import load_scenario


def _peak_mu(c1: float, c2: float, c3: float) -> float:
    """Burckhardt's peak, at κ* = ln(c1 c2 / c3) / c2 (DESIGN §2)."""
    kappa = math.log(c1 * c2 / c3) / c2
    return c1 * (1.0 - math.exp(-c2 * kappa)) - c3 * kappa


T_S = np.round(np.arange(0.0, 1.0, 0.001), 6)  # 1 kHz, 1000 samples


def test_reconvergence_time_needs_50_ms_below_the_threshold() -> None:
    error = np.where(T_S < 0.3, 2.0, 0.1)
    error[T_S == 0.33] = 0.6  # a blip 30 ms after settling restarts the count
    valid = np.ones_like(T_S, dtype=bool)
    # from 0.331 on |error| < 0.5 for good: 0.331 - 0.2
    assert reconvergence_time_s(T_S, error, 0.2, valid) == pytest.approx(0.131, abs=1e-9)
    # the same blip 60 ms after settling comes too late to matter: settled at 0.300
    error = np.where(T_S < 0.3, 2.0, 0.1)
    error[T_S == 0.36] = 0.6
    assert reconvergence_time_s(T_S, error, 0.2, valid) == pytest.approx(0.1, abs=1e-9)
    # settled only after the stop ended (valid false from 0.32): never
    assert reconvergence_time_s(T_S, error, 0.2, T_S < 0.32) is None
    # settled before the jump: the time is 0
    assert reconvergence_time_s(T_S, error, 0.5, valid) == 0.0


def test_post_jump_mae_is_the_mean_over_the_window() -> None:
    error = -T_S  # |error| = t: the mean over samples 0.200 … 0.699 is 0.4495
    valid = np.ones_like(T_S, dtype=bool)
    assert post_jump_mae(T_S, error, 0.2, valid) == pytest.approx(0.4495, abs=1e-9)
    # only the valid part: 0.200 … 0.299, mean 0.2495
    assert post_jump_mae(T_S, error, 0.2, T_S < 0.3) == pytest.approx(0.2495, abs=1e-9)
    assert post_jump_mae(T_S, error, 0.2, T_S < 0.1) is None


def test_fit_window_duration(scenarios_dir: Path) -> None:
    # 16 edges, 60 teeth, rising edges: 16/60 rev, at 1 rev/s 0.2667 s
    dry = scenarios_dir / "abs_dry_asphalt.yaml"
    omega = np.array([2.0 * math.pi, 20.0 * math.pi])
    uncapped = load_scenario(dry, ["ecu.wheel_speed={fit_events: 16}"])
    assert fit_window_s(uncapped, omega) == pytest.approx([16 / 60, 1.6 / 60])
    capped = load_scenario(dry, ["ecu.wheel_speed={fit_events: 16, fit_window_max_s: 0.03}"])
    assert fit_window_s(capped, omega) == pytest.approx([0.03, 1.6 / 60])
    # the shipped ABS scenario has no override since issue 11: the 30-edge default fit
    assert fit_window_s(load_scenario(dry), omega) == pytest.approx([30 / 60, 3.0 / 60])
    # both edges counted: 120 edges per revolution
    both = load_scenario(scenarios_dir / "abs_perturbed_measurements.yaml")
    assert fit_window_s(both, omega[:1]) == pytest.approx([30 / 120])


def test_bench_cases_cover_every_abs_scenario_once(scenarios_dir: Path) -> None:
    cases = bench_cases(scenarios_dir)
    stems = {c.file.stem for c in cases}
    assert stems == {p.stem for p in scenarios_dir.glob("abs_*.yaml")} - {"abs_xbs_dry_asphalt"}
    assert sum(c.controller == "slip_truth" for c in cases) == 1
    assert len(cases) == 3 * len(stems) + 1
    assert {(c.controller, c.signals) for c in cases if c.file.stem == "abs_snow"} == {
        ("five_phase", "estimated"),
        ("xbs_hybrid", "estimated"),
        ("five_phase", "true"),
    }


def test_one_short_mu_jump_run(scenarios_dir: Path, tmp_path: Path) -> None:
    case = Case(
        scenarios_dir / "abs_mu_jump_wet_dry.yaml", "xbs_hybrid", "estimated", ("duration_s=1.8",)
    )
    assert (case.file.stem, case.controller, case.signals) in PLOTS
    [row] = run_abs_bench(None, tmp_path, [case])
    assert tuple(row) == ROW_KEYS
    assert (row["scenario"], row["controller"], row["signals"]) == (
        "abs_mu_jump_wet_dry",
        "xbs_hybrid",
        "estimated",
    )
    # 1.6 s of braking from 25 m/s at < 1 g does not reach 3 m/s: no efficiency
    assert row["stopped"] is False and row["efficiency"] is None
    # ≤ 25 m/s for 1.6 s, and at least the ABS's mean deceleration on wet asphalt (> 3 m/s²)
    assert 25.0 * 1.6 - 0.5 * 8.0 * 1.6**2 < row["distance_m"] < 25.0 * 1.6
    # the ideal stop, 25 -> 3 m/s at the peak friction of wet, then from 1.5 s of dry asphalt
    g_wet = _peak_mu(0.857, 33.822, 0.347) * 3000 / 350  # m/s², F_z / M_eq of the scenario
    g_dry = _peak_mu(1.2801, 23.99, 0.52) * 3000 / 350
    v_jump = 25.0 - g_wet * 1.3
    ideal = (25.0**2 - v_jump**2) / (2 * g_wet) + (v_jump**2 - 3.0**2) / (2 * g_dry)
    assert row["ideal_distance_m"] == pytest.approx(ideal, rel=2e-3)
    assert 0.0 < row["friction_utilisation"] <= 1.0
    assert 0.0 <= row["wheel_lock_s"] <= 1.6
    assert row["jump_s"] == 1.5
    assert row["theta_true"] == pytest.approx([23.99, 23.99 * 0.52])
    for key in ("sa", "as", "sa_true_z1", "as_true_z1"):
        assert 0.0 <= row[f"xbs_rmse_{key}"] < 100.0
        assert 0.0 <= row[f"post_jump_mae_{key}"] < 100.0
        conv = row[f"reconvergence_s_{key}"]
        assert conv is None or 0.0 <= conv <= 0.3 - 0.05
    assert 0.0 < row["z1_rms_mps2"] < 100.0 and 0.0 < row["z1_rmse_mps2"] < 100.0
    assert 0.0 <= row["long_window_share"] <= 1.0
    assert 0.0 < row["z1_rmse_fast_shifted_mps2"] <= row["z1_rmse_fast_mps2"] < 100.0
    assert abs(row["z1_best_shift_ms"]) <= 10.0
    assert row["false_flag_periods"] == 0  # a fault-free scenario on its own nominal rig
    assert len(row["theta_final"]) == len(row["theta_final_true_z1"]) == 2
    assert (tmp_path / PLOTS[(case.file.stem, case.controller, case.signals)]).stat().st_size > 1e4
    text = format_table([row])
    assert text.count("| abs_mu_jump_wet_dry | xbs_hybrid | estimated |") == 3


def test_best_shift_finds_a_known_delay() -> None:
    """A 3-period-late copy of a signal: shift +3 periods, zero error; a mask limits the score."""
    rng = np.random.default_rng(1)
    truth = np.cumsum(rng.normal(size=400))
    late = np.concatenate([np.zeros(3), truth[:-3]])
    shift, rmse = best_shift(late, truth, np.arange(400) > 20, 1e-3)
    assert shift == pytest.approx(3e-3) and rmse == pytest.approx(0.0, abs=1e-12)
    early = np.concatenate([truth[2:], np.zeros(2)])
    shift, _ = best_shift(early, truth, np.arange(400) < 380, 1e-3)
    assert shift == pytest.approx(-2e-3)
    assert best_shift(truth, truth, np.zeros(400, dtype=bool), 1e-3) is None


def test_mismatch_cases_set_one_nominal_key_each(scenarios_dir: Path) -> None:
    cases = mismatch_cases(scenarios_dir)
    assert len(cases) == 1 + len(MISMATCH_KEYS) * len(MISMATCH_FACTORS)
    assert cases[0][1] == 1.0 and cases[0][2].extra == ()
    rig = load_scenario(scenarios_dir / "abs_dry_asphalt.yaml").rig
    folders = set()
    for key, factor, case in cases[1:]:
        (override,) = case.extra
        assert override.startswith(f"ecu.nominal.{key}=")
        section, name = key.split(".")
        nominal = getattr(getattr(case.load().ecu.nominal, section), name)
        assert nominal == pytest.approx(factor * getattr(getattr(rig, section), name))
        assert case.load().rig == rig  # the plant is not touched
        folders.add(case.folder)
    assert len(folders) == len(cases) - 1  # each run its own folder


def test_mismatch_table_reports_the_efficiency_change() -> None:
    base = {k: None for k in ROW_KEYS} | {"stopped": True, "wheel_lock_s": 0.0}
    rows = [
        base | {"key": "(matched)", "factor": 1.0, "efficiency": 0.92, "false_flag_periods": 0},
        base | {"key": "wheel.radius_m", "factor": 1.1, "efficiency": 0.9, "false_flag_periods": 7},
    ]
    text = format_mismatch_table(rows)
    assert "| wheel.radius_m | 1.1 | 0.900 | -0.020 |" in text and text.endswith("| 7 |")
