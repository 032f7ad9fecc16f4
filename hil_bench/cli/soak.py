"""``hil-bench soak``: repeated realtime ABS stops over a link, a process restart, a report."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

HELP = "soak test: ABS stops back to back in realtime over zenoh or can, with a restart"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--duration", type=float, required=True, help="wall time of the soak, s")
    p.add_argument("--transport", choices=("zenoh", "can"), required=True)
    p.add_argument("--mode", choices=("realtime", "lockstep"), default="realtime")
    p.add_argument("--out", type=Path, help="output folder (default runs/soak-<transport>)")
    p.add_argument(
        "--restart",
        choices=("ecu", "plant", "none"),
        default="ecu",
        help="process killed and restarted halfway (default ecu)",
    )
    p.add_argument(
        "--isolate",
        action="store_true",
        help="free loopback ports of the soak's own instead of the scenario's endpoints "
        "(tests, parallel soaks; third-party tools then cannot find the traffic)",
    )
    p.add_argument(
        "--scenarios",
        type=Path,
        default=Path("scenarios"),
        help="folder with the shipped ABS scenarios",
    )
    p.add_argument(
        "--authenticate",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="security.authenticate of every stop (default: the scenarios'; an ephemeral key "
        "is made for the soak, docs/security.md)",
    )


def run(args: argparse.Namespace) -> int:
    from hil_bench.cli._paths import check_output_folder
    from hil_bench.errors import InputError
    from hil_bench.runner.soak import SOAK_SCENARIOS, run_soak, soak_checks

    check_output_folder(args.out)
    if not (args.duration > 0 and args.duration < float("inf")):
        raise InputError("--duration", "", "a positive number of seconds", str(args.duration))
    missing = [n for n in SOAK_SCENARIOS if not (args.scenarios / n).is_file()]
    if missing:
        raise InputError(
            str(args.scenarios),
            "",
            f"the scenarios {', '.join(SOAK_SCENARIOS)}",
            f"no {missing[0]}",
        )
    out = args.out or Path("runs") / f"soak-{args.transport}"
    from hil_bench.runner.supervisor import NodeProcessError

    try:
        report = run_soak(
            args.duration,
            args.transport,
            out,
            args.scenarios,
            restart=args.restart,
            mode=args.mode,
            isolate=args.isolate,
            authenticate=args.authenticate,
        )
    except NodeProcessError as exc:
        print(f"hil-bench soak: {exc}", file=sys.stderr)
        return 1
    print(format_report(report))
    return 0 if all(c["passed"] for c in soak_checks(report)) else 1


def format_report(report: dict) -> str:
    from hil_bench.runner.soak import soak_checks

    f = report["frames"]
    lines = [
        f"soak {report['transport']} {report['mode']} {report['duration_s']:.0f} s: "
        f"{report['stops_run']} stops, {report['stops_passed']} passed "
        f"({report['stops_passed_without_restart']}/{report['stops_without_restart']}"
        " without the restart)",
        f"  frames sent {f['sent']} received {f['received']} lost {f['lost']}"
        f" corrupt {f['corrupt']}"
        f"  unaccounted {report['unaccounted_frames']} (over {report['stops_accounted']} stops)",
        "  minute  stops  lateness p99 ms  event age p99 ms  rss MB plant/ecu/monitor  fds",
    ]
    for row in report["per_minute"]:
        rss = "/".join(f"{row[f'rss_mb_{n}'] or 0:.0f}" for n in ("plant", "ecu", "monitor"))
        fds = "/".join(str(row[f"fds_{n}"]) for n in ("plant", "ecu", "monitor"))
        lines.append(
            f"  {row['minute']:>6}  {row['stops']:>5}  {row['lateness_p99_ms'] or 0:>15.2f}"
            f"  {row['latency_p99_ms'] or 0:>16.2f}  {rss:>24}  {fds}"
        )
    for name, m in report["processes"].items():
        lines.append(
            f"  {name:8} rss {m['rss_first_mb'] or 0:.0f} -> {m['rss_last_mb'] or 0:.0f} MB"
            f" (max {m['rss_max_mb'] or 0:.0f}), fds {m['fds_first']} -> {m['fds_last']},"
            f" restarts {m['restarts']}, crashes {m['crashes']}"
        )
    pen = report.get("efficiency_penalty") or {}
    if pen.get("stops"):
        lines.append(
            f"  realtime penalty (fast-mode efficiency of the same stop − realtime): median"
            f" {pen['median']:.4f}, worst {pen['worst']:.4f} over {pen['stops']} stops"
        )
    for c in soak_checks(report):
        lines.append(
            f"  check {'PASS' if c['passed'] else 'FAIL'} {c['name']} = {c['value']}"
            f" (limit {c['limit']})"
        )
    return "\n".join(lines)
