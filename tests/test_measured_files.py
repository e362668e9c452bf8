"""Real instrument exports through `analyze` (issue 25, part 1): every file in
shared/data/measured read and analysed or refused with exit 2, each readable one agreeing
with SurfaceTopography's own reading of it; profile text as stylus instruments write it;
missing points kept out of the filters and parameters; the sampling and outlier warnings;
Sal/Str/Std against surfalize and closed forms."""

import json
import math
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner
from scipy.ndimage import gaussian_filter
from SurfaceTopography import open_topography
from SurfaceTopography.Support.UnitConversion import get_unit_conversion_factor

from surface.metrology import iso
from surface.metrology.analysis import analyze
from surface.metrology.heightmap import Heightmap
from surface.metrology.measured import read_measurement
from twin.cli import main

MEASURED = Path(__file__).resolve().parents[2] / "shared" / "data" / "measured"
# file -> the options a user gives (xy-1.txt names no unit; the other readable ones do)
READABLE = {"frt-2.frt": [], "sur-3.sur": [], "tmd-1.tmd": [], "top-1.top": [], "opdx-3.opdx": [],
            "mitutoyo_mock.xlsx": [], "xy-1.txt": ["--height-unit", "um"], "xy-2.txt": []}
REFUSED = {"di_corrupted.di": "not a surface file", "nonsense_txt_file.txt": "not a surface file",
           "csv-2.csv": "8 measured points", "xy-1.txt": "--height-unit"}


def _analyze(tmp_path, name, *options):
    out = tmp_path / f"a-{name}-{len(options)}"
    result = CliRunner().invoke(main, ["analyze", str(MEASURED / name), *options, "--out", str(out), "--json"])
    return result, out


def test_the_shared_folder_holds_the_files_this_suite_names():
    assert {p.name for p in MEASURED.iterdir() if p.name != "README.md"} == set(READABLE) | set(REFUSED)


@pytest.mark.parametrize("name", sorted(READABLE))
def test_every_readable_instrument_file_analyses_to_surfacetopographys_own_rms_height(tmp_path, name):
    result, out = _analyze(tmp_path, name, *READABLE[name])
    assert result.exit_code == 0, result.output
    analysis = json.loads((out / "analysis.json").read_text())
    topography = open_topography(str(MEASURED / name)).topography(**({"unit": "um"} if name.startswith("xy") else {}))
    factor = get_unit_conversion_factor(topography.unit, "m") * 1e9
    levelled = topography.detrend("height")
    if topography.dim == 2:
        theirs, ours = levelled.rms_height_from_area() * factor, analysis["unfiltered"]["Sq_nm"]
        assert analysis["source"]["kind"] == "surface"
    else:
        theirs, ours = levelled.rms_height_from_profile() * factor, analysis["unfiltered"]["Rq_nm"]
        assert analysis["source"]["kind"] == "profile"
        assert analysis["roughness"]["Pq_nm"] > 0  # a profile always gets its P-parameters
    assert ours == pytest.approx(theirs, rel=5e-3)
    sizes = np.atleast_1d(topography.physical_sizes) * factor * 1e-9
    # a grid's size is its points times its spacing; uneven positions' (resampled) is their span
    ours = analysis["source"]["physical_sizes_m"][0]
    if "resampled" in analysis["source"]:
        ours -= ours / analysis["source"]["nb_grid_pts"][0]
    assert ours == pytest.approx(sizes[0], rel=5e-3)
    headline = result.output.strip().splitlines()[-1]
    assert headline.split(";")[0].strip(), "the one-line summary names parameters"


@pytest.mark.parametrize("name", sorted(REFUSED))
def test_unreadable_or_unusable_files_are_refused_with_exit_2_and_nothing_written(tmp_path, name):
    result, out = _analyze(tmp_path, name)
    assert result.exit_code == 2, result.output
    assert REFUSED[name] in result.output and not out.exists()


def test_missing_points_stay_missing_and_out_of_the_parameters():
    """frt-2 and sur-3 have missing points: Sq over the measured ones (not a mean-filled
    map), and the filters leave them missing."""
    surface = read_measurement(MEASURED / "frt-2.frt")
    assert 0.5 < np.isfinite(surface.z_m).mean() < 1.0
    analysis = analyze(surface, lc_mm=0, ls_um=0, form="plane")
    z = iso.remove_form(surface.z_m, surface.x_m, surface.y_m, "plane")
    z = z[np.isfinite(z)]
    assert analysis.roughness["Sq_nm"] == pytest.approx(np.sqrt(np.mean((z - z.mean()) ** 2)) * 1e9, rel=1e-9)
    assert analysis.source["measured_fraction"] == pytest.approx(np.isfinite(surface.z_m).mean())
    filtered = iso.areal_mean(surface.z_m, 2e-3, *surface.spacing)
    assert np.isnan(filtered[np.isnan(surface.z_m)]).all() and np.isfinite(filtered).sum() > 0.9 * z.size


def test_the_masked_gaussian_keeps_a_level_across_a_gap_and_is_the_plain_gaussian_away_from_it():
    """Normalised convolution: a constant stays that constant beside a gap (the kernel's
    weight renormalised over the measured points, as ISO 16610-28 does at the ends), the
    gap stays missing, and a kernel that does not reach the gap gives the unmasked filter."""
    dx, lc = 0.5e-6, 80e-6
    x = np.arange(4000) * dx
    level = np.full(4000, 3e-9)
    level[1500:1700] = np.nan
    mean = iso.mean_line(level, lc, dx)
    assert np.isnan(mean[1500:1700]).all() and np.isfinite(mean).sum() == 3800
    assert np.abs(mean[np.isfinite(mean)] - 3e-9).max() < 1e-12 * 3e-9
    wave = np.sin(2 * np.pi * x / 300e-6) * 1e-8
    holed = wave.copy()
    holed[1500:1700] = np.nan
    far = np.r_[0:1500 - 161, 1700 + 161:4000]  # the kernel reaches ±λc = ±160 samples
    np.testing.assert_allclose(iso.mean_line(holed, lc, dx)[far], iso.mean_line(wave, lc, dx)[far], rtol=0,
                               atol=1e-15 * 1e-8)


def test_a_one_row_map_is_analysed_as_the_profile_it_holds():
    profile = read_measurement(MEASURED / "opdx-3.opdx")
    assert profile.z_m.shape == (1, 3001) and profile.meta["feed_axis"] == "x"
    analysis = analyze(profile)
    assert analysis.source["kind"] == "profile" and "Sq_nm" not in analysis.roughness
    column = Heightmap(np.array([0.0]), np.arange(50) * 1e-6, np.sin(np.arange(50.0))[:, None] * 1e-9)
    from surface.metrology.measured import _as_profile

    assert _as_profile(column).z_m.shape == (1, 50)


def test_the_instruments_own_parameters_are_reported_beside_ours_with_its_cut_off(tmp_path):
    result, out = _analyze(tmp_path, "mitutoyo_mock.xlsx")
    analysis = json.loads((out / "analysis.json").read_text())
    instrument = analysis["source"]["instrument"]
    assert instrument["lc_mm"] == pytest.approx(0.08) and analysis["filter"]["lc_mm"] == pytest.approx(0.08)
    rows = {row["parameter"]: row for row in instrument["parameters"]}
    assert rows["Ra"]["instrument_nm"] == pytest.approx(18.0) and rows["Rz"]["instrument_nm"] == pytest.approx(191.0)
    # mock values: the file's Ra is not its data's, and the comparison says so
    assert rows["Ra"]["ours_nm"] == pytest.approx(analysis["roughness"]["Ra_nm"])
    assert rows["Ra"]["agree"] is False and abs(rows["Ra"]["relative_difference"]) > 0.05


DEKTAK = """Meta Data
Version,1.4
Recipe,fly-cut-ribbon
Scan Parameters
Scan Length,{length:.3f},µm
Scan Duration,12,s
Stylus Force,3,mg
Results
Ra (Å),{ra:.2f}
Rq,{rq:.4f},nm
Data
Lateral(µm),Total Profile(Å),,
{rows}
"""


def _dektak(tmp_path, encoding="cp1252", missing_rows=()):
    x_um = np.arange(3000) * 0.33333
    z_a = 40 * np.sin(2 * np.pi * x_um / 5.0) + 3 * np.cos(2 * np.pi * x_um / 37.0)
    rows = [f"{a:.5f},{'' if i in missing_rows else f'{b:.4f}'},," for i, (a, b) in enumerate(zip(x_um, z_a))]
    ra = float(np.mean(np.abs(z_a - z_a.mean())))
    text = DEKTAK.format(length=x_um[-1], ra=ra, rq=np.std(z_a) / 10, rows="\n".join(rows))
    path = tmp_path / "dektak.csv"
    path.write_bytes(text.encode(encoding))
    return path, x_um, z_a


@pytest.mark.parametrize("encoding", ["cp1252", "utf-8-sig", "utf-16"])
def test_a_dektak_export_with_preamble_sections_reads_in_metres_with_its_results(tmp_path, encoding):
    path, x_um, z_a = _dektak(tmp_path, encoding)
    profile = read_measurement(path)
    assert profile.z_m.shape == (1, 3000) and profile.spacing[0] == pytest.approx(0.33333e-6, rel=1e-9)
    np.testing.assert_allclose(profile.z_m[0], np.round(z_a, 4) * 1e-10, rtol=0, atol=1e-16)
    assert set(profile.meta["instrument"]["parameters_m"]) == {"Ra", "Rq"}
    assert profile.meta["instrument"]["parameters_m"]["Ra"] == pytest.approx(np.mean(np.abs(z_a - z_a.mean())) * 1e-10,
                                                                            rel=1e-3)


def test_empty_height_cells_are_missing_points_not_zeros(tmp_path):
    gone = [100, 101, 2000]
    path, _, z_a = _dektak(tmp_path, missing_rows=gone)
    profile = read_measurement(path)
    assert np.isnan(profile.z_m[0, gone]).all() and np.isfinite(profile.z_m).sum() == 2997
    i = np.delete(np.arange(3000.0), gone)
    kept = np.delete(np.round(z_a, 4), gone)
    residual = kept - np.polyval(np.polyfit(i, kept, 1), i)
    pq_nm = analyze(profile, lc_mm=0, ls_um=0).roughness["Pq_nm"]
    assert pq_nm == pytest.approx(np.sqrt(np.mean((residual - residual.mean()) ** 2)) * 0.1, rel=1e-9)


@pytest.mark.parametrize("header,unit", [("x in µm; z in nm", 1e-9), ("Position [um]\tHeight [nm]", 1e-9),
                                         ("X(mm),Z(um)", 1e-6), ("um nm", 1e-9), ("distance micron;height A", 1e-10)])
def test_header_unit_spellings_and_delimiters(tmp_path, header, unit):
    delimiter = ";" if ";" in header else "\t" if "\t" in header else "," if "," in header else " "
    lateral = 1e-3 if header.startswith("X(mm)") else 1e-6
    x = np.arange(50) * 0.25
    z = np.sin(x)
    decimal = (lambda v: f"{v:.6f}".replace(".", ",")) if delimiter == ";" else (lambda v: f"{v:.6f}")
    lines = [header, *(f"{decimal(a)}{delimiter}{decimal(b)}" for a, b in zip(x, z))]
    (tmp_path / "p.txt").write_text("\n".join(lines), encoding="utf-8")
    profile = read_measurement(tmp_path / "p.txt")
    assert profile.spacing[0] == pytest.approx(0.25 * lateral, rel=1e-6)
    np.testing.assert_allclose(profile.z_m[0], np.round(z, 6) * unit, rtol=1e-9)


def test_uneven_positions_are_resampled_and_the_sampling_warning_reads_the_measured_spacing(tmp_path):
    profile = read_measurement(MEASURED / "xy-2.txt")
    assert profile.meta["resampled"]["from_points"] == 24
    assert profile.meta["resampled"]["median_spacing_m"] == pytest.approx(1.2235e-6, rel=2e-2)
    warnings = analyze(profile).filter["warnings"]
    assert any("coarser than the λs/5" in w for w in warnings)


def test_lambda_s_on_a_coarse_grid_warns_and_a_fine_one_does_not():
    x = np.arange(4000)
    for spacing, warned in ((1.5e-6, True), (0.25e-6, False)):
        profile = Heightmap(x * spacing, np.array([0.0]), (np.sin(2 * np.pi * x * spacing / 40e-6) * 20e-9)[None, :])
        warnings = analyze(profile, lc_mm=0.25, ls_um=2.5).filter["warnings"]
        assert any("ISO 3274" in w for w in warnings) == warned


def test_spike_pixels_are_flagged_and_a_machined_cusp_surface_is_not():
    rng = np.random.default_rng(11)
    x, y = np.arange(160) * 0.5e-6, np.arange(120) * 0.5e-6
    cusps = np.tile(((x % 5e-6) - 2.5e-6) ** 2 / (2 * 0.6e-3), (len(y), 1))
    clean = Heightmap(x, y, cusps + gaussian_filter(rng.normal(0, 0.3e-9, cusps.shape), 1))
    assert analyze(clean, lc_mm=0, ls_um=0).source["spike_points"] == 0
    spiky = clean.z_m.copy()
    spiky[rng.integers(0, 120, 6), rng.integers(0, 160, 6)] += 2e-6
    analysis = analyze(Heightmap(x, y, spiky), lc_mm=0, ls_um=0)
    assert analysis.source["spike_points"] == 6
    assert analysis.roughness["Sku"] > 20 and any("spike" in w for w in analysis.filter["warnings"])


@pytest.mark.parametrize("cycles", [(8, 0), (0, 8), (6, 6), (-5, 5), (8, 4)])
def test_a_sinusoidal_lay_has_the_closed_form_sal_and_its_direction_as_std(cycles):
    """z = sin(2π(m x/L + n y/L)), whole cycles across the field: f_ACF = cos(2π t/λ) across
    the lay with λ = L/√(m²+n²), so Sal = λ·acos(0.2)/(2π); along the lay it never decays
    (Str = 0); Std is the wave vector's angle atan2(n, m) (mod 180°)."""
    m, n = cycles
    side, step = 64e-6, 0.25e-6
    xx, yy = np.meshgrid(np.arange(256) * step, np.arange(256) * step)
    z = np.sin(2 * np.pi * (m * xx + n * yy) / side)
    found = iso.spatial_parameters(z, step, step)
    wavelength = side / math.hypot(m, n)
    # over a finite field the mean of sin·sin over the overlap departs from ½cos(2πt/λ) by
    # up to λ/(2π(L − t)) of it: 2 % at λ = 8 µm, L = 64 µm
    assert found["Sal"] == pytest.approx(wavelength * math.acos(0.2) / (2 * math.pi), rel=2.5e-2)
    assert found["Str"] == 0.0
    angle = math.degrees(math.atan2(n, m)) % 180
    assert abs((found["Std_deg"] - angle + 90) % 180 - 90) <= 0.5


def _surfalize(z, step):
    from surfalize import Surface

    # surfalize's first row is the top of the map (y up); a Heightmap's is y = 0
    return Surface(np.flipud(z) * 1e6, step * 1e6, step * 1e6)


@pytest.mark.parametrize("sigmas", [(2, 2), (2, 6), (7, 2)])
def test_sal_str_std_agree_with_surfalize_on_gaussian_rough_surfaces(sigmas):
    """surfalize (another implementation of ISO 25178-2: unbiased ACF, central lobe, the
    angular amplitude density in 0.5° sectors labelled by their lower edge)."""
    step = 1e-6
    z = gaussian_filter(np.random.default_rng(sum(sigmas)).normal(size=(120, 160)), sigmas)
    z -= z.mean()
    ours, theirs = iso.spatial_parameters(z, step, step), _surfalize(z, step)
    assert ours["Sal"] * 1e6 == pytest.approx(theirs.Sal(), rel=0.02)
    assert ours["Str"] == pytest.approx(theirs.Str(), rel=0.02)
    assert 0 <= ours["Std_deg"] - theirs.Std() <= 0.5


def test_sal_str_std_agree_with_surfalize_on_a_simulated_turned_patch():
    import twin

    case = twin.Case.preset("updt").with_(surface__spacing_um=0.5)
    patch = twin.cut(case, twin.Patch(name="p", radius_mm=3.0, feed_mm=0.12, cross_mm=0.06), "exact").levelled()
    ours, theirs = iso.spatial_parameters(patch.z_m, *patch.spacing), _surfalize(patch.z_m, patch.spacing[0])
    assert ours["Sal"] * 1e6 == pytest.approx(theirs.Sal(), rel=0.02)
    # along the turning marks the autocorrelation does not decay within 60 µm: Str is not
    # determined, which surfalize says with NaN and we with 0 (a lay)
    assert math.isnan(theirs.Str()) and ours["Str"] == 0.0
    assert 0 <= ours["Std_deg"] - theirs.Std() <= 0.5
