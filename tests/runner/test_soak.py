"""The short soak stage of ``make test``: about a minute of realtime ABS stops per link.

Each soak kills the ECU halfway (SIGKILL) and starts a new one, which must join the stop in
progress; the report must account for every control-path frame, show no crash, and bounded
memory. ``make soak`` runs the long version (10 minutes per link).
"""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET

import pytest

from hil_bench.cli.main import main
from hil_bench.runner.soak import soak_checks

pytestmark = [pytest.mark.network, pytest.mark.soak]

DURATION_S = 55


@pytest.mark.parametrize("transport", ["zenoh", pytest.param("can", marks=pytest.mark.multicast)])
def test_short_soak(transport, tmp_path, scenarios_dir, capsys):
    out = tmp_path / f"soak-{transport}"
    code = main(
        [
            "soak",
            "--duration",
            str(DURATION_S),
            "--transport",
            transport,
            "--out",
            str(out),
            "--scenarios",
            str(scenarios_dir),
            "--isolate",
        ]
    )
    print(capsys.readouterr().out)  # the report, kept in the test log
    report = json.loads((out / "soak.json").read_text())
    assert report["crashes"] == 0
    assert report["processes"]["ecu"]["restarts"] == 1
    # a stop before the restart, the one the new ECU joins, one after (how many fit in the
    # duration is a timing figure: `make soak` and docs/results/soak.md)
    assert report["stops_run"] >= 3
    assert report["unaccounted_frames"] == 0 and report["stops_accounted"] >= 1
    assert report["frames"]["corrupt"] == 0
    # A minute cannot tell a slow leak from a high-water mark: this bound catches gross leaks
    # (> 0.7 MB/s); the soak's own check (20 MB, `make soak`, docs/results/soak.md) is the
    # leak criterion. Measured here: the Zenoh monitor grows 14-26 MB from the end of the first
    # road cycle to 55 s (an open item of issue 10), the CAN monitor less.
    for proc in report["processes"].values():
        assert proc["rss_growth_mb"] is not None and proc["rss_growth_mb"] < 40
        assert proc["fds_last"] <= proc["fds_first"] + 8
    # every stop beside the same resolved scenario and seed in fast mode: the realtime penalty
    for stop in report["stops"]:
        assert "efficiency_fast" in stop  # None where the stop does not end in time
        if stop["efficiency"] is not None and stop["efficiency_fast"] is not None:
            assert stop["efficiency_penalty"] == stop["efficiency_fast"] - stop["efficiency"]
    assert report["efficiency_penalty"]["stops"] >= 1
    # the stop the new ECU joined still ends (watchdog, then regulation again)
    restarted = [s for s in report["stops"] if s["restart"]]
    assert restarted and all(s["wheel_lock_s"] is not None for s in restarted)
    suite = ET.parse(out / "junit.xml").getroot().find("testsuite")
    assert int(suite.get("tests")) == report["stops_run"] + 3
    assert code == (0 if all(c["passed"] for c in soak_checks(report)) else 1)
