"""``hil-bench run``: run a scenario end to end and write the run folder (DESIGN §5)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

HELP = "run a scenario: plant, ECU and monitor; writes summary.json, traces and junit.xml"

RERUN_MODES = ("off", "spawn", "save", "serve-web", "connect")


def add_scenario_arguments(p: argparse.ArgumentParser) -> None:
    """Arguments every scenario-driven command shares (run, plant, ecu, monitor)."""
    p.add_argument("scenario", type=Path, help="scenario YAML file")
    p.add_argument(
        "--transport", choices=("inproc", "zenoh", "can"), help="override transport.kind"
    )
    p.add_argument(
        "--mode", choices=("fast", "lockstep", "realtime"), help="override transport.mode"
    )
    add_set_argument(p)


def add_set_argument(p: argparse.ArgumentParser) -> None:
    """``--set key.path=value`` (repeatable), shared by every command that reads a scenario."""
    p.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY.PATH=VALUE",
        help="override a scenario key (value parsed as YAML), repeatable",
    )


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_scenario_arguments(p)
    p.add_argument("--out", type=Path, help="run folder (default runs/<scenario name>)")
    p.add_argument(
        "--rerun",
        nargs="+",
        default=["off"],
        metavar="MODE",
        help="off | spawn | save | serve-web | connect URL (default off)",
    )
    p.add_argument("--quiet", action="store_true", help="no progress line and no summary table")
    p.add_argument(
        "--isolate",
        action="store_true",
        help="free loopback ports of this run's own instead of the scenario's endpoints "
        "(tests, parallel runs; third-party tools then cannot find the traffic)",
    )


def scenario_overrides(args: argparse.Namespace) -> list[str]:
    """``--set`` overrides plus ``--transport`` / ``--mode`` as scenario keys."""
    overrides = list(args.overrides)
    if args.transport:
        overrides.append(f"transport.kind={args.transport}")
    if args.mode:
        overrides.append(f"transport.mode={args.mode}")
    return overrides


def add_node_arguments(p: argparse.ArgumentParser) -> None:
    """Arguments of the plant, ecu and monitor processes."""
    add_scenario_arguments(p)
    p.add_argument("--out", type=Path, help="run folder (default runs/<scenario name>)")
    p.add_argument("--plan", type=Path, help="session plan of several stops (written by soak)")


def load_node_plan(args: argparse.Namespace, node: str):
    """The plan of node process ``node`` (one stop unless --plan); a node runs over a link, and
    checks the parts of each stop's scenario that it builds."""
    import dataclasses

    from hil_bench.cli._paths import check_output_folder
    from hil_bench.errors import InputError
    from hil_bench.runner.plan import Plan
    from hil_bench.scenario.construct import NODE_PARTS
    from hil_bench.scenario.load import load_scenario

    check_output_folder(args.out)
    overrides = scenario_overrides(args)
    parts = NODE_PARTS[node]
    scenario = load_scenario(args.scenario, overrides, parts)
    if scenario.transport.kind == "inproc":
        raise InputError(
            str(args.scenario), "transport.kind", "zenoh or can (--transport)", "inproc"
        )
    if args.plan is not None:
        try:
            plan = Plan.read(args.plan)
        except (OSError, ValueError, TypeError, KeyError) as exc:
            found = " ".join(str(exc).split())[:200] or type(exc).__name__
            expected = "a session plan written by hil-bench soak"
            raise InputError("--plan", "", expected, found) from None
    else:
        out = args.out if args.out is not None else Path("runs") / scenario.name
        plan = Plan.single(args.scenario, overrides, out)
    return dataclasses.replace(plan, parts=parts)


def parse_rerun(values: list[str]) -> tuple[str, str | None]:
    from hil_bench.errors import InputError

    mode, rest = values[0], values[1:]
    if mode not in RERUN_MODES:
        raise InputError("--rerun", "", f"one of {', '.join(RERUN_MODES)}", repr(mode))
    if mode == "connect":
        if len(rest) != 1:
            raise InputError("--rerun connect", "", "one viewer URL", f"{len(rest)} values")
        return mode, rest[0]
    if rest:
        raise InputError(f"--rerun {mode}", "", "no further value", repr(" ".join(rest)))
    return mode, None


def run(args: argparse.Namespace) -> int:
    from hil_bench.cli._paths import check_output_folder
    from hil_bench.runner.run import run_scenario
    from hil_bench.runner.supervisor import NodeProcessError
    from hil_bench.scenario.load import load_scenario

    rerun_mode, rerun_url = parse_rerun(args.rerun)
    check_output_folder(args.out)
    overrides = scenario_overrides(args)
    scenario = load_scenario(args.scenario, overrides)
    if args.isolate and scenario.transport.kind != "inproc":
        from hil_bench.io.ports import isolated_overrides

        moved = isolated_overrides(scenario.to_dict()["transport"])
        scenario = load_scenario(args.scenario, overrides + moved)
    out = args.out if args.out is not None else Path("runs") / scenario.name
    try:
        summary = run_scenario(
            scenario,
            out,
            rerun_mode=rerun_mode,
            rerun_url=rerun_url,
            show_progress=not args.quiet,
        )
    except NodeProcessError as exc:
        print(f"hil-bench run: {exc}", file=sys.stderr)
        return 1
    if not args.quiet:
        from hil_bench.monitor.report import format_summary

        print(format_summary(summary, out))
    return 0 if summary["passed"] else 1
