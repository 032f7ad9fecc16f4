"""Rig keys: keygen writes owner-only and never overwrites; nodes find the key or exit 2."""

from __future__ import annotations

import os
import stat
import subprocess
import sys
from pathlib import Path

import pytest

from hil_bench.errors import InputError
from hil_bench.security.keys import (
    EPHEMERAL_NAME,
    KEY_ENV,
    ephemeral_key_file,
    find_key,
    read_key_file,
    write_key_file,
)


def _hil_bench(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "hil_bench", *args], capture_output=True, text=True, timeout=60
    )


def test_keygen_writes_a_0600_key_and_refuses_to_overwrite(tmp_path: Path):
    path = tmp_path / "rig.key"
    old = os.umask(0o000)  # the most permissive umask (inherited): the file must still be 0600
    try:
        done = _hil_bench("keygen", "--out", str(path))
    finally:
        os.umask(old)
    assert done.returncode == 0, done.stderr
    assert stat.S_IMODE(path.stat().st_mode) == 0o600
    key = read_key_file(path)
    assert len(key) == 16
    again = _hil_bench("keygen", "--out", str(path))
    assert again.returncode == 2 and "existing file" in again.stderr
    assert read_key_file(path) == key


def test_two_keys_differ(tmp_path: Path):
    assert write_key_file(tmp_path / "a.key") != write_key_file(tmp_path / "b.key")


def test_the_key_file_option_wins_over_the_environment(tmp_path: Path):
    a = write_key_file(tmp_path / "a.key")
    b = write_key_file(tmp_path / "b.key")
    env = {KEY_ENV: str(tmp_path / "b.key")}
    assert find_key(tmp_path / "a.key", env) == a
    assert find_key(None, env) == b


def test_no_key_is_an_input_error_that_says_how_to_make_one():
    with pytest.raises(InputError, match="hil-bench keygen"):
        find_key(None, {})


@pytest.mark.parametrize(
    ("content", "mode", "expected"),
    [
        ("hil-bench-secoc-v1 " + "00" * 16 + "\n", 0o640, "only its owner"),
        ("hil-bench-secoc-v1 " + "00" * 15 + "\n", 0o600, "32 hex digits"),
        ("00" * 16 + "\n", 0o600, "one line"),
    ],
)
def test_a_bad_key_file_is_refused(tmp_path: Path, content: str, mode: int, expected: str):
    path = tmp_path / "bad.key"
    path.write_text(content)
    path.chmod(mode)
    with pytest.raises(InputError, match=expected):
        read_key_file(path)


def test_a_missing_key_file_is_refused(tmp_path: Path):
    with pytest.raises(InputError, match="readable key file"):
        read_key_file(tmp_path / "none.key")


def test_the_ephemeral_key_lives_only_during_its_run(tmp_path: Path):
    (tmp_path / EPHEMERAL_NAME).write_text("leftover of a killed run")
    with ephemeral_key_file(tmp_path) as env:
        path = Path(env[KEY_ENV])
        assert path.parent == tmp_path.resolve() and stat.S_IMODE(path.stat().st_mode) == 0o600
        first = read_key_file(path)
    assert not path.exists()
    with ephemeral_key_file(tmp_path) as env:
        assert read_key_file(Path(env[KEY_ENV])) != first
