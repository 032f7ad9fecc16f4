"""``hil-bench monitor``: the monitor process alone: records all traffic, writes the run folder."""

from __future__ import annotations

import argparse

HELP = "run the monitor process alone: metrics against truth, run folder, Rerun"


def add_arguments(p: argparse.ArgumentParser) -> None:
    from hil_bench.cli.run import add_node_arguments

    add_node_arguments(p)
    p.add_argument("--rerun", nargs="+", default=["off"], metavar="MODE", help="as for run")


def run(args: argparse.Namespace) -> int:
    from hil_bench.cli.run import load_node_plan, parse_rerun
    from hil_bench.estimators import jit
    from hil_bench.monitor.report import format_summary
    from hil_bench.runner import node_process
    from hil_bench.runner.monitor_node import MonitorNode
    from hil_bench.runner.run import open_rerun

    plan = load_node_plan(args, "monitor")
    mode, url = parse_rerun(args.rerun)
    rerun = open_rerun(mode, plan.run_dir(0), url, plan.scenario(0).name)
    jit.warm_up()  # the observers it runs on the true z1
    node_process.freeze_startup()
    try:
        summaries = MonitorNode(plan, rerun).run()
    finally:
        if rerun is not None:
            rerun.close()
    for i, summary in enumerate(summaries):
        print(format_summary(summary, plan.run_dir(i)))
    return 0 if summaries and all(s["passed"] for s in summaries) else 1
