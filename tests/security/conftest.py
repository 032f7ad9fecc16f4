"""Fixtures of the security tests: nothing left open (as in tests/io), certificates, a router."""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest

from hil_bench.io.ports import free_port
from hil_bench.security.certs import make_certificates
from hil_bench.security.zenoh_acl import write_configs

ACTOR = Path(__file__).with_name("zenoh_actor.py")


@pytest.fixture(autouse=True)
def _nothing_left_open(nothing_left_open):
    """Every test here: no link or thread left behind (tests/conftest.py)."""
    yield


@dataclass(frozen=True)
class Rig:
    """Certificates and Zenoh configurations of one test topology on a free loopback port."""

    cert_dir: Path
    endpoint: str

    def config(self, session: str) -> Path:
        return self.cert_dir / f"{session}.json5"


@pytest.fixture(scope="module")
def rig(tmp_path_factory: pytest.TempPathFactory) -> Rig:
    cert_dir = tmp_path_factory.mktemp("certs")
    endpoint = f"tls/127.0.0.1:{free_port('tcp')}"
    make_certificates(cert_dir)
    write_configs(cert_dir, cert_dir, listen=(endpoint,), connect=(endpoint,))
    return Rig(cert_dir, endpoint)


def actor(*args: str) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [sys.executable, str(ACTOR), *args],
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip


def _run_actor(*args: str, timeout_s: float = 30.0) -> str:
    p = actor(*args)
    out, err = p.communicate(timeout=timeout_s)
    assert p.returncode == 0, err
    return out.strip().splitlines()[-1]


@pytest.fixture
def start_actor():
    """Start an actor process (stdin, stdout, stderr piped); the test ends it."""
    return actor


@pytest.fixture
def run_actor():
    """Run an actor process to its end; returns its last stdout line."""
    return _run_actor


@pytest.fixture
def router(rig: Rig) -> Iterator[subprocess.Popen[str]]:
    """The rig's router (router.json5: TLS, mTLS, access control) in its own process."""
    p = actor("router", str(rig.config("router")))
    try:
        assert p.stdout is not None
        line = p.stdout.readline().strip()
        assert line == "ready", p.stderr.read() if p.stderr else line
        yield p
    finally:
        if p.stdin:
            p.stdin.close()
        try:
            p.wait(timeout=10)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()
