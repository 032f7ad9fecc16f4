"""``DIR/results.csv``: one row per point, the swept keys then the run's figures (DESIGN §10).

Columns: each swept key path (the value as its ``--set`` text); ``efficiency``,
``wheel_lock_s``; the estimation errors ``omega_rmse_raw``, ``omega_rmse``, ``alpha_rmse_raw``,
``alpha_rmse``, ``xbs_rmse_<observer>``; for each fault slot j (the most faults any point has)
``fault<j>_kind``, ``fault<j>_start_s``, ``fault<j>_detected_s``; ``passed``; then ``point``
(the folder ``points/<point>``), ``wall_s`` (the worker's time for the point) and ``error``
(why a point has no figures). Figures are copied from summary.json at full precision (``repr``);
empty where the summary has null.
"""

from __future__ import annotations

import csv
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from hil_bench.sweep.spec import Point

SPEED_COLUMNS = ("omega_rmse_raw", "omega_rmse", "alpha_rmse_raw", "alpha_rmse")


@dataclass(frozen=True)
class PointResult:
    """A point and what its run gave (summary None when the point failed to run)."""

    point: Point
    summary: dict[str, Any] | None
    wall_s: float | None
    error: str | None = None
    ran: bool = False  # run by this invocation (False: found done by resume)

    @property
    def passed(self) -> bool:
        return bool(self.summary and self.summary.get("passed"))

    @property
    def efficiency(self) -> float | None:
        value = (self.summary or {}).get("stop", {}).get("efficiency")
        return float(value) if isinstance(value, int | float) else None


def _observers(results: Sequence[PointResult]) -> list[str]:
    names: list[str] = []
    for r in results:
        for name in (r.summary or {}).get("estimation", {}).get("xbs_rmse") or {}:
            if name not in names:
                names.append(name)
    return names


def columns(keys: Sequence[str], results: Sequence[PointResult]) -> list[str]:
    """The header of results.csv for these swept keys and results."""
    n_faults = max((len((r.summary or {}).get("faults") or []) for r in results), default=0)
    faults = [f"fault{j}_{f}" for j in range(n_faults) for f in ("kind", "start_s", "detected_s")]
    xbs = [f"xbs_rmse_{name}" for name in _observers(results)]
    return [
        *keys,
        "efficiency",
        "wheel_lock_s",
        *SPEED_COLUMNS,
        *xbs,
        *faults,
        "passed",
        "point",
        "wall_s",
        "error",
    ]


def _cell(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    return str(value)


def row(result: PointResult) -> dict[str, str]:
    """One result as results.csv cells (columns absent from the summary stay empty)."""
    s = result.summary or {}
    stop, estimation = s.get("stop") or {}, s.get("estimation") or {}
    cells: dict[str, Any] = dict(result.point.assignments)
    cells["efficiency"] = stop.get("efficiency")
    cells["wheel_lock_s"] = stop.get("wheel_lock_s")
    for name in SPEED_COLUMNS:
        cells[name] = estimation.get(name)
    for name, value in (estimation.get("xbs_rmse") or {}).items():
        cells[f"xbs_rmse_{name}"] = value
    for j, fault in enumerate(s.get("faults") or []):
        for field in ("kind", "start_s", "detected_s"):
            cells[f"fault{j}_{field}"] = fault.get(field)
    cells["passed"] = result.passed
    cells["point"] = result.point.index
    cells["wall_s"] = result.wall_s
    cells["error"] = result.error
    return {k: _cell(v) for k, v in cells.items()}


def write_results(path: Path, keys: Sequence[str], results: Sequence[PointResult]) -> None:
    """Write results.csv, rows in point order."""
    header = columns(keys, results)
    with path.open("w", newline="", encoding="utf-8") as f:
        writer = csv.DictWriter(f, fieldnames=header, restval="", lineterminator="\n")
        writer.writeheader()
        for result in sorted(results, key=lambda r: r.point.index):
            writer.writerow(row(result))
