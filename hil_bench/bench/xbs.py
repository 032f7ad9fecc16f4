"""Microbenchmark of the XBS observers' per-period cost (issue 10 scope 3): µs per step.

The inputs are recorded from one closed-loop run of an ABS scenario (default
``scenarios/abs_dry_asphalt.yaml``, fast inproc): every call the ECU makes to each observer
— (z1, u, v_x, dt, λ, v̇_x, edge period) — and the regressor Ψ it pushes to the
persistency-of-excitation monitor. Each part then re-runs on those recorded inputs, from a
reset, ``repeats`` times; the table gives the median over the repeats of the mean CPU µs per
control period (``time.process_time``: on a shared machine wall time also counts the other
processes' slices), plus the mean RK4 sub-steps per period (the kernel's cost is per
sub-step). ``python_op_ns`` — CPU ns of one ``x = a * b + c`` loop iteration, measured in the
same run — tells how fast the machine was (≈ 30–40 ns on an idle core of ours).

    python -m hil_bench.bench.xbs [--scenario FILE] [--repeats N] [--both]
    hil-bench bench xbs                     # once registered in the bench CLI

``--both`` also runs the same measurement in a child process with ``HIL_BENCH_JIT=0`` (the
plain-Python path of the same kernels), so the numba gain is one table. Budget (issue 10):
both observers together ≤ 8 µs per period, the PE monitor ≤ 2 µs.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from hil_bench.estimators import jit, xbs_kernels
from hil_bench.estimators.excitation import ExcitationMonitor, ExcitationParams

REPO = Path(__file__).resolve().parents[2]
DEFAULT_SCENARIO = REPO / "scenarios" / "abs_dry_asphalt.yaml"
#: Budget per control period (issue 10 scope 3).
OBSERVERS_BUDGET_US = 8.0
EXCITATION_BUDGET_US = 2.0


class _Recorder:
    """Wraps an observer: passes every step through and keeps its arguments."""

    def __init__(self, observer: Any) -> None:
        self.observer = observer
        self.calls: list[tuple[tuple[Any, ...], dict[str, Any]]] = []

    def __getattr__(self, name: str) -> Any:
        return getattr(self.observer, name)

    def reset(self, *args: Any, **kwargs: Any) -> None:
        self.observer.reset(*args, **kwargs)

    def step(self, *args: Any, **kwargs: Any) -> Any:
        self.calls.append((args, kwargs))
        return self.observer.step(*args, **kwargs)


def record_inputs(scenario_path: Path = DEFAULT_SCENARIO) -> dict[str, Any]:
    """Run the scenario in process; return the observers' recorded calls and the Ψ pushed."""
    from hil_bench.runner.assemble import Assembly
    from hil_bench.scenario.load import load_scenario

    assembly = Assembly.from_scenario(load_scenario(scenario_path))
    ecu = assembly.ecu
    sa, aug = _Recorder(ecu.switched_adaptive), _Recorder(ecu.augmented_state)
    ecu.switched_adaptive, ecu.augmented_state = sa, aug
    psis: list[Any] = []
    command: float | None = None
    for _ in range(assembly.n_steps):
        frame, truth = assembly.plant.step(command)
        frame = assembly.sensor_faults.apply(frame, truth.t_s)
        cmd, _ = ecu.step(frame.edges, frame.pressure, frame.drum_speed, frame.period_end)
        command = cmd.pressure_cmd_bar
        psis.append(sa.observer.psi)
        if assembly.finished(truth):
            break
    return {
        "scenario": assembly.scenario.name,
        "switched_adaptive": (sa.observer, sa.calls),
        "augmented_state": (aug.observer, aug.calls),
        "psi": psis,
        "period_s": ecu.setup.control_period_s,
    }


def _time_observer(observer: Any, calls: list, repeats: int) -> tuple[float, float]:
    """Median over repeats of mean µs per step; mean sub-steps per step."""
    per_step = []
    substeps = 0
    jit.warm_up()  # the kernels' machine code loaded outside the timed steps
    for _ in range(repeats):
        observer.reset()
        substeps = 0
        t0 = time.process_time()
        for args, kwargs in calls:
            observer.step(*args, **kwargs)
            substeps += observer.substeps
        per_step.append((time.process_time() - t0) / len(calls) * 1e6)
    return statistics.median(per_step), substeps / len(calls)


def _time_excitation(psis: list, period_s: float, repeats: int) -> float:
    monitor = ExcitationMonitor(ExcitationParams(period_s=period_s))
    per_step = []
    for _ in range(repeats):
        monitor.reset()
        t0 = time.process_time()
        for psi in psis:
            monitor.push(psi)
            monitor.eigenvalues()
        per_step.append((time.process_time() - t0) / len(psis) * 1e6)
    return statistics.median(per_step)


def python_op_ns(n: int = 200_000) -> float:
    """CPU ns per iteration of ``for _ in range(n): x = a * b + c`` (machine speed now)."""
    a, b, c = 1.1, 2.2, 3.3
    t0 = time.process_time()
    for _ in range(n):
        x = a * b + c  # noqa: F841
    return (time.process_time() - t0) / n * 1e9


def run_xbs_bench(scenario_path: Path = DEFAULT_SCENARIO, repeats: int = 5) -> dict[str, Any]:
    """µs per control period of each observer and of the PE monitor, on recorded inputs."""
    rec = record_inputs(scenario_path)
    rows: dict[str, Any] = {}
    for name in ("switched_adaptive", "augmented_state"):
        observer, calls = rec[name]
        us, substeps = _time_observer(observer, calls, repeats)
        rows[name] = {"us_per_step": us, "substeps_per_step": substeps, "steps": len(calls)}
    rows["excitation"] = {"us_per_step": _time_excitation(rec["psi"], rec["period_s"], repeats)}
    both = rows["switched_adaptive"]["us_per_step"] + rows["augmented_state"]["us_per_step"]
    return {
        "scenario": rec["scenario"],
        "compiled": xbs_kernels.COMPILED,
        "repeats": repeats,
        "python_op_ns": python_op_ns(),
        "parts": rows,
        "observers_us_per_step": both,
        "observers_budget_us": OBSERVERS_BUDGET_US,
        "excitation_budget_us": EXCITATION_BUDGET_US,
    }


def run_python_path(scenario_path: Path = DEFAULT_SCENARIO, repeats: int = 5) -> dict[str, Any]:
    """The same bench in a child process with the kernels as plain Python (HIL_BENCH_JIT=0)."""
    env = os.environ | {"HIL_BENCH_JIT": "0"}
    cmd = [sys.executable, "-m", "hil_bench.bench.xbs", "--json", "--scenario", str(scenario_path)]
    out = subprocess.run(
        [*cmd, "--repeats", str(repeats)], env=env, check=True, capture_output=True, text=True
    )
    return json.loads(out.stdout)


def format_result(result: dict[str, Any]) -> str:
    path = "numba" if result["compiled"] else "python"
    lines = [
        f"XBS observers on {result['scenario']} ({path} kernels, median of {result['repeats']}; "
        f"CPU µs; python_op_ns {result['python_op_ns']:.0f}):",
        f"{'part':<20}{'µs/period':>11}{'RK4 sub-steps/period':>23}",
    ]
    for name, row in result["parts"].items():
        sub = row.get("substeps_per_step")
        sub_text = f"{sub:>23.2f}" if sub is not None else f"{'':>23}"
        lines.append(f"{name:<20}{row['us_per_step']:>11.2f}{sub_text}")
    ok = result["observers_us_per_step"] <= result["observers_budget_us"]
    pe_ok = result["parts"]["excitation"]["us_per_step"] <= result["excitation_budget_us"]
    lines.append(
        f"both observers {result['observers_us_per_step']:.2f} µs/period "
        f"(budget {result['observers_budget_us']:g}: {'met' if ok else 'NOT met'}); "
        f"PE monitor budget {result['excitation_budget_us']:g}: {'met' if pe_ok else 'NOT met'}"
    )
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", type=Path, default=DEFAULT_SCENARIO)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--both", action="store_true", help="also the plain-Python path (child)")
    args = ap.parse_args(argv)
    result = run_xbs_bench(args.scenario, args.repeats)
    results = [result]
    if args.both and result["compiled"]:
        results.append(run_python_path(args.scenario, args.repeats))
    if args.json:
        print(json.dumps(results[0] if len(results) == 1 else results, indent=2))
    else:
        print("\n\n".join(format_result(r) for r in results))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
