"""Benchmark of the wheel-speed estimators (issue 3): raw, compensated and each baseline.

For each speed-reference scenario (the shipped ``encoder_*`` files and an ABS-like oscillation
built here) the plant runs once, open loop; every method then runs on the same edge events at
the control rate. Per method: RMS error of ω and α against the plant's truth after the
warm-up, the reduction in dB relative to raw time-stamping, the delay (the lag that maximises
the cross-correlation of the estimate with truth, interpolated between samples) and the CPU
time per control step.

    python -m hil_bench.bench.wheel_speed [--plots DIR] [--variants]   # prints the table
    hil-bench bench wheel-speed                                         # the same table

References: issue 3 (goals); slides part II (the experiments reproduced).
"""

from __future__ import annotations

import argparse
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from hil_bench.estimators import jit
from hil_bench.estimators.drum_speed import DrumSpeedFilter, DrumSpeedParams
from hil_bench.estimators.wheel_speed import METHODS, WheelSpeedEstimator, WheelSpeedParams
from hil_bench.messages import EncoderEdge
from hil_bench.plant.plant import Plant
from hil_bench.plant.presets import plant_params_from_dict
from hil_bench.scenario.load import load_scenario, scenario_from_dict
from hil_bench.scenario.schema import Scenario

REPO = Path(__file__).resolve().parents[2]
SCENARIO_FILES = (
    "encoder_constant_32mps.yaml",
    "encoder_piecewise_constant.yaml",
    "encoder_piecewise_linear.yaml",
    "encoder_smooth.yaml",
)
#: Errors are measured from this time on (the compensation converges within ~0.3 s at 32 m/s;
#: the tooth table needs 1.5 revolutions of history before it learns at all).
WARMUP_S = 1.0
#: Largest lag searched by the cross-correlation.
MAX_LAG_S = 0.05

#: ABS-like wheel-speed oscillation: the drum held at 20 m/s; after 1 s of free rolling (where
#: an ECU would learn its encoder) the brake pressure oscillates between 0 and 60 bar at 6 Hz
#: (open loop), so the wheel cycles in slip like under ABS: slip up to ≈ 12 %, α between
#: ≈ −145 and +265 rad/s² (the spin-up after each release is the sharp part).
ABS_LIKE_FREQUENCY_HZ = 6.0
ABS_LIKE_START_S = 1.0
ABS_LIKE_AMPLITUDE_BAR = 30.0


def _abs_like_pressure_bar(t_s: float) -> float:
    if t_s < ABS_LIKE_START_S:
        return 0.0
    phase = 2.0 * math.pi * ABS_LIKE_FREQUENCY_HZ * (t_s - ABS_LIKE_START_S)
    return ABS_LIKE_AMPLITUDE_BAR * (1.0 - math.cos(phase))


ABS_LIKE: dict[str, Any] = {
    "name": "abs_like_oscillation",
    "description": "Drum at 20 m/s; from 1 s brake pressure 30 ± 30 bar at 6 Hz: ABS-like cycles",
    "duration_s": 3.0,
    "seed": 1,
    "rig": {
        "preset": "tudelft",
        "drum": {"mode": "speed_profile", "profile_mps": [[0.0, 20.0], [3.0, 20.0]]},
    },
    "road": {"surface": "dry_asphalt"},
    "braking": {"start_s": ABS_LIKE_START_S},
    "controller": {
        "type": "pressure_profile",
        "profile_bar": [
            [round(float(t), 6), round(_abs_like_pressure_bar(float(t)), 4)]
            for t in np.arange(0.0, 3.0 + 1e-9, 1.0 / (ABS_LIKE_FREQUENCY_HZ * 48.0))
        ],
    },
    "transport": {"kind": "inproc"},
}


@dataclass(frozen=True)
class Recording:
    """One open-loop plant run: each control period's edges and truth."""

    name: str
    t_s: np.ndarray
    edges: list[tuple[EncoderEdge, ...]]
    omega_radps: np.ndarray
    alpha_radps2: np.ndarray
    params: WheelSpeedParams  #: estimator parameters matching the rig's encoder
    #: the ECU's inputs of the model-aided method: measured pressure (Pa), drum v_x, v̇_x
    inputs: np.ndarray | None = None


def record(scenario: Scenario) -> Recording:
    """Run the plant of ``scenario`` open loop (its pressure profile, or no brake)."""
    rig = scenario.to_dict()["rig"]
    period_s = 1.0 / scenario.controller.rate_hz
    plant = Plant(
        plant_params_from_dict(rig, scenario.road.schedule(), period_s, seed=scenario.seed)
    )
    profile = (
        scenario.controller.profile_bar if scenario.controller.type == "pressure_profile" else None
    )
    if profile is not None:
        times_s, bars = (np.array(column, dtype=float) for column in zip(*profile, strict=True))
    n = round(scenario.duration_s / period_s)
    t = np.empty(n)
    omega = np.empty(n)
    alpha = np.empty(n)
    edges: list[tuple[EncoderEdge, ...]] = []
    inputs = np.empty((n, 3))
    drum = DrumSpeedFilter(DrumSpeedParams(period_s=period_s))
    for k in range(n):
        command = 0.0 if profile is None else float(np.interp(k * period_s, times_s, bars))
        frame, truth = plant.step(command)
        t[k], omega[k], alpha[k] = truth.t_s, truth.omega_radps, truth.alpha_radps2
        edges.append(frame.edges)
        vx = drum.step(frame.drum_speed.speed_mps)  # as the ECU filters it
        inputs[k] = (frame.pressure.pressure_bar * 1e5, vx.vx_mps, vx.vx_dot_mps2)
    encoder = rig["encoder"]
    configured = scenario.ecu.wheel_speed
    base = (
        configured if isinstance(configured, WheelSpeedParams) else WheelSpeedParams(**configured)
    )
    wheel, brake = rig["wheel"], rig["brake"]
    params = replace(
        base,
        teeth=encoder["teeth"],
        edges=encoder["edges"],
        timer_tick_s=encoder["timer_tick_s"],
        radius_m=wheel["radius_m"],
        inertia_kgm2=wheel["inertia_kgm2"],
        vertical_load_n=wheel["vertical_load_n"],
        brake_gain_nm_per_bar=brake["gain_nm_per_bar"],
    )
    return Recording(scenario.name, t, edges, omega, alpha, params, inputs)


def estimate(recording: Recording, params: WheelSpeedParams) -> tuple[np.ndarray, float]:
    """Run one estimator over a recording; columns ω_raw, α_raw, ω, α; and CPU µs per step.

    CPU time of this process (``time.process_time``), not wall time: on a shared machine the
    wall time of a step also counts the other processes' turns.
    """
    est = WheelSpeedEstimator(params)
    jit.warm_up()  # the kernels' machine code loaded outside the timed steps
    out = np.empty((len(recording.t_s), 4))
    cpu_s = 0.0
    inputs = recording.inputs
    for k, (t_s, edges) in enumerate(zip(recording.t_s, recording.edges, strict=True)):
        start = time.process_time()
        if inputs is not None:
            est.set_inputs(*inputs[k])
        est.push_edges(edges)
        w = est.estimate(float(t_s))
        cpu_s += time.process_time() - start
        out[k] = (w.omega_raw_radps, w.alpha_raw_radps2, w.omega_radps, w.alpha_radps2)
    return out, cpu_s / len(recording.t_s) * 1e6


def rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(x * x)))


def delay_s(estimate: np.ndarray, truth: np.ndarray, period_s: float) -> float | None:
    """The lag (s, > 0: the estimate is late) maximising the cross-correlation with truth.

    Both signals have their mean removed; the peak is refined by a parabola through the three
    samples around it. None if truth does not vary (nothing to correlate with).
    """
    x = estimate - estimate.mean()
    y = truth - truth.mean()
    if float(np.std(y)) <= 1e-9 * max(1.0, float(np.abs(truth).max())):
        return None
    max_lag = round(MAX_LAG_S / period_s)
    n = len(x)
    lags = np.arange(-max_lag, max_lag + 1)
    corr = np.array(
        [float(np.dot(x[max(0, L) : n + min(0, L)], y[max(0, -L) : n - max(0, L)])) for L in lags]
    )
    i = int(np.argmax(corr))
    shift = 0.0
    if 0 < i < len(lags) - 1:
        c0, c1, c2 = corr[i - 1], corr[i], corr[i + 1]
        curvature = c0 - 2.0 * c1 + c2
        if curvature < 0.0:
            shift = 0.5 * (c0 - c2) / curvature
    return float((lags[i] + shift) * period_s)


#: Parameter variants of the compensation benchmarked with ``--variants`` (label, overrides);
#: the "m=2 n=20" pair shows the same comparison on a quadratic fit (its own raw baseline).
VARIANTS: tuple[tuple[str, dict[str, Any]], ...] = (
    ("compensated M=20", {"method": "compensated", "harmonics": 20}),
    ("compensated M=30", {"method": "compensated", "harmonics": 30}),
    ("compensated n=20", {"method": "compensated", "fit_events": 20}),
    ("raw m=2 n=20", {"method": "raw", "fit_order": 2, "fit_events": 20}),
    ("compensated m=2 n=20", {"method": "compensated", "fit_order": 2, "fit_events": 20}),
    ("tooth_table m=2 n=20", {"method": "tooth_table", "fit_order": 2, "fit_events": 20}),
)


def bench_recording(
    recording: Recording,
    methods: Sequence[str] = METHODS,
    warmup_s: float = WARMUP_S,
    variants: Sequence[tuple[str, dict[str, Any]]] = (),
) -> tuple[list[dict[str, Any]], dict[str, np.ndarray]]:
    """Rows of the table for one recording, and each method's estimate columns (for plots).

    Every row's dB are relative to the raw time-stamping of the same estimator (same fit).
    """
    period_s = float(recording.t_s[1] - recording.t_s[0])
    keep = recording.t_s >= warmup_s
    w_true, a_true = recording.omega_radps[keep], recording.alpha_radps2[keep]
    rows: list[dict[str, Any]] = []
    traces: dict[str, np.ndarray] = {}
    runs = [(m, replace(recording.params, method=m)) for m in methods]
    runs += [(label, replace(recording.params, **changes)) for label, changes in variants]
    for label, params in runs:
        out, us = estimate(recording, params)
        traces[label] = out
        w_err, a_err = rms(out[keep, 2] - w_true), rms(out[keep, 3] - a_true)
        w_raw, a_raw = rms(out[keep, 0] - w_true), rms(out[keep, 1] - a_true)
        rows.append(
            {
                "scenario": recording.name,
                "method": label,
                "omega_rmse_radps": w_err,
                "alpha_rmse_radps2": a_err,
                "omega_reduction_db": 20.0 * math.log10(w_raw / w_err),
                "alpha_reduction_db": 20.0 * math.log10(a_raw / a_err),
                "omega_delay_ms": _ms(delay_s(out[keep, 2], w_true, period_s)),
                "alpha_delay_ms": _ms(delay_s(out[keep, 3], a_true, period_s)),
                "us_per_step": us,
                "warmup_s": warmup_s,
            }
        )
    return rows, traces


def _ms(value: float | None) -> float | None:
    return None if value is None else value * 1e3


def bench_scenarios() -> list[Scenario]:
    """The shipped speed-reference scenarios, the constant one also at 10 m/s (the lowest speed
    of the issue's constant-speed goal), and the ABS-like oscillation."""
    shipped = [load_scenario(REPO / "scenarios" / name) for name in SCENARIO_FILES]
    slow = load_scenario(
        REPO / "scenarios" / SCENARIO_FILES[0],
        ["name=encoder_constant_10mps", "rig.drum.profile_mps=[[0.0, 10.0], [3.0, 10.0]]"],
    )
    return [shipped[0], slow, *shipped[1:], scenario_from_dict(ABS_LIKE, "<abs_like>")]


def ideal_encoder(scenario: Scenario) -> Scenario:
    """``scenario`` with an error-free code wheel (the wheel's motion is unchanged)."""
    data = scenario.to_dict()
    data["rig"]["encoder"].update(harmonics_rad=[], pitch_error_std_rad=0.0, pulse_width_error=0.0)
    return scenario_from_dict(data, f"<{scenario.name}, ideal encoder>")


def run_wheel_speed_bench(
    plots_dir: Path | None = None,
    methods: Sequence[str] = METHODS,
    warmup_s: float = WARMUP_S,
    variants: bool = False,
) -> list[dict[str, Any]]:
    """Run every scenario and method (and the VARIANTS if asked); optionally write one PNG per
    scenario to ``plots_dir``."""
    rows: list[dict[str, Any]] = []
    for scenario in bench_scenarios():
        recording = record(scenario)
        scenario_rows, traces = bench_recording(
            recording, methods, warmup_s, VARIANTS if variants else ()
        )
        rows.extend(scenario_rows)
        # The same motion seen by a perfect encoder (only the 1 µs timer quantisation left):
        # what the time-stamping itself costs, the floor any encoder compensation can reach.
        ideal_rows, _ = bench_recording(record(ideal_encoder(scenario)), ("raw",), warmup_s)
        rows.append({**ideal_rows[0], "method": "raw, ideal encoder"})
        if plots_dir is not None:
            plot_recording(recording, traces, Path(plots_dir) / f"wheel_speed_{recording.name}.png")
    return rows


def format_table(rows: Sequence[dict[str, Any]]) -> str:
    """The rows as a Markdown table (prints well in a terminal too)."""

    def num(value: float | None, digits: int) -> str:
        return "–" if value is None else f"{value:.{digits}f}"

    lines = [
        "| scenario | method | ω RMSE rad/s | ω dB vs raw | α RMSE rad/s² | α dB vs raw "
        "| ω delay ms | α delay ms | CPU µs/step |",
        "|---|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        lines.append(
            f"| {r['scenario']} | {r['method']} | {num(r['omega_rmse_radps'], 4)} "
            f"| {num(r['omega_reduction_db'], 1)} | {num(r['alpha_rmse_radps2'], 3)} "
            f"| {num(r['alpha_reduction_db'], 1)} | {num(r['omega_delay_ms'], 2)} "
            f"| {num(r['alpha_delay_ms'], 2)} | {num(r['us_per_step'], 0)} |"
        )
    return "\n".join(lines)


def plot_recording(recording: Recording, traces: dict[str, np.ndarray], path: Path) -> None:
    """ω and α: measured (raw) vs estimated (each method) vs truth, like the slides' figures.

    Left: the whole run; right: a 0.3 s zoom in the middle of the measured part.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path.parent.mkdir(parents=True, exist_ok=True)
    t = recording.t_s
    raw = traces.get("compensated", next(iter(traces.values())))
    keep = t >= WARMUP_S
    t_zoom = 0.5 * (WARMUP_S + float(t[-1])) - 0.15
    zoom = (t >= t_zoom) & (t <= t_zoom + 0.3)
    fig, axes = plt.subplots(2, 2, figsize=(13, 7), sharex="col", width_ratios=(2, 1))
    styles = {"compensated": ("C3", 1.3), "notch": ("C2", 0.9), "tooth_table": ("C4", 0.9)}
    for row, (col, true, label) in enumerate(
        ((0, recording.omega_radps, "ω (rad/s)"), (1, recording.alpha_radps2, "α (rad/s²)"))
    ):
        for ax, part in ((axes[row, 0], slice(None)), (axes[row, 1], zoom)):
            ax.plot(t[part], raw[part, col], color="0.6", lw=0.8, label="measured (raw)")
            for method, (color, lw) in styles.items():
                if method in traces:
                    ax.plot(
                        t[part], traces[method][part, col + 2], color=color, lw=lw, label=method
                    )
            ax.plot(t[part], true[part], "k--", lw=1.0, label="truth")
            ax.grid(True, alpha=0.3)
        axes[row, 0].set_ylabel(label)
        if row == 1:  # α: scale to the measured part (the first fits of a run are wild)
            span = true[keep]
            margin = max(20.0, 0.25 * float(np.ptp(span)))
            axes[row, 0].set_ylim(float(span.min()) - margin, float(span.max()) + margin)
    axes[0, 0].legend(loc="best", fontsize=8)
    axes[1, 0].set_xlabel("t (s)")
    axes[1, 1].set_xlabel("t (s), zoom")
    fig.suptitle(f"{recording.name}: measured vs estimated vs truth")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--plots", type=Path, default=None, help="write PNG plots to this folder")
    parser.add_argument("--variants", action="store_true", help="also run the VARIANTS")
    args = parser.parse_args(argv)
    print(format_table(run_wheel_speed_bench(args.plots, variants=args.variants)))
    print(f"\nerrors after a warm-up of {WARMUP_S} s; delay = lag of the cross-correlation peak")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
