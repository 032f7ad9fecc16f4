"""``ecu.nominal``: the ECU is built from its nominal rig only, the plant from ``rig``."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import pytest

from hil_bench.errors import InputError
from hil_bench.runner.assemble import build_ecu
from hil_bench.runner.plant_parts import plant_params
from hil_bench.scenario.load import load_scenario

REPO = Path(__file__).resolve().parents[2]
SCENARIO = REPO / "scenarios" / "abs_dry_asphalt.yaml"


def constructed_with(overrides: list[str]) -> dict[str, Any]:
    """Everything the ECU of the scenario is constructed with, as plain values."""
    ecu = build_ecu(load_scenario(SCENARIO, overrides))
    return {
        "setup": dataclasses.asdict(ecu.setup),
        "wheel_speed": dataclasses.asdict(ecu.wheel_speed.params),
        "switched_adaptive": dataclasses.asdict(ecu.switched_adaptive.rig),
        "augmented_state": dataclasses.asdict(ecu.augmented_state.rig),
        "diagnostics": dataclasses.asdict(ecu.diagnostics.cfg),
        "diagnostics_encoder": (ecu.diagnostics.tick_s, ecu.diagnostics.encoder.per_rev),
        "controller": dataclasses.asdict(ecu.controller.params),
    }


#: (key below rig / ecu.nominal, the scenario's value, another value)
KEYS = [
    ("brake.delay_s", "0.003", "0.006"),
    ("brake.time_constant_s", "0.01", "0.02"),
    ("brake.gain_nm_per_bar", "20", "24"),
    ("brake.max_rate_bar_per_s", "3000", "2000"),
    ("wheel.inertia_kgm2", "1.2", "1.4"),
    ("wheel.vertical_load_n", "3000", "3300"),
    ("encoder.harmonics_rad", "[[1, 1.5e-3, 0.3]]", "[[1, 3.0e-3, 0.0]]"),
    ("sensors.pressure_noise_std_bar", "0.05", "0.2"),
]


@pytest.mark.parametrize("key, nominal, other", KEYS)
def test_the_ecu_sees_the_nominal_rig_not_the_plant(key: str, nominal: str, other: str) -> None:
    """With the calibration stated, the plant's value does not reach the ECU; the nominal does."""
    pinned = f"ecu.nominal.{key}={nominal}"
    base = constructed_with([pinned])
    assert constructed_with([pinned, f"rig.{key}={other}"]) == base, "the ECU saw the plant"
    assert constructed_with([f"ecu.nominal.{key}={other}"]) != base, "the nominal was ignored"
    # the plant runs on rig, whatever the ECU believes
    mismatch = load_scenario(SCENARIO, [f"ecu.nominal.{key}={other}"])
    assert plant_params(mismatch) == plant_params(load_scenario(SCENARIO))


def test_nominal_defaults_to_the_resolved_rig() -> None:
    """Not stated, the calibration is the rig itself (no mismatch): it follows rig's keys."""
    assert constructed_with([]) == constructed_with(["ecu.nominal.brake.delay_s=0.003"])
    moved = constructed_with(["rig.brake.delay_s=0.005"])["diagnostics"]["brake_delay_s"]
    assert moved == 0.005


def test_brake_delay_reaches_the_diagnostics_only_through_nominal() -> None:
    pinned = "ecu.nominal.brake.delay_s=0.003"
    base = constructed_with([pinned])["diagnostics"]["brake_delay_s"]
    assert base == 0.003
    plant_only = constructed_with([pinned, "rig.brake.delay_s=0.005"])["diagnostics"]
    assert plant_only["brake_delay_s"] == base
    nominal = constructed_with(["ecu.nominal.brake.delay_s=0.005"])["diagnostics"]
    assert nominal["brake_delay_s"] == 0.005


def test_nominal_wheel_reaches_the_model_aided_estimator() -> None:
    params = constructed_with(["ecu.nominal.wheel.vertical_load_n=2700"])["wheel_speed"]
    assert params["method"] == "model_aided"  # the default of a braking scenario
    assert params["vertical_load_n"] == 2700.0
    assert params["inertia_kgm2"] == load_scenario(SCENARIO).rig.wheel.inertia_kgm2


@pytest.mark.parametrize(
    "override, path",
    [
        ("ecu.nominal.brake.delay_s=-0.001", "ecu.nominal.brake.delay_s"),
        ("ecu.nominal.wheel.mass_kg=3", "ecu.nominal.wheel.mass_kg"),
        ("ecu.nominal.encoder.teeth=0", "ecu.nominal.encoder.teeth"),
    ],
)
def test_bad_nominal_keys_are_input_errors(override: str, path: str) -> None:
    with pytest.raises(InputError) as info:
        load_scenario(SCENARIO, [override])
    assert path in str(info.value)
