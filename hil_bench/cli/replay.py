"""``hil-bench replay``: re-run the ECU on a recorded bus log, scored against the log's truth
when it has some (a run's ``bus.blf``), or estimates alone (a main-bus recording of a rig)."""

from __future__ import annotations

import argparse
from pathlib import Path

from hil_bench.errors import InputError

HELP = "re-run the ECU offline on a recorded bus log (.blf, .asc, .log)"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("log", type=Path, help="bus recording (e.g. a run's bus.blf)")
    p.add_argument("--scenario", type=Path, required=True, help="scenario of the recorded run")
    p.add_argument("--out", type=Path, required=True, help="output folder")
    from hil_bench.cli.run import add_set_argument

    add_set_argument(p)


def check_recording(log: Path) -> int:
    """The number of control periods in ``log``; InputError if it cannot be read to its end or
    holds no period (a truncated, corrupted or foreign file is invalid input, not a failed run).

    Reads the whole file once through the same reader as the replay
    (:func:`hil_bench.io.recording.read_log`), before anything is written.
    """
    from hil_bench.io.recording import read_log
    from hil_bench.messages import PeriodEnd

    kind = log.suffix.lower()
    periods = 0
    try:
        for _, msg in read_log(log):
            periods += isinstance(msg, PeriodEnd)
    except Exception as exc:  # python-can's readers raise many kinds on a damaged file
        text = " ".join(str(exc).split())[:200]
        raise InputError(
            str(log),
            "",
            f"a {kind} bus recording that python-can reads to its end",
            f"{type(exc).__name__}: {text}" if text else type(exc).__name__,
        ) from None
    if periods == 0:
        raise InputError(
            str(log),
            "",
            "a recording with at least one control period (PeriodEnd frames of hil_bench.dbc)",
            "no period",
        )
    return periods


def run(args: argparse.Namespace) -> int:
    from hil_bench.cli._paths import check_output_folder
    from hil_bench.monitor.report import format_summary
    from hil_bench.runner.replay import replay_log
    from hil_bench.scenario.load import load_scenario

    check_output_folder(args.out)
    scenario = load_scenario(args.scenario, args.overrides)
    if not args.log.is_file():
        raise InputError(str(args.log), "", "a bus recording file", "no such file")
    if args.log.suffix.lower() not in (".blf", ".asc", ".log"):
        raise InputError(str(args.log), "", "a .blf, .asc or .log recording", args.log.suffix)
    check_recording(args.log)
    args.out.mkdir(parents=True, exist_ok=True)
    summary = replay_log(args.log, scenario, args.out)
    rep = summary["replay"]
    print(format_summary(summary, args.out))
    if rep["compared"]:
        print(
            f"  replay    {rep['periods_replayed']} periods, {rep['periods_identical']} identical "
            f"to the recording ({'identical' if rep['identical'] else 'different'})"
        )
    else:
        print(f"  replay    {rep['periods_replayed']} periods computed (ecu.csv)")
    for note in rep["notes"]:
        print(f"  note      {note}")
    for check in summary.get("checks_skipped", ()):
        print(f"  skipped   {check['name']}: {check['reason']}")
    return 0 if summary["passed"] else 1
