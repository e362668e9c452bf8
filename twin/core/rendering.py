"""Matplotlib without pyplot for every figure of the package: figures are `Figure` objects
on their own Agg canvas (no backend chosen, no pyplot figure manager: nothing to close,
nothing that leaks, notebooks and threads alike) until the edge (a report, a CLI file) turns
them into bytes here, in the format and resolution the caller chose (`figure_style`: PNG at
150 dpi unless told, SVG or PDF for a paper). In a notebook a figure shows itself inline
(`_repr_png_`)."""

from __future__ import annotations

import io
import math
import warnings
from contextlib import contextmanager
from contextvars import ContextVar
from dataclasses import dataclass

import matplotlib
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from PIL import Image

from twin.core.errors import InputError

_FIGURE_KEYS = ("figsize", "dpi", "layout", "facecolor")
FIGURE_FORMATS = ("png", "svg", "pdf")
DPI_RANGE = (72, 1200)


@dataclass(frozen=True)
class FigureStyle:
    """How figures leave the package: the file format and the resolution of a PNG (and of
    the images, such as a height map, inside an SVG or PDF)."""
    format: str = "png"
    dpi: int = 150


# The style of the command (or `with figure_style(...)` block) running: every figure of one
# command goes out alike without each result's files() carrying it. A context variable, so
# that two threads (or notebooks' tasks) each keep their own; a figure is drawn on the thread
# that asked for it.
_STYLE: ContextVar[FigureStyle] = ContextVar("figure_style", default=FigureStyle())


@contextmanager
def figure_style(format: str = "png", dpi: int = FigureStyle.dpi):
    if format not in FIGURE_FORMATS:
        raise InputError(f"figure format {format!r}: one of {', '.join(FIGURE_FORMATS)}")
    if not DPI_RANGE[0] <= dpi <= DPI_RANGE[1]:
        raise InputError(f"dpi {dpi}: from {DPI_RANGE[0]} to {DPI_RANGE[1]}")
    token = _STYLE.set(FigureStyle(format, int(dpi)))
    try:
        yield _STYLE.get()
    finally:
        _STYLE.reset(token)


def figure_name(stem: str) -> str:
    """The file name a figure called `stem` gets in the current style."""
    return f"{stem}.{_STYLE.get().format}"


def figure_bytes(fig) -> bytes:
    """The figure as the current style's file: PNG (figure_png), or SVG/PDF with the same
    tight box and no date or random ids (equal figures, equal bytes)."""
    style = _STYLE.get()
    if style.format == "png":
        return figure_png(fig, style.dpi)
    buffer = io.BytesIO()
    fixed = {"svg": {"Date": None}, "pdf": {"CreationDate": None, "ModDate": None}}[style.format]
    with matplotlib.rc_context({"svg.hashsalt": "spindle-twin", "svg.fonttype": "path"}):
        fig.savefig(buffer, format=style.format, dpi=style.dpi, bbox_inches="tight", pad_inches=0.1,
                    metadata=fixed)
    return buffer.getvalue()


class PlotFigure(Figure):
    """A Figure that IPython shows as the PNG the package would write."""

    def _repr_png_(self) -> bytes:
        return figure_png(self)


def figure(**options) -> PlotFigure:
    """A new figure (Figure's own keywords: figsize, layout, …) on an Agg canvas."""
    fig = PlotFigure(**options)
    FigureCanvasAgg(fig)
    return fig


def subplots(nrows: int = 1, ncols: int = 1, **options):
    """(figure, axes) as pyplot's subplots gives them, without pyplot."""
    fig = figure(**{k: options.pop(k) for k in _FIGURE_KEYS if k in options})
    return fig, fig.subplots(nrows, ncols, **options)


def on_axes(ax=None, **options):
    """(figure, axes): the user's axes (to compose a figure of their own) and its figure,
    else a new single-axes figure with these options."""
    return (ax.figure, ax) if ax is not None else subplots(**options)


def figure_png(fig, dpi: int | None = None, pad_inches: float = 0.1) -> bytes:
    """The figure as PNG bytes at `dpi` (the current style's unless given) cropped to its ink and a pad (savefig's "tight" box), no
    timestamp or software tag (equal figures, equal bytes). It is
    drawn once and the drawing cropped, the pad filled with the face colour where it
    reaches past the canvas: savefig's tight box lays every text out twice, which took a
    fifth of the main job. Ink past the canvas, which a crop would cut, goes to savefig,
    which grows the canvas instead."""
    dpi = _STYLE.get().dpi if dpi is None else dpi
    fig.set_dpi(dpi)
    canvas = fig.canvas if isinstance(fig.canvas, FigureCanvasAgg) else FigureCanvasAgg(fig)
    canvas.draw()
    ink = fig.get_tightbbox(canvas.get_renderer())
    width, height = canvas.get_width_height()
    buffer = io.BytesIO()
    if ink.x0 < 0 or ink.y0 < 0 or ink.x1 * dpi > width or ink.y1 * dpi > height:
        fig.savefig(buffer, format="png", dpi=dpi, bbox_inches="tight", pad_inches=pad_inches,
                    metadata={"Software": None})
    else:
        box = ink.padded(pad_inches)
        left, right = math.floor(box.x0 * dpi), math.ceil(box.x1 * dpi)
        top, bottom = math.floor(height - box.y1 * dpi), math.ceil(height - box.y0 * dpi)
        image = np.empty((bottom - top, right - left, 4), dtype=np.uint8)
        image[:] = np.round(np.array(fig.get_facecolor()) * 255)
        drawn = np.asarray(canvas.buffer_rgba())[max(top, 0):bottom, max(left, 0):right]
        image[max(-top, 0):max(-top, 0) + drawn.shape[0], max(-left, 0):max(-left, 0) + drawn.shape[1]] = drawn
        Image.fromarray(image).save(buffer, format="png", dpi=(dpi, dpi))
    return buffer.getvalue()


def psd_axes(title: str, ax=None):
    """A profile-PSD figure's (figure, axes): nm²·mm over mm⁻¹, log-log, gridded; `ax` given,
    that axes in its own figure. The bottom margin leaves room for the decades' superscripts
    above the x label: with the default one the label ends below the canvas and figure_png
    takes savefig's second layout."""
    new = ax is None
    fig, ax = on_axes(ax, figsize=(9, 4))
    if new:
        fig.subplots_adjust(bottom=0.14)
    ax.set(xscale="log", yscale="log", xlabel="spatial frequency (mm⁻¹)", ylabel="PSD (nm²·mm)", title=title)
    ax.grid(alpha=0.3, which="both")
    return fig, ax


def mark_frequencies(ax, marks: dict[str, float], span: tuple[float, float], log: bool = False) -> None:
    """Dashed vertical lines at the marks, labelled at the top; labels closer than 4 % of
    the axis span (linear, or decades on a log axis) step down, so that neighbours such as
    the tilt whirls and the CTFs stay readable."""
    def position(value):
        return np.log10(value) if log else value

    width = position(span[1]) - position(span[0])
    level, previous = 0, -np.inf
    for label, value in sorted(marks.items(), key=lambda item: item[1]):
        if not np.isfinite(value) or value <= 0 and log:
            continue
        with warnings.catch_warnings():  # a log axis that got no curve warns about its limits
            warnings.simplefilter("ignore", UserWarning)
            ax.axvline(value, color="0.5", lw=0.6, ls="--")
        level = level + 1 if position(value) - previous < 0.04 * width else 0
        previous = position(value)
        ax.text(value, 0.97 - 0.16 * (level % 5), f" {label}", fontsize=7, va="top", ha="left",
                transform=ax.get_xaxis_transform(), bbox={"fc": "white", "ec": "none", "alpha": 0.7, "pad": 0.5})
