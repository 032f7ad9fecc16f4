"""RerunSink's live modes over loopback gRPC: ``connect`` to a running Rerun server, and
``serve-web`` (its own server: the web-viewer page over HTTP, the gRPC proxy for data).

What reached a server is read back by a real ``rerun`` process that saves its incoming stream
to an .rrd. Run inside a fresh network namespace (``scripts/isolated``).
"""

from __future__ import annotations

import contextlib
import signal
import socket
import subprocess
import time
import urllib.request
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from hil_bench.monitor.rerun_read import read_rrd
from hil_bench.monitor.rerun_sink import RerunSink
from hil_bench.monitor.rerun_viewer import port_in_use, rerun_env, rerun_executable

pytestmark = [
    pytest.mark.network,
    pytest.mark.filterwarnings("ignore:RRD file has no footer"),  # a stream saved by `rerun`
]

N = 500


def free_ports(n: int) -> list[int]:
    socks = [socket.socket() for _ in range(n)]
    try:
        for s in socks:
            s.bind(("127.0.0.1", 0))
        return [s.getsockname()[1] for s in socks]
    finally:
        for s in socks:
            s.close()


def listen_addresses(port: int) -> set[str]:
    """Local addresses of the TCP sockets listening on ``port`` (Linux /proc/net/tcp{,6})."""
    found = set()
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        with contextlib.suppress(FileNotFoundError), open(table) as f:
            for line in f.readlines()[1:]:
                local, state = line.split()[1], line.split()[3]
                addr_hex, port_hex = local.split(":")
                if state == "0A" and int(port_hex, 16) == port:  # 0A: LISTEN
                    if len(addr_hex) == 8:
                        found.add(socket.inet_ntoa(bytes.fromhex(addr_hex)[::-1]))
                    else:
                        found.add(f"ipv6:{addr_hex}")
    return found


def wait_until(predicate, timeout_s: float = 15.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not predicate():
        assert time.monotonic() < deadline, "timed out"
        time.sleep(0.05)


def _ctrl_c_as_at_a_terminal() -> None:
    """In the child before exec: Ctrl-C (SIGINT) stops the tool as at a terminal. A job a
    non-interactive shell starts with ``&`` ignores SIGINT, and a child inherits that."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


@contextlib.contextmanager
def rerun_saver(args: list[str], rrd: Path) -> Iterator[subprocess.Popen[bytes]]:
    """A `rerun` process that saves every message it receives to ``rrd``; SIGINT ends it."""
    proc = subprocess.Popen(
        [rerun_executable(), *args, "--save", str(rrd)],
        env=rerun_env(),
        stdin=subprocess.DEVNULL,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        preexec_fn=_ctrl_c_as_at_a_terminal,
    )
    try:
        yield proc
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()


def wait_file_settled(path: Path, timeout_s: float = 15.0) -> None:
    """Wait until ``path`` exists, is non-empty and has not grown for 0.75 s."""
    deadline = time.monotonic() + timeout_s
    last, stable = -1, 0
    while stable < 15:
        assert time.monotonic() < deadline, f"{path} never settled"
        size = path.stat().st_size if path.exists() else 0
        stable = stable + 1 if size == last and size > 0 else 0
        last = size
        time.sleep(0.05)


def log_run(sink: RerunSink) -> None:
    t = np.arange(N) * 1e-3
    sink.log_columns(t, {"vx_mps": 25.0 - 9.0 * t, "slip": -0.1 * np.sin(40 * t)})
    sink.log_event(0.2, "fault", "frame_loss injected")


def check_run(rrd: Path) -> None:
    got = read_rrd(rrd)
    t_ns, vx = got.scalars["/speeds/vx_mps"]
    np.testing.assert_array_equal(t_ns, np.arange(N) * 1_000_000)
    np.testing.assert_array_equal(vx, 25.0 - 9.0 * (np.arange(N) * 1e-3))
    assert len(got.scalars["/slip/slip"][1]) == N
    assert got.texts["/events/fault"] == [(200_000_000, "WARN", "frame_loss injected")]
    assert ("TimeSeries", "Slip λ = (Rω − v_x)/v_x [–]", "/slip") in got.views


def test_connect_streams_to_a_running_server(tmp_path):
    (port,) = free_ports(1)
    rrd = tmp_path / "received.rrd"
    with rerun_saver(["--serve-grpc", "--bind", "127.0.0.1", "--port", str(port)], rrd) as srv:
        wait_until(lambda: port_in_use(port))
        url = f"rerun+http://127.0.0.1:{port}/proxy"
        with RerunSink("connect", url=url) as sink:
            assert sink.grpc_url == url
            log_run(sink)
        wait_file_settled(rrd)
    assert srv.returncode is not None
    check_run(rrd)


def test_connect_without_a_server_says_so():
    (port,) = free_ports(1)
    with pytest.raises(ConnectionError, match=f"no Rerun viewer or server listens at .*:{port}"):
        RerunSink("connect", url=f"rerun+http://127.0.0.1:{port}/proxy")


def test_serve_web_serves_the_viewer_page_and_accepts_data(tmp_path):
    grpc_port, web_port, saver_port = free_ports(3)
    sink = RerunSink("serve-web", grpc_port=grpc_port, web_port=web_port, out_dir=tmp_path)
    try:
        assert sink.viewer_url == (
            f"http://127.0.0.1:{web_port}/?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A{grpc_port}%2Fproxy"
        )
        with urllib.request.urlopen(sink.viewer_url, timeout=10) as reply:
            assert reply.status == 200
            assert reply.headers.get_content_type() == "text/html"
            page = reply.read().decode()
        assert "<html" in page and "rerun" in page.lower()
        log_run(sink)
        # a second viewer-side client: it reads the proxy's buffer and saves what it gets
        rrd = tmp_path / "from_proxy.rrd"
        saver = ["--bind", "127.0.0.1", "--port", str(saver_port), sink.grpc_url]
        with rerun_saver(saver, rrd):
            wait_file_settled(rrd)
        check_run(rrd)
        # the server listens on loopback and nowhere else (DESIGN §8)
        assert listen_addresses(grpc_port) == {"127.0.0.1"}
        assert listen_addresses(web_port) == {"127.0.0.1"}
    finally:
        sink.close()
    # close() ends the server: both ports are free again
    wait_until(lambda: not port_in_use(grpc_port) and not port_in_use(web_port))
    assert (tmp_path / "rerun_server.log").exists()


def test_serve_web_refuses_a_port_in_use():
    grpc_port, web_port = free_ports(2)
    with socket.socket() as s:
        s.bind(("127.0.0.1", web_port))
        s.listen()
        with pytest.raises(RuntimeError, match=f"port {web_port} on 127.0.0.1 is in use"):
            RerunSink("serve-web", grpc_port=grpc_port, web_port=web_port)
    assert not port_in_use(grpc_port)


def test_spawn_reuses_a_viewer_already_listening(tmp_path, monkeypatch):
    # a viewer is already up on the port: spawn connects to it and starts nothing (so it
    # needs no display either)
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    (port,) = free_ports(1)
    rrd = tmp_path / "received.rrd"
    with rerun_saver(["--serve-grpc", "--bind", "127.0.0.1", "--port", str(port)], rrd):
        wait_until(lambda: port_in_use(port))
        with RerunSink("spawn", grpc_port=port) as sink:
            assert sink._viewer is None and sink._server is None
            log_run(sink)
        wait_file_settled(rrd)
    check_run(rrd)


def test_spawn_without_a_display_says_so(monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    (port,) = free_ports(1)
    with pytest.raises(RuntimeError, match="neither DISPLAY nor WAYLAND_DISPLAY is set"):
        RerunSink("spawn", grpc_port=port)


def test_spawn_with_an_unusable_display_says_so(tmp_path, monkeypatch):
    monkeypatch.setenv("DISPLAY", ":917")  # no X server there: the viewer's window fails
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    (port,) = free_ports(1)
    expected = r"viewer exited with code \d+ at start-up \(no usable display\?\)"
    with pytest.raises(RuntimeError, match=expected):
        RerunSink("spawn", grpc_port=port, out_dir=tmp_path)
    assert not port_in_use(port)
    assert "Error" in (tmp_path / "rerun_viewer.log").read_text()


def test_a_viewer_that_goes_away_does_not_fail_close(tmp_path):
    (port,) = free_ports(1)
    with rerun_saver(
        ["--serve-grpc", "--bind", "127.0.0.1", "--port", str(port)], tmp_path / "r.rrd"
    ) as srv:
        wait_until(lambda: port_in_use(port))
        sink = RerunSink("connect", url=f"rerun+http://127.0.0.1:{port}/proxy")
        log_run(sink)
        srv.kill()
        srv.wait()
        log_run(sink)
    sink.close()  # reports on stderr when the flush fails, and returns
