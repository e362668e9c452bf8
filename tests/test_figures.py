"""Figure files: a PNG drawn once and cropped matches matplotlib's own tight box; SVG and
PDF of the same figure have its size; every figure-writing command honours
--figure-format and --dpi."""

import io

import numpy as np
import pytest
from PIL import Image

from twin.core.rendering import FigureStyle, figure_bytes, figure_png, figure_style, subplots

DPI = 110  # any resolution: the crop and savefig's tight box are compared at the same one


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
    fig.savefig(buffer, format="png", dpi=DPI, bbox_inches="tight", metadata={"Software": None})
    return buffer.getvalue()


def test_the_cropped_drawing_has_matplotlibs_tight_size_and_margins_to_a_pixel():
    for layout in (None, "constrained"):
        (size, margins), (reference_size, reference_margins) = (_ink_margins(figure_png(_figure(layout), DPI)),
                                                                _ink_margins(_savefig_tight(_figure(layout))))
        assert np.abs(np.subtract(size, reference_size)).max() <= 2, (layout, size, reference_size)
        assert np.abs(np.subtract(margins, reference_margins)).max() <= 2, (layout, margins, reference_margins)
        assert min(margins) >= 0.1 * DPI - 3  # the 0.1-inch pad, face colour where the canvas ended


def test_ink_past_the_canvas_is_kept_not_cut():
    """A crop cannot show what the canvas never held: such a figure grows as savefig grows it."""
    canvas_width = 6 * DPI
    (width, _), margins = _ink_margins(figure_png(_figure(outside=True), DPI))
    # Wider than the canvas, and inked out to the pad: the text is there, not a blank strip.
    assert width > canvas_width + 50 and abs(margins[2] - 0.1 * DPI) <= 3, (width, margins)


def test_equal_figures_give_equal_bytes_in_every_format():
    for fmt in ("png", "svg", "pdf"):
        with figure_style(fmt):
            assert figure_bytes(_figure()) == figure_bytes(_figure()), fmt


def test_png_svg_and_pdf_of_one_figure_have_one_size_and_the_png_its_dpi():
    """The tight box in inches, read three ways: the PNG's pixels over its dpi tag, the
    SVG's width/height in pt, the PDF's MediaBox in pt (1 pt = 1/72 in). A PNG at twice the
    dpi has twice the pixels. PIL, ElementTree and a regex read the files, not our writer."""
    import re
    import xml.etree.ElementTree as ET

    sizes = {}
    for dpi in (100, 200):
        with figure_style("png", dpi):
            image = Image.open(io.BytesIO(figure_bytes(_figure())))
        assert image.info["dpi"] == pytest.approx((dpi, dpi), abs=0.01)
        sizes[dpi] = np.array(image.size) / dpi
    assert sizes[100] == pytest.approx(sizes[200], abs=2 / 100)
    with figure_style("svg"):
        root = ET.fromstring(figure_bytes(_figure()))
    assert root.tag.endswith("svg")
    svg_in = np.array([float(root.get(k).removesuffix("pt")) for k in ("width", "height")]) / 72
    with figure_style("pdf"):
        pdf = figure_bytes(_figure())
    assert pdf.startswith(b"%PDF-")
    box = [float(v) for v in re.search(rb"/MediaBox \[\s*([\d. ]+)\]", pdf).group(1).split()]
    pdf_in = np.array([box[2] - box[0], box[3] - box[1]]) / 72
    # savefig's tight box for vectors and our crop for PNG: the same box to 2 px at 100 dpi
    assert svg_in == pytest.approx(pdf_in, abs=0.01)
    assert svg_in == pytest.approx(sizes[200], abs=0.02)


def test_a_figure_style_outside_the_formats_or_dpi_range_is_refused():
    from twin.core.errors import InputError

    for fmt, dpi in (("jpeg", 150), ("png", 10), ("svg", 5000)):
        with pytest.raises(InputError, match="figure format|dpi"):
            with figure_style(fmt, dpi):
                pass
    assert FigureStyle().dpi >= 150 and FigureStyle().format == "png"


def test_every_figure_of_a_command_goes_out_in_the_asked_format(tmp_path):
    """campbell as SVG, a run (its report's five figures) as PDF at 200 dpi: no PNG left
    in either folder, every figure the report names is there, the HTML shows each PDF
    figure as a PNG drawing of it (a browser shows no PDF in a page) at the asked dpi,
    and a --dpi below 72 exits 2 naming the option."""
    import base64
    import re

    from click.testing import CliRunner

    from twin.cli import main

    runner = CliRunner()
    result = runner.invoke(main, ["campbell", "updt", "--speeds", "0:2000:2000", "--figure-format", "svg",
                                  "--out", str(tmp_path / "c"), "--quiet"])
    assert result.exit_code == 0, result.output
    assert sorted(p.name for p in (tmp_path / "c").iterdir() if p.suffix in (".png", ".svg", ".pdf")) == ["campbell.svg"]
    patch = 'surface.patches=[{name="p", radius_mm=1.0, feed_mm=0.02, cross_mm=0.02}]'
    result = runner.invoke(main, ["run", "updt", "--duration", "0.01", "--no-rrd", "--quiet", "--set", patch,
                                  "--figure-format", "pdf", "--dpi", "200", "--out", str(tmp_path / "r")])
    assert result.exit_code == 0, result.output
    out = tmp_path / "r"
    assert not list(out.glob("*.png")) and not list(out.glob("*.svg"))
    named = re.findall(r"\]\(([\w.]+\.pdf)\)", (out / "report.md").read_text())
    assert set(named) == {p.name for p in out.glob("*.pdf")} and len(named) == 5
    for name in named:
        assert (out / name).read_bytes().startswith(b"%PDF-")
    previews = re.findall(r"data:image/png;base64,([A-Za-z0-9+/=]+)", (out / "report.html").read_text())
    assert len(previews) == 5
    assert Image.open(io.BytesIO(base64.b64decode(previews[0]))).info["dpi"] == pytest.approx((200, 200), abs=0.01)
    result = runner.invoke(main, ["frf", "updt", "--dpi", "50", "--out", str(tmp_path / "f")])
    assert result.exit_code == 2 and "--dpi" in result.output and "72" in result.output
    assert not (tmp_path / "f").exists()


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
