"""Start-up of each process of a run: what it does before its first period (issue 10, scope 3).

Each role runs in a fresh Python process (numba's machine code comes from its on-disk cache,
as in a node that has run before), doing what its command does before the loop: load and check
the scenario's parts it builds (``construct.NODE_PARTS``; the supervisor and ``validate`` check
them all), import its node module, build its parts, and load the kernels' machine code
(``jit.warm_up``) where it steps them. Opening the link is not included (it needs the peers).
Wall time is the child's, seen from here (interpreter start included); CPU is the child's own.
The goal: each node ready in under 2 s.
"""

from __future__ import annotations

import json
import statistics
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
SCENARIO = REPO / "scenarios" / "abs_dry_asphalt.yaml"
GOAL_S = 2.0

#: role -> the statements its process runs before its first period (``s``: the scenario path)
ROLES: dict[str, str] = {
    "validate / supervisor": """
from hil_bench.scenario.load import load_scenario
load_scenario(s)
""",
    "plant": """
from hil_bench.scenario.construct import NODE_PARTS
from hil_bench.scenario.load import load_scenario
from hil_bench.runner.plant_parts import PlantParts
import hil_bench.runner.plant_node
PlantParts.from_scenario(load_scenario(s, [], NODE_PARTS["plant"]))
""",
    "ecu": """
from hil_bench.scenario.construct import NODE_PARTS
from hil_bench.scenario.load import load_scenario
from hil_bench.estimators import jit
from hil_bench.runner.assemble import build_ecu
import hil_bench.runner.ecu_node
build_ecu(load_scenario(s, [], NODE_PARTS["ecu"]))
jit.warm_up()
""",
    "monitor": """
from hil_bench.scenario.construct import NODE_PARTS
from hil_bench.scenario.load import load_scenario
from hil_bench.estimators import jit
from hil_bench.monitor.monitor import Monitor
from hil_bench.runner.assemble import monitor_setup
import hil_bench.runner.monitor_node
Monitor(monitor_setup(load_scenario(s, [], NODE_PARTS["monitor"])))
jit.warm_up()
""",
}

_PROBE = """
import json, sys, time
s = sys.argv[1]
exec(sys.argv[2])
print(json.dumps({"cpu_s": time.process_time(), "modules": len(sys.modules)}))
"""


def _once(body: str) -> dict[str, float]:
    start = time.perf_counter()
    out = subprocess.run([sys.executable, "-c", _PROBE, str(SCENARIO), body],
                         capture_output=True, text=True, check=True, timeout=120)  # fmt: skip
    wall = time.perf_counter() - start
    return {**json.loads(out.stdout.splitlines()[-1]), "wall_s": wall}


def run_startup_bench(repeats: int = 5) -> dict:
    """Each role ``repeats`` times (after one run that fills numba's cache if it is empty):
    median and best wall time, median CPU time."""
    if repeats < 1:
        raise ValueError(f"repeats must be >= 1, got {repeats!r}")
    _once(ROLES["ecu"])
    _once(ROLES["monitor"])
    roles = {}
    for role, body in ROLES.items():
        runs = [_once(body) for _ in range(repeats)]
        walls = [r["wall_s"] for r in runs]
        roles[role] = {
            "wall_s_median": statistics.median(walls),
            "wall_s_best": min(walls),
            "cpu_s_median": statistics.median(r["cpu_s"] for r in runs),
            "modules": runs[-1]["modules"],
        }
    return {"benchmark": "startup", "scenario": SCENARIO.name, "repeats": repeats,
            "goal_s": GOAL_S, "roles": roles}  # fmt: skip


def format_result(result: dict) -> str:
    lines = [
        f"start-up to the first period ({result['scenario']}, {result['repeats']} fresh "
        "processes each; the link's opening not included)",
        f"{'role':24} {'wall s':>8} {'best s':>8} {'CPU s':>8} {'modules':>8}",
    ]
    for role, r in result["roles"].items():
        lines.append(
            f"{role:24} {r['wall_s_median']:8.2f} {r['wall_s_best']:8.2f} "
            f"{r['cpu_s_median']:8.2f} {r['modules']:8d}"
        )
    worst = max(r["wall_s_median"] for r in result["roles"].values())
    verdict = "met" if worst < result["goal_s"] else "not met"
    lines.append(f"goal: every process ready in < {result['goal_s']:.0f} s ({verdict}, "
                 f"slowest {worst:.2f} s)")  # fmt: skip
    return "\n".join(lines)
