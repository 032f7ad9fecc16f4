"""The human-readable summary printed at the end of a run."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any


def _fmt(value: Any, unit: str = "", digits: int = 3) -> str:
    if value is None:
        return "n/a"
    if isinstance(value, float):
        return f"{value:.{digits}g}{unit}"
    return f"{value}{unit}"


def format_summary(summary: Mapping[str, Any], run_dir: Path | None = None) -> str:
    stop, est, timing = summary["stop"], summary["estimation"], summary["timing"]
    link = summary["transport"]
    xbs = est["xbs_rmse"]
    lines = [
        f"scenario {summary['scenario']}  transport {link['kind']}  mode {summary['mode']}",
        f"  stop      distance {_fmt(stop['distance_m'], ' m')}"
        f"  ideal {_fmt(stop['ideal_distance_m'], ' m')}"
        f"  efficiency {_fmt(stop['efficiency'])}"
        f"  friction use {_fmt(stop['friction_utilisation'])}"
        f"  duration {_fmt(stop['duration_s'], ' s')}"
        f"  wheel lock {_fmt(stop['wheel_lock_s'], ' s')}",
        f"  speed     ω rmse raw {_fmt(est['omega_rmse_raw'])} → {_fmt(est['omega_rmse'])} rad/s"
        f"   α rmse raw {_fmt(est['alpha_rmse_raw'])} → {_fmt(est['alpha_rmse'])} rad/s²",
        "  xbs rmse  " + "  ".join(f"{k} {_fmt(v)}" for k, v in xbs.items()),
        f"  timing    realtime factor {_fmt(timing['realtime_factor'])}"
        f"  deadline misses {_fmt(timing['deadline_misses'])}",
        f"  link      sent {_fmt(link['sent'])}  received {_fmt(link['received'])}"
        f"  lost {_fmt(link['lost'])}  corrupt {_fmt(link['corrupt'])}",
    ]
    for fault in summary["faults"]:
        lines.append(
            f"  fault     {fault['kind']} at {_fmt(fault['start_s'], ' s')}"
            f" detected {_fmt(fault.get('detected_s'), ' s')}"
        )
    for check in summary["checks"]:
        mark = "PASS" if check["passed"] else "FAIL"
        lines.append(
            f"  check     {mark} {check['name']} = {_fmt(check['value'])} (limit {check['limit']})"
        )
    note = f" ({summary['verdict_note']})" if summary.get("verdict_note") else ""
    lines.append(f"  verdict   {'PASSED' if summary['passed'] else 'FAILED'}{note}")
    if run_dir is not None:
        lines.append(f"  run folder {run_dir}")
    return "\n".join(lines)
