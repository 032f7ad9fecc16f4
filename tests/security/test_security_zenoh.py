"""Zenoh with mutual TLS and access control: the generated configurations, loaded by Zenoh, a
router opened from them, the legitimate topology through it, and the attacks on it — each
actor a separate process on loopback (run inside scripts/isolated)."""

from __future__ import annotations

import json
import stat
import time
from pathlib import Path

import pytest
import zenoh
from cryptography import x509
from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

from hil_bench.errors import InputError
from hil_bench.io.codec import FrameEncoder, frame_names
from hil_bench.io.heartbeat import Heartbeat
from hil_bench.io.link import ROLES, open_link
from hil_bench.io.zenoh_link import LANE_OF, OBSERVED_LANE, pack_batch
from hil_bench.messages import BrakeCommand
from hil_bench.security.certs import SESSIONS, cert_files, common_name, make_certificates
from hil_bench.security.secured_pdu import SECURED_FRAMES
from hil_bench.security.zenoh_acl import access_control

PREFIX = "hil/tudelft"


def _link(rig, node: str):
    return open_link(
        "zenoh",
        {"mode": "client", "connect": [rig.endpoint], "config_file": str(rig.config(node))},
        role=node,
    )


def _drain(link, wait_s: float) -> list:
    got, end = [], time.monotonic() + wait_s
    while (left := end - time.monotonic()) > 0:
        msg = link.recv(left)
        if msg is not None:
            got.append(msg)
    return got


# -- certificates and configurations ---------------------------------------------------------


def test_each_certificate_is_signed_by_the_rig_ca_and_names_its_session(rig):
    ca = x509.load_pem_x509_certificate(cert_files(rig.cert_dir, "ca").cert.read_bytes())
    for session in SESSIONS:
        files = cert_files(rig.cert_dir, session)
        cert = x509.load_pem_x509_certificate(files.cert.read_bytes())
        cert.verify_directly_issued_by(ca)
        cn = cert.subject.get_attributes_for_oid(NameOID.COMMON_NAME)[0].value
        assert cn == common_name(session)
        san = cert.extensions.get_extension_for_class(x509.SubjectAlternativeName).value
        assert "localhost" in san.get_values_for_type(x509.DNSName)
        assert [str(a) for a in san.get_values_for_type(x509.IPAddress)] == ["127.0.0.1"]
        usage = cert.extensions.get_extension_for_class(x509.ExtendedKeyUsage).value
        assert {ExtendedKeyUsageOID.SERVER_AUTH, ExtendedKeyUsageOID.CLIENT_AUTH} <= set(usage)
        assert stat.S_IMODE(files.key.stat().st_mode) == 0o600


def test_certs_refuses_a_folder_that_has_certificates(rig):
    with pytest.raises(InputError, match=r"ca\.pem"):
        make_certificates(rig.cert_dir)


def test_zenoh_loads_every_configuration_and_opens_a_router_from_it(rig):
    for session in SESSIONS:
        conf = zenoh.Config.from_file(str(rig.config(session)))
        tls = json.loads(conf.get_json("transport/link/tls"))
        assert tls["enable_mtls"] is True
        assert Path(tls["root_ca_certificate"]) == cert_files(rig.cert_dir, "ca").cert
    conf = zenoh.Config.from_file(str(rig.config("router")))
    assert json.loads(conf.get_json("access_control/default_permission")) == "deny"
    assert json.loads(conf.get_json("listen/endpoints")) == [rig.endpoint]
    router = zenoh.open(conf)
    router.close()


def test_a_node_may_put_exactly_the_frames_its_link_role_publishes():
    # the rules come from the DBCs; the link's role table is the independent reference
    acl = access_control(PREFIX)
    rules = {r["id"]: r for r in acl["rules"]}
    extra = {"ecu": {name for _, name in SECURED_FRAMES.values()}}
    for node in ("plant", "ecu", "monitor"):  # the nodes with certificates
        publish, subscribe = ROLES[node]
        sent = frame_names(publish) | extra.get(node, set())
        expected = {f"{PREFIX}/{LANE_OF[n]}" for n in sent if n in LANE_OF}
        expected |= {f"{PREFIX}/{OBSERVED_LANE[n]}" for n in sent if n in OBSERVED_LANE}
        assert set(rules[f"{node}-put"]["key_exprs"]) == expected
        delivered = set(rules[f"{node}-deliver"]["key_exprs"])
        assert {f"{PREFIX}/{LANE_OF[n]}" for n in frame_names(subscribe)} <= delivered
    # the monitor reads the plant's and the ECU's heartbeats on their observed lanes
    monitor_in = set(rules["monitor-deliver"]["key_exprs"])
    assert {f"{PREFIX}/observed/heartbeat/plant", f"{PREFIX}/observed/heartbeat/ecu"} <= monitor_in
    assert f"{PREFIX}/truth" not in rules["ecu-deliver"]["key_exprs"]
    assert set(rules["monitor-put"]["key_exprs"]) == {f"{PREFIX}/heartbeat/monitor"}
    assert {s["id"]: s["cert_common_names"] for s in acl["subjects"]} == {
        n: [common_name(n)] for n in ("plant", "ecu", "monitor")
    }


# -- the topology through the router ---------------------------------------------------------


def test_the_nodes_talk_through_the_tls_router(rig, router):
    with _link(rig, "plant") as plant, _link(rig, "ecu") as ecu, _link(rig, "monitor") as mon:
        time.sleep(0.5)
        plant.send(Heartbeat(node="plant", state=2, step=7))
        ecu.send(BrakeCommand(step=7, pressure_cmd_bar=12.5))
        assert BrakeCommand(step=7, pressure_cmd_bar=12.5) in _drain(plant, 1.0)
        assert Heartbeat(node="plant", state=2, step=7) in _drain(ecu, 0.5)
        got = _drain(mon, 0.5)
        assert BrakeCommand(step=7, pressure_cmd_bar=12.5) in got
        assert Heartbeat(node="plant", state=2, step=7) in got


# -- attacks ---------------------------------------------------------------------------------


def test_a_client_without_a_certificate_is_refused_at_connect(rig, router, run_actor):
    ca = str(cert_files(rig.cert_dir, "ca").cert)
    assert run_actor("rogue", rig.endpoint, ca) == "refused"
    own = cert_files(rig.cert_dir, "monitor")  # the same client with the rig's certificate
    assert run_actor("rogue", rig.endpoint, ca, str(own.cert), str(own.key)) == "connected"


def test_a_client_with_a_certificate_of_another_ca_is_refused(rig, router, run_actor, tmp_path):
    make_certificates(tmp_path)  # a CA of the attacker's own, same names
    ca = str(cert_files(rig.cert_dir, "ca").cert)
    forged = cert_files(tmp_path, "ecu")
    assert run_actor("rogue", rig.endpoint, ca, str(forged.cert), str(forged.key)) == "refused"
    # the rig still works for its own nodes
    with _link(rig, "plant") as plant, _link(rig, "ecu") as ecu:
        time.sleep(0.5)
        ecu.send(BrakeCommand(step=1, pressure_cmd_bar=3.0))
        assert BrakeCommand(step=1, pressure_cmd_bar=3.0) in _drain(plant, 1.0)


@pytest.mark.parametrize("intruder", ["plant", "monitor"])
def test_a_valid_certificate_cannot_put_a_brake_command_it_does_not_own(
    rig, router, run_actor, intruder
):
    forged = FrameEncoder().encode(BrakeCommand(step=3, pressure_cmd_bar=150.0))[0]
    with _link(rig, "plant") as plant, _link(rig, "ecu") as ecu:
        time.sleep(0.5)
        sent = run_actor(
            "put", str(rig.config(intruder)), f"{PREFIX}/command", pack_batch([forged]).hex(), "20"
        )
        assert sent == "sent 20"
        assert _drain(plant, 0.5) == []  # dropped by the router
        assert plant.stats.received == 0
        ecu.send(BrakeCommand(step=4, pressure_cmd_bar=5.0))  # the ECU still may
        assert _drain(plant, 1.0) == [BrakeCommand(step=4, pressure_cmd_bar=5.0)]


def test_truth_reaches_the_monitor_and_never_the_ecu(rig, router, run_actor):
    got: dict[str, list[bytes]] = {"ecu": [], "monitor": []}
    sessions = {n: zenoh.open(zenoh.Config.from_file(str(rig.config(n)))) for n in got}
    try:
        subs = [
            s.declare_subscriber(
                f"{PREFIX}/truth", lambda x, n=n: got[n].append(x.payload.to_bytes())
            )
            for n, s in sessions.items()
        ]
        time.sleep(0.5)
        assert (
            run_actor("put", str(rig.config("plant")), f"{PREFIX}/truth", "00" * 64, "5")
            == "sent 5"
        )
        time.sleep(0.3)
        assert len(got["monitor"]) == 5 and got["ecu"] == []
        for sub in subs:
            sub.undeclare()
    finally:
        for s in sessions.values():
            s.close()


def test_a_node_takes_its_configuration_from_the_environment(rig, router, monkeypatch):
    from hil_bench.io.zenoh_link import CONFIG_ENV

    client = {"mode": "client", "connect": [rig.endpoint]}
    with _link(rig, "plant") as plant:
        monkeypatch.setenv(CONFIG_ENV, str(rig.config("ecu")))
        with open_link("zenoh", client, role="ecu") as ecu:
            time.sleep(0.5)
            ecu.send(BrakeCommand(step=2, pressure_cmd_bar=4.0))
            assert _drain(plant, 1.0) == [BrakeCommand(step=2, pressure_cmd_bar=4.0)]
        monkeypatch.setenv(CONFIG_ENV, str(rig.cert_dir / "none.json5"))
        with pytest.raises(InputError, match=r"none\.json5"):
            open_link("zenoh", client, role="ecu")


def test_certs_wants_tls_endpoints(tmp_path, capsys):
    from hil_bench.cli.main import main

    assert main(["certs", "--out", str(tmp_path), "--listen", "tcp/0.0.0.0:7447"]) == 2
    assert "a TLS endpoint" in capsys.readouterr().err
    assert not (tmp_path / "ca.pem").exists()
