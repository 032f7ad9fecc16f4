"""The sweep spec: grids, zips, seeds, fixed overrides and the points they expand to."""

from __future__ import annotations

import itertools
from pathlib import Path

import pytest

from hil_bench.errors import InputError
from hil_bench.scenario.load import parse_yaml
from hil_bench.sweep.spec import build_spec, split_values, value_text


def test_split_values_keeps_commas_inside_brackets_and_quotes():
    assert split_values("1, [[0, 32], [4, 32]],{a: 1, b: 2},'x,y'") == [
        "1",
        "[[0, 32], [4, 32]]",
        "{a: 1, b: 2}",
        "'x,y'",
    ]


def test_points_are_the_product_with_the_last_grid_fastest():
    spec = build_spec(["road.surface=dry_asphalt,snow", "seed=1,2,3"], None, ["duration_s=2"])
    points = spec.points()
    expected = list(itertools.product(["dry_asphalt", "snow"], ["1", "2", "3"]))
    assert [(p.value("road.surface"), p.value("seed")) for p in points] == expected
    assert [p.index for p in points] == list(range(6))
    assert spec.overrides(points[4]) == ["duration_s=2", "road.surface=snow", "seed=2"]


def test_sweep_file_grid_zip_seeds_and_set(tmp_path: Path):
    file = tmp_path / "study.yaml"
    file.write_text(
        "grid:\n  road.surface: [dry_asphalt, 'yes']\n"
        "zip:\n  - {rig.drum.initial_speed_mps: [10, 20.5], duration_s: [1.0e-1, 3]}\n"
        "seeds: [4, 5]\n"
        "set: {controller.signals: estimated, faults: [{kind: frame_loss, start_s: 0.5}]}\n"
    )
    spec = build_spec(["controller.type=five_phase,xbs_hybrid"], file)
    assert spec.keys == [
        "road.surface",
        "rig.drum.initial_speed_mps",
        "duration_s",
        "seed",
        "controller.type",
    ]
    points = spec.points()
    assert len(points) == 2 * 2 * 2 * 2
    # zip keys step together
    assert {(p.value("rig.drum.initial_speed_mps"), p.value("duration_s")) for p in points} == {
        ("10", "0.1"),
        ("20.5", "3"),
    }
    # every text parses back (as --set would) to the file's value
    first = dict(spec.overrides(points[0])[i].split("=", 1) for i in range(len(spec.fixed)))
    assert parse_yaml(first["faults"], "x") == [{"kind": "frame_loss", "start_s": 0.5}]
    assert parse_yaml(points[-1].value("road.surface"), "x") == "yes"  # a string, not True


@pytest.mark.parametrize("value", [25, 25.0, 1e-6, "wet_asphalt", "yes", "", [[0, 32.0]], True])
def test_value_text_round_trips_through_the_override_parser(value):
    assert parse_yaml(value_text(value, "x"), "x") == value
    assert type(parse_yaml(value_text(value, "x"), "x")) is type(value)


@pytest.mark.parametrize(
    ("grids", "sweep", "named"),
    [
        ([], None, "--grid"),
        (["road.surface="], None, "--grid road.surface"),
        (["road.surface=dry_asphalt,,snow"], None, "--grid road.surface"),
        (["road surface=x"], None, "--grid road surface"),
        (["noequals"], None, "--grid"),
        (["seed=1,2", "seed=3"], None, "--grid seed"),
        ([], "grid: {seed: []}", "grid.seed"),
        ([], "zip: [{seed: [1, 2], duration_s: [1]}]", "zip[0]"),
        ([], "seeds: [1, -2]", "seeds"),
        ([], "grids: {seed: [1]}", "grids"),
    ],
)
def test_invalid_specs_name_the_argument(tmp_path: Path, grids, sweep, named):
    file = None
    if sweep is not None:
        file = tmp_path / "s.yaml"
        file.write_text(sweep)
    with pytest.raises(InputError) as info:
        build_spec(grids, file)
    assert named in str(info.value)
