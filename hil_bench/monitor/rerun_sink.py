"""The monitor's Rerun output: traces to a recording file, a desktop viewer or the web viewer.

Pure logging, no metrics: the monitor hands over whole arrays (at the end of a fast run) or
batches every 50–100 ms (realtime), and each series goes out as one ``send_columns`` chunk on
the ``plant_time`` timeline (DESIGN §9: ``rr.log`` ≈ 60 µs per scalar, ``send_columns`` ≈ 0.1 µs
per point), so a live viewer keeps up with a 1 kHz loop. Where a series goes and how it is
drawn is in :mod:`hil_bench.monitor.blueprint`; the viewer and server processes of the live
modes are in :mod:`hil_bench.monitor.rerun_viewer`; reading a recording back is
:mod:`hil_bench.monitor.rerun_read`.

Modes (``--rerun``):

- ``off``: nothing is logged and the SDK is not even imported.
- ``save``: ``out_dir/run.rrd`` (``RecordingStream.save``), complete (with its footer) once
  :meth:`RerunSink.close` returns.
- ``spawn``: a desktop viewer on ``grpc_port`` (default 9876), reused if one already listens
  there; it outlives the run, as a viewer the user looks at should.
- ``serve-web``: a Rerun server (gRPC proxy + web-viewer page) started as a child process on
  loopback; the URL to open is printed and kept in :attr:`RerunSink.viewer_url`. The server
  ends with :meth:`RerunSink.close` (an open page keeps what it has received).
- ``connect``: stream to a running viewer or server at ``url``
  (default ``rerun+http://127.0.0.1:9876/proxy``).

Gaps: a sample that is not a value (NaN: "not yet available", or an observer output where
the observers are not valid, see :data:`~hil_bench.monitor.blueprint.OBSERVERS_VALID`) is not
drawn, and the line breaks there: the first such sample after a drawn one is logged as an
empty row (a clear, which the time-series view draws as a break), so a line never bridges
samples that are missing.
"""

from __future__ import annotations

import contextlib
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any
from urllib.parse import urlsplit

import numpy as np

from hil_bench.monitor import blueprint as bp
from hil_bench.monitor import rerun_viewer as viewer

if TYPE_CHECKING:
    import subprocess
    from collections.abc import Mapping

MODES = ("off", "spawn", "save", "serve-web", "connect")
APPLICATION_ID = "hil-bench"
RRD_NAME = "run.rrd"
#: How long :meth:`RerunSink.close` waits for the final flush.
FLUSH_TIMEOUT_S = 10.0


def _time_ns(t_s: np.ndarray) -> np.ndarray:
    # TimeColumn(duration=float seconds) truncates t·1e9; round to the nearest ns instead, so a
    # sample at k·1 ms lands on exactly k·10⁶ ns.
    return np.rint(t_s * 1e9).astype(np.int64).astype("timedelta64[ns]")


class RerunSink:
    """Turns the monitor's traces into a Rerun recording or a live view (see module doc).

    Not thread-safe: call it from one thread. Use as a context manager or call :meth:`close`.
    """

    def __init__(
        self,
        mode: str,
        *,
        out_dir: Path | None = None,
        url: str | None = None,
        recording_name: str = "hil-bench",
        web_port: int | None = None,
        grpc_port: int | None = None,
    ) -> None:
        if mode not in MODES:
            raise ValueError(f"unknown rerun mode {mode!r}; valid modes: {', '.join(MODES)}")
        self.mode = mode
        #: ``out_dir/run.rrd`` in ``save`` mode, else None.
        self.rrd_path: Path | None = None
        #: The gRPC proxy the recording streams to (spawn, serve-web, connect), else None.
        self.grpc_url: str | None = None
        #: The web page to open (serve-web), else None.
        self.viewer_url: str | None = None
        #: The web-viewer server this sink started (serve-web); ends with :meth:`close`.
        self._server: viewer.WebViewerServer | None = None
        #: The desktop viewer this sink started (spawn); the user's, never stopped here.
        self._viewer: subprocess.Popen[bytes] | None = None
        self._styled: set[str] = set()
        #: entities whose line is open: the last row logged was a value, not a gap
        self._open: set[str] = set()
        self._last_edge_s: float | None = None
        self._closed = False
        if mode == "off":
            self._rr: Any = None
            self._rec: Any = None
            return

        import rerun as rr

        self._rr = rr
        self._rec = rr.RecordingStream(APPLICATION_ID)
        blueprint = bp.build_blueprint()
        try:
            self._open_sink(blueprint, out_dir, url, web_port, grpc_port)
        except BaseException:
            self._stop_server()
            raise
        self._rec.send_recording_name(recording_name)

    def _open_sink(
        self,
        blueprint: Any,
        out_dir: Path | None,
        url: str | None,
        web_port: int | None,
        grpc_port: int | None,
    ) -> None:
        rec = self._rec
        if self.mode == "save":
            if out_dir is None:
                raise ValueError("rerun mode 'save' needs out_dir")
            out_dir = Path(out_dir)
            out_dir.mkdir(parents=True, exist_ok=True)
            self.rrd_path = out_dir / RRD_NAME
            rec.save(self.rrd_path, default_blueprint=blueprint)
            return
        if self.mode == "connect":
            self.grpc_url = url or viewer.grpc_url(viewer.DEFAULT_GRPC_PORT)
            parts = urlsplit(self.grpc_url)
            host = parts.hostname or viewer.LOOPBACK
            port = parts.port or viewer.DEFAULT_GRPC_PORT
            if not viewer.port_in_use(port, host):
                raise ConnectionError(
                    f"no Rerun viewer or server listens at {self.grpc_url}; start one "
                    f"(e.g. `rerun --serve-grpc --bind {viewer.LOOPBACK}`) or use --rerun save"
                )
            rec.connect_grpc(self.grpc_url, default_blueprint=blueprint)
            return
        log_dir = None if out_dir is None else Path(out_dir)
        if self.mode == "spawn":
            port = grpc_port or viewer.DEFAULT_GRPC_PORT
            if not viewer.port_in_use(port):
                log = log_dir / "rerun_viewer.log" if log_dir else None
                self._viewer = viewer.spawn_desktop_viewer(port, log)
            self.grpc_url = viewer.grpc_url(port)
            rec.connect_grpc(self.grpc_url, default_blueprint=blueprint)
            return
        # serve-web
        self._server = viewer.WebViewerServer(
            grpc_port or viewer.DEFAULT_GRPC_PORT,
            web_port or viewer.DEFAULT_WEB_PORT,
            log_dir / "rerun_server.log" if log_dir else None,
        )
        self.grpc_url = self._server.grpc_url
        self.viewer_url = self._server.viewer_url
        rec.connect_grpc(self.grpc_url, default_blueprint=blueprint)
        print(f"Rerun web viewer: {self.viewer_url}", file=sys.stderr, flush=True)

    # ------------------------------------------------------------------ logging

    def _active(self) -> bool:
        if self._closed:
            raise RuntimeError("this RerunSink is closed")
        return self._rec is not None

    def _style(self, entity: str, spec: bp.Series | None, label: str, points: bool = False) -> None:
        """Log the static look of a series the first time it appears."""
        if entity in self._styled:
            return
        self._styled.add(entity)
        rr = self._rr
        if points:
            style = rr.SeriesPoints(
                names=label, colors=spec.color if spec else None, marker_sizes=[1.5]
            )
        else:
            style = rr.SeriesLines(
                names=label,
                colors=spec.color if spec else None,
                widths=[spec.width if spec else 1.5],
                interpolation_mode="StepAfter" if spec is not None and spec.step else None,
            )
        self._rec.log(entity, style, static=True)

    def _time(self, t_ns: np.ndarray) -> Any:
        return self._rr.TimeColumn(bp.TIMELINE, duration=t_ns)

    def _send(self, entity: str, time_column: Any, values: np.ndarray) -> None:
        self._rec.send_columns(
            entity, indexes=[time_column], columns=self._rr.Scalars.columns(scalars=values)
        )

    def _send_with_gaps(self, entity: str, t_ns: np.ndarray, values: np.ndarray) -> None:
        """Log the finite ``values``; the first non-finite sample after a drawn one becomes an
        empty row (a clear), which breaks the line. Leading gaps need no row."""
        finite = np.isfinite(values)
        before = np.concatenate(([entity in self._open], finite[:-1]))
        rows = finite | before  # a value, or the first sample of a gap
        if finite[-1]:
            self._open.add(entity)
        else:
            self._open.discard(entity)
        if not rows.any():
            return
        columns = self._rr.Scalars.columns(scalars=values[finite])
        self._rec.send_columns(
            entity,
            indexes=[self._time(t_ns[rows])],
            columns=columns.partition(finite[rows].astype(np.int32)),
        )

    def log_columns(self, t_s: np.ndarray, columns: Mapping[str, np.ndarray]) -> None:
        """Log samples at plant times ``t_s`` [s] for named series (CSV column names).

        Each column has one value per time; non-finite values (NaN: "not yet available") are
        not drawn and break the line. The optional column
        :data:`~hil_bench.monitor.blueprint.OBSERVERS_VALID` (1 valid, 0 not) is not drawn: the
        observer series are treated as NaN where it is 0.
        """
        if not self._active():
            return
        t = np.asarray(t_s, dtype=np.float64)
        if t.ndim != 1:
            raise ValueError(f"t_s must be one-dimensional, got shape {t.shape}")
        if t.size == 0:
            return
        arrays = {key: np.asarray(column, dtype=np.float64) for key, column in columns.items()}
        for key, values in arrays.items():
            if values.shape != t.shape:
                raise ValueError(f"column {key!r} has shape {values.shape}, times {t.shape}")
        valid = arrays.pop(bp.OBSERVERS_VALID, None)
        t_ns = _time_ns(t)
        shared = self._time(t_ns)  # one time column for every series without gaps
        for key, values in arrays.items():
            spec = bp.SERIES.get(key)
            if valid is not None and spec is not None and spec.observer:
                values = np.where(valid > 0, values, np.nan)
            entity = bp.series_entity(key)
            if np.isfinite(values).all():
                self._style(entity, spec, spec.label if spec else key)
                self._send(entity, shared, values)
                self._open.add(entity)
                continue
            if entity not in self._styled and not np.isfinite(values).any():
                continue  # nothing drawn yet: no style, no entity
            self._style(entity, spec, spec.label if spec else key)
            self._send_with_gaps(entity, t_ns, values)

    def log_edges(self, t_s: np.ndarray) -> None:
        """Log encoder edge instants [s] as the interval to the previous edge [µs] at each edge.

        The interval pattern shows the encoder's angle errors (eccentricity: once per
        revolution) directly; the first edge ever logged has no interval and is skipped.
        """
        if not self._active():
            return
        t = np.asarray(t_s, dtype=np.float64).ravel()
        if t.size == 0:
            return
        last = np.nan if self._last_edge_s is None else self._last_edge_s
        prev = np.concatenate(([last], t[:-1]))
        self._last_edge_s = float(t[-1])
        dt_us = (t - prev) * 1e6
        keep = np.isfinite(dt_us)
        if not keep.any():
            return
        entity = bp.EDGE_INTERVAL_ENTITY
        self._style(entity, bp.EDGE_INTERVAL, bp.EDGE_INTERVAL.label, points=True)
        self._send(entity, self._time(_time_ns(t[keep])), dt_us[keep])

    def log_event(self, t_s: float, kind: str, text: str) -> None:
        """Log one event (fault injected/detected, phase change, watchdog, ...) to the text log."""
        if not self._active():
            return
        rr = self._rr
        level = bp.EVENT_LEVELS.get(kind, "INFO")
        self._rec.send_columns(
            bp.event_entity(kind),
            indexes=[self._time(_time_ns(np.array([t_s], dtype=np.float64)))],
            columns=rr.TextLog.columns(text=[text], level=[level]),
        )

    def log_link_stats(self, t_s: float, stats: Mapping[str, float]) -> None:
        """Log link statistics (sent, received, lost, corrupt, duplicates, bus_load, ...) at t_s."""
        if not self._active():
            return
        time_column = self._time(_time_ns(np.array([t_s], dtype=np.float64)))
        for key, value in stats.items():
            v = float(value)
            if not np.isfinite(v):
                continue
            entity = bp.link_entity(key)
            spec = bp.LINK_SERIES.get(key)
            self._style(entity, spec, spec.label if spec else key)
            self._send(entity, time_column, np.array([v]))

    # ------------------------------------------------------------------ lifecycle

    def close(self) -> None:
        """Flush everything; a saved ``.rrd`` is complete when this returns. Idempotent.

        A failed flush to a file raises; a viewer that went away during a live run (spawn,
        connect, serve-web) is reported on stderr instead, so the run's own outputs survive.
        """
        if self._closed:
            return
        self._closed = True
        try:
            if self._rec is not None:
                try:
                    self._rec.flush(timeout_sec=FLUSH_TIMEOUT_S)
                except RuntimeError as exc:
                    if self.mode == "save":
                        raise
                    print(f"rerun: could not flush to {self.grpc_url}: {exc}", file=sys.stderr)
                finally:
                    self._rec.disconnect()
        finally:
            self._stop_server()

    def _stop_server(self) -> None:
        server, self._server = self._server, None
        if server is not None:
            server.stop()

    def __enter__(self) -> RerunSink:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __del__(self) -> None:
        with contextlib.suppress(Exception):
            self._stop_server()
