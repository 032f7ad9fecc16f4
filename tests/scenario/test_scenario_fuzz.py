"""Garbage in a scenario never crashes the loader: it is valid, or one InputError (issue 6)."""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hil_bench.errors import InputError
from hil_bench.plant.presets import plant_params_from_dict
from hil_bench.scenario.load import load_scenario, parse_yaml, scenario_from_dict
from hil_bench.scenario.schema import Burckhardt, Rig

RIG_SECTIONS = ("wheel", "drum", "brake", "encoder", "sensors")

REPO = Path(__file__).resolve().parents[2]
DEFAULT = load_scenario(REPO / "scenarios" / "abs_dry_asphalt.yaml").to_dict()

scalars = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(min_value=-(2**70), max_value=2**70),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=12),
    st.sampled_from(
        ["dry_asphalt", "speed_profile", "pressure_profile", "missing_edges", "zenoh", "fast"]
    ),
)
values = st.recursive(
    scalars,
    lambda inner: (
        st.lists(inner, max_size=4)
        | st.dictionaries(
            st.text(max_size=8) | st.integers() | st.none() | st.booleans(), inner, max_size=4
        )
    ),
    max_leaves=12,
)


def _paths(value: Any, prefix: tuple = ()) -> list[tuple]:
    out = [prefix]
    if isinstance(value, dict):
        for k, v in value.items():
            out += _paths(v, (*prefix, k))
    elif isinstance(value, list):
        for i, v in enumerate(value):
            out += _paths(v, (*prefix, i))
    return out


PATHS = [p for p in _paths(DEFAULT) if p]


def _accepts_or_input_error(data: Any) -> None:
    try:
        scenario_from_dict(data, "fuzz.yaml")
    except InputError as exc:
        assert exc.file == "fuzz.yaml"
        assert str(exc).startswith("fuzz.yaml")


FUZZ = settings(
    max_examples=150,
    deadline=None,
    derandomize=True,  # the same examples on every run (CI reproducibility)
    database=None,
    suppress_health_check=[HealthCheck.too_slow],
)


@FUZZ
@given(path=st.sampled_from(PATHS), value=values)
def test_one_value_replaced_by_garbage(path: tuple, value: Any) -> None:
    data = copy.deepcopy(DEFAULT)
    node = data
    for part in path[:-1]:
        node = node[part]
    node[path[-1]] = value
    _accepts_or_input_error(data)


@FUZZ
@given(value=values)
def test_garbage_document(value: Any) -> None:
    _accepts_or_input_error(value if isinstance(value, dict) else {"name": "x", "rig": value})


@FUZZ
@given(text=st.text(alphabet=list("ab:-[]{},&*!|>'\"\n\t #%@`0.1e"), max_size=60))
def test_garbage_yaml_text(text: str) -> None:
    try:
        data = parse_yaml(text, "fuzz.yaml")
    except InputError as exc:
        assert exc.file == "fuzz.yaml"
        return
    if isinstance(data, dict):
        _accepts_or_input_error(data)


def _number_strategy(field: Any) -> st.SearchStrategy[Any]:
    """Values inside a numeric field's declared bounds (the schema's own contract)."""
    bounds: dict[str, float] = {}
    for meta in field.metadata:
        for attr in ("gt", "ge", "lt", "le"):
            if getattr(meta, attr, None) is not None:
                bounds[attr] = getattr(meta, attr)
    if field.annotation is int:
        low = bounds.get("ge", bounds.get("gt", -(10**6) - 1) + 1)
        return st.integers(min_value=int(low), max_value=int(bounds.get("le", 10**4)))
    low = bounds.get("gt", bounds.get("ge", -1e6))
    high = bounds.get("lt", bounds.get("le", 1e6))
    return st.floats(
        min_value=low,
        max_value=high,
        exclude_min="gt" in bounds,
        exclude_max="lt" in bounds,
        allow_nan=False,
        allow_infinity=False,
    )


RIG_NUMBERS = {
    (section, name): _number_strategy(field)
    for section, model in ((s, Rig.model_fields[s].annotation) for s in RIG_SECTIONS)
    for name, field in model.model_fields.items()
    if field.annotation in (int, float)
}


#: Key paths of the rules that bound keys against each other (each key alone is in range here).
CROSS_KEY_RULES = {
    "road.burckhardt.c3",  # c3 < c1·c2
    "rig.encoder.pitch_error_std_rad",  # against the edge spacing 2π/E
    "rig.brake.time_constant_s",  # against the control period
    "rig.encoder.teeth",  # edges per control period
    "rig.wheel",  # plant substeps per period
    "duration_s",  # memory and cost of the run
}


@FUZZ
@given(
    values=st.fixed_dictionaries(RIG_NUMBERS),
    c=st.tuples(*(_number_strategy(Burckhardt.model_fields[k]) for k in ("c1", "c2", "c3"))),
)
def test_what_the_schema_accepts_the_plant_accepts(values: dict, c: tuple) -> None:
    """The schema is at least as strict as the plant: a valid rig always builds PlantParams."""
    rig: dict[str, dict[str, Any]] = {}
    for (section, name), value in values.items():
        rig.setdefault(section, {})[name] = value
    try:
        scenario = scenario_from_dict(
            {
                "name": "x",
                "duration_s": 1.0,
                "rig": rig,
                "road": {"burckhardt": dict(zip(("c1", "c2", "c3"), c, strict=True))},
                "controller": {"type": "none"},
            }
        )
    except InputError as exc:
        assert exc.key_path in CROSS_KEY_RULES, exc  # only rules between keys may reject
        return
    plant_params_from_dict(scenario.to_dict()["rig"], scenario.road.schedule())
