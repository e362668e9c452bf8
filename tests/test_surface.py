"""Surface generation and metrology against geometry, hand calculations and a second engine."""

import dataclasses
import io
import math

import numpy as np
import pytest
import trimesh
import x3pio

from surface.generate import heightmap, patch_case
from surface.metrology.export import stl_bytes, x3p_bytes
from surface.metrology.heightmap import Heightmap, SurfaceError
from surface.metrology.metrics import areal_roughness, pattern_count, phase_shift, profile_roughness
from surface.prescribed import Vibration, prescribed_trajectory
from surface.raster import raster_cusp_height
from twin.engines.exact import simulate_exact
from twin.engines.mujoco_twin import simulate
from twin.model.case import CaseError, load_case, load_case_like
from twin.model.process import owner
from twin.model.sections import Patch


def _aligned_cut(patch, nose_mm=0.762, spacing_um=0.25):
    """Start at 3.1 mm so that, at 5 µm/rev, pass radii and cusps fall on the grid of a
    patch centred at 3 mm (in the column x = 0, where the tool starts)."""
    case = load_case("updt", {"process": {"nose_radius_mm": nose_mm, "tool_radius_mm": 3.1},
                              "surface": {"spacing_um": spacing_um}})
    inner = patch.radius_mm - patch.feed_mm / 2
    revolutions = (3.1 - inner + 0.03) / 0.005
    return load_case_like(case, {"simulation": {"duration_s": revolutions * 0.02}})


def _ideal_turning(nose_mm):
    patch = Patch(name="p", radius_mm=3.0, feed_mm=0.05, cross_mm=0.01)
    cut = _aligned_cut(patch, nose_mm)
    return heightmap(cut, prescribed_trajectory(cut, []), patch)


@pytest.mark.parametrize("nose_mm", [0.762, 0.128])
def test_turning_scallop_height_is_the_geometric_cusp(nose_mm):
    surface = _ideal_turning(nose_mm)
    _, profile = surface.column(0.0)
    r, f = nose_mm * 1e-3, 5e-6
    assert profile_roughness(profile)["Rt"] == pytest.approx(r - math.sqrt(r * r - f * f / 4), rel=0.01)


def _raster(preset_overrides, patch, shift_um=0.0, spacing_um=0.25):
    case = load_case("uprm", {**preset_overrides, "surface": {"spacing_um": spacing_um}})
    case = load_case_like(case, {"process": {"shift_um": shift_um}})
    cut = patch_case(case, patch)
    return cut, heightmap(cut, prescribed_trajectory(cut, []), patch)


TABLE_6_3 = {"process": {"feed_mm_per_min": None, "feed_um_per_rev": 20.0, "depth_um": 5.0,
                         "swing_radius_mm": 28.48, "step_um": 10.0, "nose_radius_mm": 0.619}}


@pytest.mark.parametrize("overrides", [{}, TABLE_6_3], ids=["table_4_6", "table_6_3"])
def test_raster_zero_shift_rt_is_eq_5_17(overrides):
    cut, surface = _raster(overrides, Patch(name="p", feed_mm=0.08, cross_mm=0.04))
    p = cut.process
    d1, f, r, s = p.swing_radius, p.feed_per_rev, p.nose_radius, p.step
    eq_5_17 = d1 - math.sqrt(d1**2 - (f / 2) ** 2) + r - math.sqrt(r**2 - (s / 2) ** 2)
    assert areal_roughness(surface)["St"] == pytest.approx(eq_5_17, rel=0.02)


def test_raster_vertical_cutting_swaps_the_cusps():
    """Vertical: feed cusps from the nose (pitch f), raster cusps from the arc (pitch s_r)."""
    cut, surface = _raster({"process": {"strategy": "vertical"}}, Patch(name="p", feed_mm=0.06, cross_mm=0.06))
    p = cut.process
    d1, f, r, s = p.swing_radius, p.feed_per_rev, p.nose_radius, p.step
    expected = d1 - math.sqrt(d1**2 - (s / 2) ** 2) + r - math.sqrt(r**2 - (f / 2) ** 2)
    assert areal_roughness(surface)["St"] == pytest.approx(expected, rel=0.02)


def test_raster_half_shift_cusp_height_rederived():
    cut, surface = _raster(TABLE_6_3, Patch(name="p", feed_mm=0.08, cross_mm=0.04), shift_um=10.0,
                           spacing_um=0.1)
    p = cut.process
    predicted = raster_cusp_height(p.swing_radius, p.feed_per_rev, p.nose_radius, p.step, half_shift=True)
    zero = raster_cusp_height(p.swing_radius, p.feed_per_rev, p.nose_radius, p.step, half_shift=False)
    # the crest lies on the crease between lines, off the grid's rows: followed along it
    # (surface.metrology.metrics._crease_peak), St is the closed form to 1e-3 nm (a search along x
    # then y from the grid's highest points read 1.7 % low)
    assert areal_roughness(surface, level=False)["St"] == pytest.approx(predicted, abs=1e-12)
    assert 21.0e-9 < predicted < zero < 22.1e-9  # the printed Eq. 5-18 gives ~60 nm here


def _phase_study(amplitude):
    patch = Patch(name="p", radius_mm=3.0, feed_mm=0.03, cross_mm=1.0)
    cut = _aligned_cut(patch, spacing_um=0.5)
    st, rt = [], []
    for eps in np.arange(10) / 10:
        vibration = [Vibration(amplitude, (20 + eps) * 50.0)]
        surface = heightmap(cut, prescribed_trajectory(cut, vibration), patch)
        # As the thesis does: heights from the nominal plane, without a fitted plane.
        st.append(areal_roughness(surface, level=False)["St"])
        rt.append(profile_roughness(surface.column(0.0)[1])["Rt"])
    return np.array(st), np.array(rt)


@pytest.mark.parametrize("amplitude", [8e-9, 20e-9])
def test_phase_shift_extremes_fig_5_10(amplitude):
    st, rt = _phase_study(amplitude)
    assert np.argmax(st) == 0 and np.argmin(st) == 5
    r, f = 0.762e-3, 5e-6
    assert rt[0] == pytest.approx(r - math.sqrt(r * r - f * f / 4), rel=0.05)


def test_centre_patch_shows_23_radial_patterns_at_1150_hz():
    case = load_case("updt", {"surface": {"spacing_um": 0.5}})
    patch = Patch(name="c", radius_mm=0.0, feed_mm=0.16, cross_mm=0.16)
    cut = patch_case(case, patch)
    surface = heightmap(cut, prescribed_trajectory(cut, [Vibration(8e-9, 1150.0)]), patch)
    assert phase_shift(1150.0, 3000.0) == (23, pytest.approx(0.0, abs=1e-9))
    assert pattern_count(surface, 0.05e-3) == 23


def _shaken(case):
    """The ideal path with the tip shaken on all three axes, tens of nm across and up:
    far more than a spindle's vibration, so that each pass or contact lands off the
    lattice and the candidates' lower bounds are tested where they are tight."""
    traj = prescribed_trajectory(case, [])
    t = traj.t_s[:, None]
    shake = np.array([40e-9, 150e-9, 90e-9]) * np.sin(2 * np.pi * np.array([733.0, 1310.0, 2290.0]) * t + 0.4)
    return dataclasses.replace(traj, tool_tip_wp_m=traj.tool_tip_wp_m + np.roll(shake, owner(case).normal_axis, axis=1))


@pytest.mark.parametrize("preset, overrides, patch", [
    ("updt", {}, Patch(name="r3", radius_mm=3.0, feed_mm=0.04, cross_mm=0.2)),
    ("updt", {}, Patch(name="centre", radius_mm=0.0, feed_mm=0.06, cross_mm=0.06)),
    ("uprm", {}, Patch(name="h", feed_mm=0.06, cross_mm=0.04)),
    ("uprm", {"strategy": "vertical"}, Patch(name="v", feed_mm=0.04, cross_mm=0.05)),
    ("uprm", {"direction": "down", "shift_um": 7.0}, Patch(name="d", feed_mm=0.05, cross_mm=0.04)),
], ids=["turning", "turning_centre", "raster", "raster_vertical", "raster_down_shifted"])
def test_nearest_first_heights_are_every_candidates_minimum_bit_for_bit(preset, overrides, patch):
    """The grid visits a point's candidates nearest first and skips those whose lower
    bound cannot undercut it; the sampler evaluates them all. Same bits, or a bound is
    wrong."""
    cut = patch_case(load_case(preset, {"process": overrides, "surface": {"spacing_um": 1.0}}), patch)
    surface = heightmap(cut, _shaken(cut), patch)
    assert np.array_equal(surface.z_m, surface.sampler(*np.meshgrid(surface.x_m, surface.y_m)))


def test_twin_and_exact_surfaces_agree():
    """Sa of the twin's cut and of the exact engine's: 2e-7 apart (measured), within 2e-6."""
    case = load_case("updt", {"surface": {"spacing_um": 1.0}, "spindle": {"unbalance_um": 2.0}})
    patch = Patch(name="p", radius_mm=3.0, feed_mm=0.03, cross_mm=0.5)
    cut = patch_case(case, patch)
    twin = areal_roughness(heightmap(cut, simulate(cut), patch))["Sa"]
    exact = areal_roughness(heightmap(cut, simulate_exact(cut), patch))["Sa"]
    assert twin == pytest.approx(exact, rel=2e-6)


def _grid(z, spacing=1e-6):
    ny, nx = z.shape
    return Heightmap(np.arange(nx) * spacing, np.arange(ny) * spacing, z, {})


def test_profile_metrics_on_a_cosine():
    a, n = 7e-9, 4000
    # Ten whole periods of a cosine: its least-squares line is flat, so levelling leaves it.
    z = a * np.cos(2 * np.pi * np.arange(n) / 400)
    m = profile_roughness(z)
    assert m["Ra"] == pytest.approx(2 * a / np.pi, rel=1e-4)
    assert m["Rq"] == pytest.approx(a / np.sqrt(2), rel=1e-4)
    # Sampled levelling leaves a slope of ~1e-4: peak heights move by that much.
    assert m["Rt"] == pytest.approx(2 * a, rel=1e-3)
    assert m["Rz"] == pytest.approx(2 * a, rel=1e-3) and m["Rz_JIS"] == pytest.approx(2 * a, rel=1e-3)


def test_areal_metrics_on_a_step_and_a_tilted_plane():
    z = np.where(np.arange(100)[None, :] < 50, 0.0, 4e-9) * np.ones((80, 1))
    m = areal_roughness(_grid(z))
    # A centred step of height h levels to ±h/2 around its plane fit... less the fitted tilt.
    x = np.arange(100) - 49.5
    step = np.where(x < 0, 0.0, 4e-9)
    residual = step - np.polyval(np.polyfit(x, step, 1), x)
    assert m["Sa"] == pytest.approx(np.mean(np.abs(residual)), rel=1e-9)
    assert m["Sq"] == pytest.approx(np.sqrt(np.mean(residual**2)), rel=1e-9)
    assert m["Sz"] == pytest.approx(np.ptp(residual), rel=1e-9) and m["St"] == m["Sz"]
    tilted = 1e-4 * np.arange(100)[None, :] * 1e-6 + 3e-5 * np.arange(80)[:, None] * 1e-6
    assert areal_roughness(_grid(tilted))["Sq"] < 1e-20


def test_exports_round_trip(monkeypatch):
    monkeypatch.setenv("SOURCE_DATE_EPOCH", "1767225600")  # a fixed Record2 date: equal files
    surface = _grid(np.random.default_rng(1).normal(0, 2e-9, (40, 60)))
    back = x3pio.read(io.BytesIO(x3p_bytes(surface))).layers[0].z
    np.testing.assert_allclose(back, surface.z_m, rtol=1e-12)
    assert x3p_bytes(surface) == x3p_bytes(surface)
    data, factor = stl_bytes(surface)
    mesh = trimesh.load(io.BytesIO(data), file_type="stl")
    assert len(mesh.faces) == 2 * 39 * 59
    # Millimetres laterally, heights exaggerated by the stated 1-2-5 factor to ~5 % relief.
    assert np.ptp(mesh.vertices[:, 0]) == pytest.approx(np.ptp(surface.x_m) * 1e3, rel=1e-6)
    assert np.ptp(mesh.vertices[:, 2]) == pytest.approx(np.ptp(surface.z_m) * 1e3 * factor, rel=1e-6)
    relief = np.ptp(mesh.vertices[:, 2]) / min(np.ptp(mesh.vertices[:, 0]), np.ptp(mesh.vertices[:, 1]))
    assert 0.01 < relief <= 0.05 and f"x{factor:g}".encode() in data[:80] and not data.startswith(b"solid")
    chosen, _ = stl_bytes(surface, 1000.0)  # surface.stl_vertical_exaggeration
    heights = trimesh.load(io.BytesIO(chosen), file_type="stl").vertices[:, 2]
    assert np.ptp(heights) == pytest.approx(np.ptp(surface.z_m) * 1e3 * 1000.0, rel=1e-6) and b"x1000" in chosen[:80]


def test_bad_geometry_is_refused():
    with pytest.raises(CaseError, match="process.feed_um_per_rev = 200.0"):
        load_case("updt", {"process": {"feed_um_per_rev": 200.0}})
    with pytest.raises(CaseError, match="process.depth_um"):
        load_case("uprm", {"process": {"depth_um": 30000.0}})
    case = load_case("updt", {"surface": {"spacing_um": 1.0}})
    with pytest.raises(SurfaceError, match="shorter than one grid spacing"):
        heightmap(case, simulate(load_case_like(case, {"simulation": {"duration_s": 0.01}})),
                  Patch(name="tiny", radius_mm=3.0, feed_mm=0.0005, cross_mm=0.1))
    with pytest.raises(SurfaceError, match="not covered by the trajectory"):
        heightmap(case, simulate(load_case_like(case, {"simulation": {"duration_s": 0.01}})),
                  Patch(name="far", radius_mm=2.0, feed_mm=0.05, cross_mm=0.1))


def test_x3p_opens_in_three_readers_with_heights_sizes_and_offsets(tmp_path):
    """SurfaceTopography, x3pio and verity-x3p (a Rust implementation) read the product's
    .x3p: the same heights, spacing, offsets and Record2."""
    import verity_x3p
    from SurfaceTopography import read_topography

    from twin.core.version import __version__

    z = np.random.default_rng(2).normal(0, 3e-9, (30, 50))
    surface = Heightmap(x_m=1.5e-3 + 0.5e-6 * np.arange(50), y_m=-2e-4 + 1e-6 * np.arange(30), z_m=z)
    path = tmp_path / "s.x3p"
    path.write_bytes(x3p_bytes(surface, "updt: r3mm"))
    topography = read_topography(str(path))
    assert topography.nb_grid_pts == (50, 30) and topography.unit == "m"
    np.testing.assert_allclose(topography.physical_sizes, (50 * 0.5e-6, 30 * 1e-6), rtol=1e-12)
    np.testing.assert_array_equal(topography.heights(), z.T)
    record = topography.info["raw_metadata"]
    assert record["Record1"]["Revision"] == "ISO5436 - 2000"
    assert record["Record1"]["Axes"]["CX"]["Offset"] == pytest.approx(1.5e-3)
    assert record["Record1"]["Axes"]["CY"]["Offset"] == pytest.approx(-2e-4)
    assert record["Record2"]["Creator"] == f"spindle-twin {__version__}" and record["Record2"]["Comment"] == "updt: r3mm"
    other = x3pio.read(path)
    np.testing.assert_array_equal(other.layers[0].z, z)
    np.testing.assert_allclose(other.placement.offset[:2], [1.5e-3, -2e-4])
    third = verity_x3p.read_x3p(str(path))
    np.testing.assert_array_equal(third.data, z)
    assert (third.increment_x, third.increment_y) == pytest.approx((0.5e-6, 1e-6), rel=1e-12)
    assert third.creator == f"spindle-twin {__version__}"


def test_st_at_the_turned_centre_does_not_depend_on_the_grid_beyond_its_stated_bound():
    """No vibration, the tool over the face centre: the highest point is on a curved ridge
    (9.227 nm, the issue's outside reading), which a search along x then y stops short of;
    the polar search finds it on every grid, within the stated sampling bound."""
    import twin
    from surface.metrology.metrics import areal_roughness

    readings = []
    for spacing in (0.5, 0.25):
        case = twin.Case.preset("updt").with_(surface__spacing_um=spacing, spindle__unbalance_um=0.0,
                                              forces__model="none")
        patch = twin.cut(case, twin.Patch(name="c", radius_mm=0.0, feed_mm=0.1, cross_mm=0.1), "exact")
        found = areal_roughness(patch, level=False)
        readings.append((found["St"], found["S_peak_sampling_bound"]))
    (st_coarse, bound_coarse), (st_fine, bound_fine) = readings
    assert abs(st_coarse - st_fine) <= 2 * (bound_coarse + bound_fine)
    assert st_fine == pytest.approx(9.227e-9, abs=2e-12)
    assert bound_fine < 0.01e-9
