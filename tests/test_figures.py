"""PNG output of the figures: drawn once and cropped, it matches matplotlib's own tight box."""

import io

import numpy as np
from PIL import Image

from twin.figures import figure_png, plt


def _ink_margins(png: bytes) -> tuple[tuple[int, int], list[int]]:
    """Image size and the blank margins (left, top, right, bottom) around the ink, px."""
    pixels = np.asarray(Image.open(io.BytesIO(png)).convert("L"))
    rows, cols = np.nonzero(pixels < 250)
    height, width = pixels.shape
    return (width, height), [cols.min(), rows.min(), width - 1 - cols.max(), height - 1 - rows.max()]


def _figure(layout=None, outside=False):
    fig, axes = plt.subplots(2, 1, figsize=(6, 4), layout=layout)
    for ax in axes:
        ax.semilogy(np.linspace(1, 9, 50), np.exp(np.linspace(0, 6, 50)), label="curve")
        ax.set_ylabel("PSD (nm²/Hz)")
    axes[0].legend()
    fig.suptitle("a title")
    if outside:
        fig.text(1.02, 0.5, "ink past the canvas")
    return fig


def _savefig_tight(fig) -> bytes:
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=110, bbox_inches="tight", metadata={"Software": None})
    plt.close(fig)
    return buffer.getvalue()


def test_the_cropped_drawing_has_matplotlibs_tight_size_and_margins_to_a_pixel():
    for layout in (None, "constrained"):
        (size, margins), (reference_size, reference_margins) = (_ink_margins(figure_png(_figure(layout))),
                                                                _ink_margins(_savefig_tight(_figure(layout))))
        assert np.abs(np.subtract(size, reference_size)).max() <= 2, (layout, size, reference_size)
        assert np.abs(np.subtract(margins, reference_margins)).max() <= 2, (layout, margins, reference_margins)
        assert min(margins) >= 0.1 * 110 - 3  # the 0.1-inch pad, face colour where the canvas ended


def test_ink_past_the_canvas_is_kept_not_cut():
    """A crop cannot show what the canvas never held: such a figure grows as savefig grows it."""
    canvas_width = 6 * 110
    (width, _), margins = _ink_margins(figure_png(_figure(outside=True)))
    # Wider than the canvas, and inked out to the pad: the text is there, not a blank strip.
    assert width > canvas_width + 50 and abs(margins[2] - 0.1 * 110) <= 3, (width, margins)


def test_equal_figures_give_equal_bytes():
    assert figure_png(_figure()) == figure_png(_figure())
