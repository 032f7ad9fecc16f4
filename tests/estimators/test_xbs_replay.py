"""The observers' replay on the ECU's recorded inputs (hil_bench.bench.xbs_replay): with no
overrides it reproduces the ECU's estimates bit for bit and the summary's XBS RMSE; an override
changes the adaptive observer only."""

from __future__ import annotations

from pathlib import Path

import pytest

from hil_bench.bench import xbs_replay
from hil_bench.runner.run import run_scenario
from hil_bench.scenario.load import load_scenario

SCENARIO = Path(__file__).resolve().parents[2] / "scenarios" / "abs_dry_asphalt.yaml"


@pytest.fixture(scope="module")
def recording() -> xbs_replay.Recording:
    return xbs_replay.record(SCENARIO)


def test_replay_gives_the_ecus_estimates_and_the_summarys_rmse(recording, tmp_path) -> None:
    scored = xbs_replay.score(recording, xbs_replay.observers_for(SCENARIO, []))
    summary = run_scenario(load_scenario(SCENARIO, []), tmp_path / "run", show_progress=False)
    for name in xbs_replay.OBSERVERS:
        assert scored[name]["same_as_ecu"], name
        # the monitor scores ecu.csv against truth.csv: an independent path to the same figure
        expected = summary["estimation"]["xbs_rmse"][name]
        assert scored[name]["rmse"] == pytest.approx(expected, rel=1e-12), name
    assert recording.window.sum() > 1000  # the stop's XBS window, not an empty mask
    assert 0.0 < scored["switched_adaptive"]["worst_bin_share"] <= 1.0


def test_an_override_changes_only_the_adaptive_observer(recording) -> None:
    observers = xbs_replay.observers_for(SCENARIO, ["gamma_cc_s3_per_m2=1e3"])
    assert observers["switched_adaptive"].params.gamma_cc_s3_per_m2 == 1e3
    scored = xbs_replay.score(recording, observers)
    assert not scored["switched_adaptive"]["same_as_ecu"]
    assert scored["augmented_state"]["same_as_ecu"]
    with pytest.raises(ValueError, match="KEY=VALUE"):
        xbs_replay.observers_for(SCENARIO, ["gamma_cc_s3_per_m2"])
