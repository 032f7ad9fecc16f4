"""What a sweep varies: dimensions of scenario overrides and the points they expand to.

A *dimension* is one or more key paths stepped together: a ``--grid KEY=V1,V2,...`` or a
sweep file's ``grid`` entry is one key; a ``zip`` group is several keys of equal-length lists;
``seeds`` is the key ``seed``. The points are the Cartesian product of the dimensions in the
order given (the last dimension varies fastest, as :func:`itertools.product`), numbered from 0.

Every value is kept as the YAML text that ``hil-bench run --set KEY=TEXT`` would be given, so a
point's overrides are literally ``--set`` arguments: the sweep reuses the scenario loader's
override code and a point is bit-identical to the single run with the same ``--set``.

Sweep file (YAML; every key optional, unknown keys are errors)::

    grid:                       # each key: a list of values (Cartesian product)
      road.surface: [dry_asphalt, snow]
      controller.type: [five_phase, xbs_hybrid]
    zip:                        # each group: keys stepped together, lists of equal length
      - {rig.drum.initial_speed_mps: [10, 20], duration_s: [10, 20]}
    seeds: [1, 2, 3]            # the key ``seed``
    set:                        # fixed overrides of every point (applied before the swept keys)
      controller.signals: estimated
"""

from __future__ import annotations

import itertools
import json
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from hil_bench.errors import InputError
from hil_bench.scenario.base import kind_of, show
from hil_bench.scenario.load import parse_override, parse_yaml
from hil_bench.scenario.validation import key_path

_GRID_EXPECTED = "KEY.PATH=V1,V2,... (e.g. road.surface=dry_asphalt,snow)"
_FILE_KEYS = ("grid", "zip", "seeds", "set")


@dataclass(frozen=True)
class Dimension:
    """Key paths stepped together, one YAML text per key and step."""

    keys: tuple[str, ...]
    steps: tuple[tuple[str, ...], ...]
    origin: str  # the argument or file entry that defined it, for messages

    def __len__(self) -> int:
        return len(self.steps)


@dataclass(frozen=True)
class Fixed:
    """An override every point gets (a sweep file's ``set`` entry or a ``--set``)."""

    key: str
    text: str
    origin: str


@dataclass(frozen=True)
class Point:
    """One run of the sweep: its number and the swept keys' values (YAML text)."""

    index: int
    assignments: tuple[tuple[str, str], ...]

    def value(self, key: str) -> str:
        return dict(self.assignments)[key]


@dataclass(frozen=True)
class SweepSpec:
    """The dimensions of a sweep and the overrides every point shares."""

    dimensions: tuple[Dimension, ...]
    fixed: tuple[Fixed, ...] = ()

    @property
    def keys(self) -> list[str]:
        """The swept key paths, in dimension order (the leading columns of results.csv)."""
        return [key for dim in self.dimensions for key in dim.keys]

    def points(self) -> list[Point]:
        """Every point: the Cartesian product of the dimensions, the last varying fastest."""
        points = []
        for index, combo in enumerate(itertools.product(*(dim.steps for dim in self.dimensions))):
            assignments = tuple(
                (key, text)
                for dim, step in zip(self.dimensions, combo, strict=True)
                for key, text in zip(dim.keys, step, strict=True)
            )
            points.append(Point(index, assignments))
        return points

    def overrides(self, point: Point) -> list[str]:
        """The ``--set`` arguments of ``point``: the fixed ones, then its swept keys."""
        fixed = [(f.key, f.text) for f in self.fixed]
        return [f"{key}={text}" for key, text in (*fixed, *point.assignments)]

    def origin_of(self, key: str) -> str:
        """The argument that sets ``key`` (for error messages), or '' if none does."""
        for dim in self.dimensions:
            if key in dim.keys:
                return dim.origin
        origins = [f.origin for f in self.fixed if f.key == key]
        return origins[-1] if origins else ""


# --- values --------------------------------------------------------------------------------


def value_text(value: Any, where: str) -> str:
    """The ``--set`` text of a YAML value: a plain string as is, anything else as JSON (YAML)."""
    if isinstance(value, str) and value and value.strip() == value:
        try:
            if parse_yaml(value, where) == value:
                return value
        except InputError:
            pass
    try:
        return json.dumps(value, ensure_ascii=False, allow_nan=False)
    except (TypeError, ValueError):
        expected = "a YAML value (number, string, list, mapping)"
        raise InputError(where, "", expected, show(value)) from None


def canonical_key(key: str, where: str) -> str:
    """``key`` checked as a scenario key path (``a.b[0].c``) and written canonically."""
    try:
        path, _ = parse_override(f"{key}=")
    except InputError as exc:
        raise InputError(where, key, exc.expected, exc.found) from None
    return key_path(path)


def split_values(text: str) -> list[str]:
    """Split ``V1,V2,...`` at the commas outside brackets, braces and quotes."""
    parts: list[str] = []
    depth, quote, start = 0, "", 0
    for i, ch in enumerate(text):
        if quote:
            quote = "" if ch == quote else quote
        elif ch in "'\"":
            quote = ch
        elif ch in "[{":
            depth += 1
        elif ch in "]}":
            depth -= 1
        elif ch == "," and depth == 0:
            parts.append(text[start:i])
            start = i + 1
    parts.append(text[start:])
    return [p.strip() for p in parts]


def grid_argument(text: str) -> Dimension:
    """One ``--grid KEY=V1,V2,...`` as a dimension (each value checked as YAML)."""
    key, sep, raw = text.partition("=")
    key = key.strip()
    if not sep or not key:
        raise InputError("--grid", "", _GRID_EXPECTED, show(text))
    origin = f"--grid {key}"
    key = canonical_key(key, origin)
    values = split_values(raw)
    if not raw.strip():
        raise InputError(origin, "", "at least one value after '='", "none")
    for i, value in enumerate(values):
        if not value:
            raise InputError(origin, "", "a value between the commas", f"value {i + 1} empty")
        parse_yaml(value, origin)
    return Dimension((key,), tuple((v,) for v in values), origin)


# --- sweep file ----------------------------------------------------------------------------


def _value_list(values: Any, where: str) -> list[str]:
    if not isinstance(values, list) or not values:
        raise InputError(where, "", "a non-empty list of values", kind_of(values))
    return [value_text(v, where) for v in values]


def _mapping(data: Any, where: str, expected: str) -> dict[str, Any]:
    if not isinstance(data, dict) or not data:
        raise InputError(where, "", expected, kind_of(data))
    return data


def file_dimensions(data: Any, file: str) -> tuple[list[Dimension], list[Fixed]]:
    """The dimensions and fixed overrides of a parsed sweep file."""
    data = _mapping(data, file, f"a mapping with some of {', '.join(_FILE_KEYS)}")
    for name in data:
        if name not in _FILE_KEYS:
            raise InputError(file, str(name), f"one of the keys {', '.join(_FILE_KEYS)}", "unknown")
    dims: list[Dimension] = []
    grid = data.get("grid")
    if grid is not None:
        for key, values in _mapping(grid, f"{file}: grid", "a mapping KEY: [V1, ...]").items():
            where = f"{file}: grid.{key}"
            steps = tuple((v,) for v in _value_list(values, where))
            dims.append(Dimension((canonical_key(str(key), where),), steps, where))
    groups = data.get("zip", [])
    if not isinstance(groups, list):
        raise InputError(
            f"{file}: zip", "", "a list of groups {KEY: [V1, ...], ...}", kind_of(groups)
        )
    for g, group in enumerate(groups):
        where = f"{file}: zip[{g}]"
        group = _mapping(group, where, "a mapping KEY: [V1, ...] of equal-length lists")
        keys = [canonical_key(str(k), where) for k in group]
        columns = [_value_list(v, f"{where}.{k}") for k, v in group.items()]
        lengths = {len(c) for c in columns}
        if len(lengths) != 1:
            found = ", ".join(f"{k}: {len(c)}" for k, c in zip(keys, columns, strict=True))
            raise InputError(where, "", "lists of equal length", found)
        dims.append(Dimension(tuple(keys), tuple(zip(*columns, strict=True)), where))
    if "seeds" in data:
        where = f"{file}: seeds"
        seeds = data["seeds"]
        if (
            not isinstance(seeds, list)
            or not seeds
            or not all(isinstance(s, int) and not isinstance(s, bool) and s >= 0 for s in seeds)
        ):
            raise InputError(where, "", "a non-empty list of integers ≥ 0", show(seeds))
        dims.append(Dimension(("seed",), tuple((str(s),) for s in seeds), where))
    fixed = []
    if "set" in data:
        for key, value in _mapping(data["set"], f"{file}: set", "a mapping KEY: VALUE").items():
            where = f"{file}: set.{key}"
            fixed.append(Fixed(canonical_key(str(key), where), value_text(value, where), where))
    return dims, fixed


def read_sweep_file(path: Path) -> tuple[list[Dimension], list[Fixed]]:
    """Read a sweep file (see the module docstring)."""
    file = str(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError(file, "", "an existing sweep file", "no such file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(file, "", "a readable UTF-8 sweep file", str(exc)) from None
    return file_dimensions(parse_yaml(text, file), file)


def set_argument(text: str) -> Fixed:
    """One ``--set KEY=VALUE`` of the sweep (every point gets it)."""
    key, sep, raw = text.partition("=")
    if not sep or not key.strip():
        raise InputError("--set", "", "KEY.PATH=VALUE", show(text))
    where = f"--set {key.strip()}"
    parse_yaml(raw, where)
    return Fixed(canonical_key(key.strip(), where), raw.strip(), where)


def build_spec(
    grids: Sequence[str], sweep_file: Path | None, sets: Sequence[str] = ()
) -> SweepSpec:
    """The sweep file's dimensions, then the ``--grid`` ones; fixed: its ``set``, then ``--set``.

    A key is swept once and not also fixed; fixed keys may repeat (the last wins, as in ``run``).
    """
    dims: list[Dimension] = []
    fixed: list[Fixed] = []
    if sweep_file is not None:
        dims, fixed = read_sweep_file(sweep_file)
    dims.extend(grid_argument(g) for g in grids)
    fixed.extend(set_argument(s) for s in sets)
    if not dims:
        raise InputError("--grid", "", "at least one --grid KEY=V1,V2,... or a sweep file", "none")
    swept = ((key, dim.origin) for dim in dims for key in dim.keys)
    last_fixed = {f.key: f.origin for f in fixed}
    _check_unique(itertools.chain(last_fixed.items(), swept))
    return SweepSpec(tuple(dims), tuple(fixed))


def _check_unique(keys: Iterable[tuple[str, str]]) -> None:
    seen: dict[str, str] = {}
    for key, origin in keys:
        if key in seen:
            raise InputError(origin, key, "each key swept or set once", f"also in {seen[key]}")
        seen[key] = origin
