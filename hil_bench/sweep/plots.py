"""The sweep's PNGs: efficiency against each swept dimension, and a heat map of two.

Drawn with matplotlib's object API on the Agg canvas (no pyplot state, no display needed).

- ``efficiency_vs_<key>.png`` for each dimension: efficiency over its steps, one line per
  combination of the other dimensions (up to ten; beyond that every point as a dot and the mean
  as a line). A numeric single-key dimension is a numeric axis; anything else is categorical.
- ``heatmap_efficiency.png`` when two or more dimensions are swept: rows the first dimension,
  columns the second, one panel per combination of the others (up to twelve; beyond that the
  mean over them). A point without an efficiency (the stop did not finish) is a grey cell.
"""

from __future__ import annotations

import itertools
import math
import re
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from hil_bench.sweep.results import PointResult
from hil_bench.sweep.spec import Dimension, SweepSpec

MAX_LINES = 10
MAX_PANELS = 12


def _label(dim: Dimension) -> str:
    return " / ".join(dim.keys)


def _step_label(step: tuple[str, ...]) -> str:
    return " / ".join(step)


def _numeric(dim: Dimension) -> list[float] | None:
    if len(dim.keys) != 1:
        return None
    try:
        return [float(step[0]) for step in dim.steps]
    except ValueError:
        return None


def slug(text: str) -> str:
    """A file-name-safe form of a key path."""
    return re.sub(r"[^A-Za-z0-9]+", "_", text).strip("_")


def _grid(spec: SweepSpec, results: Sequence[PointResult]) -> np.ndarray:
    """Efficiency as an array with one axis per dimension (NaN where missing)."""
    shape = tuple(len(d) for d in spec.dimensions)
    values = np.full(shape, np.nan)
    for r in results:
        index = np.unravel_index(r.point.index, shape)
        values[index] = r.efficiency if r.efficiency is not None else np.nan
    return values


def plot_efficiency_vs_keys(
    spec: SweepSpec, results: Sequence[PointResult], out: Path
) -> list[Path]:
    """One PNG per dimension; returns the files written."""
    values = _grid(spec, results)
    written = []
    for axis, dim in enumerate(spec.dimensions):
        numeric = _numeric(dim)
        x = np.array(numeric) if numeric is not None else np.arange(len(dim))
        moved = np.moveaxis(values, axis, -1).reshape(-1, len(dim))
        others = [d for i, d in enumerate(spec.dimensions) if i != axis]
        combos = list(itertools.product(*(d.steps for d in others)))
        fig = Figure(figsize=(7.0, 4.5), layout="constrained")
        ax = fig.add_subplot()
        if len(combos) <= MAX_LINES:
            for combo, series in zip(combos, moved, strict=True):
                name = ", ".join(
                    f"{_label(d)}={_step_label(s)}" for d, s in zip(others, combo, strict=True)
                )
                ax.plot(x, series, marker="o", label=name or None)
            if others:
                ax.legend(fontsize="small")
        else:
            for series in moved:
                ax.plot(x, series, "o", color="0.6", markersize=3)
            with np.errstate(all="ignore"):
                mean = np.array(
                    [np.nanmean(c) if np.isfinite(c).any() else np.nan for c in moved.T]
                )
            ax.plot(x, mean, marker="o", color="C0", label="mean over the other keys")
            ax.legend(fontsize="small")
        if numeric is None:
            ax.set_xticks(x, [_step_label(s) for s in dim.steps], rotation=30, ha="right")
        ax.set_xlabel(_label(dim))
        ax.set_ylabel("efficiency")
        ax.grid(True, alpha=0.3)
        ax.set_title(f"efficiency against {_label(dim)}")
        path = out / f"efficiency_vs_{slug(_label(dim))}.png"
        fig.savefig(path, dpi=100)
        written.append(path)
    return written


def plot_heatmap(spec: SweepSpec, results: Sequence[PointResult], out: Path) -> Path | None:
    """The heat map of the first two dimensions (None when fewer than two are swept)."""
    if len(spec.dimensions) < 2:
        return None
    values = _grid(spec, results)
    rows, cols, rest = spec.dimensions[0], spec.dimensions[1], spec.dimensions[2:]
    panels = values.reshape(len(rows), len(cols), -1)
    combos = list(itertools.product(*(d.steps for d in rest)))
    if len(combos) > MAX_PANELS:
        with np.errstate(all="ignore"):
            panels = np.nanmean(panels, axis=2, keepdims=True)
        titles = [f"mean over {', '.join(_label(d) for d in rest)}"]
    else:
        titles = [
            ", ".join(f"{_label(d)}={_step_label(s)}" for d, s in zip(rest, c, strict=True))
            for c in combos
        ]
    n = panels.shape[2]
    ncols = min(n, 3)
    nrows = math.ceil(n / ncols)
    fig = Figure(
        figsize=(1.2 + 0.9 * len(cols) * ncols + 1.5, 1.0 + 0.5 * len(rows) * nrows + 0.6),
        layout="constrained",
    )
    axes = fig.subplots(nrows, ncols, squeeze=False)
    finite = panels[np.isfinite(panels)]
    vmin, vmax = (float(finite.min()), float(finite.max())) if finite.size else (0.0, 1.0)
    image = None
    for k in range(nrows * ncols):
        ax = axes.flat[k]
        if k >= n:
            ax.set_visible(False)
            continue
        grid = np.ma.masked_invalid(panels[:, :, k])
        ax.set_facecolor("0.85")
        image = ax.imshow(grid, cmap="viridis", vmin=vmin, vmax=vmax, aspect="auto")
        for (i, j), value in np.ndenumerate(panels[:, :, k]):
            text = f"{value:.3f}" if np.isfinite(value) else "—"
            shade = "white" if np.isfinite(value) and value < (vmin + vmax) / 2 else "black"
            ax.text(j, i, text, ha="center", va="center", fontsize="small", color=shade)
        ax.set_xticks(
            range(len(cols)), [_step_label(s) for s in cols.steps], rotation=30, ha="right"
        )
        ax.set_yticks(range(len(rows)), [_step_label(s) for s in rows.steps])
        ax.set_xlabel(_label(cols))
        ax.set_ylabel(_label(rows))
        if titles[k]:
            ax.set_title(titles[k], fontsize="medium")
    if image is not None:
        fig.colorbar(image, ax=axes, label="efficiency")
    path = out / "heatmap_efficiency.png"
    fig.savefig(path, dpi=100)
    return path
