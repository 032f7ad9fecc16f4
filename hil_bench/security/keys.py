"""The rig key of the secured frames: generated, stored, found, and made per run.

A key file holds one line, ``hil-bench-secoc-v1 <32 hex digits>`` (16 random bytes from
:func:`secrets.token_bytes`, AES-128), owner-only (0600), never in the repository (keep it
outside the work tree): a node started alone finds it through ``--key-file`` or the
``HIL_BENCH_KEY_FILE`` environment variable, in that order, and stops with exit code 2 when
authentication is on and neither names a readable key file.

``hil-bench run`` and ``soak`` start every node themselves, so they make an **ephemeral key
per run** (:func:`ephemeral_key_file`): a file ``.secoc.key`` (0600) in the run folder, named
to the children by ``HIL_BENCH_KEY_FILE`` in their environment, and deleted when the run
ends. Why a file and not the key itself in an environment variable: the environment is
copied into every grandchild and shows in ``/proc/PID/environ`` and crash reports for the
whole life of the process, while a path discloses nothing and the file's 0600 and its
removal bound who can read the key and for how long. The run folder rather than a temporary
directory: it is the one place the run may write (DESIGN §8), and on a shared host it is
where the user already controls access. A key that outlives its run is worthless anyway: the
next run has another.
"""

from __future__ import annotations

import contextlib
import os
import secrets
import stat
from collections.abc import Iterator, Mapping
from pathlib import Path

from hil_bench.errors import InputError
from hil_bench.security.mac import KEY_BYTES

KEY_ENV = "HIL_BENCH_KEY_FILE"
KEY_TAG = "hil-bench-secoc-v1"
EPHEMERAL_NAME = ".secoc.key"


def generate_key() -> bytes:
    """16 bytes from the operating system's CSPRNG."""
    return secrets.token_bytes(KEY_BYTES)


def write_key_file(path: Path, key: bytes | None = None) -> bytes:
    """Create ``path`` with a new key, owner-only; refuses to overwrite (InputError)."""
    key = generate_key() if key is None else key
    if len(key) != KEY_BYTES:
        raise ValueError(f"a key is {KEY_BYTES} bytes")
    try:
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    except FileExistsError:
        raise InputError(
            str(path), "", "a path where no file exists yet", "an existing file"
        ) from None
    except OSError as exc:
        raise InputError(
            str(path), "", "a writable path for the key file", exc.strerror or str(exc)
        ) from None
    with os.fdopen(fd, "w") as f:
        os.fchmod(f.fileno(), 0o600)  # whatever the umask
        f.write(f"{KEY_TAG} {key.hex()}\n")
    return key


def read_key_file(path: Path) -> bytes:
    """The key in ``path``; InputError if missing, unreadable, malformed or readable by others."""
    try:
        mode = path.stat().st_mode
        text = path.read_text()
    except OSError as exc:
        raise InputError(
            str(path),
            "",
            "a readable key file (hil-bench keygen --out FILE)",
            exc.strerror or str(exc),
        ) from None
    if mode & (stat.S_IRWXG | stat.S_IRWXO):
        raise InputError(
            str(path),
            "",
            "a key file only its owner can access (chmod 600)",
            f"mode {stat.S_IMODE(mode):o}",
        )
    parts = text.split()
    if len(parts) != 2 or parts[0] != KEY_TAG:
        raise InputError(str(path), "", f"one line '{KEY_TAG} <32 hex digits>'", "another content")
    try:
        key = bytes.fromhex(parts[1])
    except ValueError:
        key = b""
    if len(key) != KEY_BYTES:
        raise InputError(
            str(path), "", f"{2 * KEY_BYTES} hex digits", f"{len(parts[1])} characters"
        )
    return key


def find_key(key_file: str | Path | None, environ: Mapping[str, str] | None = None) -> bytes:
    """The key named by ``--key-file``, else by ``HIL_BENCH_KEY_FILE``; InputError if none."""
    environ = os.environ if environ is None else environ
    path = key_file or environ.get(KEY_ENV)
    if not path:
        raise InputError(
            "--key-file",
            "",
            f"a key file (--key-file FILE or {KEY_ENV}; make one with hil-bench keygen --out FILE) "
            "because security.authenticate is on",
            "neither",
        )
    return read_key_file(Path(path))


@contextlib.contextmanager
def ephemeral_key_file(run_dir: Path) -> Iterator[dict[str, str]]:
    """A fresh key in ``run_dir/.secoc.key`` for one run; yields the children's environment
    additions (``{HIL_BENCH_KEY_FILE: path}``) and deletes the file afterwards."""
    path = run_dir / EPHEMERAL_NAME
    path.unlink(missing_ok=True)  # a leftover of a killed run: never reuse a key
    write_key_file(path)
    try:
        yield {KEY_ENV: str(path.resolve())}
    finally:
        path.unlink(missing_ok=True)


@contextlib.contextmanager
def children_key(run_dir: Path, enabled: bool) -> Iterator[None]:
    """``run`` / ``soak``: while the block runs, the node processes they start find an
    ephemeral key of this run (:func:`ephemeral_key_file`) through ``HIL_BENCH_KEY_FILE``.

    The children inherit the environment, so it is set in this process for the block and
    restored afterwards (nothing when ``enabled`` is false: the run does not authenticate).
    """
    if not enabled:
        yield
        return
    with ephemeral_key_file(run_dir) as env:
        saved = {name: os.environ.get(name) for name in env}
        os.environ.update(env)
        try:
            yield
        finally:
            for name, value in saved.items():
                if value is None:
                    os.environ.pop(name, None)
                else:
                    os.environ[name] = value
