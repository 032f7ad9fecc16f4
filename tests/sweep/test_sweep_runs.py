"""Sweeps end to end: every point equals a separate ``hil-bench run --set``, on the local pool
and on a real Dask LocalCluster of two workers; results.csv, PNGs and resume."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

from hil_bench.cli.main import main

pytestmark = pytest.mark.network  # Dask opens loopback sockets

SURFACES = ("dry_asphalt", "wet_asphalt")
SPEEDS = ("8", "10")
GRID = [
    "--grid",
    f"road.surface={','.join(SURFACES)}",
    "--grid",
    f"rig.drum.initial_speed_mps={','.join(SPEEDS)}",
    "--set",
    "duration_s=2.0",
]
POINTS = [(s, v) for s in SURFACES for v in SPEEDS]
#: Files that must be byte-identical to a single run (summary.json apart from its wall-clock
#: timing is compared separately; junit.xml holds the wall time).
SAME_BYTES = ("truth.csv", "ecu.csv", "edges.csv", "resolved_scenario.yaml", "scenario.yaml")


def _sweep(scenario: Path, out: Path, *extra: str) -> int:
    return main(["sweep", str(scenario), *GRID, "--out", str(out), "--quiet", *extra])


@pytest.fixture(scope="module")
def scenario(scenarios_dir) -> Path:
    return scenarios_dir / "abs_dry_asphalt.yaml"


@pytest.fixture(scope="module")
def single_runs(tmp_path_factory, scenario) -> list[Path]:
    """Each point as its own ``hil-bench run --set ...`` (the reference)."""
    folders = []
    for i, (surface, speed) in enumerate(POINTS):
        out = tmp_path_factory.mktemp(f"single{i}")
        sets = ["duration_s=2.0", f"road.surface={surface}", f"rig.drum.initial_speed_mps={speed}"]
        argv = ["run", str(scenario), "--out", str(out), "--quiet"]
        for s in sets:
            argv += ["--set", s]
        main(argv)
        folders.append(out)
    return folders


@pytest.fixture(scope="module")
def local_sweep(tmp_path_factory, scenario) -> Path:
    out = tmp_path_factory.mktemp("local") / "sweep"
    _sweep(scenario, out, "--workers", "2")
    return out


def _summary_without_timing(folder: Path) -> dict:
    summary = json.loads((folder / "summary.json").read_text())
    summary.pop("timing")  # wall-clock: realtime factor
    return summary


def _rows(sweep: Path) -> list[dict[str, str]]:
    with (sweep / "results.csv").open(newline="") as f:
        return list(csv.DictReader(f))


def _check_points_equal_single_runs(sweep: Path, single_runs: list[Path]) -> None:
    rows = _rows(sweep)
    assert len(rows) == len(POINTS)
    for i, (row, single) in enumerate(zip(rows, single_runs, strict=True)):
        point = sweep / "points" / str(i)
        for name in SAME_BYTES:
            assert (point / name).read_bytes() == (single / name).read_bytes(), (i, name)
        assert _summary_without_timing(point) == _summary_without_timing(single)
        reference = json.loads((single / "summary.json").read_text())
        assert (row["road.surface"], row["rig.drum.initial_speed_mps"]) == POINTS[i]
        assert row["point"] == str(i)
        efficiency = reference["stop"]["efficiency"]
        assert row["efficiency"] == ("" if efficiency is None else repr(efficiency))
        assert row["wheel_lock_s"] == repr(reference["stop"]["wheel_lock_s"])
        assert row["omega_rmse"] == repr(reference["estimation"]["omega_rmse"])
        assert row["alpha_rmse"] == repr(reference["estimation"]["alpha_rmse"])
        xbs = reference["estimation"]["xbs_rmse"]["switched_adaptive"]
        assert row["xbs_rmse_switched_adaptive"] == repr(xbs)
        assert row["passed"] == ("true" if reference["passed"] else "false")
        assert float(row["wall_s"]) > 0


def test_results_csv_columns(local_sweep):
    with (local_sweep / "results.csv").open(newline="") as f:
        header = next(csv.reader(f))
    assert header[:2] == ["road.surface", "rig.drum.initial_speed_mps"]
    i = header.index
    assert i("efficiency") == 2 and i("wheel_lock_s") == 3
    assert i("omega_rmse") < i("alpha_rmse") < i("xbs_rmse_switched_adaptive") < i("passed")
    assert any(row["efficiency"] for row in _rows(local_sweep))  # some stops finished


def test_local_points_are_bit_identical_to_single_runs(local_sweep, single_runs):
    _check_points_equal_single_runs(local_sweep, single_runs)


def test_dask_local_cluster_points_are_bit_identical_to_single_runs(
    tmp_path, scenario, single_runs
):
    out = tmp_path / "dask"
    _sweep(scenario, out, "--engine", "dask", "--workers", "2")
    _check_points_equal_single_runs(out, single_runs)
    report = json.loads((out / "sweep.json").read_text())
    assert report["engine"] == "Dask LocalCluster on 127.0.0.1, 2 workers"
    assert report["ran"] == len(POINTS)


def test_pngs_are_valid_images(local_sweep):
    from matplotlib.image import imread

    names = [
        "efficiency_vs_road_surface.png",
        "efficiency_vs_rig_drum_initial_speed_mps.png",
        "heatmap_efficiency.png",
    ]
    for name in names:
        data = (local_sweep / name).read_bytes()
        assert data.startswith(b"\x89PNG\r\n\x1a\n"), name
        image = imread(local_sweep / name)
        assert image.ndim == 3 and image.shape[0] > 100 and image.shape[1] > 100
        assert image.std() > 0.01  # something is drawn


def test_resume_skips_points_already_done(local_sweep, scenario, single_runs):
    done = local_sweep / "points" / "0" / "truth.csv"
    before = done.stat().st_mtime_ns
    (local_sweep / "points" / "2" / "summary.json").unlink()  # an interrupted point
    assert _sweep(scenario, local_sweep, "--workers", "1") in (0, 1)
    report = json.loads((local_sweep / "sweep.json").read_text())
    assert (report["ran"], report["skipped"]) == (1, 3)
    assert done.stat().st_mtime_ns == before
    _check_points_equal_single_runs(local_sweep, single_runs)
    # all done: nothing runs, no engine starts
    assert _sweep(scenario, local_sweep, "--engine", "dask") in (0, 1)
    report = json.loads((local_sweep / "sweep.json").read_text())
    assert (report["ran"], report["skipped"]) == (0, 4)


def test_existing_dask_cluster_through_scheduler(tmp_path, scenario):
    """``--scheduler``: the client connects to a running cluster (here a loopback one)."""
    from dask.distributed import LocalCluster

    grid = ["--grid", "seed=1,2", "--set", "duration_s=0.6"]
    with LocalCluster(
        host="127.0.0.1", dashboard_address=None, n_workers=1, threads_per_worker=1
    ) as cluster:
        out = tmp_path / "sweep"
        argv = ["sweep", str(scenario), *grid, "--out", str(out), "--quiet", "--engine", "dask"]
        main([*argv, "--scheduler", cluster.scheduler_address])
    single = tmp_path / "single"
    main(["run", str(scenario), "--set", "duration_s=0.6", "--set", "seed=2", "--out", str(single)])
    for name in SAME_BYTES:
        assert (out / "points" / "1" / name).read_bytes() == (single / name).read_bytes(), name
    report = json.loads((out / "sweep.json").read_text())
    assert report["engine"] == f"Dask cluster at {cluster.scheduler_address}, 1 workers"
