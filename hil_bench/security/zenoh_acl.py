"""Zenoh configurations for a router with mutual TLS and access control, and its clients.

The router (``router.json5``) listens on TLS endpoints only, requires a client certificate
signed by the rig CA (``enable_mtls``) and applies Zenoh 1.x access control with
``default_permission: deny``; subjects are the nodes, recognised by their certificate's
common name (:func:`hil_bench.security.certs.common_name`). The rules come from the DBCs'
senders and receivers (``hil_bench/io/hil_bench.dbc``, the SecOC frames included), so they
follow the frames:

- a node may *put* (ingress to the router) only the keys of the lanes of the frames it sends
  (:data:`hil_bench.io.zenoh_link.LANES`: each lane has one sender) — the plant
  the sensor, period and truth frames, the ECU the brake command and its estimates, the
  monitor nothing but its heartbeat (the plant waits for it before a stop);
- the router delivers (egress *put*) to a node only the frames it receives, and accepts its
  *declare_subscriber* only for them: the ECU cannot see ground truth even if it asks;
- subscriber declarations flow back to the publishers (egress *declare_subscriber* on the
  keys a node sends), so a client's publisher knows it has subscribers.

Every other message, key and unauthenticated session is denied; without a valid certificate
the TLS handshake fails before Zenoh sees the session. The node configurations
(``plant.json5``, ...) are client mode on the router's endpoint with their own certificate.
Field names are those of Zenoh 1.10 (``transport/link/tls/{root_ca_certificate,
listen_certificate, listen_private_key, connect_certificate, connect_private_key,
enable_mtls, verify_name_on_connect}``, ``access_control/{enabled, default_permission, rules,
subjects, policies}``); the tests load every file with ``zenoh.Config.from_file`` and open a
router from it. The files are JSON, which is JSON5. A node's link takes its file as the
``config_file`` setting of the Zenoh link or from ``HIL_BENCH_ZENOH_CONFIG``
(:mod:`hil_bench.io.zenoh_link`).
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from hil_bench.security.certs import SESSIONS, cert_files, common_name

NODES = tuple(s for s in SESSIONS if s != "router")
_DBC_NODES = {"Plant": "plant", "Ecu": "ecu", "Monitor": "monitor"}
DEFAULT_LISTEN = ("tls/127.0.0.1:7447",)
DEFAULT_CONNECT = ("tls/127.0.0.1:7447",)
DEFAULT_KEY_PREFIX = "hil/tudelft"


def frame_routes() -> dict[str, dict[str, set[str]]]:
    """For each node, the frame names it sends and those it receives, from the DBCs."""
    import cantools

    from hil_bench.io.codec import DBC_PATH

    routes = {n: {"sends": set(), "receives": set()} for n in NODES}
    for message in cantools.database.load_file(DBC_PATH).messages:
        for sender in message.senders:
            routes[_DBC_NODES[sender]]["sends"].add(message.name)
        for receiver in {r for s in message.signals for r in s.receivers}:
            routes[_DBC_NODES[receiver]]["receives"].add(message.name)
    return routes


def access_control(key_prefix: str = DEFAULT_KEY_PREFIX) -> dict[str, Any]:
    """The router's ``access_control`` section."""
    from hil_bench.io.zenoh_link import LANE_OF, OBSERVED_LANE

    def lane_keys(frames: set[str]) -> list[str]:
        # frames travel in lanes, one key each (the heartbeats also on their observed lanes);
        # frames no link carries (yet) have no key
        lanes = {LANE_OF[f] for f in frames if f in LANE_OF}
        lanes |= {OBSERVED_LANE[f] for f in frames if f in OBSERVED_LANE}
        return sorted(f"{key_prefix}/{lane}" for lane in lanes)

    rules, policies = [], []
    for node, route in frame_routes().items():
        sends, receives = lane_keys(route["sends"]), lane_keys(route["receives"])
        grants = [
            (f"{node}-put", ["put"], ["ingress"], sends),
            (f"{node}-deliver", ["put"], ["egress"], receives),
            (f"{node}-subscribe", ["declare_subscriber"], ["ingress"], receives),
            (f"{node}-interest", ["declare_subscriber"], ["egress"], sends),
        ]
        ids = []
        for rule_id, messages, flows, keys in grants:
            if keys:
                rules.append(
                    {"id": rule_id, "permission": "allow", "messages": messages, "flows": flows,
                     "key_exprs": keys}
                )  # fmt: skip
                ids.append(rule_id)
        policies.append({"id": f"{node}-policy", "rules": ids, "subjects": [node]})
    subjects = [{"id": node, "cert_common_names": [common_name(node)]} for node in NODES]
    return {
        "enabled": True,
        "default_permission": "deny",
        "rules": rules,
        "subjects": subjects,
        "policies": policies,
    }


def _tls(cert_dir: Path, session: str, *, listen: bool) -> dict[str, Any]:
    files = cert_files(cert_dir, session)
    tls: dict[str, Any] = {
        "root_ca_certificate": str(cert_files(cert_dir, "ca").cert),
        "enable_mtls": True,
        "verify_name_on_connect": True,
        "connect_certificate": str(files.cert),
        "connect_private_key": str(files.key),
    }
    if listen:
        tls |= {"listen_certificate": str(files.cert), "listen_private_key": str(files.key)}
    return tls


def _scouting_off() -> dict[str, Any]:
    return {"multicast": {"enabled": False}, "gossip": {"enabled": False}}


def router_config(
    cert_dir: Path, listen: Sequence[str] = DEFAULT_LISTEN, key_prefix: str = DEFAULT_KEY_PREFIX
) -> dict[str, Any]:
    """The router's configuration: TLS listen endpoints, mTLS, access control."""
    return {
        "mode": "router",
        "listen": {"endpoints": list(listen)},
        "connect": {"endpoints": []},
        "scouting": _scouting_off(),
        "transport": {"link": {"protocols": ["tls"], "tls": _tls(cert_dir, "router", listen=True)}},
        "access_control": access_control(key_prefix),
    }


def node_config(
    cert_dir: Path, node: str, connect: Sequence[str] = DEFAULT_CONNECT
) -> dict[str, Any]:
    """A node's client configuration: the router's endpoints, its own certificate."""
    return {
        "mode": "client",
        "connect": {"endpoints": list(connect)},
        "listen": {"endpoints": []},
        "scouting": _scouting_off(),
        "transport": {"link": {"protocols": ["tls"], "tls": _tls(cert_dir, node, listen=False)}},
    }


def write_configs(
    out: Path,
    cert_dir_in_config: Path,
    listen: Sequence[str] = DEFAULT_LISTEN,
    connect: Sequence[str] = DEFAULT_CONNECT,
    key_prefix: str = DEFAULT_KEY_PREFIX,
) -> dict[str, Path]:
    """Write ``router.json5`` and ``<node>.json5`` into ``out``; the certificate paths in them
    point into ``cert_dir_in_config`` (the folder as the sessions will see it)."""
    configs = {"router": router_config(cert_dir_in_config, listen, key_prefix)}
    configs |= {node: node_config(cert_dir_in_config, node, connect) for node in NODES}
    paths = {}
    for name, config in configs.items():
        paths[name] = out / f"{name}.json5"
        paths[name].write_text(json.dumps(config, indent=2) + "\n")
    return paths
