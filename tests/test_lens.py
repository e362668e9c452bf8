"""Turning a surface of revolution with the nose radius compensated, against closed forms:
the cusp between two passes on a sphere, the uncompensated cut as the sphere's offset,
the radius-compensation and tool-height signatures, and a synchronous axial error motion's
pattern on a face."""

import math

import numpy as np
import pytest

from surface.forms import EvenAsphere
from surface.lens import LensTurning
from surface.metrology.form import form_error
from twin.core.errors import SurfaceError

NOSE, FEED = 0.5e-3, 2e-6
SPHERE = EvenAsphere(radius=25e-3, aperture=3e-3)


def _grid(aperture: float, spacing: float = 10e-6):
    g = np.arange(-aperture, aperture + spacing / 2, spacing)
    return np.meshgrid(g, g)


def _centre(lens: LensTurning, u: float) -> tuple[float, float]:
    """The nose centre of pass u: X from the spiral's start, Z from the compensated sphere
    path (centres on the sphere of radius R_s − R_p about the sphere's centre)."""
    start = lens.tool_path(np.array([lens.form.aperture + lens.nose_radius]))[0][0]
    x = start - lens.feed * u
    inner = lens.form.radius - lens.nose_radius
    return x, lens.form.radius - math.sqrt(inner * inner - x * x)


def test_an_ideal_compensated_cut_leaves_no_form_on_a_sphere_or_an_asphere():
    """No vibration, exact compensation, f = 2 µm, R = 0.5 mm (scallops of 1 nm): the
    37-term form on the clear aperture is below 0.1 nm RMS, and nothing is cut below the
    design (the envelope touches it from above)."""
    asphere = EvenAsphere(radius=-30e-3, conic=-0.8, coefficients={4: 5.0, 6: -1e3}, aperture=3e-3)
    for form in (SPHERE, asphere):
        lens = LensTurning(form, NOSE, FEED)
        x, y = _grid(form.aperture)
        deviation = lens.heights(x, y) - form.sag(x, y)
        inside = np.hypot(x, y) <= form.aperture
        assert np.nanmin(deviation[inside]) > -1e-12
        result = form_error(x, y, deviation, form.aperture)
        assert result.form_rms < 0.1e-9, (form, result.form_rms)


def test_the_cusp_between_two_passes_on_a_sphere_is_where_their_circles_meet():
    """Two adjacent nose circles of radius R with centres at distance R_s − R from the
    sphere's centre meet at distance d = (R_s − R)·cos α + √(R² − (R_s − R)²·sin²α) from it
    (2α the centres' angle); the cut there stands above the sphere by that geometry, to
    1e-3. Measured along the normal it is the flat scallop R − √(R² − (s/2)²) at the local
    feed s (the arc between the contacts) times (R_s − R)/R_s: the bowl's curvature lowers
    the cusp by R/R_s, 2 % here, to 1e-3."""
    lens = LensTurning(SPHERE, NOSE, FEED)
    Rs, inner = SPHERE.radius, SPHERE.radius - NOSE
    for u in (300.5, 700.5, 1200.5):  # passes u − ½ and u + ½ on the ray φ = 0 (start angle 0)
        (x1, _), (x2, _) = _centre(lens, u - 0.5), _centre(lens, u + 0.5)
        b1, b2 = math.asin(x1 / inner), math.asin(x2 / inner)
        alpha, phi = abs(b1 - b2) / 2, (b1 + b2) / 2
        d = inner * math.cos(alpha) + math.sqrt(NOSE ** 2 - (inner * math.sin(alpha)) ** 2)
        cusp_x, cusp_z = d * math.sin(phi), Rs - d * math.cos(phi)
        expected = cusp_z - SPHERE.sag(np.array([cusp_x]), np.array([0.0]))[0]
        got = lens.heights(np.array([cusp_x]), np.array([0.0]))[0] - SPHERE.sag(np.array([cusp_x]), np.array([0.0]))[0]
        assert got == pytest.approx(expected, rel=1e-3), u
        s = Rs * 2 * alpha
        normal = expected * math.cos(phi)
        flat = NOSE - math.sqrt(NOSE ** 2 - s * s / 4)
        assert normal == pytest.approx(flat * inner / Rs, rel=1e-3), u
        assert 1 - normal / flat > 0.015  # the curvature's share is there, not within the tolerance


def test_without_compensation_the_cut_is_the_spheres_offset_by_the_nose():
    """The nose centre on the design lifted by R: the centres lie on a sphere of radius R_s
    about a point R above the design's centre, so the cut is the sphere of radius R_s + R
    about it; its difference from the design is R(sec θ − 1) to first order (SPEC §14)."""
    lens = LensTurning(SPHERE, NOSE, FEED, compensated=False)
    r = np.linspace(0, SPHERE.aperture, 301)
    outer = SPHERE.radius + NOSE
    expected = (outer - np.sqrt(outer ** 2 - r * r)) - SPHERE.sag(r, 0 * r)
    got = lens.heights(r, 0 * r) - SPHERE.sag(r, 0 * r)
    scallop = FEED ** 2 / (8 * NOSE)
    assert np.abs(got - expected).max() < 1.2 * scallop
    assert np.abs(expected).max() > 100 * scallop  # the form error dwarfs the scallop
    theta = np.arctan(SPHERE.profile(r)[1])
    first_order = -NOSE * (1 / np.cos(theta) - 1)
    assert np.abs(expected - first_order).max() < 0.03 * np.abs(first_order).max()


def test_a_radius_compensation_error_leaves_e_sec_theta_and_a_height_error_an_uncut_centre():
    """Programmed nose radius e above the true one: the cut stands e·sec θ above the design
    (e(sec θ − 1) after piston). The tool tip h above the spindle axis: the disc ρ < |h| is
    never cut, and elsewhere the part carries z(√(ρ² − h²)) − z(ρ)."""
    e, h = 1e-6, 30e-6
    r = np.linspace(0.1e-3, SPHERE.aperture, 201)
    theta = np.arctan(SPHERE.profile(r)[1])
    scallop = FEED ** 2 / (8 * NOSE)
    got = LensTurning(SPHERE, NOSE, FEED, compensation_error=e).heights(r, 0 * r) - SPHERE.sag(r, 0 * r)
    assert np.abs(got - e / np.cos(theta)).max() < 1.2 * scallop
    lens = LensTurning(SPHERE, NOSE, FEED, centre_height_error=h)
    rho = np.linspace(0, 1e-3, 2001)
    cut = lens.heights(rho, 0 * rho)
    assert np.isnan(cut[rho < h]).all() and np.isfinite(cut[rho > h]).all()
    outside = rho > h
    closed = (SPHERE.sag(np.sqrt(rho[outside] ** 2 - h * h), 0 * rho[outside]) - SPHERE.sag(rho[outside], 0 * rho[outside]))
    assert np.abs(cut[outside] - SPHERE.sag(rho[outside], 0 * rho[outside]) - closed).max() < 1.2 * scallop


def test_a_k_fold_synchronous_axial_error_motion_leaves_order_k_and_pv_2a_on_a_face():
    """δ_z = a·cos(k·2πu) (u in spindle turns) on a flat: along a circle the cut carries a
    pattern of azimuthal order k and amplitude a (PV 2a) within 1 %, the scallop's own
    orders (f = 1 µm, R = 1 mm: 0.125 nm) aside."""
    a, k = 10e-9, 3
    face = EvenAsphere(aperture=2e-3)
    lens = LensTurning(face, 1e-3, 1e-6)
    phi = np.linspace(0, 2 * math.pi, 4096, endpoint=False)
    r = 1e-3
    cut = lens.heights(r * np.cos(phi), r * np.sin(phi), lambda u, p, rc: a * np.cos(k * 2 * math.pi * u),
                       height_range=2 * a)
    spectrum = np.fft.rfft(cut - cut.mean()) / len(phi) * 2
    assert int(np.argmax(np.abs(spectrum))) == k
    assert abs(spectrum[k]) == pytest.approx(a, rel=0.01)
    assert np.ptp(cut) == pytest.approx(2 * a, rel=0.01)


def test_a_surface_curving_tighter_than_the_nose_is_refused_naming_where_the_gouge_starts():
    concave = EvenAsphere(radius=0.4e-3, aperture=0.3e-3)  # a bowl tighter than the 0.5 mm nose
    with pytest.raises(SurfaceError, match=r"gouge from r = 0 mm"):
        LensTurning(concave, NOSE, FEED).heights(np.array([0.1e-3]), np.array([0.0]))


@pytest.fixture(scope="module")
def lens_run(tmp_path_factory):
    """`spindle-twin run lens --no-rrd`, once for the tests that read it."""
    from click.testing import CliRunner

    from twin.cli import main

    out = tmp_path_factory.mktemp("lens") / "run"
    result = CliRunner().invoke(main, ["run", "lens", "--no-rrd", "--quiet", "--out", str(out)], catch_exceptions=False)
    assert result.exit_code == 0, result.output
    return out


def test_run_lens_puts_the_parts_form_first_and_each_source_apart(lens_run):
    """`spindle-twin run lens`: summary.json's form (PV, RMS, Sa after form removal first),
    the ideal cut's form RMS numerical (< 0.1 nm), the tool setting's own form error
    e(sec θ − 1)-shaped (mostly power: j = 4 holds > 90 % of its variance), the report's
    form section before the vibration, and the map and Zernike figures beside it."""
    import json

    out = lens_run
    form = json.loads((out / "summary.json").read_text())["form"]
    assert list(form["headline"]) == ["PV_nm", "RMS_nm", "Sa_after_form_removal_nm"]
    sources = form["sources_form_RMS_nm"]
    assert sources["ideal"] < 0.1 and sources["tool setting"] > 10 * sources["ideal"]
    assert form["form"]["iso_10110_5"]["notation"].startswith("3/")
    # the whole map's form is the tool setting's power, the spindle's share much smaller
    zernike = form["form"]["zernike_ansi_nm"]
    assert zernike["4"] ** 2 > 0.9 * sum(c * c for c in zernike.values())
    report = (out / "report.md").read_text()
    assert report.index("## Form of the part") < report.index("## Vibration")
    for name in ("form_map.png", "zernike.png", "form_map.npz"):
        assert (out / name).stat().st_size > 1000, name
    with np.load(out / "form_map.npz") as data:
        assert data["deviation_m"].shape == (len(data["y_m"]), len(data["x_m"]))
        assert np.nanstd(data["deviation_m"]) * 1e9 == pytest.approx(form["form"]["RMS_nm"], rel=1e-3)


def test_a_part_the_case_cannot_cut_exits_2_naming_the_field_and_writing_nothing(tmp_path):
    """A sphere of 5 mm radius has no sag beyond r = 5 mm (the aperture asks 6.35); a bowl
    of 0.3 mm under a 0.5 mm nose gouges from its centre: each exits 2 naming the field,
    and no folder appears."""
    from click.testing import CliRunner

    from twin.cli import main

    runner = CliRunner()
    for settings, words in ((["part.radius_mm=5", "part.conic=0"], "real sag only out to r = 5 mm"),
                            (["part.radius_mm=0.3", "part.conic=0", "part.clear_aperture_diameter_mm=0.5"],
                             "gouge from r = 0 mm"),):
        out = tmp_path / words[:4]
        result = runner.invoke(main, ["run", "lens", "--no-rrd", "--out", str(out), *sum((["--set", s] for s in settings), [])])
        assert result.exit_code == 2 and words in result.output, result.output
        assert not out.exists()


def test_a_slow_tool_servo_following_trefoil_leaves_its_transfer_functions_error():
    """A flat with 0.2 µm of trefoil (ANSI j = 9, n = m = 3) turned at 1000 rpm by a Z servo
    of 200 Hz and ζ = 0.7, simulated in time along the spiral: along a circle the cut's
    order-3 departure from the design is the command's times conj(H(i·3Ω)) − 1 (the tool
    sweeps φ backwards), H(s) = ω²/(s² + 2ζωs + ω²), in magnitude and phase within 1 %."""
    from surface.forms import ZernikeFreeform
    from surface.lens import SlowToolServo, servo_offset

    base = EvenAsphere(aperture=3e-3)
    trefoil = ZernikeFreeform(base, {9: 200e-9})
    lens = LensTurning(base, 0.5e-3, 5e-6)
    speed, bandwidth, damping = 1000 / 60, 200.0, 0.7
    servo = SlowToolServo(trefoil.departure, trefoil.orders, speed, bandwidth, damping)
    phi = np.linspace(0, 2 * math.pi, 2048, endpoint=False)
    x, y = 2e-3 * np.cos(phi), 2e-3 * np.sin(phi)
    cut = lens.heights(x, y, servo_offset(lens, servo), height_range=0.5e-6)
    design = trefoil.sag(x, y)
    order3 = np.fft.fft(cut - design)[3] / np.fft.fft(design)[3]
    omega, s = 2 * math.pi * bandwidth, 1j * 3 * 2 * math.pi * speed
    expected = np.conj(omega ** 2 / (s * s + 2 * damping * omega * s + omega ** 2)) - 1
    assert abs(order3) == pytest.approx(abs(expected), rel=0.01)
    assert abs(np.angle(order3 / expected)) < 0.01 * 2 * math.pi
    with pytest.raises(SurfaceError, match=r"servo_bandwidth_Hz = 40: below the sag's content, 3 per revolution"):
        SlowToolServo(trefoil.departure, trefoil.orders, speed, 40.0).following(lens)


def test_run_refuses_a_servo_slower_than_the_parts_angular_content(tmp_path):
    from click.testing import CliRunner

    from twin.cli import main

    out = tmp_path / "ff"
    result = CliRunner().invoke(main, ["run", "lens", "--no-rrd", "--set", "part.zernike_um={ 9 = 0.2 }", "--out", str(out)])
    assert result.exit_code == 2 and "part.servo_bandwidth_Hz = 200" in result.output and "300 Hz" in result.output
    assert not out.exists()


def test_compare_part_puts_a_measured_interferogram_beside_the_runs_form(lens_run, tmp_path):
    """A measured map written by numpy (the run's form plus 20 nm of coma, j = 8, and a
    3 nm ripple of 1.5 mm, in nm at 20 µm): `compare RUN FILE --part` reads both on the
    part's aperture; the difference of their coma is the 20 nm added (to 1 %), their power
    the same (to 1 %), the ripple in the measured residual only (3/√2 nm, to 3 %)."""
    import json

    from click.testing import CliRunner

    from twin.cli import main

    with np.load(lens_run / "form_map.npz") as data:
        x, y = np.meshgrid(data["x_m"], data["y_m"])
        deviation = data["deviation_m"]
    rho, theta = np.hypot(x, y) / 6.35e-3, np.arctan2(y, x)
    measured = (deviation + 20e-9 * math.sqrt(8) * (3 * rho ** 3 - 2 * rho) * np.cos(theta)
                + 3e-9 * np.cos(2 * math.pi * x / 1.5e-3))
    np.savetxt(tmp_path / "interferogram.txt", measured * 1e9)
    out = tmp_path / "vs"
    result = CliRunner().invoke(main, ["compare", str(lens_run), str(tmp_path / "interferogram.txt"), "--part",
                                       "--spacing-um", "20", "--height-unit", "nm", "--out", str(out), "--quiet"])
    assert result.exit_code == 0, result.output
    both = json.loads((out / "form_compare.json").read_text())
    meas, sim = both["interferogram.txt"], both["simulated (lens)"]
    assert meas["zernike_ansi_nm"]["8"] - sim["zernike_ansi_nm"]["8"] == pytest.approx(20.0, rel=0.01)
    assert meas["zernike_ansi_nm"]["4"] == pytest.approx(sim["zernike_ansi_nm"]["4"], rel=0.01)
    assert meas["residual_RMS_nm"] == pytest.approx(3 / math.sqrt(2), rel=0.03) and sim["residual_RMS_nm"] < 0.3
    assert (out / "form_compare.png").stat().st_size > 10000


def test_a_raster_z_slide_lags_a_sinusoidal_sag_as_its_transfer_function_says():
    """Lines of A·sin(2πx/L) at v = 1 mm/s under a 20 Hz, ζ = 0.7 servo: past the run-in,
    the following error is (H(iω) − 1)·A, ω = 2πv/L, in magnitude and phase within 1 %;
    a line run backwards lags the other way (its error mirrors the forward line's)."""
    from surface.lens import line_following

    A, L, v, bandwidth, damping, dx = 50e-9, 0.5e-3, 1e-3, 20.0, 0.7, 2e-6
    x = np.arange(0, 10e-3, dx)
    command = np.vstack([A * np.sin(2 * math.pi * x / L)] * 2)
    actual = line_following(command, dx, v, bandwidth, damping, np.array([True, False]))
    error = actual - command
    omega, w = 2 * math.pi * v / L, 2 * math.pi * bandwidth
    H = w * w / (-omega * omega + 2j * damping * w * omega + w * w)
    steady = x > 3e-3  # the run-in: 2 mm, 40 servo time constants
    design = np.column_stack([np.sin(2 * math.pi * x / L), np.cos(2 * math.pi * x / L)])[steady]
    s, c = np.linalg.lstsq(design, error[0, steady], rcond=None)[0]
    assert complex(s, c) == pytest.approx((H - 1) * A, rel=0.01)  # A·Re((H−1)e^{iωt}) = s·sin + c·cos
    back = x < 7e-3
    design = np.column_stack([np.sin(2 * math.pi * x / L), np.cos(2 * math.pi * x / L)])[back]
    s_b, c_b = np.linalg.lstsq(design, error[1, back], rcond=None)[0]
    assert complex(s_b, c_b) == pytest.approx(np.conj(H - 1) * A, rel=0.01)


def test_a_raster_z_slide_turns_power_into_a_lag_tilt_and_leaves_no_form():
    """A power sag c₄·√3(2ρ² − 1) along unidirectional lines: the slide's lag, −(2ζ/ω)·ż,
    is a tilt of ANSI coefficient −4√3·ζ·c₄·v/(ω·a) (within 1 %) plus a piston, so after
    alignment no form is left: no other term above 1e-3 of that tilt, no point above 1 %
    (the run-in follows the sag's slope, not its curvature: 0.6 % at the lines' starts,
    decaying over 1/(ζω)); raster_form on the freeform preset
    reads the same slide and reports it as the one source."""
    from surface.lens import line_following
    from surface.metrology.form import ansi_nm, fit
    from twin.model.case import load_case
    from twin.studies.lens_form import raster_form

    a, c4, v, bandwidth, damping, dx = 6e-3, 0.5e-6, 1e-3, 20.0, 0.7, 20e-6
    g = np.arange(-a, a + dx / 2, dx)
    x, y = np.meshgrid(g, g)
    rho2 = (x * x + y * y) / a ** 2
    command = c4 * math.sqrt(3) * (2 * rho2 - 1)
    following = line_following(command, dx, v, bandwidth, damping, np.ones(len(g), dtype=bool)) - command
    inside = rho2 <= 1
    coefficients, residual = fit(x[inside] / a, y[inside] / a, following[inside], [ansi_nm(j) for j in range(6)])
    tilt = -4 * math.sqrt(3) * damping * c4 * v / (2 * math.pi * bandwidth * a)
    assert coefficients[2] == pytest.approx(tilt, rel=0.01)
    assert np.abs(coefficients[3:]).max() < 1e-3 * abs(tilt) and np.abs(residual).max() < 1e-2 * abs(tilt)
    case = load_case("freeform", {"part": {"form_grid_um": 100.0}, "simulation": {"duration_s": 0.1}})
    from twin.engines.exact import simulate_exact

    result = raster_form(case, simulate_exact(case))
    assert result.summary()["sources_form_RMS_nm"]["all"] == pytest.approx(
        result.summary()["sources_form_RMS_nm"]["Z servo"], rel=1e-12)
    assert result.summary()["sources_form_RMS_nm"]["ideal"] == 0.0


def test_a_raster_part_too_steep_for_the_arc_or_a_run_too_short_for_its_motion_exits_2(tmp_path):
    """On the 705G (d1 = 23 mm, d0 = 3 µm: at most 8.1 mrad) a 30 mm sphere slopes 0.21 rad
    at its edge; a [part] run of one revolution has no steady half to average: both exit 2
    naming the field and the limit, before anything is written."""
    from click.testing import CliRunner

    from twin.cli import main

    runner = CliRunner()
    steep = runner.invoke(main, ["run", "freeform", "--no-rrd", "--set", "part.radius_mm=30", "--out", str(tmp_path / "a")])
    assert steep.exit_code == 2 and "too steep to raster-mill" in steep.output and "0.00808 rad" in steep.output
    short = runner.invoke(main, ["run", "lens", "--no-rrd", "--set", "simulation.duration_s=0.01", "--out", str(tmp_path / "b")])
    assert short.exit_code == 2 and "simulation.duration_s = 0.01" in short.output and ">= 0.04 s" in short.output
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()


def test_the_lens_form_does_not_hang_on_its_grid_tables_or_angle_samples(monkeypatch):
    """Moving each numerical setting of the lens reading: the form grid 20 → 40 µm, the
    tool-path table 20 001 → 40 001 samples, the synchronous table 360 → 720 angles. The
    form RMS of every source (the numerical ideal apart) moves by < 1e-4 of itself and the
    PV by < 1e-3 (measured: 6e-6 and 1e-4); a slow tool servo simulated at 1440 samples a
    turn instead of 720 follows trefoil with the same error to 1e-3 (measured 2.3e-4)."""
    import surface.lens
    import twin.studies.lens_form as lens_form_module
    from surface.forms import ZernikeFreeform
    from surface.lens import SlowToolServo, servo_offset
    from twin.engines.mujoco_twin import simulate
    from twin.model.case import load_case

    case = load_case("lens", {"part": {"form_grid_um": 40.0}})
    trajectory = simulate(case)

    def reading():
        s = lens_form_module.lens_form(case, trajectory).summary()
        return s["sources_form_RMS_nm"], s["form"]["PV_nm"]

    sources, pv = reading()
    assert reading() == (sources, pv)  # read again: the same bits (threads or not)
    variants = []
    coarse = load_case("lens", {"part": {"form_grid_um": 20.0}})
    s = lens_form_module.lens_form(coarse, trajectory).summary()
    variants.append((s["sources_form_RMS_nm"], s["form"]["PV_nm"]))
    monkeypatch.setattr(surface.lens, "TABLE_POINTS", 40001)
    variants.append(reading())
    monkeypatch.setattr(surface.lens, "TABLE_POINTS", 20001)
    monkeypatch.setattr(lens_form_module, "ANGLE_SAMPLES", 720)
    variants.append(reading())
    for other, other_pv in variants:
        for name in ("tool setting", "synchronous error motion", "all"):
            assert other[name] == pytest.approx(sources[name], rel=1e-4), name
        assert other_pv == pytest.approx(pv, rel=1e-3)
    base = EvenAsphere(aperture=3e-3)
    trefoil = ZernikeFreeform(base, {9: 200e-9})
    lens = LensTurning(base, 0.5e-3, 5e-6)
    phi = np.linspace(0, 2 * math.pi, 2048, endpoint=False)
    x, y = 2e-3 * np.cos(phi), 2e-3 * np.sin(phi)
    ratios = []
    for samples in (720, 1440):
        servo = SlowToolServo(trefoil.departure, trefoil.orders, 1000 / 60, 200.0, 0.7, samples_per_rev=samples)
        cut = lens.heights(x, y, servo_offset(lens, servo), height_range=0.5e-6)
        design = trefoil.sag(x, y)
        ratios.append(np.fft.fft(cut - design)[3] / np.fft.fft(design)[3])
    assert abs(ratios[1] - ratios[0]) < 1e-3 * abs(ratios[0])
