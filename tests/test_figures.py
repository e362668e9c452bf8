"""PNG output of the figures: drawn once and cropped, it matches matplotlib's own tight box."""

import io

import numpy as np
import pytest
from PIL import Image

from twin.core.rendering import figure_png, subplots


def _ink_margins(png: bytes) -> tuple[tuple[int, int], list[int]]:
    """Image size and the blank margins (left, top, right, bottom) around the ink, px."""
    pixels = np.asarray(Image.open(io.BytesIO(png)).convert("L"))
    rows, cols = np.nonzero(pixels < 250)
    height, width = pixels.shape
    return (width, height), [cols.min(), rows.min(), width - 1 - cols.max(), height - 1 - rows.max()]


def _figure(layout=None, outside=False):
    fig, axes = subplots(2, 1, figsize=(6, 4), layout=layout)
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


def test_figures_need_no_pyplot_and_show_themselves_in_a_notebook():
    """No module picks a backend or imports pyplot (a notebook keeps its inline backend,
    nothing is left open: 50 figures leave no pyplot figure manager), and a figure's
    _repr_png_ is the PNG the package writes."""
    import ast
    from pathlib import Path

    from matplotlib._pylab_helpers import Gcf

    root = Path(__file__).resolve().parents[1]
    for path in [*root.glob("twin/**/*.py"), *root.glob("surface/**/*.py")]:
        for node in ast.walk(ast.parse(path.read_text())):
            names = ([a.name for a in node.names] if isinstance(node, ast.Import) else
                     [f"{node.module}.{a.name}" for a in node.names] if isinstance(node, ast.ImportFrom) else [])
            assert not any(n.startswith("matplotlib.pyplot") for n in names), path
            assert not (isinstance(node, ast.Attribute) and node.attr == "use"
                        and getattr(node.value, "id", None) == "matplotlib"), path
    figures = [_figure() for _ in range(50)]
    assert Gcf.get_num_fig_managers() == 0
    assert figures[0]._repr_png_() == figure_png(figures[1])


def test_both_reports_mark_the_lower_ctf_as_f_theta_as_table_5_4_does(tmp_path, monkeypatch):
    """Table 5.4 at 3000 rpm: f_θ = 1953 Hz, f_φ = 2001 Hz. The run report's marks and
    `analyze --case`'s come from one function and agree with it."""
    import surface.metrology.analysis
    from twin.cli import main
    from twin.model.case import load_case
    from twin.outputs.run_report import characteristic_marks

    case = load_case("updt", {"process": {"speed_rpm": 3000.0}})
    run_marks = characteristic_marks(case)
    # within the 3 Hz validate allows Table 5.4 (its ±1 Hz and the preset's rounded inertias)
    assert run_marks["CTF θ"] == pytest.approx(1953, abs=3) and run_marks["CTF φ"] == pytest.approx(2001, abs=3)
    seen = {}
    drawn = surface.metrology.analysis.analysis_files

    def spy(surface_, analysis, name, marks=None):
        seen.update(marks or {})
        return drawn(surface_, analysis, name, marks)

    monkeypatch.setattr(surface.metrology.analysis, "analysis_files", spy)
    rng = np.random.default_rng(2)
    np.savetxt(tmp_path / "m.txt", rng.normal(0, 1e-3, (40, 60)))
    from click.testing import CliRunner

    result = CliRunner().invoke(main, ["analyze", str(tmp_path / "m.txt"), "--spacing-um", "0.5", "--height-unit",
                                       "um", "--case", "updt", "--set", "process.speed_rpm=3000", "--out",
                                       str(tmp_path / "a")])
    assert result.exit_code == 0, result.output
    from surface.metrology.analysis import Machining, feed_marks

    expected = feed_marks(Machining("turning", 3000.0, case.process.feed_per_rev * 1e6), run_marks)
    assert seen == pytest.approx(expected)
    assert "CTF θ" in seen


def test_a_plot_drawn_into_the_users_axes_draws_there_and_nowhere_else():
    """OptimizeResult.plot(ax) and Analysis.plot_psd(ax=…) compose into a figure of the
    user's: the curves land on the axes given, the figure gains no other axes."""
    import twin
    from twin.core.rendering import subplots

    patch = twin.cut(twin.Case.preset("updt"), twin.Patch(name="p", radius_mm=1.0, feed_mm=0.04, cross_mm=0.1),
                     "exact")
    fig, (left, right) = subplots(1, 2, figsize=(10, 4))
    twin.analyze(patch).plot_psd(ax=right)
    assert fig.axes == [left, right] and right.lines and not left.lines and right.get_xscale() == "log"
    best = twin.optimize(twin.Case.preset("uprm"), 4000.0, 4040.0, 20.0, confirm_with_twin=False)
    assert best.plot(ax=left) is fig and [len(line.get_xdata()) for line in left.lines][0] == 3
    assert fig.axes == [left, right]


def test_error_motion_polar_plots_carry_a_radial_scale_in_nm_and_the_iso_values():
    from twin.outputs.plots import error_motion_polar

    phi = np.linspace(0, 2 * np.pi, 64, endpoint=False)
    table = 2e-9 * np.cos(3 * phi)[None, :].repeat(4, axis=0)  # 4 nm peak to valley
    values = {"total": 4e-9, "synchronous": 4e-9, "asynchronous": 0.0}
    fig = error_motion_polar([("radial", table, values)], "a test")
    ax = fig.axes[0]
    labels = [t.get_text() for t in ax.get_yticklabels()]
    assert labels == ["0 nm", "2 nm", "4 nm"]  # the range, from the base circle
    assert ax.get_yticks()[-1] - ax.get_yticks()[0] == pytest.approx(4.0)  # labels at their radii
    texts = [t.get_text() for t in ax.texts]
    assert any("total 4 nm" in t and "asynchronous 0 nm" in t for t in texts)
