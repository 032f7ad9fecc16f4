"""``hil-bench bench``: benchmarks that print numbers (timing belongs here, not in tests)."""

from __future__ import annotations

import argparse
import json

HELP = (
    "run a benchmark and print its numbers: plant | ecu | wheel-speed | abs | links | faults | all"
)

BENCHES = ("plant", "ecu", "wheel-speed", "abs", "links", "faults")


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("name", choices=(*BENCHES, "all"), help="which benchmark")
    p.add_argument("--json", action="store_true", help="print the raw result as JSON")
    p.add_argument("--repeats", type=int, default=5, help="repetitions where the bench repeats")


def _run_one(name: str, args: argparse.Namespace) -> tuple[object, str]:
    if name == "plant":
        from hil_bench.bench.plant import format_result, run_plant_bench

        result = run_plant_bench(args.repeats)
        return result, format_result(result)
    if name == "ecu":
        from hil_bench.bench.ecu import format_result as format_ecu
        from hil_bench.bench.ecu import run_ecu_bench

        result = run_ecu_bench(args.repeats)
        return result, format_ecu(result)
    if name == "wheel-speed":
        from hil_bench.bench.wheel_speed import format_table, run_wheel_speed_bench

        rows = run_wheel_speed_bench()
        return rows, format_table(rows)
    if name == "abs":
        from hil_bench.bench.abs import format_table, run_abs_bench

        rows = run_abs_bench()
        return rows, format_table(rows)
    if name == "faults":
        from hil_bench.bench.faults import format_table, run_faults_bench

        rows = run_faults_bench()
        return rows, format_table(rows)
    from hil_bench.bench.closed_loop import format_closed_loop, run_closed_loop_bench
    from hil_bench.bench.links import format_result, run_links_bench

    result = {"links": run_links_bench(), "closed_loop": run_closed_loop_bench()}
    text = format_result(result["links"]) + "\n\n" + format_closed_loop(result["closed_loop"])
    return result, text


def run(args: argparse.Namespace) -> int:
    names = BENCHES if args.name == "all" else (args.name,)
    for name in names:
        result, text = _run_one(name, args)
        print(json.dumps(result, indent=2, default=str) if args.json else f"== {name}\n{text}")
    return 0
