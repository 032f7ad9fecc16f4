"""Rerun viewer and server processes for the monitor's live modes: start, wait until they
listen, stop — on loopback only (DESIGN §8).

- :func:`spawn_desktop_viewer` (``--rerun spawn``): a desktop viewer with its gRPC server on
  ``127.0.0.1:port``. It belongs to the user once it is up: nothing here stops it.
- :class:`WebViewerServer` (``--rerun serve-web``): a gRPC proxy plus the web-viewer page over
  HTTP, a child of the monitor that ends with :meth:`WebViewerServer.stop` (or with the monitor).

Why the ``rerun`` binary and not the SDK's own starters (checked on rerun-sdk 0.46.1):

- ``rr.serve_grpc`` and ``rr.serve_web_viewer`` take a port but no bind address, and bind
  ``0.0.0.0`` (seen in ``ss -ltn`` inside ``scripts/isolated``): the bench would serve its
  recordings to every network the host is on. ``rerun --serve-web --bind 127.0.0.1`` does not.
- ``rr.spawn`` has no bind option either (the viewer's default is ``--bind 0.0.0.0``);
  ``rr.Viewer.spawn(extra_args=["--bind", ...])`` can bind loopback, but it starts the viewer
  with the monitor's own environment and stdio: analytics could only be turned off by setting
  ``CI=1`` for the whole monitor process (which the SDK then warns about on every spawn), and a
  viewer that fails to open its window would print its error into the monitor's output instead
  of ``rerun_viewer.log`` in the run folder.

Every process started here runs with ``CI=1`` (the binary does no analytics, hence no DNS
look-up at start-up: DESIGN §8).
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING
from urllib.parse import quote

if TYPE_CHECKING:
    from collections.abc import Callable

LOOPBACK = "127.0.0.1"
DEFAULT_GRPC_PORT = 9876
DEFAULT_WEB_PORT = 9090
#: How long to wait for a started viewer or server to listen.
START_TIMEOUT_S = 20.0
#: How long a spawned desktop viewer must survive after it listens to count as started.
VIEWER_GRACE_S = 1.0
#: How long :meth:`WebViewerServer.stop` waits for the server after SIGTERM (then SIGKILL).
STOP_TIMEOUT_S = 5.0


def rerun_executable() -> str:
    """Path of the ``rerun`` binary shipped in the rerun-sdk wheel (``RERUN_CLI_PATH`` overrides).

    The binary is run directly, not through the ``rerun`` console script, whose Python wrapper
    would leave the real server running when the wrapper is terminated.
    """
    override = os.environ.get("RERUN_CLI_PATH")
    if override:
        return override
    import rerun_cli

    return str(Path(rerun_cli.__file__).parent / "rerun")


def rerun_env() -> dict[str, str]:
    """Environment for a ``rerun`` child process: analytics off (DESIGN §8: ``CI=1``)."""
    env = dict(os.environ)
    if not env.get("CI"):
        env["CI"] = "1"
    return env


def grpc_url(port: int, host: str = LOOPBACK) -> str:
    """The gRPC proxy URL of a viewer or server on ``host:port`` (what ``connect_grpc`` takes)."""
    return f"rerun+http://{host}:{port}/proxy"


def web_viewer_url(web_port: int, grpc: str) -> str:
    """The page to open: the web viewer, told which gRPC proxy to read (127.0.0.1, not
    ``localhost``, which a browser started with DESIGN §8's resolver rules cannot resolve)."""
    return f"http://{LOOPBACK}:{web_port}/?url={quote(grpc, safe='')}"


def port_in_use(port: int, host: str = LOOPBACK) -> bool:
    """True if something accepts TCP connections on ``host:port``."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.settimeout(0.5)
        return s.connect_ex((host, port)) == 0


def wait_listening(
    ports: tuple[int, ...], proc: subprocess.Popen[bytes] | None, what: str, hint: str = ""
) -> None:
    """Return once every port accepts connections; raise if ``proc`` exits first or in time."""
    deadline = time.monotonic() + START_TIMEOUT_S
    while True:
        if proc is not None and proc.poll() is not None:
            raise RuntimeError(f"{what} exited with code {proc.returncode} at start-up{hint}")
        if all(port_in_use(p) for p in ports):
            return
        if time.monotonic() > deadline:
            raise RuntimeError(f"{what} did not listen on {LOOPBACK} ports {ports} in time")
        time.sleep(0.02)


def has_display() -> bool:
    """False on Linux without an X or Wayland display (a desktop viewer cannot open a window)."""
    if sys.platform != "linux":
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def _parent_death_hook() -> Callable[[], None] | None:
    """A child-side hook that SIGTERMs the server if the monitor process dies (Linux
    ``PR_SET_PDEATHSIG``), so a killed monitor does not leave a server holding the next run's
    ports. ``prctl`` is resolved here, in the parent: the hook itself imports nothing.
    Linux sends the signal when the *thread* that started the child ends, so start a
    server in a thread that lives as long as the run (normally the main thread)."""
    if sys.platform != "linux":
        return None
    import ctypes

    prctl = ctypes.CDLL(None, use_errno=True).prctl
    pr_set_pdeathsig = 1

    def hook() -> None:
        prctl(pr_set_pdeathsig, int(signal.SIGTERM))

    return hook


def _start(args: list[str], log: Path | None, *, detach: bool) -> subprocess.Popen[bytes]:
    """``rerun ARGS`` with its output in ``log`` (or discarded); ``detach``: own session, so it
    outlives the monitor; otherwise it dies with the monitor (:func:`_parent_death_hook`)."""
    out = subprocess.DEVNULL if log is None else open(log, "wb")  # noqa: SIM115
    try:
        return subprocess.Popen(
            [rerun_executable(), *args],
            env=rerun_env(),
            stdin=subprocess.DEVNULL,
            stdout=out,
            stderr=out,
            start_new_session=detach,
            preexec_fn=None if detach else _parent_death_hook(),
        )
    finally:
        if log is not None:
            out.close()  # type: ignore[union-attr]


def _stop(proc: subprocess.Popen[bytes]) -> None:
    if proc.poll() is not None:
        return
    proc.terminate()
    try:
        proc.wait(timeout=STOP_TIMEOUT_S)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait(timeout=STOP_TIMEOUT_S)


def spawn_desktop_viewer(port: int, log: Path | None = None) -> subprocess.Popen[bytes]:
    """Start a desktop viewer listening on ``127.0.0.1:port``; return once it is up.

    The viewer listens before it opens its window, so a window that fails (no usable display)
    is caught by waiting :data:`VIEWER_GRACE_S` and checking again; its error is in ``log``.
    The returned process is detached (its own session): it is the user's to close.
    """
    if not has_display():
        raise RuntimeError(
            "rerun mode 'spawn' opens a desktop viewer, but neither DISPLAY nor "
            "WAYLAND_DISPLAY is set: use serve-web, save or connect instead"
        )
    proc = _start(["--port", str(port), "--bind", LOOPBACK, "--expect-data-soon"], log, detach=True)
    hint = " (no usable display?): use serve-web, save or connect"
    try:
        wait_listening((port,), proc, "the Rerun viewer", hint)
        time.sleep(VIEWER_GRACE_S)
        wait_listening((port,), proc, "the Rerun viewer", hint)
    except BaseException:
        _stop(proc)
        raise
    return proc


class WebViewerServer:
    """``rerun --serve-web`` on loopback: the gRPC proxy the recording streams to and the page
    that shows it. Started by the constructor (which returns once both ports listen)."""

    def __init__(self, grpc_port: int, web_port: int, log: Path | None = None) -> None:
        for p in (grpc_port, web_port):
            if port_in_use(p):
                raise RuntimeError(f"port {p} on {LOOPBACK} is in use: choose other grpc/web ports")
        args = ["--serve-web", "--bind", LOOPBACK, "--port", str(grpc_port)]
        args += ["--web-viewer-port", str(web_port)]
        self._proc: subprocess.Popen[bytes] | None = _start(args, log, detach=False)
        try:
            wait_listening((grpc_port, web_port), self._proc, "the Rerun web-viewer server")
        except BaseException:
            self.stop()
            raise
        #: where the recording streams to
        self.grpc_url = grpc_url(grpc_port)
        #: the page to open in a browser
        self.viewer_url = web_viewer_url(web_port, self.grpc_url)

    def stop(self) -> None:
        """End the server (an open page keeps what it has received). Idempotent."""
        proc, self._proc = self._proc, None
        if proc is not None:
            _stop(proc)
