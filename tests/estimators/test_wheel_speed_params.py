"""WheelSpeedParams: defaults, range checks with a clear message, scenario-friendly fields."""

from __future__ import annotations

import dataclasses

import pytest

from hil_bench.estimators.wheel_speed import METHODS, WheelSpeedEstimator, WheelSpeedParams


def test_defaults_are_valid_and_units_are_in_the_names() -> None:
    p = WheelSpeedParams()
    assert p.edges_per_rev == 60
    assert WheelSpeedParams(edges="both").edges_per_rev == 120
    for f in dataclasses.fields(WheelSpeedParams):
        if f.type == "float" and f.name not in (
            "overdue_factor",
            "edge_ratio_tolerance",
            "adaptation_gate",
            "rls_initial_covariance",
            # the model-aided filter's noise spectral densities (unit per √Hz in their
            # comments) and the dimensionless coefficients of ż2 = (c z2 + d) λ̇
            "model_accel_noise",
            "model_tyre_noise",
            "model_xbs_noise",
            "model_xbs_slope",
            "model_xbs_offset",
        ):  # the dimensionless ones say what they are; the others carry a unit
            unit = f.name.rsplit("_", 1)[-1]
            assert unit in ("s", "radps", "rev", "frac", "rad", "m", "kgm2", "n", "bar"), f.name
    with pytest.raises(dataclasses.FrozenInstanceError):
        p.teeth = 30  # type: ignore[misc]


@pytest.mark.parametrize(
    ("field", "value", "expected"),
    [
        ("method", "kalman", "one of compensated, raw, notch, tooth_table, model_aided"),
        ("model_harmonics", 0, "an integer in [1, 8]"),
        ("vertical_load_n", 0.0, "a number in (0.0, 1000000.0]"),
        ("edges", "falling", "one of rising, both"),
        ("teeth", 0, "an integer in [4, 10000]"),
        ("teeth", 60.0, "an integer in [4, 10000]"),
        ("teeth", True, "an integer in [4, 10000]"),
        ("timer_tick_s", 0.0, "a number in (0.0, 0.001]"),
        ("timer_tick_s", float("nan"), "a number in (0.0, 0.001]"),
        ("fit_order", 4, "an integer in [1, 3]"),
        ("fit_events", 3, "an integer in [4, 1000]"),
        ("fit_skip", 0, "an integer in [1, 64]"),
        ("harmonics", 31, "an integer in [1, 30]"),
        ("clamp", 1, "true or false"),
        ("standstill_timeout_s", -1.0, "a number in (0.0, 60.0]"),
        ("freeze_speed_radps", -1.0, "a number in [0.0, 10000.0]"),
        ("edge_ratio_tolerance", 0.5, "a number in (0.0, 0.45]"),
    ],
)
def test_out_of_range_values_name_the_field_and_the_range(field, value, expected) -> None:
    with pytest.raises(ValueError) as info:
        WheelSpeedParams(**{field: value})
    assert str(info.value) == f"{field}: expected {expected}, found {value!r}"


def test_every_method_builds_and_runs_a_step() -> None:
    for method in METHODS:
        est = WheelSpeedEstimator(WheelSpeedParams(method=method))
        est.push_edges([])
        w = est.estimate(0.001)
        assert not w.moving and w.omega_radps == 0.0
    assert WheelSpeedParams.field_names()[0] == "method"
