"""docker-compose.yml against the compose specification, and its commands against the CLI."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import yaml

from hil_bench.cli.main import build_parser

REPO = Path(__file__).resolve().parents[1]


def test_compose_file_matches_the_compose_spec():
    checker = Path(sys.executable).with_name("check-jsonschema")
    result = subprocess.run(
        [str(checker), "--builtin-schema", "vendor.compose-spec", str(REPO / "docker-compose.yml")],
        capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert result.returncode == 0, result.stdout + result.stderr


def test_every_node_service_is_a_valid_command_on_a_valid_scenario():
    compose = yaml.safe_load((REPO / "docker-compose.yml").read_text())
    parser = build_parser()
    nodes = {
        name: s
        for name, s in compose["services"].items()
        if "command" in s and name != "zenoh-router"
    }
    assert set(nodes) == {"plant", "ecu", "monitor"}
    from hil_bench.cli.run import scenario_overrides
    from hil_bench.scenario.load import load_scenario

    for service in nodes.values():
        args = parser.parse_args(service["command"])
        scenario = load_scenario(REPO / args.scenario, scenario_overrides(args))
        assert scenario.transport.kind == "zenoh" and scenario.transport.zenoh.mode == "client"
    assert compose["services"]["zenoh-router"]["image"].startswith("eclipse/zenoh")


#: The certificate command of docs/deployment.md and the compose file's header, for compose.
COMPOSE_CERTS = [
    "certs", "--out", "certs", "--mounted-at", "/certs", "--host", "zenoh-router",
    "--host", "localhost", "--host", "127.0.0.1", "--listen", "tls/0.0.0.0:7447",
    "--connect", "tls/zenoh-router:7447",
]  # fmt: skip


def _mounts(service: dict) -> dict[str, str]:
    """container path -> host path of a service's read-only bind mounts."""
    mounts = {}
    for volume in service.get("volumes", []):
        host, container, *mode = volume.split(":")
        if mode == ["ro"]:
            mounts[container] = host
    return mounts


def _tls_files(config: dict) -> set[str]:
    tls = config["transport"]["link"]["tls"]
    return {v for k, v in tls.items() if k.endswith(("_certificate", "_private_key")) and v}


def test_the_documented_certs_command_is_in_the_docs_and_the_compose_file():
    line = "hil-bench " + " ".join(COMPOSE_CERTS)
    flat = " ".join((REPO / "docs" / "deployment.md").read_text().replace("\\\n", " ").split())
    assert line in flat
    header = " ".join(
        ln.lstrip("# ").rstrip("\\")
        for ln in (REPO / "docker-compose.yml").read_text().splitlines()
        if ln.startswith("#")
    )
    assert line in " ".join(header.split())


def test_each_service_mounts_exactly_its_own_certificates_and_zenoh_loads_its_config(tmp_path):
    import json

    import zenoh

    from hil_bench.cli.main import main

    assert main([*COMPOSE_CERTS[:2], str(tmp_path / "certs"), *COMPOSE_CERTS[3:]]) == 0
    compose = yaml.safe_load((REPO / "docker-compose.yml").read_text())
    services = compose["services"]
    router = services["zenoh-router"]
    config_of = {"zenoh-router": router["command"][router["command"].index("-c") + 1]}
    for name in ("plant", "ecu", "monitor"):
        config_of[name] = services[name]["environment"]["HIL_BENCH_ZENOH_CONFIG"]
    private_keys = {}
    for name, container_path in config_of.items():
        mounts = _mounts(services[name])
        host_path = mounts[container_path]
        assert host_path == f"./certs/{Path(container_path).name}"
        local = tmp_path / host_path
        zenoh.Config.from_file(str(local))  # Zenoh 1.10 accepts it
        config = json.loads(local.read_text())
        files = _tls_files(config) | {config["transport"]["link"]["tls"]["root_ca_certificate"]}
        assert files <= set(mounts), f"{name} does not mount {files - set(mounts)}"
        assert all((tmp_path / mounts[f]).exists() for f in files)
        private_keys[name] = {f for f in files if f.endswith("-key.pem")}
        assert {m for m in mounts if m.endswith("-key.pem")} == private_keys[name]
    assert len({k for keys in private_keys.values() for k in keys}) == 4  # one key each
    for name in ("plant", "ecu", "monitor"):
        command = services[name]["command"]
        node = json.loads((tmp_path / "certs" / f"{name}.json5").read_text())
        assert f"transport.zenoh.connect=[{node['connect']['endpoints'][0]}]" in command
        assert services[name]["environment"]["HIL_BENCH_KEY_FILE"] == "/run/secrets/secoc_key"
    routed = json.loads((tmp_path / "certs" / "router.json5").read_text())
    assert routed["access_control"]["enabled"] and routed["transport"]["link"]["tls"]["enable_mtls"]
    port = routed["listen"]["endpoints"][0].rsplit(":", 1)[1]
    assert router["ports"] == [f"127.0.0.1:{port}:{port}"]
