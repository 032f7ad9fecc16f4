"""Reference results of the shipped scenarios: the figures users rely on, pinned.

Every shipped scenario that runs in one process is run in ``fast`` mode (the same bits as
``lockstep`` over any link, DESIGN §1) and its verdict-bearing figures — the stop, the
estimation errors on the ECU's *estimated* signals, the faults' detection times and every
check — are compared with ``summaries.json``; the default ABS stop's ``ecu.csv`` and
``truth.csv``, every 25th row, with ``abs_dry_asphalt_trace.csv``, so a diff shows *when* the
behaviour changed.

Tolerance, argued from the numerics (measured with ``--set rig.drum.initial_speed_mps=V`` on
abs_dry_asphalt, V = 25 + δ): δ = 1e-9 and 1e-8 m/s (4e-11 and 4e-10 relative) move every
figure by at most 5e-9 relative — the loop is smooth at that scale, since edge times are
floored to 1 µs ticks and no edge changes tick — while δ = 1e-4 m/s moves efficiency from
0.908 to 0.888 and δ = 1e-3 m/s gives a 44 ms wheel lock: an edge crosses a tick, an ABS phase
switches a period earlier, and the hybrid loop goes its own way. Platform differences are at
rounding level (≈ 1e-16 per libm call, ≈ 1e-13 accumulated, ×12 at most as measured), so
:data:`RTOL` = 1e-6 accepts them with a wide margin and rejects any change of behaviour
(a 0.75× pressure bug moves efficiency by 0.13). A deliberate change is accepted by
regenerating the files (``make reference``) in a commit that says why.

Run as a script to regenerate: ``.venv/bin/python tests/reference/reference.py``.
"""

from __future__ import annotations

import csv
import json
import math
import sys
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
REPO = HERE.parents[1]
SCENARIOS = REPO / "scenarios"
SUMMARIES = HERE / "summaries.json"
TRACE_SCENARIO = "abs_dry_asphalt"
TRACE = HERE / f"{TRACE_SCENARIO}_trace.csv"
TRACE_EVERY = 25
RTOL = 1e-6
ATOL = 1e-9
#: Scenarios that need processes (``process_restart`` is carried out by the supervisor).
LINK_ONLY = {"faults_ecu_restart"}


def shipped() -> list[str]:
    return sorted(p.stem for p in SCENARIOS.glob("*.yaml") if p.stem not in LINK_ONLY)


def run(name: str, out: Path) -> dict[str, Any]:
    """Run a shipped scenario in fast mode into ``out``; its summary."""
    from hil_bench.runner.run import run_scenario
    from hil_bench.scenario.load import load_scenario

    scenario = load_scenario(SCENARIOS / f"{name}.yaml", [])
    return run_scenario(scenario, out, show_progress=False)


def figures(summary: dict[str, Any]) -> dict[str, Any]:
    """The verdict-bearing figures of a summary, flattened to ``key.path -> value``."""
    flat: dict[str, Any] = {"passed": summary["passed"]}

    def walk(prefix: str, value: Any) -> None:
        if isinstance(value, dict):
            for k, v in value.items():
                walk(f"{prefix}.{k}", v)
        else:
            flat[prefix] = value

    walk("stop", summary["stop"])
    walk("estimation", summary["estimation"])
    for i, fault in enumerate(summary["faults"]):
        walk(f"faults.{i}", {k: fault.get(k) for k in ("kind", "start_s", "detected_s")})
    for check in summary["checks"]:
        walk(f"checks.{check['name']}", {k: check[k] for k in ("value", "limit", "passed")})
    return flat


def trace_rows(run_dir: Path) -> list[dict[str, str]]:
    """Every :data:`TRACE_EVERY`-th row of truth.csv joined with ecu.csv (columns prefixed)."""
    with (run_dir / "truth.csv").open() as f:
        truth = list(csv.DictReader(f))
    with (run_dir / "ecu.csv").open() as f:
        ecu = list(csv.DictReader(f))
    rows = []
    for i in range(0, min(len(truth), len(ecu)), TRACE_EVERY):
        row = {f"truth.{k}": v for k, v in truth[i].items()}
        row.update({f"ecu.{k}": v for k, v in ecu[i].items()})
        rows.append(row)
    return rows


def close(ref: Any, got: Any) -> bool:
    """Equal, or numbers within :data:`RTOL` / :data:`ATOL` (lists element-wise)."""
    if isinstance(ref, list) and isinstance(got, list):
        return len(ref) == len(got) and all(close(a, b) for a, b in zip(ref, got, strict=True))
    if isinstance(ref, bool) or isinstance(got, bool) or ref is None or got is None:
        return ref == got
    if isinstance(ref, (int, float)) and isinstance(got, (int, float)):
        if math.isnan(ref) or math.isnan(got):
            return math.isnan(ref) and math.isnan(got)
        return math.isclose(ref, got, rel_tol=RTOL, abs_tol=ATOL)
    return ref == got


def cell(text: str) -> Any:
    try:
        return float(text)
    except ValueError:
        return text


def update() -> None:
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        summaries = {}
        for name in shipped():
            print(f"  {name}", file=sys.stderr)
            summaries[name] = figures(run(name, Path(tmp) / name))
        SUMMARIES.write_text(json.dumps(summaries, indent=1, sort_keys=True) + "\n")
        rows = trace_rows(Path(tmp) / TRACE_SCENARIO)
        with TRACE.open("w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=list(rows[0]))
            writer.writeheader()
            writer.writerows(rows)
    print(f"wrote {SUMMARIES.relative_to(REPO)} and {TRACE.relative_to(REPO)}", file=sys.stderr)


if __name__ == "__main__":
    sys.path.insert(0, str(REPO))
    update()
