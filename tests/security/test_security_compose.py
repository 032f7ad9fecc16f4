"""The compose deployment authenticates its brake commands with the provisioned rig key."""

from __future__ import annotations

from pathlib import Path

import yaml

from hil_bench.cli.main import build_parser
from hil_bench.cli.run import scenario_overrides
from hil_bench.scenario.load import load_scenario
from hil_bench.security.keys import KEY_ENV
from hil_bench.security.policy import authenticates

REPO = Path(__file__).resolve().parents[2]


def test_the_compose_nodes_authenticate_with_the_rig_key_secret():
    compose = yaml.safe_load((REPO / "docker-compose.yml").read_text())
    parser = build_parser()
    for name in ("plant", "ecu", "monitor"):
        service = compose["services"][name]
        args = parser.parse_args(service["command"])
        scenario = load_scenario(REPO / args.scenario, scenario_overrides(args))
        assert scenario.security.authenticate is True, name  # explicit, not the default
        assert authenticates(scenario)
        assert service["environment"][KEY_ENV] == "/run/secrets/secoc_key"
        assert "secoc_key" in service["secrets"]
    assert compose["secrets"]["secoc_key"]["file"] == "./secrets/rig.key"


def test_the_default_turns_authentication_on_across_hosts_only():
    loopback = load_scenario(REPO / "scenarios" / "abs_dry_asphalt.yaml", ["transport.kind=zenoh"])
    assert loopback.security.authenticate is None and not authenticates(loopback)
    remote = load_scenario(
        REPO / "scenarios" / "abs_dry_asphalt.yaml",
        ["transport.kind=zenoh", "transport.zenoh.mode=client",
         "transport.zenoh.connect=[tcp/10.1.2.3:7447]"],
    )  # fmt: skip
    assert authenticates(remote)
    can = load_scenario(
        REPO / "scenarios" / "abs_dry_asphalt.yaml",
        ["transport.kind=can", "transport.can.hop_limit=1"],
    )
    assert authenticates(can)  # a multicast TTL above 0 leaves the host
    off = load_scenario(
        REPO / "scenarios" / "abs_dry_asphalt.yaml",
        ["transport.kind=can", "transport.can.hop_limit=1", "security.authenticate=false"],
    )
    assert not authenticates(off)
