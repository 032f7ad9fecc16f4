"""``hil-bench certs --out DIR``: certificates and Zenoh configurations for mutual TLS.

Writes the rig CA, a certificate per session (router, plant, ECU, monitor; their common
names are what the router's access control matches), ``router.json5`` (TLS listen, mTLS,
access control) and ``plant.json5``, ``ecu.json5``, ``monitor.json5`` (client mode on the
router). See docs/security.md and docs/deployment.md.
"""

from __future__ import annotations

import argparse
from pathlib import Path

HELP = "make a CA, node certificates and Zenoh mTLS/access-control configs (router + nodes)"


def add_arguments(p: argparse.ArgumentParser) -> None:
    from hil_bench.security.certs import DEFAULT_DAYS, DEFAULT_HOSTS
    from hil_bench.security.zenoh_acl import DEFAULT_CONNECT, DEFAULT_KEY_PREFIX, DEFAULT_LISTEN

    p.add_argument("--out", required=True, type=Path, metavar="DIR", help="folder to write")
    p.add_argument(
        "--host", action="append", metavar="NAME",
        help="host name or address in every certificate (repeat; default "
        f"{', '.join(DEFAULT_HOSTS)})",
    )  # fmt: skip
    p.add_argument("--days", type=int, default=DEFAULT_DAYS, help="validity in days")
    p.add_argument(
        "--listen", action="append", metavar="ENDPOINT",
        help=f"router TLS endpoint (repeat; default {DEFAULT_LISTEN[0]})",
    )  # fmt: skip
    p.add_argument(
        "--connect", action="append", metavar="ENDPOINT",
        help=f"router endpoint the nodes dial (repeat; default {DEFAULT_CONNECT[0]})",
    )  # fmt: skip
    p.add_argument("--key-prefix", default=DEFAULT_KEY_PREFIX, help="the scenario's key_prefix")
    p.add_argument(
        "--mounted-at", type=Path, metavar="DIR",
        help="where the sessions will see the folder (e.g. /certs in a container); "
        "default: the folder's absolute path",
    )  # fmt: skip


def run(args: argparse.Namespace) -> int:
    from hil_bench.cli._paths import check_output_folder
    from hil_bench.errors import InputError
    from hil_bench.security.certs import DEFAULT_HOSTS, make_certificates
    from hil_bench.security.zenoh_acl import DEFAULT_CONNECT, DEFAULT_LISTEN, write_configs

    for option, endpoints in (("--listen", args.listen), ("--connect", args.connect)):
        for endpoint in endpoints or ():
            if not endpoint.startswith("tls/"):
                raise InputError(option, "", "a TLS endpoint tls/HOST:PORT", endpoint)
    check_output_folder(args.out, what="a folder for the certificates")
    make_certificates(args.out, tuple(args.host or DEFAULT_HOSTS), args.days)
    configs = write_configs(
        args.out,
        args.mounted_at or args.out.resolve(),
        tuple(args.listen or DEFAULT_LISTEN),
        tuple(args.connect or DEFAULT_CONNECT),
        args.key_prefix,
    )
    print(
        f"wrote the CA, the certificates of {', '.join(configs)} and "
        f"{', '.join(p.name for p in configs.values())} to {args.out}"
    )
    return 0
