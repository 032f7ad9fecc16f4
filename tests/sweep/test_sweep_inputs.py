"""Invalid sweep input exits 2 with one line naming the argument, before anything runs."""

from __future__ import annotations

from pathlib import Path

import pytest

from hil_bench.cli.main import main

BASE = ["--grid", "road.surface=dry_asphalt,snow", "--set", "duration_s=1.0"]


def _free_tcp_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


CASES = [
    (["--grid", "road.surfac=dry_asphalt,snow"], "--grid road.surfac: road.surfac"),
    (["--grid", "road.surface=dry_asphalt,mud"], "--grid road.surface: road.surface"),
    (["--grid", "rig.drum.initial_speed_mps=10,fast"], "--grid rig.drum.initial_speed_mps"),
    (["--grid", "road.surface="], "--grid road.surface"),
    (["--grid", "road..surface=a"], "--grid road..surface"),
    ([], "--grid: expected at least one"),
    ([*BASE, "--engine", "spark"], "--engine: expected local or dask"),
    ([*BASE, "--workers", "0"], "--workers"),
    ([*BASE, "--scheduler", "tcp://127.0.0.1:8786"], "--scheduler: expected --engine dask"),
    ([*BASE, "--engine", "dask", "--scheduler", "localhost"], "--scheduler: expected a sched"),
    (["--grid", "seed=1,2", "--set", "duration_s=-1"], "--set duration_s: duration_s"),
    ([*BASE, "--set", "road.surface=snow"], "--grid road.surface: road.surface: expected each"),
    ([*BASE, "--grid", "transport.kind=inproc,zenoh"], "--grid transport.kind: transport.kind"),
    ([*BASE, "--sweep", "missing.yaml"], "missing.yaml"),
]


@pytest.mark.parametrize(("argv", "named"), CASES)
def test_bad_input_exits_2_and_writes_nothing(tmp_path, scenarios_dir, capsys, argv, named):
    out = tmp_path / "sweep"
    scenario = scenarios_dir / "abs_dry_asphalt.yaml"
    code = main(["sweep", str(scenario), *argv, "--out", str(out), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2
    assert named in err, err
    assert len(err.strip().splitlines()) == 1, err
    assert not out.exists()


def test_missing_scenario_exits_2(tmp_path, capsys):
    code = main(["sweep", str(tmp_path / "nope.yaml"), *BASE, "--out", str(tmp_path / "o")])
    assert code == 2
    assert "nope.yaml: expected an existing scenario file" in capsys.readouterr().err


@pytest.mark.network
def test_unreachable_scheduler_exits_2(tmp_path, scenarios_dir, capsys):
    out = tmp_path / "sweep"
    scheduler = f"tcp://127.0.0.1:{_free_tcp_port()}"
    argv = ["sweep", str(scenarios_dir / "abs_dry_asphalt.yaml"), *BASE, "--out", str(out)]
    code = main([*argv, "--engine", "dask", "--scheduler", scheduler, "--connect-timeout", "0.5"])
    err = capsys.readouterr().err
    assert code == 2
    expected = "--scheduler: expected a reachable Dask scheduler with at least one worker"
    assert f"{expected}, found {scheduler}" in err
    assert len(err.strip().splitlines()) == 1, err
    assert not out.exists()


def test_error_names_the_sweep_file_entry(tmp_path: Path, scenarios_dir, capsys):
    study = tmp_path / "study.yaml"
    study.write_text("grid:\n  controller.type: [five_phase, abs9000]\n")
    scenario = scenarios_dir / "abs_dry_asphalt.yaml"
    assert main(["sweep", str(scenario), "--sweep", str(study), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert f"{study}: grid.controller.type: controller.type: expected one of" in err
    assert "(point 1: controller.type=abs9000)" in err
