"""``hil-bench keygen --out FILE``: a new rig key for the secured brake commands.

The file is created owner-only (0600) and never overwritten; nodes started alone read it
through ``--key-file FILE`` or ``HIL_BENCH_KEY_FILE`` (docs/security.md). ``run`` and ``soak``
need none: they make an ephemeral key per run.
"""

from __future__ import annotations

import argparse
from pathlib import Path

HELP = "make a new rig key for the authenticated brake commands (0600, never overwrites)"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", required=True, type=Path, metavar="FILE", help="key file to create")


def run(args: argparse.Namespace) -> int:
    from hil_bench.security.keys import KEY_ENV, write_key_file

    write_key_file(args.out)
    print(f"wrote {args.out} (0600); use --key-file {args.out} or {KEY_ENV}={args.out}")
    return 0


def add_key_argument(p: argparse.ArgumentParser) -> None:
    """``--key-file`` of the plant and ECU processes."""
    p.add_argument(
        "--key-file",
        type=Path,
        metavar="FILE",
        help="rig key when security.authenticate is on (hil-bench keygen; default: "
        "$HIL_BENCH_KEY_FILE)",
    )


def node_key(args: argparse.Namespace, scenario: object) -> bytes | None:
    """The rig key of a node process when its scenario authenticates, else None.

    An InputError (exit 2) says how to make one when authentication is on and none is found.
    """
    from hil_bench.security.keys import find_key
    from hil_bench.security.policy import authenticates

    if not authenticates(scenario):
        return None
    return find_key(args.key_file)
