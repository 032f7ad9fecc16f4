"""Benchmark of closed-loop ABS with the XBS observers (issue 4, "Evidence").

Cases (:func:`bench_cases`): every shipped ABS scenario (``scenarios/abs_*.yaml``) with the
five-phase hybrid ABS and with the XBS-based hybrid ABS, both on the ECU's estimated signals
(overrides ``controller.type=…``, ``controller.signals=estimated``; everything else is the
scenario's); the five-phase ABS on true signals on the same scenarios, as the reference that
isolates the cost of the Part II estimates (for ``abs_perturbed_measurements`` it is the
scenario's own setting, the slides' case: ABS on truth, observers on the perturbed estimates);
and the slip controller on truth on dry asphalt, the upper bound. A scenario identical to an
earlier one once the controller is overridden (``abs_xbs_dry_asphalt``) is not run twice.
Each case runs in one process (inproc, fast) into its own run folder.

Per case one row (keys :data:`ROW_KEYS`; None where not applicable):

- the stop, from ``summary.json`` ``stop.*``;
- the z1 error of the Part II chain over the XBS window, split by the duration of the
  time-stamping fit window at the true wheel speed (:func:`fit_window_s`), and the delay of z1
  (lag of the cross-correlation peak);
- the XBS RMS error of the switched adaptive observer (``sa``) and the augmented-state baseline
  (``as``), on the ECU's estimated z1 and on the true z1 (the monitor's re-runs, ecu.csv's
  ``*_true_z1`` columns), over the summary's XBS window (0.1 s after the onset to the stop
  speed), and again without the samples beyond λ = −0.5 (``*_shallow``: past every road's peak,
  where a locking wheel ends most stops);
- θ̂ final against the true (c, d) of the last road, for the ECU's observer and for the true-z1
  one (re-run here: ecu.csv carries only its XBS);
- for a μ-jump, each XBS estimate's mean |error| over the ``POST_JUMP_WINDOW_S`` after the
  jump and its re-convergence time (:func:`reconvergence_time_s`);
- issue 11's z1 goal: the z1 RMSE where the true ω exceeds ``FAST_WHEEL_RADPS``, and the time
  shift of z1 (whole periods) that minimises it, with the RMSE at that shift
  (:func:`best_shift`); the periods with any fault flag raised in a fault-free scenario
  (``false_flag_periods``: false alarms).

With ``--mismatch``: the five-phase run of ``MISMATCH_SCENARIO`` with each ECU nominal value
(``ecu.nominal``, DESIGN §10) set to ``MISMATCH_FACTORS`` times the rig's, one at a time.

    hil-bench bench abs                                    # prints the tables
    python -m hil_bench.bench.abs --plots docs/results     # the same, and the plots
    python -m hil_bench.bench.abs --set KEY=VALUE ...      # every case with extra overrides
    python -m hil_bench.bench.abs --mismatch               # nominal-vs-rig mismatch rows

References: issue 4 (goals); slides part I (the figures reproduced); docs/estimators_xbs.md and
docs/control.md (the observers and controllers).
"""

from __future__ import annotations

import argparse
import math
import tempfile
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from hil_bench.bench.wheel_speed import delay_s
from hil_bench.runner.assemble import observers
from hil_bench.runner.run import run_scenario
from hil_bench.scenario.load import load_scenario
from hil_bench.scenario.params import wheel_speed_params
from hil_bench.scenario.schema import Scenario

REPO = Path(__file__).resolve().parents[2]
SCENARIO_GLOB = "abs_*.yaml"
#: (controller, signals) run on every scenario, in table order.
CONTROLLERS = (("five_phase", "estimated"), ("xbs_hybrid", "estimated"), ("five_phase", "true"))
#: The scenario of the upper-bound row: slip controller on truth (its default target λ* = −0.17
#: is dry asphalt's peak slip).
UPPER_BOUND_SCENARIO = "abs_dry_asphalt.yaml"
#: Mean |XBS error| after a μ-jump is taken over this window.
POST_JUMP_WINDOW_S = 0.5
#: Re-converged: |XBS error| below this ...
RECONVERGED_ERROR = 0.5
#: ... for at least this long without a break.
RECONVERGED_HOLD_S = 0.05
#: Samples with the slip below this are left out of the ``*_shallow`` XBS errors.
SHALLOW_SLIP = -0.5
#: z1 errors are split at this duration of the time-stamping fit window.
LONG_FIT_WINDOW_S = 0.05
#: The z1 goal of issue 11 is scored where the wheel turns faster than this (true ω).
FAST_WHEEL_RADPS = 25.0
#: Largest time shift of z1 searched for its best alignment with truth.
MAX_Z1_SHIFT_S = 0.01
#: The four XBS estimates: row-key suffix -> ecu.csv column.
XBS_COLUMNS = {
    "sa": "xbs_switched_adaptive",
    "as": "xbs_augmented_state",
    "sa_true_z1": "switched_adaptive_true_z1",
    "as_true_z1": "augmented_state_true_z1",
}

ROW_KEYS = (
    "scenario",
    "controller",
    "signals",
    "stopped",
    "distance_m",
    "ideal_distance_m",
    "efficiency",
    "friction_utilisation",
    "wheel_lock_s",
    "z1_rms_mps2",
    "z1_rmse_mps2",
    "z1_rmse_short_window_mps2",
    "z1_rmse_long_window_mps2",
    "long_window_share",
    "z1_delay_ms",
    "z1_rmse_fast_mps2",
    "z1_best_shift_ms",
    "z1_rmse_fast_shifted_mps2",
    "false_flag_periods",
    *(f"xbs_rmse_{k}" for k in XBS_COLUMNS),
    *(f"xbs_rmse_{k}_shallow" for k in XBS_COLUMNS),
    "theta_final",
    "theta_final_true_z1",
    "theta_true",
    "jump_s",
    *(f"post_jump_mae_{k}" for k in XBS_COLUMNS),
    *(f"reconvergence_s_{k}" for k in XBS_COLUMNS),
)


@dataclass(frozen=True)
class Case:
    """One run of the bench: a scenario file, its controller and signals, extra overrides."""

    file: Path
    controller: str
    signals: str
    extra: tuple[str, ...] = ()
    label: str = ""  #: names the run folder apart from others of the same scenario

    def load(self) -> Scenario:
        overrides = [f"controller.type={self.controller}", f"controller.signals={self.signals}"]
        return load_scenario(self.file, [*overrides, *self.extra])

    @property
    def folder(self) -> str:
        name = f"{self.file.stem}__{self.controller}__{self.signals}"
        return f"{name}__{self.label}" if self.label else name


def _comparable(scenario: Scenario) -> dict[str, Any]:
    data = scenario.to_dict()
    data.pop("name")
    data.pop("description", None)
    return data


def bench_cases(scenarios_dir: Path = REPO / "scenarios", extra: Sequence[str] = ()) -> list[Case]:
    """Every ABS scenario × :data:`CONTROLLERS` (duplicates dropped), then the upper bound."""
    cases: list[Case] = []
    seen: list[dict[str, Any]] = []
    for file in sorted(scenarios_dir.glob(SCENARIO_GLOB)):
        for controller, signals in CONTROLLERS:
            case = Case(file, controller, signals, tuple(extra))
            content = _comparable(case.load())
            if content not in seen:
                seen.append(content)
                cases.append(case)
    cases.append(Case(scenarios_dir / UPPER_BOUND_SCENARIO, "slip_truth", "true", tuple(extra)))
    return cases


#: Nominal-vs-rig mismatch rows (issue 11, DESIGN §10): each ECU nominal value set to a factor
#: times the rig's, one at a time, on this scenario (five-phase ABS on estimated signals).
MISMATCH_SCENARIO = "abs_dry_asphalt.yaml"
MISMATCH_KEYS = (
    "brake.gain_nm_per_bar",
    "wheel.vertical_load_n",
    "wheel.inertia_kgm2",
    "wheel.radius_m",
    "brake.delay_s",
)
MISMATCH_FACTORS = (0.8, 0.9, 1.1, 1.2)


def mismatch_cases(
    scenarios_dir: Path = REPO / "scenarios",
    extra: Sequence[str] = (),
    scenario: str = MISMATCH_SCENARIO,
    keys: Sequence[str] = MISMATCH_KEYS,
    factors: Sequence[float] = MISMATCH_FACTORS,
) -> list[tuple[str, float, Case]]:
    """(key, factor, case) for every mismatch row; first the matched calibration (factor 1)."""
    file = scenarios_dir / scenario
    rig = load_scenario(file, list(extra)).rig
    out = [("", 1.0, Case(file, "five_phase", "estimated", tuple(extra)))]
    for key in keys:
        section, name = key.split(".")
        value = getattr(getattr(rig, section), name)
        for factor in factors:
            nominal = f"ecu.nominal.{key}={value * factor!r}"
            case = Case(file, "five_phase", "estimated", (*extra, nominal), f"{name}x{factor:g}")
            out.append((key, factor, case))
    return out


def run_mismatch_bench(
    out_dir: Path | None = None, cases: Sequence[tuple[str, float, Case]] | None = None
) -> list[dict[str, Any]]:
    """Run the mismatch rows (default :func:`mismatch_cases`): each row is :func:`run_case`'s
    with the perturbed ``key`` and its ``factor`` (nominal / rig)."""
    cases = mismatch_cases() if cases is None else cases
    if out_dir is None:
        with tempfile.TemporaryDirectory(prefix="hil_bench_mismatch_") as tmp:
            return run_mismatch_bench(Path(tmp), cases)
    rows = []
    for key, factor, case in cases:
        row, _ = run_case(case, Path(out_dir))
        rows.append({"key": key or "(matched)", "factor": factor, **row})
    return rows


def format_mismatch_table(rows: Sequence[dict[str, Any]]) -> str:
    """The mismatch rows as a Markdown table; Δ efficiency against the matched row."""
    matched = next((r for r in rows if r["factor"] == 1.0), None)
    base = matched["efficiency"] if matched is not None else None
    lines = [
        "| nominal key | nominal / rig | efficiency | Δ efficiency | wheel lock s "
        f"| z1 RMSE ω > {FAST_WHEEL_RADPS:.0f} | best shift ms | XBS RMSE SA | AS "
        "| false-flag periods |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        eff = r["efficiency"] if r["stopped"] else None
        delta = None if eff is None or base is None else eff - base
        lines.append(
            f"| {r['key']} | {r['factor']:g} | {_num(eff, 3)} | {_num(delta, 3)} "
            f"| {_num(r['wheel_lock_s'], 3)} | {_num(r['z1_rmse_fast_mps2'], 2)} "
            f"| {_num(r['z1_best_shift_ms'], 0)} | {_num(r['xbs_rmse_sa'], 2)} "
            f"| {_num(r['xbs_rmse_as'], 2)} | {r['false_flag_periods']} |"
        )
    return "\n".join(lines)


def read_csv(path: Path) -> dict[str, np.ndarray]:
    """A run-folder CSV as named float columns (empty cells are NaN)."""
    data = np.genfromtxt(path, delimiter=",", names=True)
    return {name: np.asarray(data[name], dtype=float) for name in data.dtype.names}


def reconvergence_time_s(
    t_s: np.ndarray,
    error: np.ndarray,
    jump_s: float,
    valid: np.ndarray,
    threshold: float = RECONVERGED_ERROR,
    hold_s: float = RECONVERGED_HOLD_S,
) -> float | None:
    """Time from ``jump_s`` to the first sample from which |error| < threshold for ``hold_s``.

    Only samples with ``valid`` (the stop: v_x above the stop speed) count: None if the error
    does not settle like that before the stop ends. The hold is counted in samples (``hold_s``
    over the median period, rounded): at 1 kHz, 50 consecutive samples for 50 ms.
    """
    period_s = float(np.median(np.diff(t_s)))
    need = max(1, round(hold_s / period_s))
    ok = (np.abs(error) < threshold) & valid
    run = 0
    for i in np.nonzero(t_s >= jump_s)[0]:
        run = run + 1 if ok[i] else 0
        if run >= need:
            return float(t_s[i - need + 1] - jump_s)
    return None


def post_jump_mae(
    t_s: np.ndarray,
    error: np.ndarray,
    jump_s: float,
    valid: np.ndarray,
    window_s: float = POST_JUMP_WINDOW_S,
) -> float | None:
    """Mean |error| over [jump_s, jump_s + window_s) within ``valid`` (None if empty)."""
    mask = (t_s >= jump_s) & (t_s < jump_s + window_s) & valid & np.isfinite(error)
    return float(np.mean(np.abs(error[mask]))) if mask.any() else None


def fit_window_s(scenario: Scenario, omega_radps: np.ndarray) -> np.ndarray:
    """Duration of the ECU's time-stamping fit window at the wheel speed ``omega_radps``.

    n edges of the fit, every s-th one, 2π/N_e apart in angle (Merry 2010: the window is a
    number of events, so its duration grows as the wheel slows), capped by
    ``fit_window_max_s`` when set.
    """
    p = wheel_speed_params(scenario)
    angle_rad = p.fit_events * p.fit_skip * 2.0 * math.pi / p.edges_per_rev
    with np.errstate(divide="ignore"):
        window = angle_rad / np.abs(omega_radps)
    cap = p.fit_window_max_s
    return window if cap is None else np.minimum(window, cap)


def oracle_theta(scenario: Scenario, truth: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The switched adaptive observer on the true z1, as the monitor runs it, with its θ̂.

    The inputs of ``Monitor._oracle_xbs``: true z1, slip, v̇_x, and the backward difference
    of the true pressure over each period. Returns ``xbs``, ``theta_c``, ``theta_d``.
    """
    obs = observers(scenario)["switched_adaptive"]
    obs.reset()
    dt_s = 1.0 / scenario.controller.rate_hz
    p = truth["pressure_bar"]
    u_pa_per_s = np.diff(p, prepend=p[:1]) * 1e5 / dt_s
    out = np.empty((len(p), 3))
    rows = zip(
        truth["z1_true_mps2"],
        u_pa_per_s,
        truth["vx_mps"],
        truth["slip"],
        truth["ax_mps2"],
        strict=True,
    )
    for k, (z1, u, vx, slip, ax) in enumerate(rows):
        est = obs.step(float(z1), float(u), float(vx), dt_s, float(slip), float(ax))
        out[k] = (est.xbs_hat, est.theta_c, est.theta_d)
    return {"xbs": out[:, 0], "theta_c": out[:, 1], "theta_d": out[:, 2]}


@dataclass(frozen=True)
class RunData:
    """What a row is computed from (kept for the plots)."""

    case: Case
    scenario: Scenario
    summary: dict[str, Any]
    truth: dict[str, np.ndarray]
    ecu: dict[str, np.ndarray]
    oracle: dict[str, np.ndarray]
    jump_s: float | None


def best_shift(
    estimate: np.ndarray, truth: np.ndarray, mask: np.ndarray, period_s: float
) -> tuple[float, float] | None:
    """(shift s, RMSE) of the time shift of ``estimate`` (> 0: the estimate is late) that
    minimises its RMS error against ``truth`` over ``mask``, whole periods within
    ±:data:`MAX_Z1_SHIFT_S`; None if the mask is empty."""
    n = len(truth)
    best: tuple[float, float] | None = None
    max_shift = round(MAX_Z1_SHIFT_S / period_s)
    for shift in range(-max_shift, max_shift + 1):
        k = np.nonzero(mask)[0]
        k = k[(k + shift >= 0) & (k + shift < n)]
        if len(k) == 0:
            continue
        rmse = float(np.sqrt(np.mean((estimate[k + shift] - truth[k]) ** 2)))
        if best is None or rmse < best[1]:
            best = (shift * period_s, rmse)
    return best


def _rms(x: np.ndarray) -> float | None:
    x = x[np.isfinite(x)]
    with np.errstate(over="ignore"):  # a diverged estimate gives inf, shown as such
        return float(np.sqrt(np.mean(x * x))) if x.size else None


def run_case(case: Case, out_dir: Path) -> tuple[dict[str, Any], RunData]:
    """Run one case into ``out_dir / case.folder`` and compute its row."""
    scenario = case.load()
    run_dir = out_dir / case.folder
    summary = run_scenario(scenario, run_dir, show_progress=False)
    truth = read_csv(run_dir / "truth.csv")
    ecu = read_csv(run_dir / "ecu.csv")
    oracle = oracle_theta(scenario, truth)
    if not np.array_equal(oracle["xbs"], ecu["switched_adaptive_true_z1"], equal_nan=True):
        raise RuntimeError(
            f"{case.folder}: the re-run true-z1 observer differs from the monitor's "
            "(switched_adaptive_true_z1): its θ̂ would not be that observer's"
        )
    t = truth["t_s"]
    onset_s = scenario.braking.start_s
    in_stop = (t >= onset_s) & (truth["vx_mps"] >= scenario.braking.stop_speed_mps)
    # the summary's XBS window (monitor/summary.py): from the warm-up after the onset to the stop
    est = summary["estimation"]
    window = in_stop & (t >= onset_s + est["warmup_s"]["xbs_after_onset"])
    shallow = window & (truth["slip"] >= SHALLOW_SLIP)
    z1_err = ecu["z1_mps2"] - truth["z1_true_mps2"]
    long_fit = fit_window_s(scenario, truth["omega_radps"]) > LONG_FIT_WINDOW_S
    period_s = 1.0 / scenario.controller.rate_hz
    z1_delay = (
        delay_s(ecu["z1_mps2"][window], truth["z1_true_mps2"][window], period_s)
        if window.sum() > 1
        else None
    )
    fast = window & (truth["omega_radps"] > FAST_WHEEL_RADPS)
    shifted = best_shift(ecu["z1_mps2"], truth["z1_true_mps2"], fast, period_s)
    changes = scenario.road.changes
    jump_s = float(changes[0].at_s) if changes else None
    stop = summary["stop"]
    row: dict[str, Any] = {
        "scenario": scenario.name,
        "controller": case.controller,
        "signals": case.signals,
        "stopped": stop["stopped"],
        "distance_m": stop["distance_m"],
        "ideal_distance_m": stop["ideal_distance_m"],
        "efficiency": stop["efficiency"],
        "friction_utilisation": stop["friction_utilisation"],
        "wheel_lock_s": stop["wheel_lock_s"],
        "z1_rms_mps2": _rms(truth["z1_true_mps2"][window]),
        "z1_rmse_mps2": _rms(z1_err[window]),
        "z1_rmse_short_window_mps2": _rms(z1_err[window & ~long_fit]),
        "z1_rmse_long_window_mps2": _rms(z1_err[window & long_fit]),
        "long_window_share": float(np.mean(long_fit[window])) if window.any() else None,
        "z1_delay_ms": None if z1_delay is None else z1_delay * 1e3,
        "z1_rmse_fast_mps2": _rms(z1_err[fast]),
        "z1_best_shift_ms": None if shifted is None else shifted[0] * 1e3,
        "z1_rmse_fast_shifted_mps2": None if shifted is None else shifted[1],
        # fault-free scenarios: every period with a fault flag raised is a false alarm
        "false_flag_periods": int(np.count_nonzero(ecu["fault_flags"]))
        if not scenario.faults
        else None,
        "theta_final": est["theta_final"],
        "theta_final_true_z1": [float(oracle["theta_c"][-1]), float(oracle["theta_d"][-1])],
        "theta_true": est["theta_true"],
        "jump_s": jump_s,
    }
    for key, column in XBS_COLUMNS.items():
        error = ecu[column] - truth["xbs"]
        row[f"xbs_rmse_{key}"] = _rms(error[window])
        row[f"xbs_rmse_{key}_shallow"] = _rms(error[shallow])
        if jump_s is None:
            row[f"post_jump_mae_{key}"] = row[f"reconvergence_s_{key}"] = None
        else:
            row[f"post_jump_mae_{key}"] = post_jump_mae(t, error, jump_s, in_stop)
            row[f"reconvergence_s_{key}"] = reconvergence_time_s(t, error, jump_s, in_stop)
    return {k: row[k] for k in ROW_KEYS}, RunData(
        case, scenario, summary, truth, ecu, oracle, jump_s
    )


#: The runs plotted: (scenario file stem, controller, signals) -> PNG name.
PLOTS = {
    ("abs_dry_asphalt", "five_phase", "estimated"): "xbs_abs_dry_asphalt_five_phase.png",
    ("abs_mu_jump_wet_dry", "xbs_hybrid", "estimated"): "xbs_abs_mu_jump_wet_dry_xbs_hybrid.png",
    ("abs_snow", "five_phase", "estimated"): "xbs_abs_snow_five_phase.png",
    ("abs_perturbed_measurements", "five_phase", "true"): "xbs_abs_perturbed_five_phase_true.png",
}


def run_abs_bench(
    out_dir: Path | None = None,
    plots_dir: Path | None = None,
    cases: Sequence[Case] | None = None,
) -> list[dict[str, Any]]:
    """Run every case (default :func:`bench_cases`) into ``out_dir`` (default: a temporary
    folder, removed afterwards) and return the rows; write the :data:`PLOTS` to ``plots_dir``."""
    cases = bench_cases() if cases is None else cases
    if out_dir is None:
        with tempfile.TemporaryDirectory(prefix="hil_bench_abs_") as tmp:
            return run_abs_bench(Path(tmp), plots_dir, cases)
    rows = []
    for case in cases:
        row, data = run_case(case, Path(out_dir))
        rows.append(row)
        name = PLOTS.get((case.file.stem, case.controller, case.signals))
        if plots_dir is not None and name is not None:
            plot_run(data, Path(plots_dir) / name)
    return rows


def _num(value: float | None, digits: int) -> str:
    if value is None or math.isnan(value):
        return "–"
    return f"{value:.{digits}f}" if math.isfinite(value) else "inf"  # a diverged estimate


def _pair(values: Sequence[float] | None, digits: int = 1) -> str:
    return "–" if values is None else "(" + ", ".join(_num(v, digits) for v in values) + ")"


def _ms(value: float | None) -> str:
    return "never" if value is None else f"{value * 1e3:.0f}"


def format_table(rows: Sequence[dict[str, Any]]) -> str:
    """The rows as three Markdown tables: the stop, the z1 and XBS estimation, the μ-jumps."""
    lines = [
        "| scenario | controller | signals | distance m | ideal m | efficiency "
        "| friction util. | wheel lock s |",
        "|---|---|---|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        eff = _num(r["efficiency"], 3) if r["stopped"] else "not stopped"
        lines.append(
            f"| {r['scenario']} | {r['controller']} | {r['signals']} | {_num(r['distance_m'], 2)} "
            f"| {_num(r['ideal_distance_m'], 2)} | {eff} | {_num(r['friction_utilisation'], 3)} "
            f"| {_num(r['wheel_lock_s'], 3)} |"
        )
    lines += [
        "",
        "XBS RMSE: all of the window (in brackets: without λ < −0.5). z1 RMSE: all; fit window "
        f"≤ / > {LONG_FIT_WINDOW_S * 1e3:.0f} ms (share of the time with the long one).",
        "",
        "| scenario | controller | signals | z1 RMS | z1 RMSE | short / long window (share) "
        f"| z1 delay ms | z1 RMSE ω > {FAST_WHEEL_RADPS:.0f} | best shift ms (RMSE) "
        "| XBS RMSE SA | AS | SA true z1 | AS true z1 "
        "| θ̂ final (c, d) | θ̂ final, true z1 | θ true |",
        "|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        xbs = " | ".join(
            f"{_num(r[f'xbs_rmse_{k}'], 2)} ({_num(r[f'xbs_rmse_{k}_shallow'], 2)})"
            for k in XBS_COLUMNS
        )
        split = (
            f"{_num(r['z1_rmse_short_window_mps2'], 1)} / {_num(r['z1_rmse_long_window_mps2'], 1)}"
            f" ({_num(r['long_window_share'], 2)})"
        )
        lines.append(
            f"| {r['scenario']} | {r['controller']} | {r['signals']} "
            f"| {_num(r['z1_rms_mps2'], 1)} | {_num(r['z1_rmse_mps2'], 1)} | {split} "
            f"| {_num(r['z1_delay_ms'], 1)} | {_num(r['z1_rmse_fast_mps2'], 2)} "
            f"| {_num(r['z1_best_shift_ms'], 0)} ({_num(r['z1_rmse_fast_shifted_mps2'], 2)}) "
            f"| {xbs} "
            f"| {_pair(r['theta_final'])} | {_pair(r['theta_final_true_z1'])} "
            f"| {_pair(r['theta_true'])} |"
        )
    jumps = [r for r in rows if r["jump_s"] is not None]
    if jumps:
        lines += [
            "",
            f"Mean |XBS error| over the {POST_JUMP_WINDOW_S} s after the μ-jump; re-convergence: "
            f"from the jump until |error| < {RECONVERGED_ERROR} for "
            f"{RECONVERGED_HOLD_S * 1e3:.0f} ms (never: not before the stop speed).",
            "",
            "| scenario | controller | signals | jump s | error after: SA | AS | SA true z1 "
            "| AS true z1 | re-convergence ms: SA | AS | SA true z1 | AS true z1 |",
            "|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
        ]
        for r in jumps:
            mae = " | ".join(_num(r[f"post_jump_mae_{k}"], 2) for k in XBS_COLUMNS)
            conv = " | ".join(_ms(r[f"reconvergence_s_{k}"]) for k in XBS_COLUMNS)
            lines.append(
                f"| {r['scenario']} | {r['controller']} | {r['signals']} "
                f"| {_num(r['jump_s'], 2)} | {mae} | {conv} |"
            )
    return "\n".join(lines)


def plot_run(data: RunData, path: Path) -> None:
    """The slides' figures for one run: XBS true vs both observers (estimated and true z1),
    θ̂ vs true, z1 estimated vs true, ABS phase and pressure."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path.parent.mkdir(parents=True, exist_ok=True)
    tr, ecu, oracle = data.truth, data.ecu, data.oracle
    t = tr["t_s"]
    onset = data.scenario.braking.start_s
    stop = data.scenario.braking.stop_speed_mps
    below = np.nonzero((t >= onset) & (tr["vx_mps"] < stop))[0]
    t_end = float(t[below[0]]) if below.size else float(t[-1])
    show = (t >= onset - 0.05) & (t <= t_end + 0.02)
    ts = t[show]
    fig, axes = plt.subplots(5, 1, figsize=(12, 15), sharex=True)

    ax = axes[0]
    ax.plot(ts, tr["xbs"][show], "k", lw=2.0, label="true XBS")
    ax.plot(ts, ecu["xbs_switched_adaptive"][show], "C0", lw=1.0, label="switched adaptive")
    ax.plot(ts, ecu["xbs_augmented_state"][show], "C6", lw=1.0, label="augmented state")
    ax.plot(
        ts,
        ecu["switched_adaptive_true_z1"][show],
        "C9",
        lw=1.0,
        ls="--",
        label="switched adaptive, true z1",
    )
    ax.plot(
        ts,
        ecu["augmented_state_true_z1"][show],
        "C4",
        lw=1.0,
        ls="--",
        label="augmented state, true z1",
    )
    span = tr["xbs"][show]
    ax.set_ylim(min(-5.0, float(span.min()) - 5.0), float(span.max()) + 10.0)
    ax.set_ylabel("XBS dμ/dλ")
    ax.set_title("Real vs estimated XBS (z1 from the Part II estimates, and true z1)")

    ax = axes[1]
    for name, color in (("c", "C0"), ("d", "C3")):
        ax.plot(
            ts, tr[f"theta_{name}_true"][show], color=color, lw=2.0, alpha=0.5, label=f"{name} true"
        )
        ax.plot(ts, ecu[f"theta_{name}"][show], color=color, lw=1.0, label=f"{name}̂")
        ax.plot(
            ts,
            oracle[f"theta_{name}"][show],
            color=color,
            lw=1.0,
            ls="--",
            label=f"{name}̂, true z1",
        )
    ax.set_yscale("symlog", linthresh=10.0)
    ax.set_ylabel("θ = (c, d)")
    ax.set_title("θ̂ vs true (plant convention c = c2, d = c2·c3)")

    ax = axes[2]
    ax.plot(ts, ecu["z1_mps2"][show], "C0", lw=0.8, label="z1 = R·α̂ − v̇_x (ECU)")
    ax.plot(ts, tr["z1_true_mps2"][show], "k", lw=1.2, label="z1 true")
    ax.set_ylabel("z1 (m/s²)")
    ax.set_title("Wheel acceleration offset: estimated vs true")

    ax = axes[3]
    ax.plot(ts, ecu["pressure_cmd_bar"][show], "C1", lw=1.0, label="command")
    ax.plot(ts, ecu["pressure_meas_bar"][show], "C2", lw=0.8, label="measured")
    ax.plot(ts, tr["pressure_bar"][show], "k", lw=1.0, ls="--", label="actual")
    ax.set_ylabel("pressure (bar)")
    twin = ax.twinx()
    twin.step(ts, ecu["abs_phase"][show], "C7", lw=0.8, where="post", label="ABS phase")
    twin.set_ylabel("ABS phase")
    ax.set_title("ABS phase and brake pressure")

    ax = axes[4]
    ax.plot(ts, tr["slip"][show], "k", lw=1.0, label="slip λ (true)")
    ax.set_ylabel("slip λ")
    ax.set_ylim(max(-1.05, float(tr["slip"][show].min()) - 0.02), 0.02)
    ax.set_xlabel("t (s)")
    ax.set_title("Slip")

    for ax in axes:
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize=8, ncol=3)
        if data.jump_s is not None:
            ax.axvline(data.jump_s, color="C3", lw=0.8, ls=":")
    stop_s = data.summary["stop"]
    fig.suptitle(
        f"{data.scenario.name}, {data.case.controller} on {data.scenario.controller.signals} "
        f"signals: efficiency {_num(stop_s['efficiency'], 3)}"
    )
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--plots", type=Path, default=None, help="write PNG plots to this folder")
    parser.add_argument("--out", type=Path, default=None, help="keep the run folders here")
    parser.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="an extra scenario override applied to every case (repeatable)",
    )
    parser.add_argument(
        "--mismatch",
        action="store_true",
        help="run the nominal-vs-rig mismatch rows (ecu.nominal ±10/20 %%) instead",
    )
    args = parser.parse_args(argv)
    start = time.perf_counter()
    if args.mismatch:
        rows = run_mismatch_bench(args.out, mismatch_cases(extra=args.overrides))
        print(format_mismatch_table(rows))
    else:
        rows = run_abs_bench(args.out, args.plots, bench_cases(extra=args.overrides))
        print(format_table(rows))
    print(f"\n{len(rows)} runs, {time.perf_counter() - start:.0f} s wall")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
