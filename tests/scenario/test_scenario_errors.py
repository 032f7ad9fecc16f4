"""Invalid scenario files: exit code 2 and one message naming file, key path, expected, found."""

from __future__ import annotations

import copy
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
import yaml

from hil_bench.cli.main import main
from hil_bench.plant.tyre import ROAD_PRESETS
from hil_bench.scenario.faults import FAULT_KINDS
from hil_bench.scenario.schema import CHECKS

REPO = Path(__file__).resolve().parents[2]

BASE: dict[str, Any] = {
    "name": "t",
    "duration_s": 3.0,
    "rig": {"preset": "tudelft", "drum": {"initial_speed_mps": 25.0}},
    "road": {"surface": "dry_asphalt"},
    "controller": {"type": "pressure_profile", "profile_bar": [[0.2, 0.0], [0.5, 40.0]]},
}


def _with(path: str, value: Any) -> dict[str, Any]:
    """BASE with the dotted ``path`` set to ``value`` (mappings created on the way)."""
    data = copy.deepcopy(BASE)
    node = data
    *parents, last = path.split(".")
    for part in parents:
        node = node.setdefault(part, {})
    node[last] = value
    return data


def _validate(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    rc = main(["validate", *argv])
    out, err = capsys.readouterr()
    return rc, out, err


# (case id, scenario data, key path, expected fragment, found fragment)
CASES: list[tuple[str, dict[str, Any], str, str, str]] = [
    (
        "unknown top-level key",
        {**BASE, "durations_s": 3.0},
        "durations_s",
        "one of the keys name, description, duration_s, seed, rig, road",
        "unknown key 'durations_s'",
    ),
    (
        "unknown rig key",
        _with("rig.drum.mass_kg", 350),
        "rig.drum.mass_kg",
        "one of the keys mode, equivalent_mass_kg, initial_speed_mps, profile_mps, "
        "profile_interpolation",
        "unknown key 'mass_kg'",
    ),
    (
        "unknown rig section",
        _with("rig.tyre", {}),
        "rig.tyre",
        "one of the keys preset, wheel, drum, brake, encoder, sensors",
        "unknown key 'tyre'",
    ),
    (
        "string for a number",
        _with("rig.drum.equivalent_mass_kg", "350"),
        "rig.drum.equivalent_mass_kg",
        "a number",
        "'350' (a string)",
    ),
    (
        "boolean for a number",
        {**BASE, "duration_s": True},
        "duration_s",
        "a number",
        "true (a boolean)",
    ),
    (
        "float for an integer",
        _with("rig.encoder.teeth", 60.5),
        "rig.encoder.teeth",
        "an integer",
        "60.5",
    ),
    (
        "negative mass",
        _with("rig.drum.equivalent_mass_kg", -350),
        "rig.drum.equivalent_mass_kg",
        "a number ≥ 10",
        "-350",
    ),
    ("zero inertia", _with("rig.wheel.inertia_kgm2", 0), "rig.wheel.inertia_kgm2", "≥ 0.05", "0"),
    (
        "infinite duration",
        {**BASE, "duration_s": float("inf")},
        "duration_s",
        "a finite number",
        "inf",
    ),
    (
        "unknown surface",
        _with("road.surface", "mud"),
        "road.surface",
        ", ".join(f"'{s}'" for s in list(ROAD_PRESETS)[:-1]),
        "'mud'",
    ),
    (
        "c2 <= 0",
        {**BASE, "road": {"burckhardt": {"c1": 1.28, "c2": 0.0, "c3": 0.52}}},
        "road.burckhardt.c2",
        "a number > 0",
        "0.0",
    ),
    (
        "negative c2",
        {**BASE, "road": {"burckhardt": {"c1": 1.28, "c2": -24, "c3": 0.52}}},
        "road.burckhardt.c2",
        "> 0",
        "-24",
    ),
    (
        "curve without braking force",
        {**BASE, "road": {"burckhardt": {"c1": 0.1, "c2": 2.0, "c3": 0.5}}},
        "road.burckhardt.c3",
        "c3 < c1·c2 = 0.2",
        "0.5",
    ),
    (
        "surface and burckhardt",
        {**BASE, "road": {"surface": "snow", "burckhardt": {"c1": 1, "c2": 2, "c3": 0}}},
        "road",
        "exactly one of surface or burckhardt",
        "both",
    ),
    (
        "road change without a road",
        _with("road.changes", [{"at_s": 1.0}]),
        "road.changes[0]",
        "exactly one of surface or burckhardt",
        "neither",
    ),
    (
        "road changes out of order",
        _with("road.changes", [{"at_s": 1.0, "surface": "snow"}, {"at_s": 0.5, "surface": "ice"}]),
        "road.changes[1].at_s",
        "a time > 1 s",
        "0.5",
    ),
    (
        "drum profile time goes backwards",
        _with("rig.drum", {"mode": "speed_profile", "profile_mps": [[0, 10], [2, 20], [1, 30]]}),
        "rig.drum.profile_mps[2][0]",
        "a time > 2 s (times strictly increasing)",
        "1",
    ),
    (
        "drum profile repeated time",
        _with("rig.drum", {"mode": "speed_profile", "profile_mps": [[0, 10], [0, 20]]}),
        "rig.drum.profile_mps[1][0]",
        "a time > 0 s",
        "0",
    ),
    (
        "drum profile negative speed",
        _with("rig.drum", {"mode": "speed_profile", "profile_mps": [[0, 10], [1, -2]]}),
        "rig.drum.profile_mps[1][1]",
        "v_mps ≥ 0",
        "-2",
    ),
    (
        "drum profile point is not a pair",
        _with("rig.drum", {"mode": "speed_profile", "profile_mps": [[0, 10], [1]]}),
        "rig.drum.profile_mps[1]",
        "a point [t_s, v_mps]",
        "[1] (a list)",
    ),
    (
        "drum profile empty",
        _with("rig.drum", {"mode": "speed_profile", "profile_mps": []}),
        "rig.drum.profile_mps",
        "at least one point",
        "an empty list",
    ),
    (
        "speed_profile without a profile",
        _with("rig.drum", {"mode": "speed_profile"}),
        "rig.drum.profile_mps",
        "required with mode speed_profile",
        "nothing",
    ),
    (
        "pressure profile time goes backwards",
        _with("controller.profile_bar", [[0.2, 0.0], [0.1, 50.0]]),
        "controller.profile_bar[1][0]",
        "a time > 0.2 s",
        "0.1",
    ),
    (
        "pressure profile negative pressure",
        _with("controller.profile_bar", [[0.2, -1.0]]),
        "controller.profile_bar[0][1]",
        "bar ≥ 0",
        "-1.0",
    ),
    (
        "pressure_profile without profile",
        {**BASE, "controller": {"type": "pressure_profile"}},
        "controller.profile_bar",
        "required by type pressure_profile",
        "nothing",
    ),
    (
        "unknown controller",
        {**BASE, "controller": {"type": "abs"}},
        "controller.type",
        "'five_phase', 'xbs_hybrid', 'slip_truth', 'pressure_profile' or 'none'",
        "'abs'",
    ),
    ("missing name", {k: v for k, v in BASE.items() if k != "name"}, "name", "required", "nothing"),
    (
        "missing controller",
        {k: v for k, v in BASE.items() if k != "controller"},
        "controller",
        "required",
        "nothing",
    ),
    ("bad name", {**BASE, "name": "../escape"}, "name", "a name of letters, digits", "'../escape'"),
    ("negative seed", {**BASE, "seed": -1}, "seed", "≥ 0", "-1"),
    ("unknown rig preset", _with("rig.preset", "delft"), "rig.preset", "one of tudelft", "'delft'"),
    (
        "harmonic order zero",
        _with("rig.encoder.harmonics_rad", [[0, 1e-3, 0.0]]),
        "rig.encoder.harmonics_rad[0][0]",
        "≥ 1",
        "0",
    ),
    (
        "harmonic order twice",
        _with("rig.encoder.harmonics_rad", [[1, 1e-3, 0.0], [1, 2e-3, 0.0]]),
        "rig.encoder.harmonics_rad[1][0]",
        "each harmonic order k at most once",
        "k = 1 again",
    ),
    (
        "pulse width error out of range",
        _with("rig.encoder.pulse_width_error", 0.5),
        "rig.encoder.pulse_width_error",
        "< 0.5",
        "0.5",
    ),
    (
        "unknown edge mode",
        _with("rig.encoder.edges", "falling"),
        "rig.encoder.edges",
        "'rising' or 'both'",
        "'falling'",
    ),
    (
        "braking after the end",
        _with("braking.start_s", 3.0),
        "braking.start_s",
        "a time < duration_s (3 s)",
        "3.0",
    ),
    ("zero stop speed", _with("braking.stop_speed_mps", 0), "braking.stop_speed_mps", "≥ 0.5", "0"),
    ("zero control rate", _with("controller.rate_hz", 0), "controller.rate_hz", "≥ 100", "0"),
    (
        "fast mode over zenoh",
        {**BASE, "transport": {"kind": "zenoh", "mode": "fast"}},
        "transport.mode",
        "lockstep or realtime",
        "'fast'",
    ),
    (
        "zenoh endpoint without protocol",
        {**BASE, "transport": {"zenoh": {"listen": ["127.0.0.1:7447"]}}},
        "transport.zenoh.listen[0]",
        "a Zenoh endpoint",
        "'127.0.0.1:7447'",
    ),
    (
        "zenoh key prefix with wildcard",
        {**BASE, "transport": {"zenoh": {"key_prefix": "hil/*"}}},
        "transport.zenoh.key_prefix",
        "a Zenoh key without wildcards",
        "'hil/*'",
    ),
    (
        "socketcan without channel",
        {**BASE, "transport": {"can": {"interface": "socketcan"}}},
        "transport.can.channel",
        "required",
        "nothing",
    ),
    (
        "hop limit out of range",
        {**BASE, "transport": {"can": {"hop_limit": 256}}},
        "transport.can.hop_limit",
        "≤ 255",
        "256",
    ),
    (
        "unknown fault kind",
        {**BASE, "faults": [{"kind": "gremlins", "start_s": 1.0}]},
        "faults[0].kind",
        "'missing_edges', 'extra_edges'",
        "'gremlins'",
    ),
    (
        "fault without kind",
        {**BASE, "faults": [{"start_s": 1.0}]},
        "faults[0].kind",
        "required",
        "nothing",
    ),
    (
        "unknown fault parameter",
        {
            **BASE,
            "faults": [{"kind": "frame_loss", "start_s": 1.0, "probability": 0.1, "burst": 3}],
        },
        "faults[0].burst",
        "one of the keys kind, start_s, end_s, probability",
        "unknown key 'burst'",
    ),
    (
        "fault probability above 1",
        {**BASE, "faults": [{"kind": "missing_edges", "start_s": 1.0, "probability": 1.5}]},
        "faults[0].probability",
        "≤ 1",
        "1.5",
    ),
    (
        "negative fault probability",
        {**BASE, "faults": [{"kind": "frame_loss", "start_s": 1.0, "probability": -0.1}]},
        "faults[0].probability",
        "≥ 0",
        "-0.1",
    ),
    (
        "fault missing parameter",
        {**BASE, "faults": [{"kind": "frame_delay", "start_s": 1.0}]},
        "faults[0].delay_s",
        "required",
        "nothing",
    ),
    (
        "fault ends before it starts",
        {**BASE, "faults": [{"kind": "bus_off", "start_s": 1.0, "end_s": 0.5}]},
        "faults[0].end_s",
        "a time > start_s",
        "0.5",
    ),
    (
        "fault after the end",
        {**BASE, "faults": [{"kind": "encoder_dropout", "start_s": 5.0}]},
        "faults[0].start_s",
        "a time < duration_s (3 s)",
        "5.0",
    ),
    (
        "unknown sensor",
        {**BASE, "faults": [{"kind": "sensor_stuck", "start_s": 1.0, "sensor": "wheel_speed"}]},
        "faults[0].sensor",
        "'pressure' or 'drum_speed'",
        "'wheel_speed'",
    ),
    (
        "broken tooth beyond the code wheel",
        {**BASE, "faults": [{"kind": "broken_tooth", "start_s": 1.0, "tooth": 60}]},
        "faults[0].tooth",
        "a tooth index 0 … 59",
        "60",
    ),
    (
        "unknown process",
        {**BASE, "faults": [{"kind": "process_restart", "start_s": 1.0, "process": "monitor"}]},
        "faults[0].process",
        "'plant' or 'ecu'",
        "'monitor'",
    ),
    (
        "unknown check",
        {**BASE, "checks": {"efficiency": 0.8}},
        "checks.efficiency",
        ", ".join(CHECKS),
        "unknown check 'efficiency'",
    ),
    (
        "efficiency limit above 1",
        {**BASE, "checks": {"efficiency_min": 1.2}},
        "checks.efficiency_min",
        "≤ 1",
        "1.2",
    ),
    (
        "check limit not a number",
        {**BASE, "checks": {"wheel_lock_s_max": "short"}},
        "checks.wheel_lock_s_max",
        "a number",
        "'short' (a string)",
    ),
    (
        "section not a mapping",
        {**BASE, "braking": [0.2, 3.0]},
        "braking",
        "a mapping",
        "[0.2, 3.0]",
    ),
    (
        "unknown ECU section",
        _with("ecu.observer", {}),
        "ecu.observer",
        "wheel_speed, xbs_observer",
        "'observer'",
    ),
]


@pytest.mark.parametrize(
    ("data", "key", "expected", "found"), [c[1:] for c in CASES], ids=[c[0] for c in CASES]
)
def test_invalid_scenario_gives_exit_2_and_one_clear_message(
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    data: dict[str, Any],
    key: str,
    expected: str,
    found: str,
) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    rc, out, err = _validate(capsys, str(path))
    assert rc == 2
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    message = lines[0]
    assert message.startswith(f"hil-bench validate: error: {path}: {key}: expected "), message
    head, _, tail = message.partition(", found ")
    assert expected in head, message
    assert found in tail, message


# The parameters of each fault kind (the catalogue of DESIGN §7 and issue 6), written out here
# independently of the models.
FAULT_PARAMETERS: dict[str, dict[str, Any]] = {
    "missing_edges": {"probability": 0.01},
    "extra_edges": {"rate_hz": 20.0},
    "edge_jitter": {"std_s": 2e-6},
    "encoder_dropout": {},
    "broken_tooth": {"tooth": 7},
    "direction_glitch": {"edges": 3},
    "sensor_noise": {"sensor": "pressure", "std": 2.0},
    "sensor_bias": {"sensor": "drum_speed", "bias": -0.5},
    "sensor_drift": {"sensor": "pressure", "rate_per_s": 4.0},
    "sensor_stuck": {"sensor": "drum_speed"},
    "sensor_dropout": {"sensor": "pressure"},
    "frame_loss": {"probability": 0.05},
    "frame_burst_loss": {"burst_frames": 5, "every_s": 0.5},
    "frame_delay": {"delay_s": 0.002, "jitter_s": 0.0005},
    "frame_duplicate": {"probability": 0.01},
    "frame_reorder": {"probability": 0.01},
    "frame_corrupt": {"probability": 0.01},
    "bus_off": {},
    "process_restart": {"process": "ecu"},
}


def test_the_fault_catalogue_is_the_documented_one() -> None:
    assert set(FAULT_KINDS) == set(FAULT_PARAMETERS)


@pytest.mark.parametrize("kind", list(FAULT_PARAMETERS))
def test_each_fault_kind_validates_and_rejects_unknown_parameters(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], kind: str
) -> None:
    fault = {"kind": kind, "start_s": 1.0, "end_s": 2.0, **FAULT_PARAMETERS[kind]}
    base = dict(BASE)
    if kind == "process_restart":  # kills a real process: an ECU behind a link, in realtime
        base["transport"] = {"kind": "zenoh", "mode": "realtime"}
    good = tmp_path / "good.yaml"
    good.write_text(yaml.safe_dump({**base, "faults": [fault]}))
    assert _validate(capsys, str(good))[0] == 0
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump({**base, "faults": [fault, {**fault, "bogus": 1}]}))
    rc, _, err = _validate(capsys, str(bad))
    keys = ", ".join(["kind", "start_s", "end_s", *FAULT_PARAMETERS[kind]])
    assert rc == 2
    assert (
        f"{bad}: faults[1].bogus: expected one of the keys {keys}, found unknown key 'bogus'" in err
    )


YAML_CASES = [
    ("malformed flow list", "name: t\nrig: {drum: [1, 2\n", "", "a problem at line 3, column 1"),
    (
        "bad indentation",
        "name: t\nrig:\n  drum: {}\n wheel: {}\n",
        "",
        "a problem at line 4, column 2",
    ),
    ("tab indentation", "name: t\nrig:\n\tdrum: {}\n", "", "at line 3, column 1"),
    (
        "duplicate key",
        "name: t\nduration_s: 1\nname: u\n",
        "",
        "at line 3, column 1: duplicate key 'name'",
    ),
    (
        "python tag",
        "name: !!python/object/apply:os.system [ls]\n",
        "",
        "could not determine a constructor",
    ),
    ("empty file", "", "", "an empty file"),
    ("only a comment", "# nothing here\n", "", "an empty file"),
    ("top level a list", "- name: t\n", "", "a list"),
    ("top level a string", "abs_dry_asphalt\n", "", "a string"),
]


@pytest.mark.parametrize(
    ("text", "key", "found"), [c[1:] for c in YAML_CASES], ids=[c[0] for c in YAML_CASES]
)
def test_unreadable_file_gives_exit_2_and_where(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], text: str, key: str, found: str
) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    rc, _, err = _validate(capsys, str(path))
    assert rc == 2
    assert err.startswith(f"hil-bench validate: error: {path}: expected "), err
    assert found in err.partition(", found ")[2], err
    assert len(err.strip().splitlines()) == 1


def test_missing_file_and_directory(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rc, _, err = _validate(capsys, str(tmp_path / "nope.yaml"))
    assert rc == 2
    missing = tmp_path / "nope.yaml"
    assert err.strip() == (
        f"hil-bench validate: error: {missing}: expected an existing scenario file, "
        "found no such file"
    )
    rc, _, err = _validate(capsys, str(tmp_path))
    assert rc == 2
    assert f"{tmp_path}: expected a scenario file, found a directory" in err


def test_not_utf8(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "latin1.yaml"
    path.write_bytes("name: caf\xe9\n".encode("latin-1"))
    rc, _, err = _validate(capsys, str(path))
    assert rc == 2
    assert "expected UTF-8 text, found byte 9 is not UTF-8" in err


SET_CASES = [
    ("no equals sign", "duration_s", "--set: expected KEY.PATH=VALUE", "'duration_s'"),
    ("empty key", "=3", "--set: expected KEY.PATH=VALUE", "'=3'"),
    ("empty segment", "rig..drum=3", "--set: rig..drum: expected KEY.PATH=VALUE", "'' in"),
    (
        "bad segment",
        "rig.drum-mass=3",
        "--set: rig.drum-mass: expected KEY.PATH=VALUE",
        "'drum-mass'",
    ),
    (
        "index past the end",
        "controller.profile_bar[5][0]=1",
        "--set: controller.profile_bar[5][0]:",
        "a list of 2 items",
    ),
    (
        "through a scalar",
        "name.first=x",
        "--set: name.first: expected a mapping at name",
        "a string",
    ),
    (
        "malformed value",
        "rig.drum.profile_mps=[[0, 1]",
        "--set rig.drum.profile_mps: expected well-formed YAML",
        "a problem",
    ),
    (
        "value of the wrong type",
        "duration_s=long",
        "bad.yaml: duration_s: expected a number",
        "'long' (a string) (set by --set)",
    ),
    (
        "value out of range",
        "rig.brake.delay_s=-0.001",
        "bad.yaml: rig.brake.delay_s: expected a number ≥ 0",
        "-0.001 (set by --set)",
    ),
]


@pytest.mark.parametrize(
    ("override", "head", "found"), [c[1:] for c in SET_CASES], ids=[c[0] for c in SET_CASES]
)
def test_bad_set_gives_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], override: str, head: str, found: str
) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(BASE))
    rc, out, err = _validate(capsys, str(path), "--set", override)
    assert rc == 2
    assert out == ""
    assert head in err, err
    assert found in err.partition(", found ")[2], err


def test_several_files_report_each_and_fail_once_any_fails(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    good = tmp_path / "good.yaml"
    good.write_text(yaml.safe_dump(BASE))
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump(_with("road.surface", "mud")))
    rc, out, err = _validate(capsys, str(good), str(bad), str(good))
    assert rc == 2
    assert out.splitlines() == [f"OK {good}", f"OK {good}"]
    assert err.count("error:") == 1 and f"{bad}: road.surface" in err


def test_real_process_exit_code_and_stderr(tmp_path: Path) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(_with("rig.drum.equivalent_mass_kg", -350)))
    proc = subprocess.run(
        [sys.executable, "-m", "hil_bench", "validate", str(path)],
        capture_output=True,
        text=True,
        cwd=REPO,
        timeout=60,
    )
    assert proc.returncode == 2
    assert proc.stdout == ""
    assert proc.stderr.strip() == (
        f"hil-bench validate: error: {path}: rig.drum.equivalent_mass_kg: "
        "expected a number ≥ 10, found -350"
    )
