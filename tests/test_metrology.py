"""Measured surfaces in, ISO metrology out (issue 12): files written by other programs read
with SurfaceTopography's own Sq, the ISO 16610-21 Gaussian filter's transmission and an
independent implementation, the ideal turned profile's Ra, λs on feed marks, the analyze
command end to end."""

import json
import math

import numpy as np
import pytest
import x3pio
from click.testing import CliRunner
from scipy.ndimage import gaussian_filter1d
from SurfaceTopography import Topography, UniformLineScan, read_topography

from surface.metrology import iso
from surface.metrology.analysis import analyze
from surface.metrology.measured import read_measurement
from twin.cli import main


def _sq(surface):
    z = surface.z_m[np.isfinite(surface.z_m)]
    return float(np.sqrt(np.mean((z - z.mean()) ** 2)))


@pytest.fixture
def rough():
    rng = np.random.default_rng(7)
    return gaussian_filter1d(gaussian_filter1d(rng.normal(0, 5e-9, (48, 64)), 2, axis=0), 2, axis=1)


def test_surfacetopography_x3p_matrix_and_gwy_files_give_its_own_sq(rough, tmp_path):
    topography = Topography(rough.T.copy(), physical_sizes=(64e-6, 48e-6), unit="m")
    writers = {"st.x3p": topography.to_x3p, "st.gwy": topography.to_gwy, "st.txt": topography.to_matrix}
    for name, write in writers.items():
        path = tmp_path / name
        write(str(path))
        theirs = read_topography(str(path))
        ours = read_measurement(path)
        assert _sq(ours) == pytest.approx(theirs.rms_height_from_area() * _unit(theirs.unit), rel=1e-9), name
        assert ours.z_m.shape == (48, 64), name


def _unit(unit):
    from SurfaceTopography.Support.UnitConversion import get_unit_conversion_factor

    return get_unit_conversion_factor(unit, "m")


def test_x3pio_and_numpy_files_give_surfacetopographys_sq(rough, tmp_path):
    expected = Topography(rough.T.copy(), physical_sizes=(64e-6, 48e-6), unit="m").rms_height_from_area()
    x3pio.Surface.from_array(rough, x_scale=1e-6, y_scale=1e-6).save(tmp_path / "x.x3p")  # ISO 25178-72 DAM1
    np.savetxt(tmp_path / "n.txt", rough * 1e6)  # a plain matrix of heights, read as SurfaceTopography does
    assert _sq(read_measurement(tmp_path / "x.x3p")) == pytest.approx(expected, rel=1e-9)
    theirs = read_topography(str(tmp_path / "n.txt"), physical_sizes=(64.0, 48.0), unit="um")
    ours = read_measurement(tmp_path / "n.txt", spacing_m=1e-6, height_unit="um")
    assert _sq(ours) == pytest.approx(theirs.rms_height_from_area() * 1e-6, rel=1e-9)
    assert ours.spacing == pytest.approx((1e-6, 1e-6)) and _sq(ours) == pytest.approx(expected, rel=1e-9)


def test_dektak_csv_profile_in_angstrom_reads_in_metres(tmp_path):
    x_um = np.arange(2000) * 0.1
    z_a = 40 * np.sin(2 * np.pi * x_um / 5.0) + 3 * np.cos(2 * np.pi * x_um / 37.0)
    lines = ["Meta Data,", "Scan Length,200 µm", "", "Lateral(µm),Total Profile(Å)"]
    lines += [f"{a:.4f},{b:.6f}" for a, b in zip(x_um, z_a)]
    (tmp_path / "d.csv").write_text("\n".join(lines) + "\n", encoding="utf-8")
    profile = read_measurement(tmp_path / "d.csv")
    assert profile.z_m.shape == (1, 2000) and profile.spacing[0] == pytest.approx(1e-7)
    theirs = UniformLineScan(np.loadtxt(tmp_path / "d.csv", delimiter=",", skiprows=4)[:, 1] * 1e-10,
                             physical_sizes=2000 * 1e-7, unit="m").rms_height_from_profile()
    assert _sq(profile) == pytest.approx(theirs, rel=1e-9)


def test_unreadable_files_exit_2(tmp_path):
    (tmp_path / "junk.opd").write_bytes(b"\x00\x01not a surface")
    for path in (tmp_path / "junk.opd", tmp_path / "missing.x3p"):
        result = CliRunner().invoke(main, ["analyze", str(path), "--out", str(tmp_path / "a")])
        assert result.exit_code == 2 and str(path.name) in result.output
    assert not (tmp_path / "a").exists()


def test_gaussian_filter_transmission_at_the_cutoffs():
    dx, lc = 0.5e-6, 0.08e-3
    x = np.arange(40000) * dx
    trim = int(2 * lc / dx)
    for wavelength, lo, hi in ((lc, 0.495, 0.505), (10 * lc, 0.99, 1.0), (lc / 5, 0.0, 0.01)):
        line = iso.mean_line(np.sin(2 * np.pi * x / wavelength), lc, dx)
        kept = np.ptp(line[trim:-trim]) / 2
        assert lo <= kept <= hi, (wavelength / lc, kept)


def test_gaussian_filter_equals_an_independent_gaussian_on_a_rough_profile():
    """ISO 16610-21's weighting exp(−π(x/αλc)²) is a normal density of σ = αλc/√(2π):
    scipy's Gaussian filter, truncated where ours is (±λc), gives the same mean line."""
    dx, lc = 0.25e-6, 0.08e-3
    z = gaussian_filter1d(np.random.default_rng(3).normal(0, 1e-9, 20000), 3)
    sigma = iso.ALPHA * lc / math.sqrt(2 * math.pi) / dx
    theirs = gaussian_filter1d(z, sigma, mode="reflect", truncate=(lc / dx) / sigma)
    np.testing.assert_allclose(iso.mean_line(z, lc, dx), theirs, rtol=0, atol=1e-6 * np.ptp(z))


def _turned_profile(feed, nose, dx, length):
    x = np.arange(int(length / dx)) * dx
    u = (x % feed) - feed / 2
    return nose - np.sqrt(nose**2 - u * u)


def test_ideal_turned_profile_ra_after_lambda_c_is_the_closed_form():
    feed, nose, dx = 5e-6, 0.762e-3, 0.05e-6  # the grid resolves the cusp: 100 points a feed
    z = _turned_profile(feed, nose, dx, 0.5e-3)
    r = iso.profile_parameters(z, dx, 0.08e-3, None)
    assert r["Ra"] == pytest.approx(feed**2 / (18 * math.sqrt(3) * nose), rel=0.01)
    assert r["RSm"] == pytest.approx(feed, rel=1e-3) and r["sampling_lengths"] == 5


def test_lambda_s_attenuates_the_feed_marks_as_the_gaussian_transmits_them():
    """ISO 4288 picks λc = 0.08 mm for a 5 µm feed (RSm below its smallest band) and ISO
    3274 λs = 2.5 µm with it, which passes exp(−π(α·2.5/5)²) = 84 % of the feed marks."""
    feed, nose, dx = 5e-6, 0.762e-3, 0.05e-6
    z = _turned_profile(feed, nose, dx, 0.5e-3)
    choice = iso.profile_defaults(z, dx)
    assert (choice.lc_mm, choice.ls_um) == (0.08, 2.5)
    x = np.arange(len(z)) * dx

    trim = slice(int(10e-6 / dx), -int(10e-6 / dx))

    def fundamental(profile):
        part = profile[trim]
        return abs(np.sum((part - part.mean()) * np.exp(-2j * np.pi * x[trim] / feed)))

    ratio = fundamental(iso.mean_line(z, 2.5e-6, dx)) / fundamental(z)
    assert ratio == pytest.approx(iso.transmission(feed, 2.5e-6), rel=0.01)
    from surface.metrology.heightmap import Heightmap

    warned = analyze(Heightmap(x_m=x, y_m=np.array([0.0]), z_m=z[None, :], meta={"feed_axis": "x"}))
    assert any("feed marks" in w for w in warned.filter["warnings"])


def test_form_removal_takes_off_a_sphere_and_a_polynomial():
    x = np.linspace(-1e-3, 1e-3, 81)
    y = np.linspace(-0.8e-3, 0.8e-3, 65)
    xx, yy = np.meshgrid(x, y)
    ripple = 2e-9 * np.sin(2 * np.pi * xx / 50e-6)
    sphere = 0.2 - np.sqrt(0.2**2 - xx**2 - yy**2)
    assert np.std(iso.remove_form(sphere + ripple, x, y, "sphere") - ripple) < 1e-12
    poly = 1e-6 * xx * yy + 3e-4 * xx**2
    assert np.std(iso.remove_form(poly + ripple, x, y, "poly2") - ripple) < 1e-12


def test_analyze_writes_the_promised_json_and_report(tmp_path):
    from surface.metrology.export import x3p_bytes
    from surface.metrology.heightmap import Heightmap

    rng = np.random.default_rng(5)
    x, y = np.arange(900) * 0.5e-6, np.arange(120) * 0.5e-6
    # feed marks across x (the lay along y) and a little smooth noise
    z = 3e-9 * np.sin(2 * np.pi * x / 7e-6)[None, :] + gaussian_filter1d(rng.normal(0, 0.3e-9, (120, 900)), 2)
    surface = Heightmap(x_m=x, y_m=y, z_m=z)
    (tmp_path / "s.x3p").write_bytes(x3p_bytes(surface))
    result = CliRunner().invoke(main, ["analyze", str(tmp_path / "s.x3p"), "--lc-mm", "0.08", "--ls-um", "0",
                                       "--out", str(tmp_path / "a")])
    assert result.exit_code == 0, result.output
    report = json.loads((tmp_path / "a" / "analysis.json").read_text())
    assert set(report) == {"source", "filter", "roughness", "unfiltered", "psd", "patterns"}
    assert report["source"]["nb_grid_pts"] == [900, 120] and report["filter"]["lc_mm"] == 0.08
    assert {"Ra_nm", "Rq_nm", "Rz_nm", "Rsk", "Rku", "RSm_um", "Sa_nm", "Sq_nm", "Sdq_rad", "Sdr_ratio", "Sal_um",
            "Str", "Std_deg", "Pt_nm"} <= set(report["roughness"])
    assert {"Ra_nm", "St_nm", "S10z_nm"} <= set(report["unfiltered"])
    # the unfiltered areal Sq (least-squares plane removed) is SurfaceTopography's
    theirs = read_topography(str(tmp_path / "s.x3p")).detrend("height").rms_height_from_area() * 1e9
    assert report["unfiltered"]["Sq_nm"] == pytest.approx(theirs, rel=1e-9)
    assert report["patterns"]["dominant_wavelengths"][0]["wavelength_um"] == pytest.approx(7.0, rel=0.01)
    assert report["roughness"]["RSm_um"] == pytest.approx(7.0, rel=0.01)
    assert "<img" in (tmp_path / "a" / "report.html").read_text()


@pytest.mark.parametrize("frequency_Hz", [1234.5, 1010.0, 1975.3])
def test_radial_patterns_and_the_vibration_frequency_from_the_surface_alone(frequency_Hz):
    """A face turned with a prescribed vibration (Eq. 5-2) at 3000 rpm: α and ε of Eq. 5-6
    are read back from the heights, and with them the vibration, (α + ε)·SRF, within 0.5 %."""
    from surface.generate import heightmap, patch_case
    from surface.metrology.metrics import phase_shift, radial_patterns
    from surface.prescribed import Vibration, prescribed_trajectory
    from twin.model.case import load_case
    from twin.model.sections import Patch

    case = load_case("updt", {"forces": {"model": "none"}, "spindle": {"unbalance_um": 0.0}})
    patch = Patch(name="c", radius_mm=0.0, feed_mm=0.2, cross_mm=0.2)
    cut = patch_case(case, patch)
    surface = heightmap(cut, prescribed_trajectory(cut, [Vibration(8e-9, frequency_Hz)]), patch)
    found = radial_patterns(surface, case.process.feed_per_rev, 0.08e-3)
    alpha, epsilon = phase_shift(frequency_Hz, 3000.0)
    assert found["per_revolution"] == alpha
    assert found["phase_shift"] == pytest.approx(epsilon, abs=0.01)
    assert found["frequency_per_srf"] * 50.0 == pytest.approx(frequency_Hz, rel=0.005)


def test_compare_a_twin_run_with_a_measured_like_surface(tmp_path):
    """`compare` puts a twin run's patch beside a surface made by prescribed vibration
    (Eq. 5-2) and written by x3pio: its areal Sa/Sq are recomputed here with
    SurfaceTopography, and every difference in its tables from the two columns."""
    from surface.generate import heightmap, patch_case
    from surface.prescribed import Vibration, prescribed_trajectory
    from twin.model.case import load_case
    from twin.model.sections import Patch

    patch = 'surface.patches=[{name="p", radius_mm=1.0, feed_mm=0.04, cross_mm=0.1}]'
    run = CliRunner().invoke(main, ["run", "updt", "--duration", "0.002", "--no-rrd", "--quiet", "--set", patch,
                                    "--out", str(tmp_path / "run")])
    assert run.exit_code == 0, run.output
    case = load_case("updt", {"forces": {"model": "none"}, "spindle": {"unbalance_um": 0.0}})
    region = Patch(name="m", radius_mm=1.0, feed_mm=0.04, cross_mm=0.1)
    cut = patch_case(case, region)
    measured = heightmap(cut, prescribed_trajectory(cut, [Vibration(3e-9, 1234.5)]), region)
    x3pio.Surface.from_array(measured.z_m, x_scale=measured.spacing[0], y_scale=measured.spacing[1],
                             revision=x3pio.Revision.ISO5436_2000).save(tmp_path / "measured.x3p")
    result = CliRunner().invoke(main, ["compare", str(tmp_path / "run"), str(tmp_path / "measured.x3p"),
                                       "--out", str(tmp_path / "c")])
    assert result.exit_code == 0, result.output
    report = json.loads((tmp_path / "c" / "compare.json").read_text())
    simulated = np.load(tmp_path / "run" / "surface_p.npz")["z_m"]
    theirs = {
        "measured.x3p": read_topography(str(tmp_path / "measured.x3p")).detrend("height"),
        "simulated p": Topography(simulated.T.copy(), physical_sizes=(1.0, 1.0)).detrend("height"),
    }
    assert measured.spacing[0] == pytest.approx(measured.spacing[1], rel=1e-9)
    rows = {r["parameter"]: r for r in report["unfiltered"]}
    filtered = {r["parameter"]: r for r in report["roughness"]}
    ls = report["filter"]["ls_um"] * 1e-6
    assert report["filter"]["lc_mm"] is None  # a 40 µm feed profile is shorter than 2 λc
    dx = measured.spacing[0]
    for name, topography in theirs.items():
        assert rows["Sq_nm"][name] == pytest.approx(topography.rms_height_from_area() * 1e9, rel=1e-9)
        h = topography.heights()  # [x, y], least-squares plane removed by SurfaceTopography
        assert rows["Sa_nm"][name] == pytest.approx(np.mean(np.abs(h - h.mean())) * 1e9, rel=1e-9)
        for key, value in (("Sp_nm", h.max() - h.mean()), ("Sv_nm", h.mean() - h.min()), ("St_nm", np.ptp(h))):
            assert rows[key][name] == pytest.approx(value * 1e9, rel=1e-9), key
        # the feed profile (along y) through the middle, least-squares line removed by numpy
        z = h[h.shape[0] // 2]
        r = z - np.polyval(np.polyfit(np.arange(len(z)), z, 1), np.arange(len(z)))
        for key, value in (("Ra_nm", np.mean(np.abs(r))), ("Rq_nm", np.sqrt(np.mean(r**2))), ("Rt_nm", np.ptp(r))):
            assert rows[key][name] == pytest.approx(value * 1e9, rel=1e-9), key
        # λs as an S-filter on both axes, by scipy's Gaussian (σ = αλs/√(2π), cut at ±λs)
        sigma = iso.ALPHA * ls / math.sqrt(2 * math.pi) / dx
        smooth = gaussian_filter1d(gaussian_filter1d(h, sigma, axis=0, mode="reflect", truncate=(ls / dx) / sigma),
                                   sigma, axis=1, mode="reflect", truncate=(ls / dx) / sigma)
        smooth = smooth - smooth.mean()
        for key, value in (("Sa_nm", np.mean(np.abs(smooth))), ("Sq_nm", np.sqrt(np.mean(smooth**2))),
                           ("Sp_nm", smooth.max()), ("Sv_nm", -smooth.min())):
            assert filtered[key][name] == pytest.approx(value * 1e9, rel=1e-6), key
    for row in report["unfiltered"] + report["roughness"]:
        assert row["difference"] == pytest.approx(row["simulated p"] - row["measured.x3p"], rel=1e-12, abs=1e-15)
    assert (tmp_path / "c" / "compare.png").stat().st_size > 10000


def test_raster_patterns_along_the_feed_are_the_aliased_vibration():
    """One contact per revolution samples a vibration at the SRF: a raster-milled surface
    made with a prescribed 1238.3 Hz vibration at 4000 rpm (f/SRF = 18.57) shows a period of
    feed/0.43 = 35.3 µm along the feed, and reading that period back lists 1238.3 Hz among
    the candidate vibrations (n ± δ)·SRF."""
    from surface.generate import heightmap, patch_case
    from surface.metrology.analysis import Machining
    from surface.metrology.spectra import raster_feed_wavelength
    from surface.prescribed import Vibration, prescribed_trajectory
    from twin.model.case import load_case
    from twin.model.sections import Patch

    case = load_case("uprm", {"forces": {"model": "none"}})
    p = case.process
    patch = Patch(name="p", feed_mm=0.6, cross_mm=0.03)
    cut = patch_case(case, patch)
    surface = heightmap(cut, prescribed_trajectory(cut, [Vibration(5e-9, 1238.3)]), patch)
    expected = raster_feed_wavelength(1238.3, p.speed_rpm, p.feed_per_rev)
    result = analyze(surface, machining=Machining("raster_milling", p.speed_rpm, p.feed_per_rev * 1e6))
    found = result.patterns["vibrations"]["feed_wavelengths"][0]
    assert found["wavelength_um"] == pytest.approx(expected * 1e6, rel=0.01)
    assert min(abs(f - 1238.3) for f in found["candidate_vibrations_Hz"]) < 0.01 * 1238.3


def test_our_own_npz_reads_back_exactly(tmp_path):
    from surface.metrology.heightmap import Heightmap

    surface = Heightmap(x_m=np.arange(20) * 1e-6, y_m=np.arange(10) * 2e-6,
                        z_m=np.random.default_rng(4).normal(0, 1e-9, (10, 20)), meta={"feed_axis": "y"})
    (tmp_path / "s.npz").write_bytes(surface.npz_payload())
    back = read_measurement(tmp_path / "s.npz")
    np.testing.assert_array_equal(back.z_m, surface.z_m)
    assert back.meta["feed_axis"] == "y" and back.spacing == pytest.approx((1e-6, 2e-6))


def test_a_patch_compared_with_its_own_x3p_differs_by_nothing(tmp_path):
    """The product's .x3p read back as a measurement: every compared parameter agrees to
    round-off (the export and the reader lose nothing, the same filters apply to both)."""
    import twin
    from surface.metrology.export import x3p_bytes

    simulated = twin.cut(twin.Case.preset("updt"), twin.Patch(name="p", radius_mm=1.0, feed_mm=0.04, cross_mm=0.1),
                         "exact")
    (tmp_path / "field.x3p").write_bytes(x3p_bytes(simulated))
    result = twin.compare(simulated, twin.read_measurement(tmp_path / "field.x3p"))
    for row in result.roughness + result.unfiltered:
        assert abs(row["relative_difference"] or 0.0) < 1e-9, row


def test_both_psds_find_the_feed_and_the_2d_psd_its_direction():
    """The thesis's Hamming PSD and SurfaceTopography's C¹ᴰ(q) of the same turned profile
    peak at the feed (q = 2π/f), and the 2-D PSD puts it across the lay."""
    from surface.metrology.heightmap import Heightmap

    feed, dx = 5e-6, 0.25e-6
    x = np.arange(400) * dx
    z = np.tile(_turned_profile(feed, 0.762e-3, dx, 400 * dx)[:, None], (1, 60))  # feed along y
    surface = Heightmap(x_m=np.arange(60) * dx, y_m=x, z_m=z, meta={"feed_axis": "y"})
    result = analyze(surface, lc_mm=0, ls_um=0)
    assert result.patterns["dominant_wavelengths"][0]["wavelength_um"] == pytest.approx(5.0, rel=0.01)
    st = result.psd["surfacetopography"]
    q_peak = st["q_per_m"][int(np.argmax(st["C1D_m3"]))]
    assert 2 * np.pi / q_peak == pytest.approx(feed, rel=0.01)
    peak = result.psd["psd_2d_peak"]
    assert peak["kx_per_mm"] == 0 and peak["wavelength_um"] == pytest.approx(5.0, rel=0.01)


def test_ribbon_stripes_across_raster_lines_name_the_vibration():
    """Across the lines a vibration gains (f·T_line) mod 1 of a period per line: with
    f·T_line = 0.735 the line bottoms repeat every 1/0.265 = 3.77 lines (ribbon stripes), and
    the vibration is among the candidates (n ± δ)/T_line read back from them."""
    from surface.generate import heightmap, patch_case
    from surface.metrology.analysis import Machining
    from surface.metrology.spectra import ribbon_phase
    from surface.prescribed import Vibration, prescribed_trajectory
    from surface.raster import layout
    from twin.model.case import load_case
    from twin.model.sections import Patch

    case = load_case("uprm", {"forces": {"model": "none"}})
    p = case.process
    patch = Patch(name="p", feed_mm=0.1, cross_mm=0.4)
    line_period = layout(case, patch).contacts_per_line * 60 / p.speed_rpm
    frequency = 1231.0 + 0.3 / line_period
    cut = patch_case(case, patch)
    surface = heightmap(cut, prescribed_trajectory(cut, [Vibration(5e-9, frequency)]), patch)
    result = analyze(surface, machining=Machining("raster_milling", p.speed_rpm, p.feed_per_rev * 1e6,
                                                  step_um=p.step_um, line_period_s=line_period))
    stripes = result.patterns["vibrations"]["ribbon_stripes"]
    phase = ribbon_phase(frequency, line_period)
    assert stripes["period_lines"] == pytest.approx(1 / min(phase, 1 - phase), rel=0.02)
    assert min(abs(f - frequency) for f in stripes["candidate_vibrations_Hz"]) < 1e-3 * frequency


def test_modes_are_marked_where_the_feed_aliases_them(tmp_path):
    """Once a revolution the cut samples a mode f: along the feed it shows at δ/feed,
    δ = distance of f/SRF to a whole number (the UPDT axial mode, 1125.4 Hz at 3000 rpm:
    δ = 0.49, so about 98 mm⁻¹ for a 5 µm feed); `analyze --case` marks these on its PSD."""
    from surface.metrology.analysis import Machining, feed_marks

    marks = feed_marks(Machining("turning", 3000.0, 5.0), {"axial": 1125.4, "at_srf_multiple": 1150.0})
    assert marks["1/feed"] == pytest.approx(200.0)
    assert marks["axial"] == pytest.approx(abs(1125.4 / 50 - 23) / 5e-3, rel=1e-9)
    assert "at_srf_multiple" not in marks  # a whole multiple of the SRF leaves no pattern along the feed
    from surface.metrology.export import x3p_bytes
    from surface.metrology.heightmap import Heightmap

    z = 2e-9 * np.sin(2 * np.pi * np.arange(300)[:, None] * 0.5e-6 / 5e-6) * np.ones((1, 40))
    (tmp_path / "t.x3p").write_bytes(x3p_bytes(Heightmap(np.arange(40) * 0.5e-6, np.arange(300) * 0.5e-6, z)))
    result = CliRunner().invoke(main, ["analyze", str(tmp_path / "t.x3p"), "--case", "updt", "--out", str(tmp_path / "a")])
    assert result.exit_code == 0, result.output
    assert "spindle's modes" in (tmp_path / "a" / "report.md").read_text()
