"""``hil-bench run`` over a link: plant, ECU and monitor as three processes.

The parent refuses endpoints another bench already uses (:mod:`hil_bench.runner.endpoints`;
``--isolate`` moves a run to free ports before it gets here), writes the resolved scenario
into the run folder, starts the monitor, the ECU and the plant on it, and supervises them
(:mod:`hil_bench.runner.supervisor`): a child that fails stops the others within a second,
and the error names it and quotes its stderr; Ctrl-C stops all of them. The monitor's
summary.json is the run's result. A ``process_restart`` fault of the scenario is carried out
here: the ECU is killed (SIGKILL) at ``start_s`` of the realtime plant's clock and started
again at ``end_s``; it rejoins the stop in progress by the plant's beacon.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path
from typing import Any

import yaml

from hil_bench.errors import InputError
from hil_bench.faults.process_faults import ProcessFaultSchedule
from hil_bench.runner.link_setup import read_clock
from hil_bench.runner.plant_parts import fault_specs
from hil_bench.runner.supervisor import (
    FAIL_STOP_S,
    STOP_GRACE_S,
    NodeProcess,
    NodeProcessError,
    stop_all,
)
from hil_bench.scenario.schema import Scenario
from hil_bench.security.keys import children_key
from hil_bench.security.policy import authenticates

#: Wall-time budget of a run: generous, the plant bounds every wait itself.
RUN_TIMEOUT_S = 600.0


def node_command(node: str, scenario_file: Path, run_dir: Path, *extra: str) -> list[str]:
    return [
        sys.executable,
        "-m",
        "hil_bench",
        node,
        str(scenario_file),
        "--out",
        str(run_dir),
        *extra,
    ]


def run_processes(
    scenario: Scenario,
    out: Path,
    *,
    rerun_mode: str = "off",
    rerun_url: str | None = None,
) -> dict[str, Any]:
    from hil_bench.runner.endpoints import check_endpoints_free

    check_endpoints_free(scenario)
    data = scenario.to_dict()
    scenario_file = out / "resolved_scenario.yaml"
    scenario_file.write_text(yaml.safe_dump(data, sort_keys=False))
    for stale in ("plant_stats.json", "ecu_stats.json", "plant_clock_stats.json", "summary.json"):
        (out / stale).unlink(missing_ok=True)
    rerun = ["--rerun", rerun_mode] + ([rerun_url] if rerun_url else [])
    procs = {
        "monitor": NodeProcess("monitor", node_command("monitor", scenario_file, out, *rerun), out),
        "ecu": NodeProcess("ecu", node_command("ecu", scenario_file, out), out),
        "plant": NodeProcess(
            "plant", node_command("plant", scenario_file, out, "--wait-for", "ecu,monitor"), out
        ),
    }
    for p in procs.values():
        for path in (p.stdout_path, p.stderr_path):
            path.unlink(missing_ok=True)
    grace = FAIL_STOP_S
    with children_key(out, authenticates(scenario)):  # an ephemeral key per run
        try:
            for p in procs.values():
                p.start()
            _supervise(procs, out, ProcessFaultSchedule(fault_specs(scenario)))
            grace = STOP_GRACE_S
        except KeyboardInterrupt:
            grace = STOP_GRACE_S
            raise
        finally:
            stop_all(list(procs.values()), grace)
    summary_path = out / "summary.json"
    if not summary_path.exists():
        raise NodeProcessError(f"the monitor wrote no summary; see {procs['monitor'].stderr_path}")
    return json.loads(summary_path.read_text())


def _supervise(procs: dict[str, NodeProcess], out: Path, restarts: ProcessFaultSchedule) -> None:
    """Wait for the nodes; carry out ``process_restart`` faults on the realtime plant's clock.

    Any node that exits with an error, or the monitor exiting before it has written its
    summary (exit 1 with a summary is its verdict: a check failed), fails the run at once.
    """
    deadline = time.monotonic() + RUN_TIMEOUT_S
    t0_ns: int | None = None
    killed: set[str] = set()
    while True:
        if restarts.pending:
            t0_ns = t0_ns or read_clock(out)
            if t0_ns is not None:
                for action, name in restarts.actions((time.monotonic_ns() - t0_ns) * 1e-9):
                    if action == "kill":
                        procs[name].kill()  # a crash, not a shutdown
                        killed.add(name)
                    else:
                        procs[name].start()
                        killed.discard(name)
        codes = {name: p.poll() for name, p in procs.items() if name not in killed}
        if codes.get("monitor") == 1 and (out / "summary.json").exists():
            codes["monitor"] = 0  # the run completed and a check failed: the summary says so
        for name, code in codes.items():
            if code == 2:
                tail = " | ".join(procs[name].stderr_tail(2))
                raise InputError(
                    str(out / "resolved_scenario.yaml"), "", f"a valid run ({name})", tail
                )
            if code not in (None, 0):
                raise procs[name].failure(code)
        if all(code == 0 for code in codes.values()):
            return
        if time.monotonic() > deadline:
            raise NodeProcessError(f"run did not finish within {RUN_TIMEOUT_S} s")
        time.sleep(0.02)
