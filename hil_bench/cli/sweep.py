"""``hil-bench sweep``: run a scenario over a grid of overrides (DESIGN §10, docs/sweeps.md)."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from hil_bench.cli.run import add_set_argument

if TYPE_CHECKING:
    from hil_bench.sweep.sweep import Engine

HELP = "run a scenario over a grid of --set values (local pool or Dask); results.csv and plots"

ENGINES = ("local", "dask")


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("scenario", type=Path, help="scenario YAML file (inproc, fast)")
    p.add_argument(
        "--grid",
        action="append",
        default=[],
        metavar="KEY.PATH=V1,V2,...",
        help="sweep a scenario key over values (parsed as YAML, as --set); repeatable: product",
    )
    p.add_argument(
        "--sweep", type=Path, metavar="FILE", help="sweep file: grid, zip, seeds, set (YAML)"
    )
    add_set_argument(p)
    p.add_argument("--engine", default="local", metavar="ENGINE", help="local (default) | dask")
    p.add_argument(
        "--scheduler",
        metavar="tcp://HOST:PORT",
        help="with --engine dask: an existing scheduler (default: a loopback LocalCluster)",
    )
    p.add_argument(
        "--workers", metavar="N", help="worker processes (default: the cores of this host)"
    )
    p.add_argument(
        "--connect-timeout",
        default="10",
        metavar="S",
        help="seconds to reach the --scheduler and find a worker (default 10)",
    )
    p.add_argument("--out", type=Path, help="sweep folder (default runs/<scenario name>-sweep)")
    p.add_argument("--quiet", action="store_true", help="no progress bar and no closing line")


def _positive(text: str, arg: str, kind: type) -> float:
    from hil_bench.errors import InputError

    try:
        value = kind(text)
    except ValueError:
        value = None
    if value is None or not 0 < value < float("inf"):
        noun = "an integer ≥ 1" if kind is int else "a number > 0"
        raise InputError(arg, "", noun, repr(text))
    return value


def make_engine(args: argparse.Namespace, n_points: int) -> Engine:
    """The engine the arguments ask for (checked, not yet started)."""
    from hil_bench.errors import InputError

    if args.engine not in ENGINES:
        raise InputError("--engine", "", " or ".join(ENGINES), repr(args.engine))
    workers = int(_positive(args.workers, "--workers", int)) if args.workers else None
    timeout = float(_positive(args.connect_timeout, "--connect-timeout", float))
    if args.scheduler is not None and args.engine != "dask":
        raise InputError("--scheduler", "", "--engine dask with it", f"--engine {args.engine}")
    if args.scheduler is not None and workers is not None:
        raise InputError(
            "--workers", "", "no --workers with --scheduler (the cluster's own)", str(workers)
        )
    default = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    n = max(1, min(workers or default or 1, n_points))
    if args.engine == "local":
        from hil_bench.sweep.local_engine import LocalEngine

        return LocalEngine(n)
    from hil_bench.sweep.dask_engine import DaskEngine, check_scheduler_address

    scheduler = check_scheduler_address(args.scheduler) if args.scheduler is not None else None
    return DaskEngine(n if scheduler is None else None, scheduler, timeout)


def run(args: argparse.Namespace) -> int:
    from hil_bench.cli._paths import check_output_folder
    from hil_bench.sweep.spec import build_spec
    from hil_bench.sweep.sweep import plan_points, run_sweep

    check_output_folder(args.out)
    spec = build_spec(args.grid, args.sweep, args.overrides)
    n_points = len(spec.points())
    engine = make_engine(args, n_points)
    planned = plan_points(args.scenario, spec)
    out = (
        args.out if args.out is not None else Path("runs") / f"{planned[0].resolved['name']}-sweep"
    )
    report = run_sweep(
        args.scenario, spec, out, engine, show_progress=not args.quiet, planned=planned
    )
    if not args.quiet:
        passed = sum(r.passed for r in report.results)
        errors = sum(r.error is not None for r in report.results)
        print(
            f"hil-bench sweep: {len(report.results)} points ({report.ran} run, {report.skipped}"
            f" already done) on {report.engine} in {report.wall_s:.1f} s: {passed} passed,"
            f" {len(report.results) - passed - errors} failed a check, {errors} errors;"
            f" {out / 'results.csv'}",
            file=sys.stderr,
        )
    return 0 if report.passed else 1
