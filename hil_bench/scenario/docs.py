"""``docs/scenarios.md``, generated from the schema so that the two cannot drift.

Run ``python -m hil_bench.scenario.docs > docs/scenarios.md`` after changing the schema, the
presets or the shipped scenarios; a test fails while the committed file differs.

Units come from the key names (``_s`` → s, ``_mps`` → m/s, ...) or, for keys without a unit
suffix, from the field's ``json_schema_extra={"unit": ...}``. Rig defaults are the values of
the default rig preset.
"""

from __future__ import annotations

import dataclasses
import inspect
import re
import sys
import types
import typing
from collections.abc import Iterator
from pathlib import Path
from typing import Any, Literal, Union, get_args, get_origin

import annotated_types
import yaml
from pydantic import BaseModel, ValidationError
from pydantic.fields import FieldInfo
from pydantic_core import PydanticUndefined

from hil_bench.monitor.summary import VACUOUS_VERDICT
from hil_bench.plant.tyre import ROAD_PRESETS, peak_mu, peak_slip
from hil_bench.scenario import limits
from hil_bench.scenario.base import Section, number, plain
from hil_bench.scenario.faults import FAULT_MODELS, SENSOR_UNITS, Fault, fault_kind
from hil_bench.scenario.load import rig_presets
from hil_bench.scenario.schema import (
    CHECKS,
    DEFAULT_RIG_PRESET,
    MAX_HARMONIC_SLOPE,
    MAX_PITCH_ERROR_FRACTION,
    Scenario,
)
from hil_bench.scenario.sections import DataclassSection

#: Unit suffix of a key name → unit (longest suffix first).
UNIT_SUFFIXES: tuple[tuple[str, str], ...] = (
    ("_nm_per_bar", "N m/bar"),
    ("_bar_per_s", "bar/s"),
    ("_radps2", "rad/s²"),
    ("_radps", "rad/s"),
    ("_kgm2", "kg m²"),
    ("_mps2", "m/s²"),
    ("_mps", "m/s"),
    ("_rad", "rad"),
    ("_bar", "bar"),
    ("_hz", "Hz"),
    ("_kg", "kg"),
    ("_n", "N"),
    ("_m", "m"),
    ("_s", "s"),
)

_SCALARS = {float: "number", int: "integer", str: "string", bool: "boolean"}


def unit_of(name: str, field: FieldInfo | None = None) -> str:
    """The unit of a key: its ``json_schema_extra`` unit, else its name's suffix, else ``—``."""
    extra = field.json_schema_extra if field is not None else None
    if isinstance(extra, dict) and "unit" in extra:
        return str(extra["unit"])
    for suffix, unit in UNIT_SUFFIXES:
        if name.endswith(suffix):
            return unit
    return "—"


def type_name(hint: Any) -> str:
    """A reader's name for a type hint: number, integer, one of ..., list of ..., mapping."""
    if hint in _SCALARS:
        return _SCALARS[hint]
    origin, args = get_origin(hint), get_args(hint)
    if origin is typing.Annotated:
        marker = next((a for a in args[1:] if isinstance(a, DataclassSection)), None)
        return "mapping" if marker else type_name(args[0])
    if origin is Literal:
        return "one of " + ", ".join(f"`{a}`" for a in args)
    if origin in (Union, types.UnionType):
        if all(isinstance(a, type) and issubclass(a, Fault) for a in args):
            return "fault"
        kinds = [type_name(a) for a in args if a is not type(None)]
        return " or ".join(kinds) + (" or null" if type(None) in args else "")
    if origin is list:
        return f"list of {type_name(args[0])}"
    if origin is tuple:
        return "[" + ", ".join(type_name(a) for a in args) + "]"
    if origin is dict:
        return "mapping"
    if isinstance(hint, type) and (issubclass(hint, BaseModel) or dataclasses.is_dataclass(hint)):
        return "mapping"
    return str(hint)


def range_text(field: FieldInfo) -> str:
    """Bounds of a field: ``> 0``, ``≥ 0, ≤ 1`` (choices are in its type)."""
    parts = []
    for meta in field.metadata:
        for attr, sign in (("gt", ">"), ("ge", "≥"), ("lt", "<"), ("le", "≤")):
            bound = getattr(meta, attr, None)
            if isinstance(meta, annotated_types.BaseMetadata) and bound is not None:
                parts.append(f"{sign} {number(bound)}")
    return ", ".join(parts)


def flow(value: Any) -> str:
    """A value as YAML flow text, in backticks."""
    if isinstance(value, BaseModel):
        value = value.model_dump(exclude_defaults=True)
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        value = dataclasses.asdict(value)
    text = yaml.safe_dump(plain(value), default_flow_style=True, width=10_000).strip()
    text = text.removesuffix("...").strip()
    return f"`{text}`"


def default_text(field: FieldInfo, preset_value: Any = PydanticUndefined) -> str:
    """The default of a field: the preset's value for rig keys, else the schema's.

    A field filled by a validator when absent says so in ``json_schema_extra["default"]``.
    """
    extra = field.json_schema_extra
    if isinstance(extra, dict) and "default" in extra:
        return str(extra["default"])
    if preset_value is not PydanticUndefined:
        return flow(preset_value)
    if field.default_factory is not None:
        value = field.default_factory()  # type: ignore[call-arg]
        if isinstance(value, BaseModel) and _is_empty_default(value):
            return "all defaults"
        return flow(value)
    if field.default is PydanticUndefined:
        return "**required**"
    return flow(field.default)


def _is_empty_default(value: BaseModel) -> bool:
    """True when the section's default is what an empty mapping gives."""
    try:
        return type(value).model_validate({}) == value
    except ValidationError:
        return False


def _cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def _section_of(hint: Any) -> type[Section] | None:
    if isinstance(hint, type) and issubclass(hint, Section):
        return hint
    origin, args = get_origin(hint), get_args(hint)
    if origin in (Union, types.UnionType) and len(args) == 2 and type(None) in args:
        return _section_of(next(a for a in args if a is not type(None)))
    return None


def _dataclass_of(field: FieldInfo) -> type | None:
    """The dataclass of a ``dataclass_section`` field (optional or not), else None."""
    metadata = list(field.metadata)
    for arg in get_args(field.annotation):
        if get_origin(arg) is typing.Annotated:
            metadata += get_args(arg)[1:]
    marker = next((m for m in metadata if isinstance(m, DataclassSection)), None)
    return marker.cls if marker else None


def dataclass_comments(cls: type) -> dict[str, str]:
    """``name: type = default  #: comment`` lines of a dataclass's source → {name: comment}."""
    try:
        source = inspect.getsource(cls)
    except (OSError, TypeError):
        return {}
    return dict(re.findall(r"^\s+(\w+)\s*:[^\n]*?#:\s*(.+?)\s*$", source, flags=re.MULTILINE))


def key_rows(
    model: type[BaseModel], prefix: str = "", preset: Any = None
) -> Iterator[tuple[str, str, str, str, str, str]]:
    """(key path, type, unit, default, range, meaning) of every key below ``model``."""
    for name, field in model.model_fields.items():
        path = f"{prefix}{name}"
        preset_value = (
            preset[name] if isinstance(preset, dict) and name in preset else PydanticUndefined
        )
        nested = _section_of(field.annotation)
        is_list_of_sections = get_origin(field.annotation) is list and _section_of(
            get_args(field.annotation)[0]
        )
        if isinstance(preset_value, dict):
            default = "from `rig.preset`"
        else:
            default = default_text(field, preset_value)
        yield (
            f"`{path}`",
            type_name(field.annotation),
            "" if nested else unit_of(name, field),
            default,
            range_text(field),
            field.description or "",
        )
        dataclass = _dataclass_of(field)
        if nested is not None:
            yield from key_rows(
                nested, f"{path}.", preset_value if isinstance(preset_value, dict) else None
            )
        elif is_list_of_sections:
            yield from key_rows(_section_of(get_args(field.annotation)[0]), f"{path}[].")  # type: ignore[arg-type]
        elif dataclass is not None:
            yield from _dataclass_rows(dataclass, f"{path}.")


def _dataclass_rows(cls: type, prefix: str) -> Iterator[tuple[str, str, str, str, str, str]]:
    hints = typing.get_type_hints(cls, include_extras=True)
    comments = dataclass_comments(cls)
    for f in dataclasses.fields(cls):
        if not f.init:
            continue
        if f.default is not dataclasses.MISSING:
            default = flow(f.default)
        elif f.default_factory is not dataclasses.MISSING:
            default = flow(f.default_factory())
        else:
            default = "**required**"
        yield (
            f"`{prefix}{f.name}`",
            type_name(hints[f.name]),
            unit_of(f.name),
            default,
            "",
            comments.get(f.name, ""),
        )


def _table(header: tuple[str, ...], rows: Any) -> list[str]:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(_cell(c) for c in row) + " |" for row in rows]
    return lines


def _scenario_rows(scenarios_dir: Path) -> list[tuple[str, str]]:
    rows = []
    for path in sorted(scenarios_dir.glob("*.yaml")):
        data = yaml.safe_load(path.read_text(encoding="utf-8")) or {}
        rows.append((f"`{path.name}`", str(data.get("description", ""))))
    return rows


_INTRO = """\
# Scenario files

<!-- Generated by `python -m hil_bench.scenario.docs > docs/scenarios.md` from the schema in
hil_bench/scenario/ — edit the models there, not this file (a test compares the two). -->

A scenario is a YAML file that says everything about one run: the rig, the road, when braking
starts, the controller, the links, the faults to inject and the checks that decide the verdict.
It is validated completely before anything runs (`hil-bench validate SCENARIO.yaml...`; every
`run` validates first).

- **Units are in the key names**: `_s` seconds, `_mps` m/s, `_bar` bar, `_hz` Hz, `_rad`
  radians, `_kg`, `_n` newtons, `_m` metres, `_kgm2` kg m², `_nm_per_bar` N m per bar.
- **Unknown keys are errors**, and so are wrong types: a number written as a string
  (`"350"`), a float where an integer is expected (`teeth: 60.0`), `true` as a number. An
  integer is fine where a number is expected. `.inf` and `.nan` are rejected.
- **`rig.preset` supplies every rig value** (the default preset is `{preset}`); a rig key
  given in the file overrides the preset's value, key by key within each rig section. Lists
  (`profile_mps`, `harmonics_rad`) are replaced, not merged. A file that switches
  `rig.drum.mode` to `speed_profile` must give `rig.drum.profile_mps`.
- **Overrides**: `--set key.path=value` (repeatable) sets a key before validation; list items
  are addressed by index (`--set road.changes[0].at_s=1.5`). The value is read as YAML:
  `--set controller.type=none`, `--set rig.drum.profile_mps=[[0,32],[4,32]]`.
- **YAML details**: `1e-6` is read as a number (YAML 1.2; plain PyYAML would read a string);
  a key given twice is an error; only plain data is allowed (`yaml.safe_load` rules, no tags).
- **Errors** name the file, the key path, what was expected and what was found, e.g.
  `scenarios/x.yaml: rig.drum.equivalent_mass_kg: expected a number ≥ 10, found -350`, and
  give exit code 2 (DESIGN §5). Nothing runs.
- **Every number has a range** (the `range` column), chosen around real rigs with a wide margin
  and bounded by what the frames carry; keys that bound each other and what a run may cost
  (memory, integration steps) are in Limits below. `validate` then builds every part of the run
  without stepping it, so whatever `run` would refuse, `validate` refuses.

Point lists (`profile_mps`, `profile_bar`) are `[[t_s, value], ...]` with at least one point and
times strictly increasing and ≥ 0; between points the value is interpolated, before the first
point the first value holds and after the last the last.

A minimal file (everything else takes its default):

```yaml
name: abs_dry_asphalt
duration_s: 4.0
rig: {{preset: {preset}, drum: {{initial_speed_mps: 25.0}}}}
road: {{surface: dry_asphalt}}
controller: {{type: five_phase}}
checks: {{efficiency_min: 0.85}}
```

## Keys

Rig defaults are the `{preset}` preset's values (representative of a tyre-in-the-loop rig, not
measured on the TU Delft bench). "all defaults" means the section may be left out.
"""

_FAULTS_INTRO = """\
## Faults

`faults:` is a list; each entry has `kind`, `start_s` (≥ 0, before `duration_s`) and
optionally `end_s` (> `start_s`; left out: until the end of the run), plus the parameters of
its kind below. Unknown kinds and parameters are errors. Sensor faults take `sensor:
pressure` (values in {pressure}) or `sensor: drum_speed` (values in {drum_speed}). Probabilities
are per encoder edge (encoder faults) or per frame (link faults), in [0, 1].
"""

_CHECKS_INTRO = """\
## Checks

`checks:` maps a check name to its limit. A name ending in `_min` passes when the run's value is
at least the limit, `_max` when at most; a value that could not be computed (null in
`summary.json`) fails. Each check becomes a JUnit test case. Unknown names are errors.
`checks: {{}}` is allowed: the run then passes vacuously, and says so — `summary.json` has
`verdict_note: "{vacuous}"`, the printed summary ends `PASSED ({vacuous})`, and `junit.xml` has
no test case.
"""

_CODE = """
## From Python

```python
from hil_bench.scenario.load import load_scenario

scenario = load_scenario("scenarios/abs_dry_asphalt.yaml", ["rig.drum.initial_speed_mps=20"])
scenario.rig.drum.equivalent_mass_kg   # typed, validated, preset merged
scenario.road.schedule()               # the plant's RoadSchedule
scenario.to_dict()                     # the resolved scenario (resolved_scenario.yaml of a run)
```

`load_scenario` raises `hil_bench.errors.InputError` (file, key_path, expected, found);
`scenario_from_dict(data, file, overrides)` does the same for a mapping in memory."""


def _param_text(name: str, field: FieldInfo) -> str:
    """``probability`` (number, > 0, ≤ 1: meaning): one fault parameter, for the fault table."""
    parts = [type_name(field.annotation)]
    if unit_of(name, field) != "—":
        parts.append(unit_of(name, field))
    if range_text(field):
        parts.append(range_text(field))
    if field.default is not PydanticUndefined:
        parts.append(f"default {flow(field.default)}")
    meaning = f": {field.description}" if field.description else ""
    return f"`{name}` ({', '.join(parts)}{meaning})"


def render(scenarios_dir: Path | None = None) -> str:
    """The whole of ``docs/scenarios.md``."""
    preset = rig_presets()[DEFAULT_RIG_PRESET]
    lines = [_INTRO.format(preset=DEFAULT_RIG_PRESET)]
    header = ("key", "type", "unit", "default", "range", "meaning")
    rows = list(key_rows(Scenario, "", {"rig": preset}))
    sections = [n for n, f in Scenario.model_fields.items() if _section_of(f.annotation)]
    lines.append("### Top level\n")
    lines += _table(header, [r for r in rows if re.fullmatch(r"`\w+`", r[0])])
    lines.append("")
    for name in sections:
        lines.append(f"### `{name}`\n")
        lines += _table(header, [r for r in rows if re.match(rf"`{name}[.\[]", r[0])])
        lines.append("")
    lines.append("### Road surfaces\n")
    lines.append("`road.surface` and `road.changes[].surface` name one of these Burckhardt curves")
    lines.append("(Kiencke & Nielsen); κ* and μ* are the peak slip and friction over 0 ≤ κ ≤ 1.\n")
    lines += _table(
        ("surface", "c1", "c2", "c3", "κ*", "μ*"),
        [
            (
                f"`{n}`",
                number(p.c1),
                number(p.c2),
                number(p.c3),
                f"{peak_slip(p):.3f}",
                f"{peak_mu(p):.3f}",
            )
            for n, p in ROAD_PRESETS.items()
        ],
    )
    lines.append("")
    lines.append(_FAULTS_INTRO.format(**SENSOR_UNITS))
    common = set(Fault.model_fields)
    fault_rows = [
        (
            f"`{fault_kind(model)}`",
            model.family,
            "; ".join(_param_text(n, f) for n, f in model.model_fields.items() if n not in common)
            or "—",
            inspect.getdoc(model) or "",
        )
        for model in FAULT_MODELS
    ]
    lines += _table(("kind", "family", "parameters", "effect"), fault_rows)
    lines.append("")
    lines.append(_CHECKS_INTRO.format(vacuous=VACUOUS_VERDICT))
    lines += _table(
        ("check", "unit", "limit range", "bounds"),
        [
            (
                f"`{n}`",
                c.unit,
                f"≥ {number(c.low)}" + ("" if c.high is None else f", ≤ {number(c.high)}"),
                c.bounds,
            )
            for n, c in CHECKS.items()
        ],
    )
    lines.append("")
    lines += limits_section()
    lines.append(_CODE)
    if scenarios_dir is not None:
        lines.append("\n## Shipped scenarios\n")
        lines.append("In `scenarios/`; each validates (a test runs `hil-bench validate` on all).\n")
        lines += _table(("file", "description"), _scenario_rows(scenarios_dir))
    return "\n".join(lines) + "\n"


_LIMITS_INTRO = """\
## Limits

Besides each key's own range (the tables above: around real rigs, with a wide margin), a
scenario must keep these limits between keys, set by the frame fields of
`hil_bench/io/hil_bench.dbc`, the plant's integration and what a run may cost. Each is checked
before anything runs (by `validate` and by every command that loads a scenario) and reported at
the key named here. Last, every part of the run is built once without being stepped (plant,
encoder, sensors, ECU, controller, fault injectors, link settings, monitor): a part that
refuses its values is reported at the scenario section it is built from.
"""


def limits_section() -> list[str]:
    """The Limits section: each limit with its value, the key it is reported at and its reason."""
    e_max = limits.MAX_EDGES_PER_PERIOD
    rows = [
        ("pressure sensor full scale", f"{number(limits.PRESSURE_FIELD_MAX_BAR)} bar",
         "`rig.brake.max_pressure_bar`; pressure sensor faults",
         "PressureSensor.pressure_bar is 16-bit signed × 0.01 bar; a reading saturates there "
         "(clamped after rounding, so it never rounds past the field)"),
        ("drum speed full scale", f"{number(limits.DRUM_SPEED_FIELD_MAX_MPS)} m/s",
         "`rig.drum.initial_speed_mps`, `rig.drum.profile_mps`, `braking.stop_speed_mps`; "
         "drum-speed sensor faults",
         "DrumSpeed.speed_mps is 16-bit unsigned × 0.001 m/s"),
        ("brake command full scale", f"{number(limits.COMMAND_FIELD_MAX_BAR)} bar",
         "`controller.profile_bar`", "BrakeCommand.pressure_cmd_bar is 16-bit unsigned × 0.01 bar"),
        ("profile below P_max", "≤ `rig.brake.max_pressure_bar`", "`controller.profile_bar[i][1]`",
         "the plant rejects a command above its saturation"),
        ("sensor fault magnitudes", "|std|, |bias|, |rate_per_s| ≤ full scale",
         "`faults[i].std`, `.bias`, `.rate_per_s`",
         "beyond it the reading sits at a rail for every value"),
        ("brake lag", "≥ half the control period", "`rig.brake.time_constant_s`",
         "the plant's nominal RK4 step is half a period"),
        ("edges per control period", f"≤ {e_max}", "`rig.encoder.teeth`",
         "edges per revolution × v_max / (2π R) (+ extra_edges rates) / rate_hz: the 16-bit "
         "edge counter must not wrap within one period"),
        ("pitch error", f"std ≤ {number(MAX_PITCH_ERROR_FRACTION)} × 2π/E",
         "`rig.encoder.pitch_error_std_rad`", "E edges per revolution: the edges keep their order"),
        ("harmonics", f"Σ k·|A_k| ≤ {number(MAX_HARMONIC_SLOPE)}",
         "`rig.encoder.harmonics_rad`",
         "the angle map φ + f(φ) keeps a slope ≥ 0.5: the edges keep their order"),
        ("trace memory", f"≤ {limits.MAX_TRACE_BYTES >> 20} MiB", "`duration_s`",
         f"periods × {limits.TRACE_COLUMNS} columns × {limits.BYTES_PER_VALUE} B + edges × "
         f"{limits.BYTES_PER_EDGE} B (measured: a run holds its truth and ECU rows, then writes "
         "them); at 1 kHz and the tudelft rig about 8 minutes of simulated time"),
        ("plant steps per period", f"≤ {limits.MAX_SUBSTEPS_PER_PERIOD}", "`rig.wheel`",
         "RK4 substeps at the slip floor: F_z (R²/I + 1/M_eq) c1 c2 / v_min × period / 0.5 (the "
         "plant keeps the slip mode's rate × step ≤ 0.5)"),
        ("plant steps per run", f"≤ {limits.MAX_SUBSTEPS_RUN:.0e}", "`duration_s`",
         "periods × steps per period (≈ 2 µs each)"),
    ]  # fmt: skip
    return [_LIMITS_INTRO, *_table(("limit", "value", "reported at", "why"), rows), ""]


def main(argv: list[str] | None = None) -> None:
    """Print the document; the optional argument is the scenarios folder (default scenarios)."""
    args = sys.argv[1:] if argv is None else argv
    sys.stdout.write(render(Path(args[0] if args else "scenarios")))


if __name__ == "__main__":
    main()
