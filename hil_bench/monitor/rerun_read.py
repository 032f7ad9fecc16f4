"""Read a recording written by :class:`~hil_bench.monitor.rerun_sink.RerunSink` back into
arrays: what each series draws, where its line breaks, its style, and the blueprint's views.

For tests and offline checks. It uses the SDK's own reader, ``rerun.chunk.RrdReader`` (in
rerun-sdk 0.46 the older ``rerun.recording`` / ``rerun.dataframe`` readers are gone, and the
DataFrame query ``ChunkStore.reader`` needs ``datafusion``, which the bench does not install),
and only turns its Arrow chunks into numpy arrays and plain values.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from hil_bench.monitor.blueprint import TIMELINE

if TYPE_CHECKING:
    from pathlib import Path

    import pyarrow as pa

SCALARS = "Scalars:scalars"


@dataclass
class RrdContents:
    """What a ``.rrd`` written by ``RerunSink`` holds."""

    #: entity → (plant time [ns] sorted ascending, value) of every drawn sample
    scalars: dict[str, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)
    #: entity → plant times [ns] of the empty (cleared) rows, where the line is broken
    gaps: dict[str, np.ndarray] = field(default_factory=dict)
    #: entity → [(plant time [ns], level, text)] sorted by time
    texts: dict[str, list[tuple[int, str, str]]] = field(default_factory=dict)
    #: entity → static component (e.g. ``"SeriesLines:names"``) → its first value
    styles: dict[str, dict[str, Any]] = field(default_factory=dict)
    #: blueprint views as (class, display name, origin)
    views: list[tuple[str, str, str]] = field(default_factory=list)
    #: view origin → (y min, y max) of the views whose y-axis range the blueprint sets
    y_ranges: dict[str, tuple[float, float]] = field(default_factory=dict)
    #: display names of the blueprint's named containers (the tabs)
    containers: list[str] = field(default_factory=list)
    recording_name: str | None = None


def _first(column: pa.Array) -> Any:
    row = column.to_pylist()[0]
    return row[0] if isinstance(row, list) and row else row


def read_rrd(path: Path) -> RrdContents:
    """Read a recording written by ``RerunSink`` (see the module doc)."""
    import pyarrow as pa
    from rerun.chunk import RrdReader

    reader = RrdReader(path)
    out = RrdContents()
    drawn: dict[str, list[tuple[np.ndarray, np.ndarray]]] = {}
    gaps: dict[str, list[np.ndarray]] = {}
    for chunk in reader.stream():
        rb = chunk.to_record_batch()
        names = rb.schema.names
        entity = chunk.entity_path
        if chunk.is_static:
            if entity == "/__properties" and "RecordingInfo:name" in names:
                out.recording_name = _first(rb.column("RecordingInfo:name"))
            else:
                comps = out.styles.setdefault(entity, {})
                for n in names:
                    if not n.startswith("rerun.controls"):
                        comps[n] = _first(rb.column(n))
            continue
        if TIMELINE not in names:
            continue
        t_ns = np.asarray(rb.column(TIMELINE).cast(pa.int64()).to_numpy(), dtype=np.int64)
        if SCALARS in names:
            column = rb.column(SCALARS)
            # one scalar per drawn row; an empty row is a clear: the line breaks there
            lengths = column.value_lengths().fill_null(0).to_numpy(zero_copy_only=False)
            values = column.flatten().to_numpy(zero_copy_only=False)
            drawn.setdefault(entity, []).append(
                (t_ns[lengths > 0], np.asarray(values, dtype=np.float64))
            )
            if (lengths == 0).any():
                gaps.setdefault(entity, []).append(t_ns[lengths == 0])
        if "TextLog:text" in names:
            texts = [row[0] for row in rb.column("TextLog:text").to_pylist()]
            levels = [row[0] for row in rb.column("TextLog:level").to_pylist()]
            rows = zip(t_ns.tolist(), levels, texts, strict=True)
            out.texts.setdefault(entity, []).extend(rows)
    for entity, parts in drawn.items():
        t = np.concatenate([p[0] for p in parts])
        v = np.concatenate([p[1] for p in parts])
        order = np.argsort(t, kind="stable")
        out.scalars[entity] = (t[order], v[order])
    out.gaps = {entity: np.sort(np.concatenate(parts)) for entity, parts in gaps.items()}
    for entity in out.texts:
        out.texts[entity].sort(key=lambda row: row[0])
    _read_blueprint(reader, out)
    return out


def _read_blueprint(reader: Any, out: RrdContents) -> None:
    """Views, tabs and y-axis ranges of the blueprint stores in the file.

    A view's property archetypes (e.g. its ``ScalarAxis``) are logged under the view's own
    entity ``/view/<id>/<Archetype>``, so ranges are joined to origins through the view id.
    """
    origins: dict[str, str] = {}
    ranges: dict[str, tuple[float, float]] = {}
    for store in reader.blueprints():
        for chunk in reader.stream(store=store):
            rb = chunk.to_record_batch()
            names = rb.schema.names
            entity = chunk.entity_path
            if "ViewBlueprint:class_identifier" in names:
                origin = _first(rb.column("ViewBlueprint:space_origin"))
                out.views.append(
                    (
                        _first(rb.column("ViewBlueprint:class_identifier")),
                        _first(rb.column("ViewBlueprint:display_name")),
                        origin,
                    )
                )
                origins[entity] = origin
            elif "ContainerBlueprint:display_name" in names:
                out.containers.append(_first(rb.column("ContainerBlueprint:display_name")))
            elif "ScalarAxis:range" in names:
                lo, hi = _first(rb.column("ScalarAxis:range"))
                ranges[entity.rsplit("/", 1)[0]] = (float(lo), float(hi))
    out.y_ranges = {origins[v]: r for v, r in ranges.items() if v in origins}
