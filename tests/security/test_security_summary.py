"""``summary.json.security``: an inproc run says its commands were not authenticated."""

from __future__ import annotations

import json

from hil_bench.cli.main import main
from hil_bench.security.report import Rejection, SecurityCounts


def test_an_inproc_run_reports_unauthenticated_commands(tmp_path, scenarios_dir):
    out = tmp_path / "dry"
    main(["run", str(scenarios_dir / "abs_dry_asphalt.yaml"), "--out", str(out), "--quiet"])
    summary = json.loads((out / "summary.json").read_text())
    assert summary["security"] == {
        "commands_authenticated": False,
        "rejected": {"mac": 0, "freshness": 0, "unauthorised": 0},
        "first_rejected_s": None,
    }


def test_the_counts_keep_the_first_attempts_with_their_times():
    counts = SecurityCounts(max_attempts=2)
    for t_s, reason in ((0.5, Rejection.MAC), (0.7, Rejection.FRESHNESS), (0.9, Rejection.MAC)):
        counts.reject(t_s, "BrakeCommand", reason)
    assert counts.as_summary() == {
        "commands_authenticated": True,
        "rejected": {"mac": 2, "freshness": 1, "unauthorised": 0},
        "first_rejected_s": 0.5,
    }
    assert [a.t_s for a in counts.attempts] == [0.5, 0.7]
