"""Building blocks of the scenario schema: strict scalars, sections, point lists, errors.

Scalars are strict (pydantic ``Strict``): a string is never silently read as a number, a
float is never truncated to an integer, ``true`` is not a number. An integer is accepted
where a number is expected. Infinite and NaN values are rejected everywhere.

A validator that finds a problem raises :func:`invalid`, which carries the expected and the
found text and, in ``at``, the key path below the validated value; :mod:`.validation` turns
it into one :class:`~hil_bench.errors.InputError`.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Annotated, Any

from pydantic import AfterValidator, BaseModel, BeforeValidator, ConfigDict, Strict, model_validator
from pydantic_core import PydanticCustomError

#: A number (an integer is accepted); never a string or a boolean.
Float = Annotated[float, Strict()]
#: An integer; never a float, a string or a boolean.
Int = Annotated[int, Strict()]
#: A string; never a number.
Str = Annotated[str, Strict()]
#: ``true`` or ``false``.
Bool = Annotated[bool, Strict()]

#: pydantic error type of the errors raised through :func:`invalid`.
INVALID = "hil_input"


def show(value: Any, limit: int = 60) -> str:
    """A value as the user wrote it, shortened: strings quoted, ``None`` as ``null``."""
    if value is None:
        text = "null"
    elif isinstance(value, bool):
        text = "true" if value else "false"
    else:
        text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def kind_of(value: Any) -> str:
    """The YAML kind of a value, for messages ("a string", "a list", ...)."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, int):
        return "an integer"
    if isinstance(value, float):
        return "a number"
    if isinstance(value, str):
        return "a string"
    if isinstance(value, (list, tuple)):
        return "a list"
    if isinstance(value, dict):
        return "a mapping"
    return type(value).__name__


def shown_with_kind(value: Any) -> str:
    """``'12 bar' (a string)``: the value and its kind, for wrong-type messages."""
    return "null" if value is None else f"{show(value)} ({kind_of(value)})"


def number(value: Any) -> str:
    """A bound for messages: ``0`` rather than ``0.0``, ``1e-06`` as is."""
    return f"{value:g}" if isinstance(value, float) else str(value)


def plain(value: Any) -> Any:
    """A deep copy of nested mappings and sequences as dicts and lists (YAML's own shapes)."""
    if isinstance(value, Mapping):
        return {k: plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    return value


def invalid(expected: str, found: str, at: Sequence[str | int] = ()) -> PydanticCustomError:
    """An error naming what was expected and found; ``at`` is the key path below the value."""
    return PydanticCustomError(
        INVALID,
        "expected {expected}, found {found}",
        {"expected": expected, "found": found, "at": tuple(at)},
    )


def one_of(names: Sequence[str]) -> str:
    """``one of a, b, c`` (the valid names, in their order)."""
    return "one of " + ", ".join(names)


class Section(BaseModel):
    """A mapping of the scenario file: unknown keys are errors that list the valid keys."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    @model_validator(mode="before")
    @classmethod
    def _known_keys(cls, data: Any) -> Any:
        if isinstance(data, dict):
            valid = list(cls.model_fields)
            for key in data:
                if key not in cls.model_fields:
                    raise invalid(
                        f"one of the keys {', '.join(valid)}", f"unknown key {show(key)}", at=(key,)
                    )
        return data


def point_shape(*names: str) -> Callable[[Any], Any]:
    """Before-validator: every item of a list is a point, a list of ``len(names)`` values."""
    shape = "[" + ", ".join(names) + "]"

    def check(value: Any) -> Any:
        if isinstance(value, list):
            for i, item in enumerate(value):
                if not isinstance(item, list) or len(item) != len(names):
                    raise invalid(f"a point {shape}", shown_with_kind(item), at=(i,))
        return value

    return check


def _increasing_times(
    value_name: str, value_min: float | None, value_max: float | None, t_max: float | None
) -> Callable[[list[tuple[float, float]]], list[tuple[float, float]]]:
    """After-validator: times in [0, t_max], strictly increasing; values in [min, max]."""

    def check(points: list[tuple[float, float]]) -> list[tuple[float, float]]:
        for i, (t, v) in enumerate(points):
            if t < 0 or (t_max is not None and t > t_max):
                bound = "≥ 0 s" if t_max is None else f"in [0, {number(t_max)}] s"
                raise invalid(f"a time {bound}", show(t), at=(i, 0))
            if i > 0 and t <= points[i - 1][0]:
                raise invalid(
                    f"a time > {number(points[i - 1][0])} s (times strictly increasing)",
                    show(t),
                    at=(i, 0),
                )
            if value_min is not None and v < value_min:
                raise invalid(f"{value_name} ≥ {number(value_min)}", show(v), at=(i, 1))
            if value_max is not None and v > value_max:
                raise invalid(f"{value_name} ≤ {number(value_max)}", show(v), at=(i, 1))
        return points

    return check


def time_series(
    value_name: str,
    value_min: float | None = None,
    value_max: float | None = None,
    t_max: float | None = None,
) -> Any:
    """Type of a list of ``[t_s, value]`` points, at least one, times strictly increasing."""
    return Annotated[
        list[tuple[Float, Float]],
        BeforeValidator(point_shape("t_s", value_name)),
        AfterValidator(_non_empty),
        AfterValidator(_increasing_times(value_name, value_min, value_max, t_max)),
    ]


def _non_empty(points: list[Any]) -> list[Any]:
    if not points:
        raise invalid("at least one point", "an empty list")
    return points
