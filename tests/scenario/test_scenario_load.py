"""Loading scenarios: shipped files, rig preset merge, ``--set`` overrides, YAML details."""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

import pytest
import yaml

from hil_bench.cli.main import main
from hil_bench.errors import InputError
from hil_bench.plant.presets import RIG_PRESETS, plant_params_from_dict
from hil_bench.plant.tyre import ROAD_PRESETS, BurckhardtParams
from hil_bench.scenario.load import load_scenario, parse_override, scenario_from_dict
from hil_bench.scenario.schema import UDP_MULTICAST_CHANNEL

REPO = Path(__file__).resolve().parents[2]
SHIPPED = sorted((REPO / "scenarios").glob("*.yaml"))

MINIMAL: dict[str, Any] = {"name": "m", "duration_s": 2.0, "controller": {"type": "none"}}


def _lists(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _lists(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_lists(v) for v in value]
    return value


def test_shipped_scenarios_are_the_promised_set() -> None:
    names = {p.stem for p in SHIPPED}
    promised = {
        "open_loop_dry_asphalt",
        "open_loop_wet_asphalt",
        "open_loop_snow",
        "open_loop_mu_jump_dry_wet",
        "encoder_constant_32mps",
        "encoder_piecewise_constant",
        "encoder_piecewise_linear",
        "encoder_smooth",
        "abs_dry_asphalt",
        "abs_wet_asphalt",
        "abs_snow",
        "abs_dry_cobblestone",
        "abs_mu_jump_dry_wet",
        "abs_mu_jump_wet_dry",
        "abs_xbs_dry_asphalt",
        "abs_perturbed_measurements",
    }
    assert promised <= names


def test_validate_accepts_every_shipped_scenario(capsys: pytest.CaptureFixture[str]) -> None:
    rc = main(["validate", *map(str, SHIPPED)])
    out, err = capsys.readouterr()
    assert (rc, err) == (0, "")
    assert out.splitlines() == [f"OK {p}" for p in SHIPPED]


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.stem)
def test_shipped_scenario_is_coherent_and_builds_the_plant(path: Path) -> None:
    scenario = load_scenario(path)
    assert scenario.name == path.stem
    assert scenario.source_path == path
    assert scenario.description
    assert scenario.checks, "every shipped scenario has checks"
    rig = scenario.to_dict()["rig"]
    plant = plant_params_from_dict(
        rig, scenario.road.schedule(), 1.0 / scenario.controller.rate_hz, scenario.seed
    )
    assert plant.drum.mode == scenario.rig.drum.mode
    kind = path.stem.split("_")[0]
    if kind == "encoder":
        assert (scenario.rig.drum.mode, scenario.controller.type) == ("speed_profile", "none")
    elif kind == "open":
        assert scenario.controller.type == "pressure_profile"
    else:
        assert scenario.controller.type in ("five_phase", "xbs_hybrid")
        assert "efficiency_min" in scenario.checks


def test_open_loop_pressure_crosses_the_peak_friction_pressure() -> None:
    """Each open-loop profile exceeds the pressure that holds the road's peak friction."""
    from hil_bench.plant.tyre import peak_mu

    for path in [p for p in SHIPPED if p.stem.startswith("open_loop")]:
        s = load_scenario(path)
        wheel, brake = s.rig.wheel, s.rig.brake
        lowest_peak = min(
            peak_mu(p) for p in [s.road.params(), *(c.params() for c in s.road.changes)]
        )
        peak_bar = lowest_peak * wheel.vertical_load_n * wheel.radius_m / brake.gain_nm_per_bar
        assert max(bar for _, bar in s.controller.profile_bar) > peak_bar, path.name


def test_preset_supplies_every_rig_value() -> None:
    scenario = scenario_from_dict(MINIMAL)
    rig = scenario.to_dict()["rig"]
    assert rig.pop("preset") == "tudelft"
    assert rig == _lists(RIG_PRESETS["tudelft"])


def test_given_keys_override_the_preset_key_by_key() -> None:
    data = {
        **MINIMAL,
        "rig": {
            "drum": {"initial_speed_mps": 12},
            "encoder": {"harmonics_rad": [[2, 1e-3, 0.5]], "edges": "both"},
        },
    }
    rig = scenario_from_dict(data).to_dict()["rig"]
    expected = copy.deepcopy(_lists(RIG_PRESETS["tudelft"]))
    expected["drum"]["initial_speed_mps"] = 12.0
    expected["encoder"]["harmonics_rad"] = [[2, 1e-3, 0.5]]  # lists replace, they do not merge
    expected["encoder"]["edges"] = "both"
    rig.pop("preset")
    assert rig == expected
    assert isinstance(rig["drum"]["initial_speed_mps"], float)  # an integer where a number goes


def test_loading_does_not_change_the_preset_or_the_input() -> None:
    before = copy.deepcopy(RIG_PRESETS)
    data = {**MINIMAL, "rig": {"drum": {"mode": "speed_profile", "profile_mps": [[0, 5], [1, 6]]}}}
    kept = copy.deepcopy(data)
    scenario_from_dict(data, overrides=["rig.wheel.radius_m=0.31"])
    assert before == RIG_PRESETS
    assert data == kept


def test_speed_profile_given_in_the_file_is_used() -> None:
    data = {
        **MINIMAL,
        "rig": {"drum": {"mode": "speed_profile", "profile_mps": [[0, 32], [4, 32]]}},
    }
    drum = scenario_from_dict(data).rig.drum
    assert drum.mode == "speed_profile"
    assert drum.profile_mps == [(0.0, 32.0), (4.0, 32.0)]


def test_defaults() -> None:
    s = scenario_from_dict(MINIMAL)
    assert (s.seed, s.description) == (0, "")
    assert s.road.surface == "dry_asphalt" and s.road.changes == []
    assert (s.braking.start_s, s.braking.stop_speed_mps) == (0.2, 3.0)
    assert (s.controller.signals, s.controller.rate_hz, s.controller.profile_bar) == (
        "estimated",
        1000.0,
        None,
    )
    assert (s.transport.kind, s.transport.mode) == ("inproc", "fast")
    assert s.transport.zenoh.mode == "peer"
    assert all(
        e.startswith("tcp/127.0.0.1:") for e in s.transport.zenoh.listen + s.transport.zenoh.connect
    )
    can = s.transport.can
    assert (can.interface, can.channel, can.bitrate, can.fd, can.hop_limit) == (
        "udp_multicast",
        "239.74.163.2",
        1_000_000,
        True,
        0,
    )
    assert s.faults == [] and s.checks == {}


def test_transport_mode_defaults_to_lockstep_over_a_link() -> None:
    for kind in ("zenoh", "can"):
        s = scenario_from_dict(MINIMAL, overrides=[f"transport.kind={kind}"])
        assert (s.transport.kind, s.transport.mode) == (kind, "lockstep")
    s = scenario_from_dict(
        {
            **MINIMAL,
            "transport": {
                "kind": "can",
                "mode": "realtime",
                "can": {"interface": "socketcan", "channel": "vcan0"},
            },
        }
    )
    assert (s.transport.mode, s.transport.can.channel) == ("realtime", "vcan0")
    assert UDP_MULTICAST_CHANNEL == "239.74.163.2"


def test_signals_true_is_read_as_the_true_mode() -> None:
    s = scenario_from_dict({**MINIMAL, "controller": {"type": "slip_truth", "signals": True}})
    assert s.controller.signals == "true"


def test_road_schedule_and_explicit_coefficients() -> None:
    data = {
        **MINIMAL,
        "road": {
            "burckhardt": {"c1": 1.0, "c2": 20, "c3": 0.4},
            "changes": [
                {"at_s": 0.5, "surface": "snow"},
                {"at_s": 1.5, "burckhardt": {"c1": 0.3, "c2": 40, "c3": 0}},
            ],
        },
    }
    road = scenario_from_dict(data).road
    assert road.segments() == [
        (0.0, BurckhardtParams(1.0, 20.0, 0.4)),
        (0.5, ROAD_PRESETS["snow"]),
        (1.5, BurckhardtParams(0.3, 40.0, 0.0)),
    ]
    schedule = road.schedule()
    assert schedule.at(0.0) == BurckhardtParams(1.0, 20.0, 0.4)
    assert schedule.at(0.5) == ROAD_PRESETS["snow"]
    assert schedule.at(1.49) == ROAD_PRESETS["snow"]
    assert schedule.at(1.5) == BurckhardtParams(0.3, 40.0, 0.0)


def test_faults_are_typed_and_end_defaults_to_none() -> None:
    data = {
        **MINIMAL,
        "faults": [
            {"kind": "frame_delay", "start_s": 0.5, "delay_s": 0.002},
            {"kind": "sensor_bias", "start_s": 1.0, "end_s": 1.5, "sensor": "pressure", "bias": 3},
        ],
    }
    delay, bias = scenario_from_dict(data).faults
    assert (type(delay).__name__, delay.delay_s, delay.jitter_s, delay.end_s) == (
        "FrameDelay",
        0.002,
        0.0,
        None,
    )
    assert (type(bias).__name__, bias.sensor, bias.bias, bias.end_s) == (
        "SensorBias",
        "pressure",
        3.0,
        1.5,
    )


@pytest.mark.parametrize(
    ("text", "path", "value"),
    [
        ("duration_s=2.5", ["duration_s"], 2.5),
        ("seed=7", ["seed"], 7),
        ("controller.type=five_phase", ["controller", "type"], "five_phase"),
        ("rig.encoder.timer_tick_s=1e-6", ["rig", "encoder", "timer_tick_s"], 1e-6),
        ("transport.can.fd=true", ["transport", "can", "fd"], True),
        ("road.changes[1].at_s=1.5", ["road", "changes", 1, "at_s"], 1.5),
        (
            "rig.drum.profile_mps=[[0, 32], [4, 32]]",
            ["rig", "drum", "profile_mps"],
            [[0, 32], [4, 32]],
        ),
        ("description=a=b", ["description"], "a=b"),
        ("description=", ["description"], None),
    ],
)
def test_parse_override(text: str, path: list[Any], value: Any) -> None:
    assert parse_override(text) == (path, value)


def test_overrides_apply_before_the_preset_and_validation(tmp_path: Path) -> None:
    path = tmp_path / "s.yaml"
    path.write_text(
        yaml.safe_dump(
            {
                **MINIMAL,
                "road": {"surface": "dry_asphalt", "changes": [{"at_s": 1.0, "surface": "snow"}]},
            }
        )
    )
    s = load_scenario(
        path,
        [
            "rig.drum.initial_speed_mps=18",  # creates rig and rig.drum in the data
            "road.changes[0].surface=ice",
            "rig.preset=tudelft",
            "controller.type=pressure_profile",
            "controller.profile_bar=[[0.2, 0], [0.4, 30]]",
            "duration_s=1.5",
        ],
    )
    assert s.rig.drum.initial_speed_mps == 18.0
    assert s.rig.drum.equivalent_mass_kg == RIG_PRESETS["tudelft"]["drum"]["equivalent_mass_kg"]
    assert s.road.changes[0].surface == "ice"
    assert s.controller.profile_bar == [(0.2, 0.0), (0.4, 30.0)]
    assert s.duration_s == 1.5


def test_set_switching_the_drum_to_speed_profile_needs_a_profile() -> None:
    with pytest.raises(InputError) as err:
        scenario_from_dict(MINIMAL, "x.yaml", ["rig.drum.mode=speed_profile"])
    assert (err.value.key_path, err.value.found) == ("rig.drum.profile_mps", "nothing")
    s = scenario_from_dict(
        MINIMAL, "x.yaml", ["rig.drum.mode=speed_profile", "rig.drum.profile_mps=[[0, 9]]"]
    )
    assert s.rig.drum.profile_mps == [(0.0, 9.0)]


def test_validate_takes_set_too(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(MINIMAL))
    assert main(["validate", str(path), "--set", "duration_s=3"]) == 0
    assert main(["validate", str(path), "--set", "duration_s=0"]) == 2
    assert "duration_s: expected a number > 0, found 0 (set by --set)" in capsys.readouterr().err


def test_yaml_exponent_floats_are_numbers(tmp_path: Path) -> None:
    path = tmp_path / "s.yaml"
    path.write_text(
        "name: m\nduration_s: 2\ncontroller: {type: none}\n"
        "rig:\n  encoder: {timer_tick_s: 1e-6, pitch_error_std_rad: 5E-5,\n"
        "            harmonics_rad: [[1, 1.5e-3, 3e0]]}\n"
    )
    encoder = load_scenario(path).rig.encoder
    assert (encoder.timer_tick_s, encoder.pitch_error_std_rad) == (1e-6, 5e-5)
    assert encoder.harmonics_rad == [(1, 1.5e-3, 3.0)]


def test_to_dict_round_trips_through_yaml(tmp_path: Path) -> None:
    for source in SHIPPED:
        scenario = load_scenario(source)
        resolved = tmp_path / f"{source.stem}.yaml"
        resolved.write_text(yaml.safe_dump(scenario.to_dict(), sort_keys=False))
        again = load_scenario(resolved)
        assert again.to_dict() == scenario.to_dict()
        assert again.model_dump() == scenario.model_dump()


def test_error_attributes_name_the_parts() -> None:
    with pytest.raises(InputError) as err:
        scenario_from_dict({**MINIMAL, "rig": {"drum": {"equivalent_mass_kg": -1}}}, "f.yaml")
    e = err.value
    assert (e.file, e.key_path, e.expected, e.found) == (
        "f.yaml",
        "rig.drum.equivalent_mass_kg",
        "a number ≥ 10",
        "-1",
    )
