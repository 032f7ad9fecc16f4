"""``hil-bench soak``: ABS stops back to back in realtime over a link, for as long as asked.

One plant, one ECU and one monitor process live for the whole soak and run a plan of stops
that cycles over roads (dry asphalt, wet asphalt, snow, dry cobblestone) with a new seed each
stop. Halfway through, one process is killed (SIGKILL, a crash) and started again: a new ECU
joins the stop in progress (the plant's watchdog holds a safe pressure meanwhile); a new plant
starts the next stop. The supervisor samples each process's RSS and open file descriptors
every second; at the end it writes ``soak.json``, a per-minute table, and ``junit.xml`` with one
test case per stop plus the soak-level checks.

Frame accounting: on the control path (plant → ECU sensor frames, ECU → plant commands) every
frame a sender put on the link must be received or detected lost by the receiver's E2E
counters in the same stop — ``unaccounted`` counts those that are neither. Stops touched by
the restart are not counted (a killed process takes its counters with it).
"""

from __future__ import annotations

import contextlib
import json
import os
import statistics
import sys
import time
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hil_bench.io.frame import SENSOR_FRAMES
from hil_bench.runner.plan import Plan
from hil_bench.runner.supervisor import (
    FAIL_STOP_S,
    STOP_GRACE_S,
    NodeProcess,
    NodeProcessError,
    stop_all,
)
from hil_bench.security.keys import children_key
from hil_bench.security.policy import authenticates

#: The roads a soak cycles through.
SOAK_SCENARIOS = (
    "abs_dry_asphalt.yaml",
    "abs_wet_asphalt.yaml",
    "abs_snow.yaml",
    "abs_dry_cobblestone.yaml",
)
SAMPLE_PERIOD_S = 1.0
#: Memory growth is measured from the first sample at least this long into the soak and after
#: every road of the cycle has run once (each stop's run folder is assembled after the stop, so
#: the longest road sets the monitor's high-water mark): it shows leaks, not start-up.
WARMUP_S = 10.0
#: Spacing of the RSS trace in the report, s.
TRACE_EVERY_S = 5.0
FRAME_COUNTS = ("sent", "received", "lost", "corrupt", "duplicates")


@dataclass
class _Proc(NodeProcess):
    """A soak node: a supervised node process, its restarts and crashes, its RSS/fd samples."""

    restarts: int = 0
    crashes: int = 0
    samples: list[tuple[float, int, int]] = field(default_factory=list)  # (t_s, rss_kb, fds)
    warm_s: float = WARMUP_S  #: growth is measured from the first sample after this

    def sample(self, t_s: float) -> None:
        p = self.popen
        if p is None or p.poll() is not None:
            return
        try:
            status = Path(f"/proc/{p.pid}/status").read_text()
            rss = next(
                int(line.split()[1]) for line in status.splitlines() if line.startswith("VmRSS")
            )
            fds = len(os.listdir(f"/proc/{p.pid}/fd"))
        except (OSError, StopIteration):
            return
        self.samples.append((t_s, rss, fds))


def _transport_overrides(transport: str, mode: str, scenario: Path, isolate: bool) -> list[str]:
    """The soak's transport overrides; with ``isolate``, free ports of its own (else the
    scenario's endpoints, refused if another bench uses them: :mod:`hil_bench.runner.endpoints`)."""
    from hil_bench.io.ports import isolated_overrides
    from hil_bench.runner.endpoints import check_endpoints_free
    from hil_bench.scenario.load import load_scenario

    overrides = [f"transport.kind={transport}", f"transport.mode={mode}"]
    resolved = load_scenario(scenario, overrides)
    if isolate:
        return overrides + isolated_overrides(resolved.to_dict()["transport"])
    check_endpoints_free(resolved)
    return overrides


def run_soak(
    duration_s: float,
    transport: str,
    out: Path,
    scenarios_dir: Path,
    *,
    restart: str = "ecu",
    mode: str = "realtime",
    isolate: bool = False,
    authenticate: bool | None = None,
) -> dict[str, Any]:
    files = [str(scenarios_dir / name) for name in SOAK_SCENARIOS]
    overrides = _transport_overrides(transport, mode, Path(files[0]), isolate)
    if authenticate is not None:  # security.authenticate of every stop (docs/security.md)
        overrides.append(f"security.authenticate={str(authenticate).lower()}")
    out.mkdir(parents=True, exist_ok=True)
    plan = Plan(
        tuple(files), tuple(overrides), str(out), stops=None, duration_s=duration_s, first_seed=1
    )
    plan_file = out / "plan.json"
    plan.write(plan_file)

    def node(name: str, *extra: str) -> _Proc:
        cmd = [
            sys.executable,
            "-m",
            "hil_bench",
            name,
            files[0],
            *[a for o in overrides for a in ("--set", o)],
            "--plan",
            str(plan_file),
            *extra,
        ]
        return _Proc(name, cmd, out)

    procs = {
        "monitor": node("monitor"),
        "ecu": node("ecu"),
        "plant": node("plant", "--wait-for", "ecu,monitor"),
    }
    t0 = time.monotonic()
    restart_at = duration_s / 2 if restart != "none" else None
    restarted_stops: set[int] = set()
    grace = FAIL_STOP_S
    key = contextlib.ExitStack()  # an ephemeral key per soak, deleted at the end
    key.enter_context(children_key(out, authenticates(plan.scenario(0))))
    try:
        for p in procs.values():
            p.start()
        next_sample = 0.0
        cycle_done = out / f"stop_{len(SOAK_SCENARIOS) - 1:04d}" / "summary.json"
        warm_s: float | None = None
        while True:
            t = time.monotonic() - t0
            if warm_s is None and cycle_done.exists():
                warm_s = max(t, WARMUP_S)
            if t >= next_sample:
                for p in procs.values():
                    p.sample(t)
                next_sample += SAMPLE_PERIOD_S
            if restart_at is not None and t >= restart_at:
                stop = _running_stop(out)
                if stop is not None:
                    _restart(procs[restart], stop, restarted_stops)
                    restart_at = None
            codes = {n: p.poll() for n, p in procs.items()}
            _check_exits(procs, codes)
            if all(c is not None for c in codes.values()):
                break
            if t > duration_s + 120:
                raise NodeProcessError("soak did not end within 120 s of its duration")
            time.sleep(0.02)
        grace = STOP_GRACE_S
    finally:
        stop_all(list(procs.values()), grace)
        key.close()
    for p in procs.values():
        p.warm_s = WARMUP_S if warm_s is None else warm_s
    report = _report(out, procs, restarted_stops, duration_s, transport, mode, restart)
    _add_fast_mode(report, plan, out)
    (out / "soak.json").write_text(json.dumps(report, indent=2))
    _write_junit(out / "junit.xml", report)
    return report


def fast_mode_efficiency(plan: Plan, index: int, out: Path) -> float | None:
    """The efficiency of stop ``index``'s resolved scenario and seed run inproc in fast mode:
    the reference a realtime stop is compared with (what the bench's timing costs the stop)."""
    from hil_bench.runner.run import run_scenario
    from hil_bench.scenario.load import load_scenario

    overrides = [*plan.overrides, "transport.kind=inproc", "transport.mode=fast"]
    if plan.first_seed is not None:
        overrides.append(f"seed={plan.first_seed + index}")
    scenario = load_scenario(plan.scenarios[index % len(plan.scenarios)], overrides)
    summary = run_scenario(scenario, out, show_progress=False)
    efficiency: float | None = summary["stop"]["efficiency"]
    return efficiency


def _add_fast_mode(report: dict[str, Any], plan: Plan, out: Path) -> None:
    """Each stop's fast-mode efficiency beside its own, and the penalty (fast − realtime)."""
    penalties = []
    for stop in report["stops"]:
        fast = fast_mode_efficiency(plan, stop["stop"], out / f"stop_{stop['stop']:04d}" / "fast")
        stop["efficiency_fast"] = fast
        eff = stop["efficiency"]
        stop["efficiency_penalty"] = fast - eff if fast is not None and eff is not None else None
        if stop["efficiency_penalty"] is not None:
            penalties.append(stop["efficiency_penalty"])
    report["efficiency_penalty"] = {
        "median": statistics.median(penalties) if penalties else None,
        "worst": max(penalties) if penalties else None,
        "stops": len(penalties),
    }


def _running_stop(out: Path) -> int | None:
    """Index of a stop that has been running for at least 0.5 s and is not finished."""
    for clock in sorted(out.glob("stop_*/plant_clock_stats.json"), reverse=True):
        run_dir = clock.parent
        if (run_dir / "plant_stats.json").exists():
            return None
        if time.time() - clock.stat().st_mtime >= 0.5:
            return int(run_dir.name.split("_")[1])
        return None
    return None


def _check_exits(procs: dict[str, _Proc], codes: dict[str, int | None]) -> None:
    """Fail the soak at once on a node that exits with an error: any non-zero code, except
    the monitor's 1 once the plant has ended (its verdict: a stop failed a check)."""
    for name, code in codes.items():
        verdict = name == "monitor" and code == 1 and codes["plant"] == 0
        if code not in (None, 0) and not verdict:
            procs[name].crashes += 1
            raise procs[name].failure(code)


def _restart(proc: _Proc, stop: int, restarted: set[int]) -> None:
    proc.kill()  # a crash: no clean shutdown
    proc.restarts += 1
    restarted.update({stop, stop + 1})
    # a new plant starts the next stop; a new ECU joins the running one by the plant's beacon
    proc.start(["--first-stop", str(stop + 1)] if proc.name == "plant" else [])


def _stream_accounting(sender: dict, receiver: dict, frames: tuple[str, ...]) -> int:
    sent = sum(sender.get("sent_by_frame", {}).get(f, 0) for f in frames)
    got = sum(receiver.get("received_by_frame", {}).get(f, 0) for f in frames)
    lost = sum(receiver.get("lost_by_frame", {}).get(f, 0) for f in frames)
    return sent - got - lost


def _report(
    out: Path,
    procs: dict[str, _Proc],
    restarted: set[int],
    duration_s: float,
    transport: str,
    mode: str,
    restart: str,
) -> dict[str, Any]:
    stops = []
    for summary_path in sorted(out.glob("stop_*/summary.json")):
        s = json.loads(summary_path.read_text())
        index = int(summary_path.parent.name.split("_")[1])
        nodes = s.get("nodes", {})
        plant, ecu = nodes.get("plant", {}), nodes.get("ecu", {})
        unaccounted = None
        if index not in restarted and plant.get("link") and ecu.get("link"):
            unaccounted = _stream_accounting(plant["link"], ecu["link"], SENSOR_FRAMES)
        t = s["timing"]
        stops.append(
            {
                "stop": index,
                "scenario": s["scenario"],
                "passed": s["passed"],
                "restart": index in restarted,
                "interrupted": bool(s.get("interrupted")),
                "efficiency": s["stop"]["efficiency"],
                "wheel_lock_s": s["stop"]["wheel_lock_s"],
                "frames": {k: s["transport"].get(k) for k in FRAME_COUNTS},
                "unaccounted": unaccounted,
                "loop_lateness_p99_ms": (t.get("loop_lateness_ms") or {}).get("p99"),
                "event_latency_p99_ms": (t.get("event_latency_ms") or {}).get("p99"),
                "deadline_misses": t.get("deadline_misses"),
                "wall_end_s": summary_path.stat().st_mtime,
            }
        )
    minutes = _per_minute(stops, procs)
    counted = [s for s in stops if s["unaccounted"] is not None]
    memory = {
        name: {
            "rss_growth_from_s": _baseline(p)[0] if p.samples else None,
            "rss_first_mb": _baseline(p)[1] / 1024 if p.samples else None,
            "rss_last_mb": p.samples[-1][1] / 1024 if p.samples else None,
            "rss_max_mb": max(x[1] for x in p.samples) / 1024 if p.samples else None,
            "fds_first": _baseline(p)[2] if p.samples else None,
            "fds_last": p.samples[-1][2] if p.samples else None,
            "restarts": p.restarts,
            "crashes": p.crashes,
            #: (t_s, RSS MB) every TRACE_EVERY_S: where memory grows (a step, a slope, a restart)
            "rss_trace_mb": _trace(p.samples),
        }
        for name, p in procs.items()
    }
    for m in memory.values():
        m["rss_growth_mb"] = (m["rss_last_mb"] - m["rss_first_mb"]) if m["rss_first_mb"] else None
    return {
        "duration_s": duration_s,
        "transport": transport,
        "mode": mode,
        "restart": restart,
        "stops_run": len(stops),
        "stops_passed": sum(s["passed"] for s in stops),
        "stops_passed_without_restart": sum(s["passed"] for s in stops if not s["restart"]),
        "stops_without_restart": sum(not s["restart"] for s in stops),
        "frames": {k: sum(s["frames"][k] or 0 for s in stops) for k in FRAME_COUNTS},
        "unaccounted_frames": sum(s["unaccounted"] for s in counted) if counted else None,
        "stops_accounted": len(counted),
        "crashes": sum(p.crashes for p in procs.values()),
        "processes": memory,
        "per_minute": minutes,
        "stops": stops,
    }


def _trace(samples: list[tuple[float, int, int]]) -> list[tuple[float, float]]:
    """The first sample of every :data:`TRACE_EVERY_S` window, as (t_s, RSS MB)."""
    out: list[tuple[float, float]] = []
    for t_s, rss_kb, _ in samples:
        if not out or t_s >= out[-1][0] + TRACE_EVERY_S:
            out.append((round(t_s, 1), round(rss_kb / 1024, 1)))
    return out


def _baseline(proc: _Proc) -> tuple[float, int, int]:
    """The sample growth is measured from: the first after the warm-up (:data:`WARMUP_S`)."""
    warm = [x for x in proc.samples if x[0] >= proc.warm_s]
    return warm[0] if warm else proc.samples[-1]


def _per_minute(stops: list[dict[str, Any]], procs: dict[str, _Proc]) -> list[dict[str, Any]]:
    if not stops:
        return []
    t_first = min(s["wall_end_s"] for s in stops)
    rows: dict[int, dict[str, Any]] = {}
    for s in stops:
        m = int((s["wall_end_s"] - t_first) // 60)
        row = rows.setdefault(
            m, {"minute": m, "stops": 0, "lateness_p99_ms": [], "latency_p99_ms": []}
        )
        row["stops"] += 1
        if s["loop_lateness_p99_ms"] is not None:
            row["lateness_p99_ms"].append(s["loop_lateness_p99_ms"])
        if s["event_latency_p99_ms"] is not None:
            row["latency_p99_ms"].append(s["event_latency_p99_ms"])
    for row in rows.values():
        for key in ("lateness_p99_ms", "latency_p99_ms"):
            values = row[key]
            row[key] = max(values) if values else None  # worst stop of the minute
        for name, p in procs.items():
            in_minute = [x for x in p.samples if int(x[0] // 60) == row["minute"]]
            row[f"rss_mb_{name}"] = max(x[1] for x in in_minute) / 1024 if in_minute else None
            row[f"fds_{name}"] = max(x[2] for x in in_minute) if in_minute else None
    return [rows[m] for m in sorted(rows)]


def soak_checks(report: dict[str, Any]) -> list[dict[str, Any]]:
    """The soak-level pass/fail: no crash, every frame accounted for, bounded memory growth."""
    growth = [
        m["rss_growth_mb"] for m in report["processes"].values() if m["rss_growth_mb"] is not None
    ]
    checks = [
        ("no_crash", report["crashes"], 0),
        ("unaccounted_frames", report["unaccounted_frames"], 0),
        ("rss_growth_mb_max", max(growth) if growth else None, 20.0),
    ]
    return [
        {"name": n, "value": v, "limit": lim, "passed": v is not None and v <= lim}
        for n, v, lim in checks
    ]


def _write_junit(path: Path, report: dict[str, Any]) -> None:
    checks = soak_checks(report)
    cases = [
        (f"stop_{s['stop']:04d}_{s['scenario']}", s["passed"] or s["restart"], s)
        for s in report["stops"]
    ]
    cases += [(c["name"], c["passed"], c) for c in checks]
    suite = ET.Element(
        "testsuite",
        name=f"soak_{report['transport']}",
        tests=str(len(cases)),
        failures=str(sum(not ok for _, ok, _ in cases)),
        errors="0",
    )
    for name, ok, detail in cases:
        case = ET.SubElement(suite, "testcase", classname=f"soak.{report['transport']}", name=name)
        if not ok:
            ET.SubElement(case, "failure", message=f"{name} failed").text = json.dumps(
                detail, default=str
            )
    root = ET.Element("testsuites")
    root.append(suite)
    ET.ElementTree(root).write(path, encoding="utf-8", xml_declaration=True)
