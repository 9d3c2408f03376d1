"""What a figure shows, for the tests: every figure a module saves through
wamrc.experiments.figures.save_figure, captured with the file it wrote, and the data of its
curves by label, so that a test asserts what is drawn (not only that a PNG exists)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from PIL import Image

from wamrc.experiments import figures

PNG = b"\x89PNG\r\n\x1a\n"


class Drawn:
    """The figures saved while installed: {file name: Figure}."""

    def __init__(self, monkeypatch, *modules) -> None:
        self.saved: dict[str, Figure] = {}
        original = figures.save_figure

        def save(figure: Figure, path, dpi: int = 150) -> Path:
            written = original(figure, path, dpi)
            self.saved[Path(path).name] = figure
            assert_png_of(written, figure, dpi)
            return written

        for module in modules:
            monkeypatch.setattr(module, "save_figure", save)

    def __getitem__(self, name: str) -> Figure:
        return self.saved[name]


def assert_png_of(path: Path, figure: Figure, dpi: int = 150) -> None:
    """`path` is a PNG of `figure`'s size in pixels that is not blank."""
    assert path.read_bytes()[:8] == PNG, path
    image = np.asarray(Image.open(path).convert("L"), dtype=float)
    width, height = figure.get_size_inches() * dpi
    assert image.shape == (round(height), round(width)), (path, image.shape)
    assert image.std() > 5.0, f"{path}: a blank image"


def curves(axes) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """The labelled lines of one axes: {label: (x, y)}."""
    return {line.get_label(): (np.asarray(line.get_xdata(), dtype=float), np.asarray(line.get_ydata(), dtype=float))
            for line in axes.get_lines() if not line.get_label().startswith("_")}


def bars(axes) -> np.ndarray:
    """The heights of one axes' bars, left to right."""
    patches = sorted(axes.patches, key=lambda patch: patch.get_x())
    return np.array([patch.get_height() for patch in patches])
