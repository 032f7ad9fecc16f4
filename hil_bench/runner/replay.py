"""``hil-bench replay``: re-run the ECU offline on a recorded bus log (PX4-style replay).

The log (BLF, ASC or candump .log, by suffix) is either a run's ``bus.blf`` — the sensor frames
the ECU received, the ECU's own estimates and the plant's truth — or a recording of the main
bus alone, as python-can's logger writes it on a rig (``python -m can.logger ... -f bus.blf``):
sensor frames and commands, no truth, no estimates. The replayed ECU — the scenario's, possibly
with new estimator parameters through ``--set`` — computes every period again from the sensor
frames alone, and its estimates and commands are written in full (``ecu.csv``) either way.

- With truth in the log, the monitor scores the replayed ECU against it as in a run.
- Without truth, what needs truth — the stop figures, the estimation errors, the true θ, the
  oracle observers, ``truth.csv``, the checks on them — is ``null`` / not written / skipped,
  and ``summary.json.replay.without_truth`` says so.
- With the ECU's recorded estimates in the log, the new ones are compared field by field;
  without, the comparison is skipped (``replay.compared: false``) and ``identical`` is null.
"""

from __future__ import annotations

import time
from dataclasses import fields
from pathlib import Path
from typing import Any

import numpy as np

from hil_bench.ecu.inbox import PeriodInbox
from hil_bench.faults.schedule import FaultLog
from hil_bench.io.recording import read_log
from hil_bench.io.stats import LinkStats
from hil_bench.messages import EcuEstimates, EncoderEdge, PeriodEnd, PressureSample, Truth
from hil_bench.monitor.checks import evaluate_checks
from hil_bench.monitor.monitor import Monitor
from hil_bench.monitor.outputs import ECU_CSV_COLUMNS, write_columns_csv, write_summary
from hil_bench.runner.assemble import build_ecu, monitor_setup
from hil_bench.runner.plant_parts import needs_truth
from hil_bench.scenario.schema import Scenario

_COMPARED = tuple(f.name for f in fields(EcuEstimates) if f.name not in ("step",))
#: ecu.csv's columns from the ECU alone, in the monitor's order (``Monitor.columns``): the
#: contract's columns, then the remaining estimate fields; the oracle columns need truth.
ECU_ONLY_COLUMNS = (
    *ECU_CSV_COLUMNS,
    *(f.name for f in fields(EcuEstimates) if f.name not in ("step", *ECU_CSV_COLUMNS)),
)
#: Checks whose value is computed against truth (skipped on a log without truth).
TRUTH_CHECKS = frozenset(
    {
        "efficiency_min",
        "friction_utilisation_min",
        "wheel_lock_s_max",
        "omega_rmse_max",
        "alpha_rmse_max",
        "xbs_rmse_max",
    }
)
NO_TRUTH_NOTE = (
    "the log holds no truth (a recording of the main bus alone): the stop figures, the "
    "estimation errors, theta_true, the oracle observers and truth.csv need truth and are "
    "null / not written; checks on them are skipped"
)
NO_ESTIMATES_NOTE = (
    "the log holds no recorded estimates: the comparison with the recorded ECU is skipped"
)


def replay_log(log: Path, scenario: Scenario, out: Path) -> dict[str, Any]:
    ecu = build_ecu(scenario)
    monitor = Monitor(monitor_setup(scenario, transport="replay", mode="replay"))
    inbox = PeriodInbox(needs_truth(scenario))
    recorded: dict[int, EcuEstimates] = {}
    replayed: dict[int, EcuEstimates] = {}
    stats = LinkStats()
    pressure: PressureSample | None = None
    wall0 = time.perf_counter()
    for _, msg in read_log(log, stats=stats):
        if isinstance(msg, EcuEstimates):
            recorded[msg.step] = msg
            continue
        if isinstance(msg, Truth):
            monitor.trace.add_truth(msg)
        elif isinstance(msg, EncoderEdge):
            monitor.add_edges((msg,))
        elif isinstance(msg, PressureSample):
            pressure = msg
        elif isinstance(msg, PeriodEnd):
            monitor.add_pressure(msg.step, pressure)
            pressure = None
        for period in inbox.push(msg):
            _, est = ecu.step(
                period.edges, period.pressure, period.drum_speed, period.end, period.truth
            )
            replayed[est.step] = est
            monitor.trace.add_ecu(est)
    wall = time.perf_counter() - wall0
    if monitor.trace.truth:
        summary = monitor.finish(out, wall)
    else:
        summary = _finish_without_truth(monitor, replayed, out, wall)
    summary["replay"] = _compare(log, recorded, replayed, stats)
    summary["replay"]["truth"] = bool(monitor.trace.truth)
    notes = [] if monitor.trace.truth else [NO_TRUTH_NOTE]
    if not recorded:
        notes.append(NO_ESTIMATES_NOTE)
    summary["replay"]["notes"] = notes
    write_summary(out, summary)
    return summary


def ecu_columns(monitor: Monitor, replayed: dict[int, EcuEstimates]) -> dict[str, np.ndarray]:
    """ecu.csv's columns from the replayed ECU alone (every period it computed), with the
    measured pressure and the wheel speed as the monitor derives them. ``t_s`` is the period's
    control instant (step + 1)·T, the time a run's ecu.csv takes from the plant's truth (the
    ECU's own time stamp, from timer ticks, may differ from it in the last bit)."""
    steps = sorted(replayed)
    rows = [replayed[k] for k in steps]
    cols = {name: np.asarray([getattr(r, name) for r in rows], float) for name in ECU_ONLY_COLUMNS}
    period_s = monitor.setup.control_period_s
    cols["t_s"] = np.asarray([(k + 1) * period_s for k in steps], float)
    pressure = monitor._pressure_meas
    cols["pressure_meas_bar"] = np.array([pressure.get(k, np.nan) for k in steps])
    cols["wheel_speed_mps"] = monitor.setup.context.radius_m * cols["omega_radps"]
    return cols


def _finish_without_truth(
    monitor: Monitor, replayed: dict[int, EcuEstimates], out: Path, wall_s: float
) -> dict[str, Any]:
    """summary.json, ecu.csv and edges.csv of a replay on a log without truth."""
    summary = monitor.finish(None, wall_s)  # the shape of a run's summary; truth figures null
    setup = monitor.setup
    summary["stop"] = dict.fromkeys(summary["stop"])
    est = summary["estimation"]
    for key in ("omega_rmse_raw", "omega_rmse", "alpha_rmse_raw", "alpha_rmse"):
        est[key] = None
    est["xbs_rmse"] = dict.fromkeys(est["xbs_rmse"])
    est["theta_true"] = est["theta_true_mid_stop"] = est["theta_mid_stop"] = None
    est["theta_mid_stop_window_s"] = None
    last = replayed[max(replayed)] if replayed else None
    est["theta_final"] = [last.theta_c, last.theta_d] if last is not None else None
    log = FaultLog(setup.fault_specs)
    for k in sorted(replayed):  # at the control instants, as the monitor does (ecu_columns)
        log.update((k + 1) * setup.control_period_s, int(replayed[k].fault_flags))
    summary["faults"] = log.records()
    summary["steps"] = len(replayed)
    summary["timing"]["realtime_factor"] = (
        replayed[max(replayed)].t_s / wall_s if replayed and wall_s > 0 else None
    )
    limits = {k: v for k, v in setup.context.checks.items() if k not in TRUTH_CHECKS}
    summary["checks"] = evaluate_checks(limits, summary)
    summary["checks_skipped"] = [
        {"name": k, "limit": v, "reason": "needs truth: the log has none"}
        for k, v in setup.context.checks.items()
        if k in TRUTH_CHECKS
    ]
    summary["passed"] = all(c["passed"] for c in summary["checks"])
    summary.pop("verdict_note", None)
    if not summary["checks"]:
        summary["verdict_note"] = "no check could be evaluated without truth: verdict vacuous"
    out.mkdir(parents=True, exist_ok=True)
    write_columns_csv(out / "ecu.csv", ecu_columns(monitor, replayed))
    trace = monitor.trace
    write_columns_csv(
        out / "edges.csv",
        {"t_s": np.asarray(trace.edges_t_s), "count": np.asarray(trace.edges_count)},
    )
    (out / "truth.csv").unlink(missing_ok=True)  # a stale one would pass for this log's truth
    return summary


def _compare(
    log: Path,
    recorded: dict[int, EcuEstimates],
    replayed: dict[int, EcuEstimates],
    stats: LinkStats,
) -> dict[str, Any]:
    if not recorded:
        return {
            "log": str(log),
            "periods_replayed": len(replayed),
            "periods_recorded": 0,
            "compared": False,
            "periods_identical": None,
            "identical": None,
            "max_abs_diff": None,
            "log_stats": stats.as_dict(),
        }
    common = sorted(recorded.keys() & replayed.keys())
    max_diff = dict.fromkeys(_COMPARED, 0.0)
    identical = 0
    for step in common:
        a, b = recorded[step], replayed[step]
        same = True
        for name in _COMPARED:
            x, y = getattr(a, name), getattr(b, name)
            if x != y and not (x != x and y != y):  # NaN == NaN for this purpose
                same = False
                max_diff[name] = max(max_diff[name], abs(x - y))
        identical += same
    return {
        "log": str(log),
        "periods_replayed": len(replayed),
        "periods_recorded": len(recorded),
        "compared": True,
        "periods_identical": identical,
        "identical": bool(common) and identical == len(common) == len(replayed),
        "max_abs_diff": max_diff,
        "log_stats": stats.as_dict(),
    }
