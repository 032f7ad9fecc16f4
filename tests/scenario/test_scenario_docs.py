"""``docs/scenarios.md`` is generated from the schema and lists every key, fault and check."""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

from hil_bench.scenario.docs import UNIT_SUFFIXES, render, unit_of
from hil_bench.scenario.faults import FAULT_KINDS, Fault
from hil_bench.scenario.load import scenario_from_dict
from hil_bench.scenario.schema import CHECKS

REPO = Path(__file__).resolve().parents[2]
DOC = REPO / "docs" / "scenarios.md"


def test_committed_doc_is_the_generated_one() -> None:
    assert DOC.read_text(encoding="utf-8") == render(REPO / "scenarios"), (
        "docs/scenarios.md is stale: run `python -m hil_bench.scenario.docs > docs/scenarios.md`"
    )


def _paths(value: Any, prefix: str = "") -> list[str]:
    """Dotted key paths of every key in a resolved scenario (list items as ``[]``)."""
    out = []
    if isinstance(value, dict):
        for key, item in value.items():
            path = f"{prefix}.{key}" if prefix else key
            out.append(path)
            out += _paths(item, path)
    elif isinstance(value, list) and value and isinstance(value[0], dict):
        out += _paths(value[0], f"{prefix}[]")
    return out


def test_doc_names_every_key_of_a_resolved_scenario() -> None:
    scenario = scenario_from_dict(
        {
            "name": "every_key",
            "duration_s": 3.0,
            "road": {
                "burckhardt": {"c1": 1.0, "c2": 20.0, "c3": 0.3},
                "changes": [{"at_s": 1.0, "burckhardt": {"c1": 0.5, "c2": 30.0, "c3": 0.2}}],
            },
            "controller": {"type": "pressure_profile", "profile_bar": [[0.2, 10.0]]},
        }
    )
    text = DOC.read_text(encoding="utf-8")
    keys = [
        p
        for p in _paths(scenario.to_dict())
        if not p.startswith(
            ("faults", "checks.", "controller.params.", "ecu.wheel_speed.", "ecu.xbs_observer.")
        )
    ]
    assert len(keys) > 60
    missing = [k for k in keys if f"| `{k}` |" not in text]
    assert missing == []


def test_doc_lists_every_fault_kind_with_its_parameters_and_every_check() -> None:
    text = DOC.read_text(encoding="utf-8")
    common = set(Fault.model_fields)
    for kind, model in FAULT_KINDS.items():
        row = next(line for line in text.splitlines() if line.startswith(f"| `{kind}` |"))
        for name in set(model.model_fields) - common:
            assert f"`{name}` (" in row, (kind, name)
    for name in CHECKS:
        assert f"| `{name}` |" in text


def test_every_numeric_key_has_a_unit_or_is_dimensionless_by_name() -> None:
    """A number without a unit suffix must be one of the known dimensionless quantities."""
    dimensionless = {
        "seed",
        "teeth",
        "c1",
        "c2",
        "c3",
        "probability",
        "tooth",
        "edges",
        "burst_frames",
        "hop_limit",
        "port",
        "priority",  # a SCHED_FIFO level, 0-99
    }
    text = DOC.read_text(encoding="utf-8")
    rows = re.findall(
        r"^\| `([\w.\[\]]+)` \| (number|integer)[^|]*\| ([^|]+) \|", text, flags=re.MULTILINE
    )
    assert rows
    for key, _, unit in rows:
        if unit.strip() == "—":
            assert key.rsplit(".", 1)[-1] in dimensionless, key


def test_unit_suffixes() -> None:
    assert unit_of("max_rate_bar_per_s") == "bar/s"
    assert unit_of("gain_nm_per_bar") == "N m/bar"
    assert unit_of("vertical_load_n") == "N"
    assert unit_of("inertia_kgm2") == "kg m²"
    assert unit_of("profile_mps") == "m/s"
    assert unit_of("teeth") == "—"
    assert [s for s, _ in UNIT_SUFFIXES] == sorted(
        (s for s, _ in UNIT_SUFFIXES), key=len, reverse=True
    )
