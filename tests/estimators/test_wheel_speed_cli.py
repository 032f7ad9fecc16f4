"""``hil-bench estimate-speed``: the DESIGN §5 contract and every bad-input case (exit 2)."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import pytest

from hil_bench.cli.main import main

OUT_HEADER = ["t_s", "omega_raw_radps", "alpha_raw_radps2", "omega_radps", "alpha_radps2"]


def _events(path: Path, omega: float = 100.0, n: int = 200, count0: int = 65500) -> list[float]:
    """Edges of a 60-tooth wheel at constant ω, on the 1 µs grid; the counter wraps."""
    pitch = 2.0 * math.pi / 60
    times = [math.floor((i + 1) * pitch / omega / 1e-6) * 1e-6 for i in range(n)]
    with open(path, "w", encoding="utf-8") as f:
        f.write("t_s,count\n")
        for i, t in enumerate(times):
            f.write(f"{t!r},{(count0 + i) % 65536}\n")
    return times


def test_one_row_per_edge_and_empty_until_available(tmp_path: Path) -> None:
    events, out = tmp_path / "edges.csv", tmp_path / "sub" / "speed.csv"
    times = _events(events)
    assert main(["estimate-speed", str(events), "--teeth", "60", "--out", str(out)]) == 0
    with open(out, newline="", encoding="utf-8") as f:
        rows = list(csv.reader(f))
    assert rows[0] == OUT_HEADER
    assert len(rows) == 1 + len(times)
    assert [float(r[0]) for r in rows[1:]] == times
    filling = 30 - 1  # the default window holds 30 edges
    assert all(r[1:] == ["", "", "", ""] for r in rows[1 : 1 + filling])
    for r in rows[1 + filling :]:
        assert float(r[1]) == pytest.approx(100.0, rel=1e-3)  # ω raw
        assert float(r[3]) == pytest.approx(100.0, rel=1e-3)  # ω compensated
        assert abs(float(r[2])) < 20.0 and abs(float(r[4])) < 20.0


def test_edges_both_and_other_methods(tmp_path: Path) -> None:
    events, out = tmp_path / "edges.csv", tmp_path / "speed.csv"
    _events(events, omega=50.0)
    for method in ("raw", "notch", "tooth_table"):
        args = [
            "estimate-speed",
            str(events),
            "--teeth",
            "30",
            "--edges",
            "both",
            "--method",
            method,
            "--param",
            "fit_events=10",
            "--out",
            str(out),
        ]
        assert main(args) == 0
        with open(out, newline="", encoding="utf-8") as f:
            last = list(csv.reader(f))[-1]
        assert float(last[3]) == pytest.approx(50.0, rel=1e-3)  # 30 teeth × 2 edges = 60/rev


BAD_CASES = [
    (
        "missing column",
        "t_s,cnt\n0.001,1\n",
        "line 1: expected a header with the columns t_s,count, found no column count in t_s,cnt",
    ),
    ("empty file", "", "line 1: expected a header t_s,count, found an empty file"),
    (
        "header only",
        "t_s,count\n",
        "line 2: expected at least one edge row, found a header and no rows",
    ),
    (
        "non-monotonic",
        "t_s,count\n0.002,1\n0.001,2\n",
        "line 3, column t_s: expected a time after the previous edge's 0.002 s "
        "(strictly increasing), found '0.001'",
    ),
    (
        "repeated time",
        "t_s,count\n0.002,1\n0.002,2\n",
        "line 3, column t_s: expected a time after the previous edge's 0.002 s "
        "(strictly increasing), found '0.002'",
    ),
    (
        "nan",
        "t_s,count\n0.001,1\nnan,2\n",
        "line 3, column t_s: expected a finite time in seconds, found 'nan'",
    ),
    (
        "non-numeric time",
        "t_s,count\nabc,1\n",
        "line 2, column t_s: expected a time in seconds, found 'abc'",
    ),
    (
        "non-numeric count",
        "t_s,count\n0.001,x\n",
        "line 2, column count: expected a non-negative integer edge count, found 'x'",
    ),
    (
        "fractional count",
        "t_s,count\n0.001,1.5\n",
        "line 2, column count: expected a non-negative integer edge count, found '1.5'",
    ),
    (
        "negative count",
        "t_s,count\n0.001,-1\n",
        "line 2, column count: expected a non-negative integer edge count, found '-1'",
    ),
    (
        "short row",
        "t_s,count\n0.001\n",
        "line 2: expected 2 fields like the header, found 1 fields",
    ),
    (
        "absurd time",
        "t_s,count\n1e308,1\n",
        "line 2, column t_s: expected a time of at most 9.0072e+09 s in magnitude "
        "(2^53 ticks of --timer-tick-s), found '1e308'",
    ),
    (
        "absurd negative time",
        "t_s,count\n-1e20,1\n",
        "line 2, column t_s: expected a time of at most 9.0072e+09 s in magnitude "
        "(2^53 ticks of --timer-tick-s), found '-1e20'",
    ),
    (
        "time going back",
        "t_s,count\n0.002,1\n0.001,2\n",
        "line 3, column t_s: expected a time after the previous edge's 0.002 s (strictly "
        "increasing), found '0.001'",
    ),
    (
        "count of 5000 digits",
        "t_s,count\n0.001," + "9" * 5000 + "\n",
        "line 2, column count: expected a non-negative integer edge count, found '"
        + "9" * 5000
        + "'",
    ),
]


@pytest.mark.parametrize(("case", "text", "message"), BAD_CASES, ids=[c[0] for c in BAD_CASES])
def test_bad_input_exits_2_with_file_place_expected_and_found(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], case: str, text: str, message: str
) -> None:
    events, out = tmp_path / "edges.csv", tmp_path / "speed.csv"
    events.write_text(text, encoding="utf-8")
    assert main(["estimate-speed", str(events), "--teeth", "60", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.strip() == f"hil-bench estimate-speed: error: {events}: {message}"
    assert not out.exists()  # nothing is written


def test_missing_file_and_bad_parameters_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = str(tmp_path / "o.csv")
    assert main(["estimate-speed", str(tmp_path / "nope.csv"), "--teeth", "60", "--out", out]) == 2
    assert "nope.csv: expected an existing CSV file, found no such file" in capsys.readouterr().err
    events = tmp_path / "edges.csv"
    _events(events)
    assert main(["estimate-speed", str(events), "--teeth", "2", "--out", out]) == 2
    assert "--teeth: expected an integer in [4, 10000], found 2" in capsys.readouterr().err
    assert main(["estimate-speed", str(events), "--teeth", "60", "--timer-tick-s", "nan",
                 "--out", out]) == 2  # fmt: skip
    assert "--timer-tick-s: expected a number in" in capsys.readouterr().err
    assert (
        main(
            ["estimate-speed", str(events), "--teeth", "60", "--param", "fit_order=x", "--out", out]
        )
        == 2
    )
    assert "--param: fit_order: expected a value of type int, found 'x'" in capsys.readouterr().err
    assert (
        main(["estimate-speed", str(events), "--teeth", "60", "--param", "bogus=1", "--out", out])
        == 2
    )
    assert "--param: bogus: expected NAME=VALUE" in capsys.readouterr().err


def test_out_naming_a_folder_or_below_a_file_exits_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    events = tmp_path / "edges.csv"
    _events(events)
    assert main(["estimate-speed", str(events), "--teeth", "60", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert err == (
        "hil-bench estimate-speed: error: --out: expected an output file (existing or new), "
        f"found {tmp_path}: a folder"
    )
    below_file = events / "speed.csv"
    assert main(["estimate-speed", str(events), "--teeth", "60", "--out", str(below_file)]) == 2
    assert f"{events} is a file, not a folder" in capsys.readouterr().err
