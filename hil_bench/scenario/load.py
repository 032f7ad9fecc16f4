"""Loading a scenario: YAML, ``--set`` overrides, the rig preset, validation.

Order: read and parse the file; apply each ``--set key.path=value`` (the value is parsed as
YAML, so ``20``, ``true``, ``wet_asphalt`` and ``[[0, 32], [4, 32]]`` all work); fill the rig
from ``rig.preset`` (the preset supplies every rig key, the file and the overrides override
it, key by key inside each rig section); validate against :class:`~.schema.Scenario`.

Every problem raises one :class:`~hil_bench.errors.InputError` naming the file, the key path,
what was expected and what was found. YAML is read with a ``SafeLoader`` that also reads
``1e-6`` as a number (YAML 1.2; PyYAML's 1.1 rules would read it as a string) and rejects
duplicate keys (PyYAML keeps the last one silently).
"""

from __future__ import annotations

import re
from collections.abc import Collection, Hashable, Mapping, Sequence
from pathlib import Path
from typing import Any

import yaml
from pydantic import ValidationError

from hil_bench.errors import InputError
from hil_bench.scenario.base import kind_of, one_of, plain, show
from hil_bench.scenario.construct import check_construction
from hil_bench.scenario.params import check_params
from hil_bench.scenario.schema import DEFAULT_RIG_PRESET, Scenario
from hil_bench.scenario.validation import input_error, key_path

#: Largest number of values a scenario document may expand to (YAML aliases can multiply).
MAX_NODES = 100_000
OVERRIDE_SOURCE = "--set"


class _Loader(yaml.SafeLoader):
    """``yaml.SafeLoader`` with YAML 1.2 exponent floats and duplicate keys as errors."""


# YAML 1.2 core schema floats with an exponent: PyYAML's 1.1 resolver reads 1e-6 and 1.5e3 as
# strings (it wants a dot and a signed exponent).
_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)[eE][-+]?[0-9]+$"),
    list("-+0123456789."),
)


def _construct_mapping(loader: _Loader, node: yaml.MappingNode) -> dict[Any, Any]:
    """A mapping whose keys are scalars given once (keys merged in by ``<<:`` may be overridden)."""
    own: set[Any] = set()
    for key_node, _ in node.value:
        if key_node.tag == "tag:yaml.org,2002:merge":
            continue
        key = loader.construct_object(key_node, deep=True)
        if not isinstance(key, Hashable):
            problem = f"found a key that is not a scalar ({kind_of(key)})"
            raise yaml.constructor.ConstructorError(None, None, problem, key_node.start_mark)
        if key in own:
            problem = f"found duplicate key {show(key)}"
            raise yaml.constructor.ConstructorError(None, None, problem, key_node.start_mark)
        own.add(key)
    loader.flatten_mapping(node)
    return {
        loader.construct_object(k, deep=True): loader.construct_object(v, deep=True)
        for k, v in node.value
    }


_Loader.add_constructor("tag:yaml.org,2002:map", _construct_mapping)


def parse_yaml(text: str, file: str) -> Any:
    """The YAML document in ``text``; malformed YAML raises InputError with line and column."""
    try:
        data = yaml.load(text, Loader=_Loader)
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = (exc.problem or exc.context or "").removeprefix("found ")
        raise InputError(file, "", "well-formed YAML", f"a problem{where}: {problem}") from None
    except yaml.reader.ReaderError as exc:
        found = f"a character YAML does not allow ({exc.character!r}) at offset {exc.position}"
        raise InputError(file, "", "well-formed YAML", found) from None
    except yaml.YAMLError as exc:
        raise InputError(file, "", "well-formed YAML", str(exc).replace("\n", " ")) from None
    if _count_nodes(data, MAX_NODES) > MAX_NODES:
        raise InputError(
            file, "", f"a document of at most {MAX_NODES} values", "more (YAML aliases)"
        )
    return data


def _count_nodes(data: Any, budget: int) -> int:
    """Number of values in ``data``, counting stops once it exceeds ``budget``."""
    count, stack = 0, [data]
    while stack and count <= budget:
        node = stack.pop()
        count += 1
        if isinstance(node, dict):
            stack.extend(node.values())
        elif isinstance(node, list):
            stack.extend(node)
    return count


def read_scenario_file(path: Path) -> dict[str, Any]:
    """The top-level mapping of a scenario file (missing, empty, not a mapping: InputError)."""
    file = str(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError(file, "", "an existing scenario file", "no such file") from None
    except IsADirectoryError:
        raise InputError(file, "", "a scenario file", "a directory") from None
    except UnicodeDecodeError as exc:
        raise InputError(file, "", "UTF-8 text", f"byte {exc.start} is not UTF-8") from None
    except OSError as exc:
        raise InputError(file, "", "a readable scenario file", exc.strerror or str(exc)) from None
    data = parse_yaml(text, file)
    if data is None:
        raise InputError(
            file, "", "a scenario mapping (name, duration_s, rig, ...)", "an empty file"
        )
    if not isinstance(data, dict):
        raise InputError(
            file, "", "a mapping at the top level (name: ..., rig: ...)", kind_of(data)
        )
    return data


# --- overrides -----------------------------------------------------------------------------

_SEGMENT = re.compile(r"([A-Za-z_][A-Za-z0-9_]*)((?:\[[0-9]+\])*)")
_INDEX = re.compile(r"\[([0-9]+)\]")
_SET_EXPECTED = "KEY.PATH=VALUE (e.g. rig.drum.initial_speed_mps=20 or road.changes[0].at_s=1.5)"


def parse_override(text: str) -> tuple[list[str | int], Any]:
    """``"road.changes[0].at_s=1.5"`` → ``(["road", "changes", 0, "at_s"], 1.5)``."""
    key, sep, raw = text.partition("=")
    key = key.strip()
    if not sep or not key:
        raise InputError(OVERRIDE_SOURCE, "", _SET_EXPECTED, show(text))
    path: list[str | int] = []
    for segment in key.split("."):
        match = _SEGMENT.fullmatch(segment)
        if match is None:
            raise InputError(
                OVERRIDE_SOURCE, key, _SET_EXPECTED, f"{show(segment)} in {show(text)}"
            )
        path.append(match.group(1))
        path.extend(int(i) for i in _INDEX.findall(match.group(2)))
    value = parse_yaml(raw, f"{OVERRIDE_SOURCE} {key}") if raw.strip() else None
    return path, value


def apply_override(data: dict[str, Any], path: Sequence[str | int], value: Any) -> None:
    """Set ``data[path] = value``, creating missing mappings on the way (in place)."""
    node: Any = data
    for depth, part in enumerate(path[:-1]):
        below = path[depth + 1]
        where = key_path(path[: depth + 1])
        if isinstance(part, int):
            if not isinstance(node, list) or part >= len(node):
                size = f"a list of {len(node)} items" if isinstance(node, list) else kind_of(node)
                raise InputError(OVERRIDE_SOURCE, key_path(path), f"an existing item {where}", size)
            node = node[part]
            continue
        if not isinstance(node, dict):
            raise InputError(
                OVERRIDE_SOURCE,
                key_path(path),
                f"a mapping at {key_path(path[:depth])}",
                kind_of(node),
            )
        if part not in node:
            if isinstance(below, int):
                raise InputError(
                    OVERRIDE_SOURCE, key_path(path), f"an existing list {where}", "no such key"
                )
            node[part] = {}
        node = node[part]
    last = path[-1]
    if isinstance(last, int):
        if not isinstance(node, list) or last >= len(node):
            size = f"a list of {len(node)} items" if isinstance(node, list) else kind_of(node)
            raise InputError(OVERRIDE_SOURCE, key_path(path), "an existing list item", size)
    elif not isinstance(node, dict):
        raise InputError(
            OVERRIDE_SOURCE, key_path(path), f"a mapping at {key_path(path[:-1])}", kind_of(node)
        )
    node[last] = value


# --- rig preset ----------------------------------------------------------------------------


def rig_presets() -> dict[str, Mapping[str, Mapping[str, Any]]]:
    """Rig preset name → nested mapping of every rig value (from :mod:`hil_bench.plant.presets`)."""
    from hil_bench.plant.presets import RIG_PRESETS

    return dict(RIG_PRESETS)


def merge_rig_preset(data: dict[str, Any], file: str) -> dict[str, Any]:
    """``data`` with ``rig`` completed from its preset (a new dict; ``data`` is not changed)."""
    rig = data.get("rig", {})
    if not isinstance(rig, dict):
        return data  # validation reports "rig: expected a mapping"
    presets = rig_presets()
    name = rig.get("preset", DEFAULT_RIG_PRESET)
    if not isinstance(name, str) or name not in presets:
        raise InputError(file, "rig.preset", one_of(list(presets)), show(name))
    preset = plain(presets[name])
    merged: dict[str, Any] = {"preset": name}
    for section, defaults in preset.items():
        given = rig.get(section, {})
        merged[section] = {**defaults, **given} if isinstance(given, dict) else given
    merged.update({k: v for k, v in rig.items() if k not in merged})
    # A preset's speed profile belongs to its drum mode: a file that switches the drum to
    # speed_profile must say which profile.
    given_drum, preset_drum = rig.get("drum", {}), preset.get("drum", {})
    if (
        isinstance(given_drum, dict)
        and given_drum.get("mode") == "speed_profile"
        and preset_drum.get("mode") != "speed_profile"
        and "profile_mps" not in given_drum
    ):
        raise InputError(
            file,
            "rig.drum.profile_mps",
            "speed points [[t_s, v_mps], ...] (required with mode speed_profile)",
            "nothing",
        )
    return {**data, "rig": merged}


# --- loading -------------------------------------------------------------------------------


def scenario_from_dict(
    data: Mapping[str, Any], file: str = "<scenario>", overrides: Sequence[str] = ()
) -> Scenario:
    """Validate an in-memory scenario mapping (as read from a file) into a :class:`Scenario`."""
    if not isinstance(data, Mapping):
        raise InputError(
            file, "", "a mapping at the top level (name: ..., rig: ...)", kind_of(data)
        )
    data = plain(data)
    overridden = []
    for text in overrides:
        path, value = parse_override(text)
        apply_override(data, path, value)
        overridden.append(key_path(path))
    data = merge_rig_preset(data, file)
    try:
        return Scenario.model_validate(data)
    except ValidationError as exc:
        raise input_error(exc, file, data, overridden) from None


def load_scenario(
    path: str | Path, overrides: Sequence[str] = (), parts: Collection[str] | None = None
) -> Scenario:
    """Read, override, complete and validate a scenario file (DESIGN §6).

    Validation ends by building every part of the run without stepping it
    (:func:`~hil_bench.scenario.construct.check_construction`), so whatever ``run`` would
    reject is rejected here, before anything runs or is written. ``parts``: only these parts
    (a node process's own, :data:`~hil_bench.scenario.construct.NODE_PARTS`; the ECU's
    parameter sets with the ``ecu`` part).
    """
    path = Path(path)
    scenario = scenario_from_dict(read_scenario_file(path), str(path), overrides)
    scenario._source_path = path
    if parts is None or "ecu" in parts:
        check_params(scenario)
    check_construction(scenario, str(path), parts)
    return scenario
