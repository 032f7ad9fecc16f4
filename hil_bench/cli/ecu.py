"""``hil-bench ecu``: the ECU process alone (the device under test), behind a Zenoh or CAN link."""

from __future__ import annotations

import argparse
import json

HELP = "run the ECU process alone (estimators and ABS) behind a zenoh or can link"


def add_arguments(p: argparse.ArgumentParser) -> None:
    from hil_bench.cli.keygen import add_key_argument
    from hil_bench.cli.run import add_node_arguments

    add_node_arguments(p)
    add_key_argument(p)


def run(args: argparse.Namespace) -> int:
    from hil_bench.cli.keygen import node_key
    from hil_bench.cli.run import load_node_plan
    from hil_bench.estimators import jit
    from hil_bench.runner import node_process
    from hil_bench.runner.ecu_node import EcuNode

    plan = load_node_plan(args, "ecu")
    scenario = plan.scenario(0)
    node_process.for_loop_node(scenario)  # before the link opens: its threads inherit it
    jit.warm_up()  # the ECU's kernels, before the first period
    node_process.freeze_startup()
    for stats in EcuNode(plan, key=node_key(args, scenario)).run():
        print(json.dumps({k: v for k, v in stats.items() if k != "link"}))
    return 0
