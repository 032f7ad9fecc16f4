"""One sweep point as a task a worker runs, and its run folder on the client's side.

A worker gets the scenario file's bytes and the point's ``--set`` overrides, loads them with the
same loader as ``hil-bench run`` and runs them with the same :func:`run_scenario` into a
temporary folder of its own, and sends the folder's files back. So a worker needs hil-bench
installed but no file system shared with the client (a Dask cluster of other hosts works), and
the client alone writes ``DIR/points/<i>/`` — ``summary.json`` last, by an atomic rename, so a
complete summary.json means a complete point (what resume relies on).
"""

from __future__ import annotations

import json
import socket
import tempfile
import time
import traceback
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

#: Written into each point folder beside the ordinary run files: the point's overrides and the
#: worker's wall time for it (load + run + outputs).
POINT_FILE = "sweep_point.json"
SUMMARY_FILE = "summary.json"
RESOLVED_FILE = "resolved_scenario.yaml"


@dataclass(frozen=True)
class PointTask:
    """Everything a worker needs to run one point (picklable, no paths of the client's)."""

    index: int
    scenario_name: str  # the scenario file's name (the run folder's scenario.yaml is its copy)
    scenario_bytes: bytes
    overrides: tuple[str, ...]


@dataclass(frozen=True)
class PointOutcome:
    """What a worker sends back: the run folder's files, or the error that stopped the point."""

    index: int
    files: dict[str, bytes]
    wall_s: float
    host: str
    error: str | None = None


def run_point(task: PointTask) -> PointOutcome:
    """Run one point exactly as ``hil-bench run SCENARIO --set ...`` (inproc, no Rerun)."""
    from hil_bench.runner.run import run_scenario
    from hil_bench.scenario.load import load_scenario

    host = socket.gethostname()
    with tempfile.TemporaryDirectory(prefix="hil-bench-point-") as tmp:
        source = Path(tmp) / task.scenario_name
        source.write_bytes(task.scenario_bytes)
        out = Path(tmp) / "run"
        start = time.perf_counter()
        try:
            scenario = load_scenario(source, task.overrides)
            if scenario.transport.kind != "inproc":  # parallel points: free ports each
                from hil_bench.io.ports import isolated_overrides

                moved = isolated_overrides(scenario.to_dict()["transport"])
                scenario = load_scenario(source, [*task.overrides, *moved])
            run_scenario(scenario, out, show_progress=False)
        except Exception as exc:  # a point's failure is reported; the other points go on
            last = traceback.format_exception_only(exc)[-1].strip()
            return PointOutcome(task.index, {}, time.perf_counter() - start, host, last)
        wall_s = time.perf_counter() - start
        files = {p.name: p.read_bytes() for p in sorted(out.iterdir()) if p.is_file()}
    return PointOutcome(task.index, files, wall_s, host)


def write_point(folder: Path, outcome: PointOutcome, overrides: tuple[str, ...]) -> None:
    """Write a finished point's run folder; ``summary.json`` goes last, atomically."""
    folder.mkdir(parents=True, exist_ok=True)
    for stale in folder.iterdir():
        if stale.is_file():
            stale.unlink()
    for name, data in outcome.files.items():
        if Path(name).name != name or name == SUMMARY_FILE:
            continue  # plain file names only: output stays inside the point folder
        (folder / name).write_bytes(data)
    record = {
        "point": outcome.index,
        "overrides": list(overrides),
        "wall_s": outcome.wall_s,
        "host": outcome.host,
    }
    (folder / POINT_FILE).write_text(json.dumps(record, indent=2) + "\n", encoding="utf-8")
    if SUMMARY_FILE in outcome.files:
        partial = folder / (SUMMARY_FILE + ".part")
        partial.write_bytes(outcome.files[SUMMARY_FILE])
        partial.replace(folder / SUMMARY_FILE)


def read_done_point(folder: Path, resolved: dict[str, Any]) -> dict[str, Any] | None:
    """The summary of a point already run with this resolved scenario, else None (run it)."""
    try:
        summary = json.loads((folder / SUMMARY_FILE).read_text(encoding="utf-8"))
        ran = yaml.safe_load((folder / RESOLVED_FILE).read_text(encoding="utf-8"))
    except (OSError, ValueError, yaml.YAMLError):
        return None
    if not isinstance(summary, dict) or "passed" not in summary or ran != resolved:
        return None
    return summary


def read_point_wall_s(folder: Path) -> float | None:
    """The worker's wall time recorded for a point (None if not recorded)."""
    try:
        value = json.loads((folder / POINT_FILE).read_text(encoding="utf-8")).get("wall_s")
    except (OSError, ValueError, AttributeError):
        return None
    return float(value) if isinstance(value, int | float) else None
