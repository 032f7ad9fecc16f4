"""``hil-bench plant``: the plant process alone, behind a Zenoh or CAN link."""

from __future__ import annotations

import argparse
import json

HELP = "run the plant process alone (the emulated rig) behind a zenoh or can link"

#: Nodes whose heartbeat the plant can wait for (hil_bench.io.heartbeat.NODES but the plant).
WAIT_FOR_NODES = ("ecu", "monitor")


def add_arguments(p: argparse.ArgumentParser) -> None:
    from hil_bench.cli.keygen import add_key_argument
    from hil_bench.cli.run import add_node_arguments

    add_node_arguments(p)
    add_key_argument(p)
    p.add_argument(
        "--wait-for",
        default="ecu",
        help="comma-separated nodes whose heartbeat the plant waits for (default: ecu)",
    )
    p.add_argument("--first-stop", type=int, default=0, help="plan index to start from")


def run(args: argparse.Namespace) -> int:
    from hil_bench.cli.keygen import node_key
    from hil_bench.cli.run import load_node_plan
    from hil_bench.errors import InputError
    from hil_bench.runner import node_process
    from hil_bench.runner.plant_node import PlantNode

    wait_for = tuple(n.strip() for n in args.wait_for.split(",") if n.strip())
    for name in wait_for:
        if name not in WAIT_FOR_NODES:
            raise InputError(
                "--wait-for",
                "",
                f"comma-separated node names from {', '.join(WAIT_FOR_NODES)}",
                repr(name),
            )
    plan = load_node_plan(args, "plant")
    scenario = plan.scenario(args.first_stop)
    node_process.for_loop_node(scenario)  # before the link opens: its threads inherit it
    node_process.freeze_startup()
    key = node_key(args, scenario)
    for stats in PlantNode(plan, wait_for, args.first_stop, key=key).run():
        print(json.dumps({k: v for k, v in stats.items() if k != "link"}))
    return 0
