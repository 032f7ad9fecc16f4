"""The XBS observers re-run on the ECU's recorded inputs, against truth (issue 11.3's analysis).

One closed-loop run per shipped ABS scenario (fast inproc) records, period by period, every
call the ECU makes to each observer — (z1, u, v_x, dt, λ, v̇_x, edge period) — the resets it
orders, and the plant's truth. The observers are then re-run on those inputs with the
scenario's parameters plus ``--set`` overrides of ``ecu.xbs_observer`` (e.g.
``gamma_cc_s3_per_m2=2e3``), and scored like ``summary.json``'s ``estimation.xbs_rmse``: RMSE
against the true XBS from 0.1 s after the onset down to the stop speed. With no overrides the
re-run gives the ECU's own estimates bit for bit (checked here, and by a test).

The re-run is exact only where the XBS estimate does not act on the loop: the five-phase ABS
does not read it (every shipped ``abs_*`` scenario but ``abs_xbs_dry_asphalt``), the XBS hybrid
does — there the figures are those of the recorded trajectory, not of a new closed loop.

Per scenario the table gives both RMSEs overall, inside the valid range (the SA's ``valid``
flag) and the squared error's share in the window's worst 0.2 s bin (where a loss comes from).

    python -m hil_bench.bench.xbs_replay                          # the shipped ABS scenarios
    python -m hil_bench.bench.xbs_replay --set k1_pos=200 --set k1_neg=-200
    python -m hil_bench.bench.xbs_replay --scenario scenarios/abs_snow.yaml

References: docs/estimators_xbs.md ("Projection and Zhang's cancellation"), issue 11.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from hil_bench.estimators.switched_adaptive import SwitchedAdaptiveObserver

REPO = Path(__file__).resolve().parents[2]
#: The shipped ABS scenarios whose XBS estimate does not act on the loop (exact re-runs).
DEFAULT_SCENARIOS = tuple(
    REPO / "scenarios" / f"abs_{name}.yaml"
    for name in ("dry_asphalt", "dry_cobblestone", "mu_jump_dry_wet", "mu_jump_wet_dry", "snow",
                 "wet_asphalt")
)  # fmt: skip
#: The summary's XBS window starts this long after the onset (hil_bench.monitor.summary).
XBS_WARMUP_S = 0.1
#: Width of the time bins of the error breakdown.
BIN_S = 0.2
OBSERVERS = ("switched_adaptive", "augmented_state")


class _Recorder:
    """Wraps an observer: passes every call through; keeps the steps' arguments and, as
    ``("reset", args, kwargs)`` entries, the resets ordered from outside."""

    def __init__(self, observer: Any) -> None:
        self.observer = observer
        self.log: list[tuple[str, tuple[Any, ...], dict[str, Any]]] = []
        self.steps = 0

    def __getattr__(self, name: str) -> Any:
        return getattr(self.observer, name)

    def reset(self, *args: Any, **kwargs: Any) -> None:
        self.log.append(("reset", args, kwargs))
        self.observer.reset(*args, **kwargs)

    def step(self, *args: Any, **kwargs: Any) -> Any:
        self.log.append(("step", args, kwargs))
        self.steps += 1
        return self.observer.step(*args, **kwargs)


@dataclasses.dataclass
class Recording:
    """One run: the observers' call logs, the ECU's estimates and the truth, per period."""

    scenario: str
    logs: dict[str, list[tuple[str, tuple[Any, ...], dict[str, Any]]]]
    #: per period, the number of steps each observer had made by its end (the estimate of the
    #: period is that of its last step; a period without a step — the ECU holding the
    #: observers on a fault — keeps the previous estimate, as the ECU does)
    steps_by_period: dict[str, list[int]]
    ecu_xbs: dict[str, np.ndarray]  #: the ECU's XBS estimates per period
    t_s: np.ndarray
    vx_mps: np.ndarray
    xbs_true: np.ndarray
    window: np.ndarray  #: the summary's XBS window (bool per period)


def record(scenario_path: Path, overrides: Sequence[str] = ()) -> Recording:
    """Run the scenario in process (fast) and record what the observers saw and the truth."""
    from hil_bench.runner.assemble import Assembly
    from hil_bench.scenario.load import load_scenario

    assembly = Assembly.from_scenario(load_scenario(scenario_path, list(overrides)))
    ecu = assembly.ecu
    recorders = {name: _Recorder(getattr(ecu, name)) for name in OBSERVERS}
    for name, rec in recorders.items():
        setattr(ecu, name, rec)
    steps: dict[str, list[int]] = {name: [] for name in OBSERVERS}
    ecu_xbs: dict[str, list[float]] = {name: [] for name in OBSERVERS}
    t, vx, xbs = [], [], []
    command: float | None = None
    for _ in range(assembly.n_steps):
        frame, truth = assembly.plant.step(command)
        frame = assembly.sensor_faults.apply(frame, truth.t_s)
        cmd, est = ecu.step(frame.edges, frame.pressure, frame.drum_speed, frame.period_end)
        command = cmd.pressure_cmd_bar
        for name, rec in recorders.items():
            steps[name].append(rec.steps)
        ecu_xbs["switched_adaptive"].append(est.xbs_switched_adaptive)
        ecu_xbs["augmented_state"].append(est.xbs_augmented_state)
        t.append(truth.t_s)
        vx.append(truth.vx_mps)
        xbs.append(truth.xbs)
        if assembly.finished(truth):
            break
    scenario = assembly.scenario
    t_s, vx_mps = np.array(t), np.array(vx)
    onset = scenario.braking.start_s
    window = (t_s >= onset + XBS_WARMUP_S) & (vx_mps >= scenario.braking.stop_speed_mps)
    return Recording(
        scenario=scenario.name,
        logs={name: rec.log for name, rec in recorders.items()},
        steps_by_period=steps,
        ecu_xbs={name: np.array(v) for name, v in ecu_xbs.items()},
        t_s=t_s,
        vx_mps=vx_mps,
        xbs_true=np.array(xbs),
        window=window,
    )


def replay(observer: Any, recording: Recording, name: str) -> tuple[np.ndarray, np.ndarray]:
    """Re-run ``observer`` on the recorded calls of ``name``; its XBS estimate and ``valid``
    flag per period. The ECU's divergence guard (reset and step again on a non-finite θ̂ or an
    arithmetic error, ``hil_bench.ecu.ecu``) is re-enacted from the log: it shows there as a
    reset followed by a second step in the same period."""
    observer.reset()
    estimates: list[Any] = []
    for kind, args, kwargs in recording.logs[name]:
        if kind == "reset":
            observer.reset(*args, **kwargs)
        else:
            estimates.append(observer.step(*args, **kwargs))
    xbs = np.full(len(recording.t_s), np.nan)
    valid = np.zeros(len(recording.t_s), dtype=bool)
    for k, n in enumerate(recording.steps_by_period[name]):
        if n:
            xbs[k], valid[k] = estimates[n - 1].xbs_hat, estimates[n - 1].valid
    return xbs, valid


def observers_for(scenario_path: Path, overrides: Sequence[str]) -> dict[str, Any]:
    """Fresh observers with the scenario's parameters plus ``ecu.xbs_observer`` overrides
    ``KEY=VALUE`` (value parsed as YAML, "1e3" as a number) applied to the switched adaptive
    one."""
    from hil_bench.runner.assemble import observers
    from hil_bench.scenario.load import load_scenario

    obs = observers(load_scenario(scenario_path, []))
    if overrides:
        sa = obs["switched_adaptive"]
        changes = {}
        for item in overrides:
            key, sep, value = item.partition("=")
            if not sep:
                raise ValueError(f"--set expects KEY=VALUE, got {item!r}")
            parsed = yaml.safe_load(value)
            if isinstance(parsed, str):  # YAML 1.1 reads "1e3" as a string
                with contextlib.suppress(ValueError):
                    parsed = float(parsed)
            changes[key.strip()] = parsed
        obs["switched_adaptive"] = SwitchedAdaptiveObserver(
            dataclasses.replace(sa.params, **changes), sa.rig
        )
    return obs


def rmse(estimate: np.ndarray, truth: np.ndarray, mask: np.ndarray) -> float:
    if not mask.any():
        return math.nan
    return float(np.sqrt(np.mean((estimate[mask] - truth[mask]) ** 2)))


def score(recording: Recording, observers: dict[str, Any]) -> dict[str, Any]:
    """Both observers re-run: RMSE overall and in the SA's valid range, the worst 0.2 s bin."""
    out: dict[str, Any] = {"scenario": recording.scenario}
    window, truth, t = recording.window, recording.xbs_true, recording.t_s
    valid_sa = None
    for name in OBSERVERS:
        xbs, valid = replay(observers[name], recording, name)
        if name == "switched_adaptive":
            valid_sa = valid
        err2 = np.where(window, (xbs - truth) ** 2, 0.0)
        total = float(err2.sum())
        start = t[window][0] if window.any() else 0.0
        bins = np.floor((t - start) / BIN_S)
        worst = max(((float(err2[bins == b].sum()), b) for b in np.unique(bins[window])),
                    default=(0.0, 0.0))  # fmt: skip
        out[name] = {
            "rmse": rmse(xbs, truth, window),
            "rmse_valid": rmse(xbs, truth, window & valid_sa),
            "worst_bin_s": start + worst[1] * BIN_S,
            "worst_bin_share": worst[0] / total if total else 0.0,
            "same_as_ecu": bool(np.array_equal(xbs, recording.ecu_xbs[name], equal_nan=True)),
        }
    return out


def format_rows(rows: Sequence[dict[str, Any]], overrides: Sequence[str]) -> str:
    head = "overrides: " + (" ".join(overrides) if overrides else "none (the ECU's own)")
    lines = [
        head,
        "| scenario | SA | AS | SA valid range | AS valid range | worst 0.2 s bin: SA (share)"
        " | AS (share) | = ECU's |",
        "|---|---:|---:|---:|---:|---:|---:|---|",
    ]
    for r in rows:
        sa, aug = r["switched_adaptive"], r["augmented_state"]
        same = "yes" if sa["same_as_ecu"] and aug["same_as_ecu"] else "no"
        lines.append(
            f"| {r['scenario']} | {sa['rmse']:.3f} | {aug['rmse']:.3f} | {sa['rmse_valid']:.3f}"
            f" | {aug['rmse_valid']:.3f} | {sa['worst_bin_s']:.1f} s ({sa['worst_bin_share']:.2f})"
            f" | {aug['worst_bin_s']:.1f} s ({aug['worst_bin_share']:.2f}) | {same} |"
        )
    wins = sum(r["switched_adaptive"]["rmse"] < r["augmented_state"]["rmse"] for r in rows)
    lines.append(f"SA below AS in {wins} of {len(rows)}")
    return "\n".join(lines)


def run_xbs_replay_bench(
    scenarios: Sequence[Path] = (), overrides: Sequence[str] = ()
) -> dict[str, Any]:
    """Every scenario (default: the shipped ABS ones) recorded, then re-run and scored."""
    rows = [score(record(p), observers_for(p, overrides)) for p in scenarios or DEFAULT_SCENARIOS]
    return {"benchmark": "xbs-replay", "overrides": list(overrides), "rows": rows}


def format_result(result: dict[str, Any]) -> str:
    return format_rows(result["rows"], result["overrides"])


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", type=Path, action="append", help="repeatable")
    ap.add_argument(
        "--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
        help="override of the switched adaptive observer's ecu.xbs_observer key (repeatable)",
    )  # fmt: skip
    args = ap.parse_args(argv)
    print(format_result(run_xbs_replay_bench(args.scenario or (), args.overrides)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
