"""Matplotlib, headless, for every figure of the package: figures are Figure objects
until the edge (a report, a CLI file) turns them into PNG bytes here."""

from __future__ import annotations

import io

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def figure_png(fig) -> bytes:
    """The figure as PNG bytes (no timestamp or software tag: equal figures, equal bytes);
    the figure is closed."""
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=110, bbox_inches="tight", metadata={"Software": None})
    plt.close(fig)
    return buffer.getvalue()
