"""Report-quality matplotlib figures: titled, labelled axes with units, legends and a grid.

Uses matplotlib's object-oriented API with the Agg canvas only (no pyplot, no global backend
switch, no windows), so it works headless and in parallel tests. PNGs are written without a
timestamp or software tag, so the same data gives the same file.

    figure, axes = new_figure(rows=2, title="Case 1: position")
    axes[0].plot(t, q, label="RC")
    label_axes(axes[0], "time t [s]", "position q [rad]")
    save_figure(figure, "results/case1/fig9.png")
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from gen.files import write_atomically

COLORS = {"RC": "tab:blue", "CT": "tab:red", "PD": "tab:green", "CT-RC": "tab:orange", "reference": "black"}
"""One colour per controller (case2's rc, ct and the baselines pd, ct-rc), the same in every figure."""


def new_figure(rows: int = 1, columns: int = 1, title: str | None = None,
               size: tuple[float, float] | None = None,
               sharex: bool = True) -> tuple[Figure, np.ndarray]:
    """A figure with a rows x columns grid of axes (always returned as a flat array)."""
    if size is None:
        size = (9.0, 2.2 + 2.6 * rows)
    figure = Figure(figsize=size, layout="constrained")
    FigureCanvasAgg(figure)
    axes = figure.subplots(rows, columns, sharex=sharex, squeeze=False).ravel()
    if title is not None:
        figure.suptitle(title, fontsize=13)
    return figure, axes


def label_axes(axes: Axes, xlabel: str, ylabel: str, title: str | None = None,
               legend: bool = True) -> None:
    """Axis labels (give units in brackets), optional title, grid, and a legend if labelled."""
    axes.set_xlabel(xlabel)
    axes.set_ylabel(ylabel)
    if title is not None:
        axes.set_title(title, fontsize=11)
    axes.grid(True, which="major", alpha=0.5)
    axes.grid(True, which="minor", alpha=0.15)
    if legend and axes.get_legend_handles_labels()[0]:
        axes.legend(loc="best", framealpha=0.9)


def save_figure(figure: Figure, path: str | Path, dpi: int = 150) -> Path:
    """Write `figure` as PNG to `path` (parent folders created) atomically (gen.files); returns
    the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    image = io.BytesIO()
    figure.savefig(image, format="png", dpi=dpi, metadata={"Software": None})
    write_atomically(path, image.getvalue())
    return path
