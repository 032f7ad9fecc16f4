"""Per-node accounting: ``summary.json.transport.by_node`` and top-level counts that mean the
same on every link (docs/links.md, "Frame accounting in summary.json").

A stop with corrupted frames in both directions (frame_corrupt, 2 %, 0.2–0.5 s), run inproc
(through in-memory links) and in lockstep over Zenoh and CAN. References independent of the
receivers' counters: what the senders say they sent (their ``sent_by_frame``) and what the
fault injectors say they corrupted. The stop runs on past the fault window, so every loss is
followed by a good frame and shows in the alive counters.
"""

from __future__ import annotations

import json

import pytest

from hil_bench.cli.main import main
from hil_bench.io.frame import COMMAND_FRAMES, SENSOR_FRAMES

pytestmark = pytest.mark.network

FAULTS = "faults=[{kind: frame_corrupt, start_s: 0.2, end_s: 0.5, probability: 0.02}]"
SHORT = ["--set", "duration_s=0.7", "--set", FAULTS, "--quiet", "--isolate"]
TOP = ("sent", "received", "lost", "corrupt", "duplicates", "reordered")


@pytest.fixture(scope="module")
def inproc(tmp_path_factory, scenarios_dir):
    out = tmp_path_factory.mktemp("by_node") / "inproc"
    main(["run", str(scenarios_dir / "abs_dry_asphalt.yaml"), "--out", str(out), *SHORT])
    return json.loads((out / "summary.json").read_text())


def _check_nodes(transport: dict) -> None:
    by_node = transport["by_node"]
    plant, ecu = by_node["plant"], by_node["ecu"]
    for name, node in by_node.items():
        if node is None:
            continue
        assert node["expected"] == node["received"] + node["lost"], name
        for frame, c in node["by_frame"].items():
            assert c["expected"] == c["received"] + c["lost"], (name, frame)
        assert sum(c["received"] for c in node["by_frame"].values()) == node["received"]
    # what each receiver expected is what its sender sent (independent of the receiver)
    for frame in SENSOR_FRAMES:
        sent = plant["sent_by_frame"].get(frame, 0)
        assert ecu["by_frame"].get(frame, {}).get("expected", 0) == sent, frame
    for frame in COMMAND_FRAMES:  # BrakeCommandMac only with security.authenticate
        sent = ecu["sent_by_frame"].get(frame, 0)
        assert plant["by_frame"].get(frame, {}).get("expected", 0) == sent, frame
    injected = transport["injected"]
    assert injected["sensors"]["corrupted"] > 0 and injected["commands"]["corrupted"] > 0
    assert ecu["corrupt"] == injected["sensors"]["corrupted"]
    assert plant["corrupt"] == injected["commands"]["corrupted"]
    # the top level: the control path, each frame counted once, at its one receiver
    control = (*SENSOR_FRAMES, *COMMAND_FRAMES)
    assert transport["sent"] == sum(
        n["sent_by_frame"].get(f, 0) for n in (plant, ecu) for f in control
    )
    assert transport["corrupt"] == plant["corrupt"] + ecu["corrupt"]
    assert transport["lost"] == transport["sent"] - transport["received"]


def test_inproc_counts_each_node(inproc):
    _check_nodes(inproc["transport"])
    assert inproc["transport"]["by_node"]["monitor"] is None  # in process: no link of its own


@pytest.mark.parametrize("transport", ["zenoh", pytest.param("can", marks=pytest.mark.multicast)])
def test_links_count_as_inproc_does(transport, inproc, tmp_path, scenarios_dir):
    out = tmp_path / transport
    main(["run", str(scenarios_dir / "abs_dry_asphalt.yaml"), "--transport", transport,
          "--mode", "lockstep", "--out", str(out), *SHORT])  # fmt: skip
    got = json.loads((out / "summary.json").read_text())["transport"]
    _check_nodes(got)
    # the same meaning on every link: lockstep is deterministic, so the very same numbers
    assert {k: got[k] for k in TOP} == {k: inproc["transport"][k] for k in TOP}
    monitor = got["by_node"]["monitor"]  # the live observer: truth, estimates, heartbeats
    assert monitor["by_frame"]["TruthA"]["expected"] > 0
    assert not set(monitor["by_frame"]) & set(SENSOR_FRAMES)
