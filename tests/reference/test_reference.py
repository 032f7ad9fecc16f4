"""The shipped scenarios reproduce their committed reference results (see reference.py)."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

import reference as ref

REFERENCE = json.loads(ref.SUMMARIES.read_text())


def test_every_shipped_scenario_has_a_reference():
    assert sorted(REFERENCE) == ref.shipped()


@pytest.mark.parametrize("name", ref.shipped())
def test_summary_figures_match_reference(name, tmp_path):
    got = ref.figures(ref.run(name, tmp_path))
    want = REFERENCE[name]
    assert sorted(got) == sorted(want), "the set of pinned figures changed"
    diffs = [
        f"{k}: reference {want[k]!r}, now {got[k]!r}"
        for k in want
        if not ref.close(want[k], got[k])
    ]
    assert not diffs, (
        f"{name} differs from tests/reference (make reference if deliberate):\n" + "\n".join(diffs)
    )


def test_default_stop_trace_matches_reference(tmp_path):
    ref.run(ref.TRACE_SCENARIO, tmp_path)
    got = ref.trace_rows(tmp_path)
    import csv

    with ref.TRACE.open() as f:
        want = list(csv.DictReader(f))
    assert len(got) == len(want)
    assert list(got[0]) == list(want[0]), "trace columns changed"
    for g, w in zip(got, want, strict=True):
        bad = [c for c in w if not ref.close(ref.cell(w[c]), ref.cell(g[c]))]
        assert not bad, (
            f"first difference at t = {w['truth.t_s']} s in {bad}: {[(w[c], g[c]) for c in bad]}"
        )


def test_reference_catches_a_pressure_bug(tmp_path, monkeypatch):
    """A deliberate 0.75x command-pressure bug in the ECU must fail the reference (issue 9)."""
    from dataclasses import replace

    from hil_bench.ecu import ecu as ecu_module
    from hil_bench.messages import COMMAND_RESOLUTION_BAR

    real_step = ecu_module.Ecu.step

    def buggy_step(self, *args, **kwargs):
        command, estimates = real_step(self, *args, **kwargs)
        bar = (
            round(0.75 * command.pressure_cmd_bar / COMMAND_RESOLUTION_BAR) * COMMAND_RESOLUTION_BAR
        )
        return replace(command, pressure_cmd_bar=bar), estimates

    monkeypatch.setattr(ecu_module.Ecu, "step", buggy_step)
    got = ref.figures(ref.run(ref.TRACE_SCENARIO, tmp_path))
    want = REFERENCE[ref.TRACE_SCENARIO]
    assert not ref.close(want["stop.efficiency"], got["stop.efficiency"])
