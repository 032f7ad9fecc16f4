"""``hil-bench bench``: benchmarks that print numbers (timing belongs here, not in tests)."""

from __future__ import annotations

import argparse
import importlib
import json

from hil_bench.errors import InputError

#: name -> (module in hil_bench.bench, its run function, its formatter, takes ``repeats``).
#: Modules are imported only when their bench runs.
TABLE: dict[str, tuple[str, str, str, bool]] = {
    "plant": ("plant", "run_plant_bench", "format_result", True),
    "ecu": ("ecu", "run_ecu_bench", "format_result", True),
    "xbs": ("xbs", "run_xbs_bench", "format_result", True),
    "wheel-speed": ("wheel_speed", "run_wheel_speed_bench", "format_table", False),
    "abs": ("abs", "run_abs_bench", "format_table", False),
    "security": ("security", "run_security_bench", "format_result", True),
    "links": ("links", "run_links_bench", "format_result", False),
    "closed-loop": ("closed_loop", "run_closed_loop_bench", "format_closed_loop", False),
    "faults": ("faults", "run_faults_bench", "format_table", False),
    "xbs-replay": ("xbs_replay", "run_xbs_replay_bench", "format_result", False),
    "startup": ("startup", "run_startup_bench", "format_result", True),
}
BENCHES = tuple(TABLE)

HELP = f"run a benchmark and print its numbers: {' | '.join(BENCHES)} | all"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("name", choices=(*BENCHES, "all"), help="which benchmark")
    p.add_argument("--json", action="store_true", help="print the raw result as JSON")
    p.add_argument("--repeats", type=int, default=5, help="repetitions where the bench repeats")
    p.add_argument(
        "options",
        nargs="*",
        help="after --: the bench's own options, e.g. `hil-bench bench faults -- --roads dry "
        "--modes fast,zenoh,can` (`python -m hil_bench.bench.NAME --help` lists them)",
    )


def _run_one(name: str, args: argparse.Namespace) -> tuple[object, str]:
    module_name, run_name, format_name, repeats = TABLE[name]
    module = importlib.import_module(f"hil_bench.bench.{module_name}")
    result = getattr(module, run_name)(**({"repeats": args.repeats} if repeats else {}))
    return result, getattr(module, format_name)(result)


def run(args: argparse.Namespace) -> int:
    options = list(args.options)
    if options:
        if args.name == "all":
            raise InputError("bench", "options", "one bench name with options", "all")
        module = importlib.import_module(f"hil_bench.bench.{TABLE[args.name][0]}")
        if not hasattr(module, "main"):
            raise InputError("bench", "options", "no options: this bench has none", options[0])
        return int(module.main(options))
    names = BENCHES if args.name == "all" else (args.name,)
    for name in names:
        result, text = _run_one(name, args)
        print(json.dumps(result, indent=2, default=str) if args.json else f"== {name}\n{text}")
    return 0
