"""``hil-bench estimate-speed EVENTS.csv --teeth N [--edges rising|both] --out OUT.csv``.

Offline wheel speed and acceleration from recorded encoder edges (DESIGN §5 contract). Input:
a CSV with header ``t_s,count`` (further columns are ignored), one row per edge, ``t_s`` the
capture time in seconds (strictly increasing; converted to capture-timer ticks with
``--timer-tick-s``) and ``count`` the edge counter as the sensor interface reports it (a
non-negative integer, taken modulo 2**16 like the hardware counter). Output: a CSV with header
``t_s,omega_raw_radps,alpha_raw_radps2,omega_radps,alpha_radps2``, one row per input edge,
the estimator evaluated at that edge's time; the values are empty while the estimate is not
available (the fit window is still filling, after a reset or a long gap). ``raw`` is
time-stamping alone, the other two columns the ``--method`` output (compensated by default).

Malformed input (a missing file or column, an empty file, a non-numeric, NaN or infinite
value, a count that is not a non-negative integer, a time that does not increase) is an
InputError naming the file, the line and column, what was expected and what was found: exit 2.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import math
from collections.abc import Sequence
from pathlib import Path

from hil_bench.errors import EXIT_OK, InputError

HELP = "wheel speed and acceleration from an edge-event CSV (t_s,count) to a CSV"

INPUT_COLUMNS = ("t_s", "count")
OUTPUT_COLUMNS = ("t_s", "omega_raw_radps", "alpha_raw_radps2", "omega_radps", "alpha_radps2")


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("events", metavar="EVENTS.csv", help="edge events, header t_s,count")
    p.add_argument("--teeth", type=int, required=True, help="teeth of the code wheel")
    p.add_argument(
        "--edges",
        choices=("rising", "both"),
        default="rising",
        help="rising: one counted edge per tooth; both: two (default rising)",
    )
    p.add_argument(
        "--method",
        choices=("compensated", "raw", "notch", "tooth_table"),
        default="compensated",
        help="method of the omega/alpha columns",
    )
    p.add_argument(
        "--timer-tick-s",
        type=float,
        default=1.0e-6,
        help="capture-timer tick used to quantise t_s (default 1e-6)",
    )
    p.add_argument(
        "--param",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="any other estimator parameter (see docs/estimators_wheel_speed.md)",
    )
    p.add_argument("--out", required=True, metavar="OUT.csv", help="output CSV")


#: Largest |t_s| in capture-timer ticks: below 2**53 a time converts to whole ticks exactly.
MAX_TIME_TICKS = 2**53


def read_edges_csv(path: str | Path, timer_tick_s: float = 1.0e-6) -> tuple[list[float], list[int]]:
    """Times (s) and counter values of the edges in ``path``; InputError if malformed.

    A time must be finite and at most 2**53 ticks of ``timer_tick_s`` in magnitude (beyond,
    it has no exact tick count: 285 years at 1 µs).
    """
    name = str(path)
    max_t_s = MAX_TIME_TICKS * timer_tick_s
    try:
        with open(path, newline="", encoding="utf-8") as f:
            rows = list(csv.reader(f))
    except FileNotFoundError:
        raise InputError(name, "", "an existing CSV file", "no such file") from None
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise InputError(name, "", "a readable UTF-8 CSV file", str(exc)) from None
    if not rows or not any(cell.strip() for cell in rows[0]):
        raise InputError(name, "line 1", "a header t_s,count", "an empty file")
    header = [cell.strip() for cell in rows[0]]
    missing = [c for c in INPUT_COLUMNS if c not in header]
    if missing:
        raise InputError(
            name,
            "line 1",
            f"a header with the columns {','.join(INPUT_COLUMNS)}",
            f"no column {missing[0]} in {','.join(header)}",
        )
    i_t, i_count = header.index("t_s"), header.index("count")
    times: list[float] = []
    counts: list[int] = []
    for line, row in enumerate(rows[1:], start=2):
        if not row or not any(cell.strip() for cell in row):
            continue  # blank lines are not edges
        if len(row) != len(header):
            raise InputError(
                name, f"line {line}", f"{len(header)} fields like the header", f"{len(row)} fields"
            )
        t_text, count_text = row[i_t].strip(), row[i_count].strip()
        try:
            t_s = float(t_text)
        except ValueError:
            raise InputError(
                name, f"line {line}, column t_s", "a time in seconds", repr(t_text)
            ) from None
        if not math.isfinite(t_s):
            raise InputError(
                name, f"line {line}, column t_s", "a finite time in seconds", repr(t_text)
            )
        if abs(t_s) > max_t_s:
            raise InputError(
                name,
                f"line {line}, column t_s",
                f"a time of at most {max_t_s:g} s in magnitude (2^53 ticks of --timer-tick-s)",
                repr(t_text),
            )
        if times and not t_s > times[-1]:
            raise InputError(
                name,
                f"line {line}, column t_s",
                f"a time after the previous edge's {times[-1]!r} s (strictly increasing)",
                repr(t_text),
            )
        try:
            count = int(count_text)
        except ValueError:
            raise InputError(
                name,
                f"line {line}, column count",
                "a non-negative integer edge count",
                repr(count_text),
            ) from None
        if count < 0:
            raise InputError(
                name,
                f"line {line}, column count",
                "a non-negative integer edge count",
                repr(count_text),
            )
        times.append(t_s)
        counts.append(count)
    if not times:
        raise InputError(name, "line 2", "at least one edge row", "a header and no rows")
    return times, counts


def _params(args: argparse.Namespace):  # -> WheelSpeedParams (imported lazily)
    from hil_bench.estimators.wheel_speed import WheelSpeedParams

    kinds = {f.name: f.type for f in dataclasses.fields(WheelSpeedParams)}
    values: dict[str, object] = {
        "teeth": args.teeth,
        "edges": args.edges,
        "method": args.method,
        "timer_tick_s": args.timer_tick_s,
    }
    for text in args.param:
        key, sep, raw = text.partition("=")
        key = key.strip()
        if not sep or key not in kinds:
            raise InputError(
                "--param",
                key or text,
                "NAME=VALUE with NAME one of " + ", ".join(sorted(kinds)),
                repr(text),
            )
        values[key] = _convert(key, raw.strip(), kinds[key])
    try:
        return WheelSpeedParams(**values)  # type: ignore[arg-type]
    except ValueError as exc:
        name, _, rest = str(exc).partition(": ")
        expected, _, found = rest.removeprefix("expected ").partition(", found ")
        if name in ("teeth", "edges", "method", "timer_tick_s"):  # their own options
            raise InputError("--" + name.replace("_", "-"), "", expected, found) from None
        raise InputError("--param", name, expected, found) from None


def _convert(key: str, raw: str, kind: object) -> object:
    kind_name = kind if isinstance(kind, str) else getattr(kind, "__name__", str(kind))
    try:
        if kind_name == "bool":
            if raw.lower() not in ("true", "false"):
                raise ValueError(raw)
            return raw.lower() == "true"
        if kind_name == "int":
            return int(raw)
        if kind_name == "float":
            return float(raw)
    except ValueError:
        raise InputError("--param", key, f"a value of type {kind_name}", repr(raw)) from None
    return raw


def estimate_rows(times: Sequence[float], counts: Sequence[int], params) -> list[list[str]]:
    """The output rows (strings) for edges at ``times`` with counter values ``counts``."""
    from hil_bench.estimators.wheel_speed import WheelSpeedEstimator
    from hil_bench.messages import EDGE_COUNT_BITS, TIMER_BITS, EncoderEdge

    est = WheelSpeedEstimator(params)
    tick = params.timer_tick_s
    rows = []
    for t_s, count in zip(times, counts, strict=True):
        ticks = round(t_s / tick) % (1 << TIMER_BITS)
        est.push_edges([EncoderEdge(ticks, count % (1 << EDGE_COUNT_BITS))])
        w = est.estimate(t_s)
        values = (w.omega_raw_radps, w.alpha_raw_radps2, w.omega_radps, w.alpha_radps2)
        rows.append([repr(t_s), *(repr(v) if w.valid else "" for v in values)])
    return rows


def run(args: argparse.Namespace) -> int:
    from hil_bench.cli._paths import check_output_file

    out = Path(args.out)
    check_output_file(out)
    params = _params(args)
    times, counts = read_edges_csv(args.events, params.timer_tick_s)
    rows = estimate_rows(times, counts, params)
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        with open(out, "w", newline="", encoding="utf-8") as f:
            writer = csv.writer(f, lineterminator="\n")
            writer.writerow(OUTPUT_COLUMNS)
            writer.writerows(rows)
    except OSError as exc:
        raise InputError(str(out), "", "a writable output path", str(exc)) from None
    return EXIT_OK
