"""A separate process on the Zenoh side of the attack tests: the router, or an attacker.

``python zenoh_actor.py router CONFIG``: a Zenoh session in router mode from CONFIG (in place
of ``zenohd``); prints ``ready`` and runs until stdin closes.
``python zenoh_actor.py rogue ENDPOINT CA [CERT KEY]``: a client that trusts the rig CA and
presents CERT/KEY if given (none, or one of another CA); prints ``refused`` or ``connected``.
``python zenoh_actor.py put CONFIG KEY HEX N``: a client from a node configuration (a valid
certificate) that puts the payload HEX on KEY N times; prints ``sent N``.
``python zenoh_actor.py flood CONFIG KEY HEX``: the same, a put every millisecond until stdin
closes; prints ``sent N``.
"""

from __future__ import annotations

import json
import select
import sys
import time

import zenoh


def _router(config: str) -> None:
    session = zenoh.open(zenoh.Config.from_file(config))
    print("ready", flush=True)
    sys.stdin.read()
    session.close()


def _rogue(endpoint: str, ca: str, cert: str | None, key: str | None) -> None:
    conf = zenoh.Config()
    conf.insert_json5("mode", '"client"')
    conf.insert_json5("connect/endpoints", json.dumps([endpoint]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("transport/link/tls/root_ca_certificate", json.dumps(ca))
    if cert and key:
        conf.insert_json5("transport/link/tls/connect_certificate", json.dumps(cert))
        conf.insert_json5("transport/link/tls/connect_private_key", json.dumps(key))
        conf.insert_json5("transport/link/tls/enable_mtls", "true")
    try:
        session = zenoh.open(conf)
    except zenoh.ZError:
        print("refused", flush=True)
        return
    print("connected", flush=True)
    session.close()


def _put(config: str, key: str, payload_hex: str, n: int) -> None:
    session = zenoh.open(zenoh.Config.from_file(config))
    publisher = session.declare_publisher(key, congestion_control=zenoh.CongestionControl.BLOCK)
    time.sleep(0.3)  # let the router learn the session
    for _ in range(n):
        publisher.put(bytes.fromhex(payload_hex))
        time.sleep(0.002)
    time.sleep(0.3)
    print(f"sent {n}", flush=True)
    publisher.undeclare()
    session.close()


def _flood(config: str, key: str, payload_hex: str) -> None:
    session = zenoh.open(zenoh.Config.from_file(config))
    publisher = session.declare_publisher(key, congestion_control=zenoh.CongestionControl.DROP)
    payload, n = bytes.fromhex(payload_hex), 0
    print("flooding", flush=True)
    while not select.select([sys.stdin], [], [], 0.001)[0]:
        publisher.put(payload)
        n += 1
    print(f"sent {n}", flush=True)
    publisher.undeclare()
    session.close()


if __name__ == "__main__":
    what, *args = sys.argv[1:]
    if what == "router":
        _router(args[0])
    elif what == "rogue":
        _rogue(args[0], args[1], *(args[2:4] if len(args) >= 4 else (None, None)))
    elif what == "put":
        _put(args[0], args[1], args[2], int(args[3]))
    elif what == "flood":
        _flood(args[0], args[1], args[2])
    else:
        raise SystemExit(f"unknown actor {what}")
