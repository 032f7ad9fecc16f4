"""A sweep end to end: validate every point, skip the ones done, run the rest, write results.

Order (nothing runs before every input is checked, DESIGN §5): build the spec; load and validate
each point's scenario exactly as ``hil-bench run SCENARIO --set ...`` would (an error names the
argument that set the key); refuse non-inproc-fast points (a sweep point runs in one worker
process; link transports would need free ports per point); find the points already done (a
complete summary.json whose resolved scenario equals the point's); open the engine (a Dask
scheduler that cannot be reached is invalid input too); run; write ``results.csv``, the PNGs and
``sweep.json`` (engine, counts, wall times).
"""

from __future__ import annotations

import contextlib
import json
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

from hil_bench.errors import InputError
from hil_bench.sweep.cost import expected_sim_s
from hil_bench.sweep.point import (
    PointOutcome,
    PointTask,
    read_done_point,
    read_point_wall_s,
    write_point,
)
from hil_bench.sweep.progress import Progress
from hil_bench.sweep.results import PointResult, write_results
from hil_bench.sweep.spec import Point, SweepSpec

POINTS_DIR = "points"


class Engine(Protocol):
    """Where points run: a context manager that starts and stops the workers, and ``run``."""

    name: str

    def describe(self) -> str: ...
    def __enter__(self) -> Engine: ...
    def __exit__(self, *exc: Any) -> None: ...
    def run(self, tasks: Sequence[PointTask]) -> Iterator[PointOutcome]:
        """Submit the tasks in the order given; yield their outcomes as they finish."""
        ...


@dataclass(frozen=True)
class PlannedPoint:
    """A validated point: its overrides and its fully resolved scenario."""

    point: Point
    overrides: tuple[str, ...]
    resolved: dict[str, Any]
    cost: float  # expected simulated seconds (longest first, :mod:`.cost`)


@dataclass(frozen=True)
class SweepReport:
    """What a sweep did (also written as ``sweep.json``)."""

    results: list[PointResult]
    ran: int
    skipped: int
    wall_s: float
    engine: str

    @property
    def passed(self) -> bool:
        return all(r.passed for r in self.results)


def _point_error(exc: InputError, spec: SweepSpec, scenario: Path, point: Point) -> InputError:
    """``exc`` (from loading a point) restated to name the argument that set the bad key."""
    origin = ""
    for key in spec.keys + [f.key for f in spec.fixed]:
        if exc.key_path == key or exc.key_path.startswith((key + ".", key + "[")):
            origin = spec.origin_of(key)
            break
    values = ", ".join(f"{k}={v}" for k, v in point.assignments)
    found = exc.found.replace(" (set by --set)", "") + f" (point {point.index}: {values})"
    return InputError(origin or str(scenario), exc.key_path, exc.expected, found)


def plan_points(scenario: Path, spec: SweepSpec) -> list[PlannedPoint]:
    """Load and validate every point's scenario (InputError on the first invalid one)."""
    from hil_bench.scenario.load import load_scenario, read_scenario_file

    read_scenario_file(scenario)  # a missing or malformed file is named as itself
    planned = []
    for point in spec.points():
        overrides = tuple(spec.overrides(point))
        try:
            resolved = load_scenario(scenario, overrides)
        except InputError as exc:
            raise _point_error(exc, spec, scenario, point) from None
        transport = resolved.transport
        if transport.kind != "inproc" or transport.mode != "fast":
            key = "transport.kind" if transport.kind != "inproc" else "transport.mode"
            origin = spec.origin_of(key) or str(scenario)
            found = f"{transport.kind} {transport.mode} (point {point.index})"
            raise InputError(origin, key, "inproc fast (a sweep runs inproc fast points)", found)
        planned.append(PlannedPoint(point, overrides, resolved.to_dict(), expected_sim_s(resolved)))
    return planned


def run_sweep(
    scenario: Path,
    spec: SweepSpec,
    out: Path,
    engine: Engine,
    *,
    show_progress: bool = True,
    planned: list[PlannedPoint] | None = None,
) -> SweepReport:
    """Run every point not yet done and write the sweep folder; returns what happened.

    ``planned`` is :func:`plan_points`'s result when the caller has it already.
    """
    from hil_bench.sweep.plots import plot_efficiency_vs_keys, plot_heatmap

    if planned is None:
        planned = plan_points(scenario, spec)
    points_dir = out / POINTS_DIR
    done: dict[int, PointResult] = {}
    for p in planned:
        folder = points_dir / str(p.point.index)
        summary = read_done_point(folder, p.resolved)
        if summary is not None:
            done[p.point.index] = PointResult(p.point, summary, read_point_wall_s(folder))
    todo = sorted(
        (p for p in planned if p.point.index not in done), key=lambda p: (-p.cost, p.point.index)
    )
    scenario_bytes = scenario.read_bytes()
    tasks = [PointTask(p.point.index, scenario.name, scenario_bytes, p.overrides) for p in todo]
    by_index = {p.point.index: p for p in planned}
    start = time.perf_counter()
    results = dict(done)
    # The engine opens before anything is written: an unreachable scheduler is invalid input.
    with engine if tasks else contextlib.nullcontext():
        out.mkdir(parents=True, exist_ok=True)
        progress = Progress(len(planned), len(done), enabled=show_progress)
        if tasks:
            for outcome in engine.run(tasks):
                results[outcome.index] = _store(points_dir, by_index[outcome.index], outcome)
                progress.advance(
                    _progress_label(by_index[outcome.index].point, outcome),
                    failed=not results[outcome.index].passed,
                )
        description = engine.describe()
    progress.close()
    wall_s = time.perf_counter() - start
    ordered = [results[p.point.index] for p in planned]
    write_results(out / "results.csv", spec.keys, ordered)
    plot_efficiency_vs_keys(spec, ordered, out)
    plot_heatmap(spec, ordered, out)
    report = SweepReport(ordered, len(tasks), len(done), wall_s, description)
    _write_report(out / "sweep.json", scenario, spec, report)
    return report


def _store(points_dir: Path, planned: PlannedPoint, outcome: PointOutcome) -> PointResult:
    """Write a finished point's folder and read back its summary."""
    write_point(points_dir / str(outcome.index), outcome, planned.overrides)
    summary = None
    if outcome.error is None and "summary.json" in outcome.files:
        summary = json.loads(outcome.files["summary.json"])
    return PointResult(planned.point, summary, outcome.wall_s, outcome.error, ran=True)


def _progress_label(point: Point, outcome: PointOutcome) -> str:
    values = " ".join(f"{k}={v}" for k, v in point.assignments)
    status = f"error: {outcome.error}" if outcome.error else f"{outcome.wall_s:.1f} s"
    return f"point {point.index} ({values}) {status}"


def _write_report(path: Path, scenario: Path, spec: SweepSpec, report: SweepReport) -> None:
    ran = report.results if not report.skipped else [r for r in report.results if r.ran]
    walls = [r.wall_s for r in ran if r.wall_s is not None]
    record = {
        "scenario": str(scenario),
        "keys": spec.keys,
        "fixed": [f"{f.key}={f.text}" for f in spec.fixed],
        "engine": report.engine,
        "points": len(report.results),
        "ran": report.ran,
        "skipped": report.skipped,
        "passed": sum(r.passed for r in report.results),
        "errors": sum(r.error is not None for r in report.results),
        "wall_s": report.wall_s,
        "ran_points_wall_s_sum": sum(walls),
    }
    path.write_text(json.dumps(record, indent=2) + "\n", encoding="utf-8")
