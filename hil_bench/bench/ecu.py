"""Benchmark of the ECU core on recorded frames: µs per control period, part by part.

The run: the default ABS stop (``scenarios/abs_dry_asphalt.yaml``) in the fast inproc chain,
once, keeping each period's inbox contents (edges, pressure and drum-speed samples, period
marker, and truth where the ECU reads it) and the command the ECU sent; the plant's step is
timed there, alone. The recorded periods are then replayed through a fresh :class:`Ecu`
built from the same scenario, ``repeats`` times:

- a clean pass times ``Ecu.step`` as a whole (nothing inside is touched);
- a timed pass wraps the ECU's sub-objects' step methods (wheel speed, drum-speed filter,
  pressure-rate filter, each observer, diagnostics, controller) in ``perf_counter_ns`` pairs
  *from here*, so the ECU core carries no timing code; ``glue`` is, period by period, the
  clean pass's total less the parts the timed pass measured (paired repeat by repeat). (It
  used to be the timed pass's total less its parts and less the wrappers' cost calibrated on
  a no-op; a wrapped call costs ≈ 1 µs more than that no-op here — the timed total exceeds
  the clean one by that per call — which that figure counted as glue, ≈ 7 µs too much.)

Every replay must reproduce the recorded commands bit for bit (else the bench raises): the
numbers are those of the run that was recorded. Beside p50/p99/mean over all repeats, each part
has ``p50_best``: the p50 over periods of each period's fastest repeat — what the code costs
when nothing preempts it, the figure to compare on a shared machine (other load inflates every
sample it hits, and the best of a few repeats removes most of that). ``hil-bench bench ecu``
prints the result; the per-period budget it checks against is issue 10's (``Ecu.step``
≤ 40 µs p50, the plant's step ≤ 30 µs).

``Ecu.step`` is also split by whether a period brought encoder edges (``total_by_edges``): an
edge costs the wheel-speed chain and the encoder checks far more than a period without one,
and in the default stop fewer than half the periods have an edge, so the p50 of all periods
is set by the periods *without* edges — the split says which work a change of the p50 must
come from.
"""

from __future__ import annotations

import gc
import statistics
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from hil_bench.ecu.ecu import Ecu
from hil_bench.messages import DrumSpeedSample, EncoderEdge, PeriodEnd, PressureSample, Truth

SCENARIO = Path(__file__).resolve().parents[2] / "scenarios" / "abs_dry_asphalt.yaml"

#: (report name, ECU attribute, method names): the parts the timed pass wraps.
PARTS: tuple[tuple[str, str, tuple[str, ...]], ...] = (
    ("wheel_speed", "wheel_speed", ("push_edges", "estimate")),
    ("drum_speed", "drum_speed", ("step",)),
    ("pressure_rate", "pressure_rate", ("step",)),
    ("switched_adaptive", "switched_adaptive", ("step",)),
    ("augmented_state", "augmented_state", ("step",)),
    ("diagnostics", "diagnostics", ("step",)),
    ("controller", "controller", ("step",)),
)
#: issue 10's per-period budget (µs, p50)
BUDGET_US = {"ecu_total": 40.0, "plant_step": 30.0}


@dataclass(frozen=True)
class RecordedPeriod:
    """One period's inbox contents as the ECU received them, and the command it sent."""

    edges: tuple[EncoderEdge, ...]
    pressure: PressureSample | None
    drum_speed: DrumSpeedSample | None
    end: PeriodEnd
    truth: Truth | None
    command_bar: float


@dataclass(frozen=True)
class Recording:
    scenario: Any  #: the validated scenario (the replay builds its ECU from it)
    periods: tuple[RecordedPeriod, ...]
    plant_step_ns: tuple[int, ...]  #: Plant.step alone, per period
    plant_cpu_ns: int  #: thread CPU time of all the plant's steps


def record(scenario_path: Path = SCENARIO, overrides: list[str] | None = None) -> Recording:
    """Run the inproc chain once (fast mode, no monitor) and keep every period's frames."""
    from hil_bench.runner.assemble import Assembly
    from hil_bench.scenario.load import load_scenario

    scenario = load_scenario(scenario_path, overrides or [])
    a = Assembly.from_scenario(scenario)
    clock = time.perf_counter_ns
    periods: list[RecordedPeriod] = []
    plant_ns: list[int] = []
    plant_cpu = 0
    command: float | None = None
    for _ in range(a.n_steps):
        c0 = time.thread_time_ns()
        t0 = clock()
        frame, truth = a.plant.step(command)
        plant_ns.append(clock() - t0)
        plant_cpu += time.thread_time_ns() - c0
        frame = a.sensor_faults.apply(frame, truth.t_s)
        seen = truth if a.ecu_reads_truth else None
        cmd, _ = a.ecu.step(frame.edges, frame.pressure, frame.drum_speed, frame.period_end, seen)
        command = cmd.pressure_cmd_bar
        periods.append(
            RecordedPeriod(
                frame.edges, frame.pressure, frame.drum_speed, frame.period_end, seen, command
            )
        )
        if a.finished(truth):
            break
    return Recording(scenario, tuple(periods), tuple(plant_ns), plant_cpu)


def _fresh_ecu(scenario: Any) -> Ecu:
    from hil_bench.estimators import jit
    from hil_bench.runner.assemble import build_ecu

    ecu = build_ecu(scenario)
    jit.warm_up()  # its kernels' machine code loaded before the first timed period
    return ecu


def _check(period: RecordedPeriod, command_bar: float, k: int) -> None:
    if command_bar != period.command_bar:
        raise RuntimeError(
            f"replay diverged at period {k}: {command_bar!r} bar, recorded {period.command_bar!r}"
        )


def _replay_clean(rec: Recording) -> tuple[list[int], int]:
    """``Ecu.step`` as a whole: wall time per period (ns), and the pass's thread CPU time (ns:
    unlike wall time, not inflated when other processes preempt this one)."""
    ecu, clock, out = _fresh_ecu(rec.scenario), time.perf_counter_ns, []
    gc.collect()
    cpu0 = time.thread_time_ns()
    for k, p in enumerate(rec.periods):
        t0 = clock()
        cmd, _ = ecu.step(p.edges, p.pressure, p.drum_speed, p.end, p.truth)
        out.append(clock() - t0)
        _check(p, cmd.pressure_cmd_bar, k)
    return out, time.thread_time_ns() - cpu0


def _timed(fn: Callable[..., Any], acc: list[int], slot: int) -> Callable[..., Any]:
    clock = time.perf_counter_ns

    def wrapper(*args: Any, **kwargs: Any) -> Any:
        t0 = clock()
        result = fn(*args, **kwargs)
        acc[slot] += clock() - t0
        return result

    return wrapper


def _replay_timed(rec: Recording) -> tuple[list[int], list[list[int]], int]:
    """Per period: the total and each part's time (ns); and the number of wrapped calls."""
    ecu, clock = _fresh_ecu(rec.scenario), time.perf_counter_ns
    acc = [0] * len(PARTS)
    calls = [0]
    for slot, (_, attr, methods) in enumerate(PARTS):
        part = getattr(ecu, attr)
        for name in methods:
            inner = _timed(getattr(part, name), acc, slot)

            def counted(*a: Any, _inner: Callable[..., Any] = inner, **kw: Any) -> Any:
                calls[0] += 1
                return _inner(*a, **kw)

            setattr(part, name, counted)
    totals: list[int] = []
    parts: list[list[int]] = [[] for _ in PARTS]
    gc.collect()
    for k, p in enumerate(rec.periods):
        for i in range(len(acc)):
            acc[i] = 0
        t0 = clock()
        cmd, _ = ecu.step(p.edges, p.pressure, p.drum_speed, p.end, p.truth)
        totals.append(clock() - t0)
        for i, ns in enumerate(acc):
            parts[i].append(ns)
        _check(p, cmd.pressure_cmd_bar, k)
    return totals, parts, calls[0]


def wrapper_overhead_ns(n: int = 20000) -> float:
    """What one wrapped call adds outside the part's own interval (median, ns)."""
    acc, calls, clock = [0], [0], time.perf_counter_ns

    def noop(*args: Any) -> None:
        return None

    inner = _timed(noop, acc, 0)

    def counted(*a: Any) -> Any:
        calls[0] += 1
        return inner(*a)

    samples = []
    for _ in range(n):
        acc[0] = 0
        t0 = clock()
        counted(1)
        t1 = clock()
        noop(1)
        t2 = clock()
        samples.append((t1 - t0 - acc[0]) - (t2 - t1))
    return float(statistics.median(samples))


def _stats_us(repeats: list[list[int]]) -> dict[str, float]:
    """p50, p99, mean over all samples of all repeats; p50_best over the per-period minima."""
    s = sorted(v for values in repeats for v in values)
    n = len(s)
    best = sorted(min(values) for values in zip(*repeats, strict=True))
    return {
        "p50": s[n // 2] / 1e3,
        "p99": s[min(n - 1, int(0.99 * n))] / 1e3,
        "mean": sum(s) / n / 1e3,
        "p50_best": best[len(best) // 2] / 1e3,
    }


def _split_by_edges(rec: Recording, repeats: list[list[int]]) -> dict[str, Any]:
    """``Ecu.step``'s statistics over the periods with encoder edges and over those without."""
    has_edges = [bool(p.edges) for p in rec.periods]
    split: dict[str, Any] = {"periods_with_edges": sum(has_edges)}
    for key, want in (("with_edges", True), ("without_edges", False)):
        picked = [[v for v, e in zip(r, has_edges, strict=True) if e is want] for r in repeats]
        split[key] = _stats_us(picked) if picked[0] else None
    return split


def run_ecu_bench(
    repeats: int = 5, scenario_path: Path = SCENARIO, overrides: list[str] | None = None
) -> dict[str, Any]:
    """Record the stop once, replay it ``repeats`` times each way; µs per period per part."""
    if repeats < 1:
        raise ValueError(f"repeats must be >= 1, got {repeats!r}")
    rec = record(scenario_path, overrides)
    overhead = wrapper_overhead_ns()
    clean: list[list[int]] = []
    cpu_ns = 0
    glue: list[list[int]] = []
    parts: list[list[list[int]]] = [[] for _ in PARTS]
    timed_totals: list[list[int]] = []
    for _ in range(repeats):
        wall, cpu = _replay_clean(rec)
        clean.append(wall)
        cpu_ns += cpu
        totals, per_part, _ = _replay_timed(rec)
        timed_totals.append(totals)
        for i, values in enumerate(per_part):
            parts[i].append(values)
        glue.append([ns - sum(values[k] for values in per_part) for k, ns in enumerate(wall)])
    result: dict[str, Any] = {
        "benchmark": "ecu",
        "scenario": rec.scenario.name,
        "periods": len(rec.periods),
        "repeats": repeats,
        "edges": sum(len(p.edges) for p in rec.periods),
        "wrapper_overhead_us": overhead / 1e3,
        "us_per_period": {
            **{name: _stats_us(parts[i]) for i, (name, _, _) in enumerate(PARTS)},
            "glue": _stats_us(glue),
            "total": _stats_us(clean),
            "total_timed": _stats_us(timed_totals),
            "plant_step": _stats_us([list(rec.plant_step_ns)]),
        },
        "total_by_edges": _split_by_edges(rec, clean),
        "total_cpu_us_mean": cpu_ns / (repeats * len(rec.periods)) / 1e3,
        "plant_cpu_us_mean": rec.plant_cpu_ns / len(rec.periods) / 1e3,
        "budget_us_p50": dict(BUDGET_US),
    }
    return result


def format_result(result: dict[str, Any]) -> str:
    us = result["us_per_period"]
    lines = [
        f"ecu: {result['scenario']} replayed, {result['periods']} periods x "
        f"{result['repeats']} repeats, {result['edges']} edges; us per period "
        f"(glue: total less the timed parts; a no-op wrapped costs "
        f"{result['wrapper_overhead_us']:.2f} us/call)",
        f"{'part':<20}{'p50':>9}{'p99':>9}{'mean':>9}{'best p50':>10}",
    ]
    for name, s in us.items():
        lines.append(
            f"{name:<20}{s['p50']:>9.2f}{s['p99']:>9.2f}{s['mean']:>9.2f}{s['p50_best']:>10.2f}"
        )
    split = result["total_by_edges"]
    for key, label in (("with_edges", "with edges"), ("without_edges", "without edges")):
        if split[key] is not None:
            t = split[key]
            n = split["periods_with_edges"]
            n = n if key == "with_edges" else result["periods"] - n
            lines.append(
                f"Ecu.step, {n} periods {label}: p50 {t['p50']:.2f}, best p50 "
                f"{t['p50_best']:.2f}, mean {t['mean']:.2f} us"
            )
    lines.append(
        f"thread CPU time, mean per period: Ecu.step {result['total_cpu_us_mean']:.2f} us, "
        f"plant step {result['plant_cpu_us_mean']:.2f} us (not inflated by preemption)"
    )
    b = result["budget_us_p50"]
    lines.append(
        f"budget p50: Ecu.step <= {b['ecu_total']:.0f} us (now {us['total']['p50']:.1f}, best "
        f"{us['total']['p50_best']:.1f}), plant step <= {b['plant_step']:.0f} us "
        f"(now {us['plant_step']['p50']:.1f})"
    )
    return "\n".join(lines)


if __name__ == "__main__":
    print(format_result(run_ecu_bench()))
