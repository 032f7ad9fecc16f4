"""Fault specs, parameter validation, the registry and the detector table."""

from __future__ import annotations

import pytest

from hil_bench.errors import InputError
from hil_bench.faults.flags import FaultFlag, detector_mask
from hil_bench.faults.registry import FAULT_KINDS, check_spec, family, parameters
from hil_bench.faults.spec import FaultSpec, fault_rng

#: DESIGN §7 and issue 6: every kind with its parameter names
CATALOGUE = {
    "missing_edges": {"probability"},
    "extra_edges": {"rate_hz"},
    "edge_jitter": {"std_s"},
    "encoder_dropout": set(),
    "broken_tooth": {"tooth"},
    "direction_glitch": {"edges"},
    "sensor_noise": {"sensor", "std"},
    "sensor_bias": {"sensor", "bias"},
    "sensor_drift": {"sensor", "rate_per_s"},
    "sensor_stuck": {"sensor"},
    "sensor_dropout": {"sensor"},
    "frame_loss": {"probability"},
    "frame_burst_loss": {"burst_frames", "every_s"},
    "frame_delay": {"delay_s", "jitter_s"},
    "frame_duplicate": {"probability"},
    "frame_reorder": {"probability"},
    "frame_corrupt": {"probability"},
    "bus_off": set(),
    "process_restart": {"process"},
}

VALID = {
    "missing_edges": {"probability": 0.1},
    "extra_edges": {"rate_hz": 10.0},
    "edge_jitter": {"std_s": 1e-5},
    "encoder_dropout": {},
    "broken_tooth": {"tooth": 3},
    "direction_glitch": {"edges": 2},
    "sensor_noise": {"sensor": "pressure", "std": 1.0},
    "sensor_bias": {"sensor": "drum_speed", "bias": -0.2},
    "sensor_drift": {"sensor": "pressure", "rate_per_s": 5.0},
    "sensor_stuck": {"sensor": "drum_speed"},
    "sensor_dropout": {"sensor": "pressure"},
    "frame_loss": {"probability": 0.5},
    "frame_burst_loss": {"burst_frames": 4, "every_s": 0.1},
    "frame_delay": {"delay_s": 0.002, "jitter_s": 0.001},
    "frame_duplicate": {"probability": 0.1},
    "frame_reorder": {"probability": 0.1},
    "frame_corrupt": {"probability": 0.1},
    "bus_off": {},
    "process_restart": {"process": "ecu"},
}


def test_registry_holds_exactly_the_catalogue_with_its_parameter_names():
    assert set(FAULT_KINDS) == set(CATALOGUE)
    for kind, names in CATALOGUE.items():
        assert {p.name for p in parameters(kind)} == names, kind


def test_families():
    assert family("broken_tooth") == "encoder"
    assert family("sensor_drift") == "sensor"
    assert family("bus_off") == "link"
    assert family("process_restart") == "process"


@pytest.mark.parametrize("kind", sorted(CATALOGUE))
def test_valid_spec_passes_and_every_kind_has_a_detector(kind):
    spec = FaultSpec(kind, 1.0, 2.0, VALID[kind])
    check_spec(spec)
    assert detector_mask(kind, VALID[kind]) != FaultFlag.NONE


@pytest.mark.parametrize(
    ("spec", "where"),
    [
        (FaultSpec("no_such_fault", 0.0, None, {}), "faults.kind"),
        (
            FaultSpec("missing_edges", 0.0, None, {"probability": 0.1, "p": 1}),
            "faults[missing_edges].p",
        ),
        (FaultSpec("missing_edges", 0.0, None, {}), "faults[missing_edges].probability"),
        (
            FaultSpec("missing_edges", 0.0, None, {"probability": 1.5}),
            "faults[missing_edges].probability",
        ),
        (
            FaultSpec("missing_edges", 0.0, None, {"probability": "x"}),
            "faults[missing_edges].probability",
        ),
        (
            FaultSpec("missing_edges", 0.0, None, {"probability": True}),
            "faults[missing_edges].probability",
        ),
        (FaultSpec("extra_edges", 0.0, None, {"rate_hz": 0.0}), "faults[extra_edges].rate_hz"),
        (FaultSpec("broken_tooth", 0.0, None, {"tooth": 1.5}), "faults[broken_tooth].tooth"),
        (FaultSpec("edge_jitter", 0.0, None, {"std_s": float("nan")}), "faults[edge_jitter].std_s"),
        (
            FaultSpec("sensor_bias", 0.0, None, {"sensor": "wheel", "bias": 1}),
            "faults[sensor_bias].sensor",
        ),
        (
            FaultSpec("process_restart", 0.0, None, {"process": "monitor"}),
            "faults[process_restart].process",
        ),
        (FaultSpec("bus_off", 2.0, 1.0, {}), "faults[bus_off].end_s"),
        (FaultSpec("bus_off", -1.0, None, {}), "faults[bus_off].start_s"),
    ],
)
def test_invalid_specs_name_the_key(spec, where):
    with pytest.raises(InputError) as err:
        check_spec(spec)
    assert err.value.key_path == where


def test_window_is_half_open_and_overlap_clips():
    spec = FaultSpec("bus_off", 1.0, 2.0, {})
    assert [spec.active(t) for t in (0.999, 1.0, 1.5, 1.999, 2.0)] == [
        False,
        True,
        True,
        True,
        False,
    ]
    assert FaultSpec("bus_off", 1.0, None, {}).active(1e9)
    assert spec.overlap(0.5, 1.5) == (1.0, 1.5)
    assert spec.overlap(1.5, 3.0) == (1.5, 2.0)
    assert spec.overlap(2.0, 3.0) is None
    assert spec.overlap(0.0, 1.0) is None


def test_sensor_detectors_follow_the_sensor_parameter():
    assert detector_mask("sensor_bias", {"sensor": "pressure"}) == FaultFlag.PRESSURE_IMPLAUSIBLE
    assert detector_mask("sensor_bias", {"sensor": "drum_speed"}) == (
        FaultFlag.DRUM_SPEED_IMPLAUSIBLE | FaultFlag.DRUM_SPEED_DRIFT  # the momentum balance
    )
    assert detector_mask("sensor_dropout", {"sensor": "pressure"}) == FaultFlag.PRESSURE_DROPOUT
    assert FaultFlag.SENSOR_DROPOUT & FaultFlag.DRUM_SPEED_DROPOUT


def test_fault_generators_are_reproducible_and_independent():
    a = fault_rng(5, 0).random(4)
    assert list(a) == list(fault_rng(5, 0).random(4))
    assert list(a) != list(fault_rng(5, 1).random(4))
    assert list(a) != list(fault_rng(6, 0).random(4))
