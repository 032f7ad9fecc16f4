"""The short soak stage of ``make test``: 20 s of realtime ABS stops per link.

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

pytestmark = [pytest.mark.network, pytest.mark.soak, pytest.mark.serial]

DURATION_S = 20  #: the restart at 10 s: stops before it, the one it hits, and after it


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
    # Half a minute cannot tell a slow leak from a high-water mark: this bound catches gross
    # leaks (> 2 MB/s after the first road cycle); the soak's own check (20 MB, `make soak`,
    # docs/results/soak.md) is the leak criterion. Measured: on a quiet machine the Zenoh
    # monitor grew 14-26 MB from the end of the first road cycle to 55 s (open, issue 10); in 20
    # 55 s soaks at load 9-18 at most 0.5 MB.
    for proc in report["processes"].values():
        assert proc["rss_growth_mb"] is not None and proc["rss_growth_mb"] < 40
        times = [t for t, _ in proc["rss_trace_mb"]]  # where it grew: one sample per 5 s
        assert len(times) >= DURATION_S // 5 - 1 and times == sorted(times)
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
