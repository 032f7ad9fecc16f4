"""The web viewer in headless Chromium shows the plots (DESIGN §8, issues 5 and 11).

Two pages, both in Chromium started with DESIGN §8's flags, so that nothing but 127.0.0.1
resolves: RerunSink in ``serve-web`` mode streaming a short synthetic ABS stop in realtime
batches while the page is open; and the demo stop's own ``run.rrd`` served from the file by
``rerun --serve-web`` on loopback. Chromium is driven over the DevTools protocol on a pipe
(``--remote-debugging-pipe``: NUL-terminated JSON on fds 3 and 4, no websocket client needed);
``--screenshot`` would fire before the wasm viewer has loaded. From 10 s after navigation the
page is captured every few seconds until the series colours of the blueprint are on screen
(the software-rendered viewer takes far longer on a loaded machine), and must be by the end.
Set ``HIL_BENCH_SCREENSHOT=PATH`` (synthetic stop) or ``HIL_BENCH_DEMO_SCREENSHOT=PATH`` (demo
recording) to keep the picture; docs/results/rerun_web_viewer.png is the demo's.
"""

from __future__ import annotations

import base64
import fcntl
import io
import json
import os
import shutil
import socket
import subprocess
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from hil_bench.monitor import blueprint as bp
from hil_bench.monitor.rerun_sink import RerunSink
from hil_bench.monitor.rerun_viewer import (
    grpc_url,
    rerun_env,
    rerun_executable,
    wait_listening,
    web_viewer_url,
)

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
pytestmark = [
    pytest.mark.network,
    pytest.mark.timeout(240),
    pytest.mark.skipif(
        CHROMIUM is None, reason="chromium not installed (Debian: apt-get install chromium)"
    ),
]

WIDTH, HEIGHT = 1600, 1000
CAPTURE_AFTER_S = 10.0  # DESIGN §8: capture 10–20 s after navigation ...
CAPTURE_UNTIL_S = 150.0  # ... and again until the traces are drawn (a loaded 2-core machine)
CAPTURE_EVERY_S = 5.0


class DevToolsPipe:
    """A minimal Chrome DevTools Protocol client over ``--remote-debugging-pipe``."""

    def __init__(self, argv: list[str], log: Path) -> None:
        cmd_r, self._cmd_w = os.pipe()  # we write commands, Chromium reads fd 3
        self._out_r, out_w = os.pipe()  # Chromium writes replies on fd 4

        def child_fds() -> None:  # move the pipe ends to fds 3 and 4, clear of any collision
            a = fcntl.fcntl(cmd_r, fcntl.F_DUPFD, 10)
            b = fcntl.fcntl(out_w, fcntl.F_DUPFD, 10)
            os.dup2(a, 3)
            os.dup2(b, 4)

        with open(log, "wb") as err:
            self.proc = subprocess.Popen(
                argv,
                preexec_fn=child_fds,
                pass_fds=(3, 4),
                stdin=subprocess.DEVNULL,
                stdout=subprocess.DEVNULL,
                stderr=err,
            )
        os.close(cmd_r)
        os.close(out_w)
        self._buf = b""
        self._id = 0

    def call(
        self,
        method: str,
        params: dict[str, Any] | None = None,
        *,
        timeout_s: float = 30.0,
        **kw: Any,
    ) -> Any:
        self._id += 1
        msg: dict[str, Any] = {"id": self._id, "method": method, "params": params or {}}
        msg.update(kw)
        os.write(self._cmd_w, json.dumps(msg).encode() + b"\0")
        deadline = time.monotonic() + timeout_s
        while True:
            while b"\0" in self._buf:
                raw, self._buf = self._buf.split(b"\0", 1)
                reply = json.loads(raw)
                if reply.get("id") == self._id:
                    if "error" in reply:
                        raise RuntimeError(f"{method}: {reply['error']}")
                    return reply["result"]
            assert time.monotonic() < deadline, f"no reply to {method}"
            chunk = os.read(self._out_r, 1 << 20)
            assert chunk, f"chromium closed the DevTools pipe (exit {self.proc.poll()})"
            self._buf += chunk

    def close(self) -> None:
        if self.proc.poll() is None:
            try:
                self.call("Browser.close")
                self.proc.wait(timeout=10)
            except (AssertionError, RuntimeError, OSError, subprocess.TimeoutExpired):
                self.proc.kill()
                self.proc.wait()
        os.close(self._cmd_w)
        os.close(self._out_r)


def synthetic_stop(seed: int = 5) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """A plausible 2 s ABS stop on dry asphalt (Burckhardt, DESIGN §2), cycling at 5 Hz."""
    rng = np.random.default_rng(seed)
    dt, n, r_m = 1e-3, 2000, 0.3
    c1, c2, c3 = 1.2801, 23.99, 0.52
    t = np.arange(n) * dt
    vx = 25.0 - 8.5 * t
    kappa = 0.09 + 0.06 * np.sin(2 * np.pi * 5 * t)  # κ = −λ ≥ 0
    omega = vx * (1 - kappa) / r_m
    alpha = np.gradient(omega, dt)
    xbs = c1 * c2 * np.exp(-c2 * kappa) - c3
    cmd = 70 + 35 * np.sin(2 * np.pi * 5 * t + 1.2)
    actual = np.concatenate((np.full(13, cmd[0]), cmd[:-13]))  # ≈ delay + lag
    est_on = np.where(t < 0.15, np.nan, 1.0)
    return t, {
        "vx_mps": vx,
        "wheel_speed_mps": vx * (1 - kappa) + 0.05 * rng.standard_normal(n),
        "omega_radps": omega,
        "omega_raw_radps": omega + 0.4 * rng.standard_normal(n),
        "omega_est_radps": omega + 0.05 * rng.standard_normal(n),
        "alpha_radps2": alpha,
        "alpha_raw_radps2": alpha + 60 * rng.standard_normal(n),
        "alpha_est_radps2": alpha + 8 * rng.standard_normal(n),
        "slip": -kappa,
        "mu": -(c1 * (1 - np.exp(-c2 * kappa)) - c3 * kappa),
        "xbs": xbs,
        "xbs_switched_adaptive": est_on * (xbs + 0.8 * rng.standard_normal(n)),
        "xbs_augmented_state": est_on * (0.8 * xbs + 1.5),
        "theta_c": est_on * c2 * (1 - np.exp(-t / 0.4)),
        "theta_c_true": np.full(n, c2),
        "theta_d": est_on * c2 * c3 * (1 - np.exp(-t / 0.6)),
        "theta_d_true": np.full(n, c2 * c3),
        "pressure_cmd_bar": cmd,
        "pressure_bar": actual,
        "pressure_meas_bar": np.round(actual + 0.4 * rng.standard_normal(n), 2),
        "abs_phase": 1 + np.floor(t * 25) % 5,
    }


def colour_pixels(png: bytes, rgb: tuple[int, int, int], tol: int = 40) -> int:
    from PIL import Image

    img = np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=np.int16)
    return int((np.abs(img - np.array(rgb, dtype=np.int16)).sum(axis=2) < tol).sum())


def free_ports(n: int) -> list[int]:
    socks = [socket.socket() for _ in range(n)]
    for s in socks:
        s.bind(("127.0.0.1", 0))
    ports = [s.getsockname()[1] for s in socks]
    for s in socks:
        s.close()
    return ports


#: trace name → (colour, pixels it must cover at least)
Colours = dict[str, tuple[bp.Rgb, int]]


class ViewerPage:
    """Headless Chromium (DESIGN §8 flags) with one page on ``url``, captured on demand."""

    def __init__(self, url: str, tmp_path: Path) -> None:
        assert CHROMIUM is not None
        argv = [
            CHROMIUM,
            "--host-resolver-rules=MAP * ~NOTFOUND, EXCLUDE 127.0.0.1",
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--no-first-run",
            f"--user-data-dir={tmp_path / 'chromium-profile'}",
            f"--window-size={WIDTH},{HEIGHT}",
            "--remote-debugging-pipe",
            "about:blank",
        ]
        self.browser = DevToolsPipe(argv, tmp_path / "chromium.log")
        try:
            b = self.browser
            target = b.call("Target.createTarget", {"url": "about:blank"})["targetId"]
            attach = {"targetId": target, "flatten": True}
            self.session = b.call("Target.attachToTarget", attach)["sessionId"]
            metrics = {"width": WIDTH, "height": HEIGHT, "deviceScaleFactor": 1, "mobile": False}
            b.call("Emulation.setDeviceMetricsOverride", metrics, sessionId=self.session)
            b.call("Page.navigate", {"url": url}, sessionId=self.session)
        except BaseException:
            self.browser.close()
            raise
        self.opened = time.monotonic()

    def capture(self) -> bytes:
        params = {"format": "png"}
        # a page busy loading a recording (software rendering) can take a minute to answer
        shot = self.browser.call(
            "Page.captureScreenshot", params, sessionId=self.session, timeout_s=90.0
        )
        return base64.b64decode(shot["data"])

    def capture_when_drawn(self, colours: Colours, keep: str | None) -> bytes:
        """Capture from CAPTURE_AFTER_S on until every colour covers its number of pixels (or
        CAPTURE_UNTIL_S); return the last picture, kept at ``keep`` if given."""
        time.sleep(max(0.0, CAPTURE_AFTER_S - (time.monotonic() - self.opened)))
        while True:
            png = self.capture()
            drawn = all(colour_pixels(png, rgb) > n for rgb, n in colours.values())
            if drawn or time.monotonic() - self.opened > CAPTURE_UNTIL_S:
                break
            time.sleep(CAPTURE_EVERY_S)
        if keep:
            Path(keep).parent.mkdir(parents=True, exist_ok=True)
            Path(keep).write_bytes(png)
        return png

    def close(self) -> None:
        self.browser.close()


def check_drawn(png: bytes, colours: Colours) -> None:
    from PIL import Image

    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    assert Image.open(io.BytesIO(png)).size == (WIDTH, HEIGHT)
    for name, (rgb, least) in colours.items():
        count = colour_pixels(png, rgb)
        assert count > least, f"{name} trace colour {rgb}: only {count} pixels on the screenshot"


def test_web_viewer_in_headless_chromium_shows_the_plots(tmp_path):
    grpc_port, web_port = free_ports(2)
    t, cols = synthetic_stop()
    batch = 100  # 100 ms of a 1 kHz run per batch, as the realtime monitor sends it
    # the traces of the first tab: raw α̂ (orange), wheel R·ω̂ and the switched observer
    # (blue), the pressure command (yellow) and the measured pressure (green); the viewer's own
    # chrome has almost none of these colours
    colours = {
        "raw": (bp.RAW, 1000),
        "estimate": (bp.EST, 1000),
        "command": (bp.CMD, 1000),
        "meas": (bp.MEAS, 1000),
    }
    sink = RerunSink("serve-web", grpc_port=grpc_port, web_port=web_port, recording_name="web")
    page = None
    try:
        sink.log_columns(t[:batch], {k: v[:batch] for k, v in cols.items()})
        assert sink.viewer_url is not None
        page = ViewerPage(sink.viewer_url, tmp_path)
        # the rest of the stop arrives live while the viewer loads and draws
        for i in range(batch, len(t), batch):
            time.sleep(0.1)
            sink.log_columns(t[i : i + batch], {k: v[i : i + batch] for k, v in cols.items()})
            if i == 10 * batch:
                sink.log_event(float(t[i]), "fault", "missing_edges injected")
        png = page.capture_when_drawn(colours, os.environ.get("HIL_BENCH_SCREENSHOT"))
    finally:
        if page is not None:
            page.close()
        sink.close()
    (tmp_path / "rerun_web_viewer.png").write_bytes(png)
    check_drawn(png, colours)


def test_demo_recording_in_the_web_viewer_shows_the_observer_comparison(tmp_path, scenarios_dir):
    """The demo stop's run.rrd, served from the file: the XBS view draws the switched adaptive
    observer (blue) against the augmented-state baseline (magenta) — the only magenta on the
    ABS tab — and the pressures are drawn too."""
    from hil_bench.cli.main import main

    out = tmp_path / "demo"
    main(["run", str(scenarios_dir / "abs_dry_asphalt.yaml"), "--out", str(out),
          "--rerun", "save", "--quiet"])  # fmt: skip
    grpc_port, web_port = free_ports(2)
    args = ["--serve-web", "--bind", "127.0.0.1", "--port", str(grpc_port)]
    args += ["--web-viewer-port", str(web_port), str(out / "run.rrd")]
    with open(tmp_path / "rerun_server.log", "wb") as log:
        server = subprocess.Popen(
            [rerun_executable(), *args], env=rerun_env(), stdout=log, stderr=log
        )
    # the baseline's thin line runs mostly under the others: a few hundred pixels (none at all
    # on a page whose plots are still empty, ~350 of blue there: tabs and legend dots)
    colours = {
        "switched adaptive": (bp.EST, 2000),
        "augmented state": (bp.AUG, 200),
        "command": (bp.CMD, 1000),
    }
    page = None
    try:
        wait_listening((grpc_port, web_port), server, "rerun --serve-web")
        page = ViewerPage(web_viewer_url(web_port, grpc_url(grpc_port)), tmp_path)
        png = page.capture_when_drawn(colours, os.environ.get("HIL_BENCH_DEMO_SCREENSHOT"))
    finally:
        if page is not None:
            page.close()
        server.terminate()
        server.wait(timeout=10)
    check_drawn(png, colours)
