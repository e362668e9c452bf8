"""Prediction, sweeps and optimization: resonances, the force-size finding, the optimizer,
and that serial, process and Dask runs (and resumed ones) give the same rows."""

import math

import numpy as np
import pytest

from twin.model.case import load_case
from twin.model.forces import chip_area
from twin.studies.optimization import exact_mode_frequencies_Hz, local_maxima, local_minima, optimize, resonance_speeds
from twin.studies.prediction import predict
from twin.studies.sweeps import connect, read_rows, run_sweep

TABLE_6_3 = {"process": {"feed_mm_per_min": None, "feed_um_per_rev": 20.0, "depth_um": 5.0,
                         "swing_radius_mm": 28.48, "step_um": 10.0, "nose_radius_mm": 0.619}}
SPEEDS = [float(v) for v in range(4000, 4901, 20)]


@pytest.fixture(scope="module")
def table_6_3_sweeps(tmp_path_factory):
    """The full Table 6.3 sweep (46 speeds × 5/10/20 µm, exact) from rest and from steady
    state: start -> (case, rows, rows computed)."""
    sweeps = {}
    for start in ("at_speed", "steady"):
        case = load_case("uprm", {**TABLE_6_3, "simulation": {"start": start}})
        rows, computed = run_sweep(case, SPEEDS, [5.0, 10.0, 20.0], "exact", tmp_path_factory.mktemp(start), workers=2)
        sweeps[start] = (case, rows, computed)
    return sweeps


@pytest.fixture(scope="module")
def steady_uprm_sweep(table_6_3_sweeps):
    case, rows, _ = table_6_3_sweeps["steady"]
    return case, [r for r in rows if r["depth_um"] == 5.0]


def test_vibration_at_contact_peaks_at_tilt_resonances(steady_uprm_sweep):
    case, rows = steady_uprm_sweep
    normal = np.array([r["normal_at_contact_nm"] for r in rows])
    resonances = resonance_speeds(case, SPEEDS[0], SPEEDS[-1])
    maxima = [SPEEDS[i] for i in local_maxima(normal) if 0 < i < len(SPEEDS) - 1]
    assert maxima, "no interior maximum"
    for speed in maxima:  # every maximum sits on a resonance (mode = n × SRF)
        assert min(abs(speed - r["speed_rpm"]) for r in resonances) <= 20
    tilt = [r["speed_rpm"] for r in resonances if r["mode"].startswith("tilt")]
    for speed in tilt:  # every tilt resonance in range shows
        assert any(abs(speed - m) <= 20 for m in maxima)
    # Minima near half-integer ratios f_tilt / SRF (Eq. 5-24).
    f_tilt = exact_mode_frequencies_Hz(case)["tilt_forward"]
    for i in local_minima(normal):
        if 0 < i < len(SPEEDS) - 1:
            ratio = f_tilt / (SPEEDS[i] / 60)
            assert abs(ratio - math.floor(ratio) - 0.5) < 0.2
    # The well-damped radial mode (μ = 0.025) barely shows: at its n = 7 resonance the
    # contact vibration is below a tenth of the tilt peaks.
    radial = [r["speed_rpm"] for r in resonances if r["mode"] == "radial_x"]
    for speed in radial:
        i = int(np.argmin(np.abs(np.array(SPEEDS) - speed)))
        assert normal[i] < 0.1 * normal.max()


def test_steady_state_st_is_the_ideal_cusp_at_every_speed(steady_uprm_sweep):
    """In the periodic steady state one pulse per revolution leaves the same vibration at
    every contact: the vibration shifts the whole surface and St stays Eq. 5-17's cusp,
    resonance or not (the refined peaks leave no grid-dependent spread)."""
    case, rows = steady_uprm_sweep
    p = case.process
    ideal = (p.swing_radius - math.sqrt(p.swing_radius**2 - p.feed_per_rev**2 / 4)
             + p.nose_radius - math.sqrt(p.nose_radius**2 - p.step**2 / 4)) * 1e9
    st = np.array([r["St_nm"] for r in rows])
    np.testing.assert_allclose(st, ideal, rtol=5e-4)
    normal = np.array([r["normal_at_contact_nm"] for r in rows])
    assert normal.max() > 10 * normal.min()  # while the contact vibration itself varies a lot


def _updt(depth, start, engine, **forces):
    case = load_case("updt", {"forces": {"model": "chip_area", **forces}, "simulation": {"start": start},
                              "spindle": {"unbalance_um": 0.0}, "surface": {"nose_margin_nm": 100.0}})
    return predict(case, engine, 3000.0, depth)


def test_thesis_vibration_and_roughness_rise_with_depth_exact_steady_does_not():
    depths = (1.0, 5.0, 25.0)
    thesis_runs = [_updt(d, "steady", "thesis") for d in depths]
    # Its rotating-frame torques make it vibrate at the SRF in proportion to the force.
    tilt = [p.vibration_at_contact["tilt_alpha"] for p in thesis_runs]
    area = [chip_area(d * 1e-6, 5e-6, 0.762e-3) for d in depths]
    np.testing.assert_allclose(np.array(tilt) / tilt[0], np.array(area) / area[0], rtol=0.02)
    st = [p.roughness["St_nm"] for p in thesis_runs]
    assert st[0] < st[1] < st[2]
    # The rigid body under a constant force only deflects: the same surface at any depth.
    exact_st = [_updt(d, "steady", "exact").roughness["St_nm"] for d in depths]
    assert max(exact_st) == pytest.approx(min(exact_st), rel=0.01)
    # What does raise it: the cut-start transient (+3.5 % at 25 µm here) and fluctuation.
    assert _updt(25.0, "at_speed", "exact").roughness["St_nm"] > 1.02 * exact_st[2]
    assert _updt(25.0, "steady", "exact", fluctuation_rms_percent=20.0).roughness["St_nm"] > 1.02 * exact_st[2]


def test_optimizer_picks_the_lowest_and_the_twin_confirms(tmp_path):
    # A 1 µm cut (the fly-cutter's arc reaches ±0.24 mm) keeps the twin's two cuts short.
    shallow = {**TABLE_6_3, "process": {**TABLE_6_3["process"], "depth_um": 1.0}}
    case = load_case("uprm", {**shallow, "simulation": {"start": "at_speed"}})
    found = optimize(case, 4060.0, 4140.0, 20.0, "exact", tmp_path)
    result, rows = found.result, found.rows
    st = [r["St_nm"] for r in rows]
    assert result["recommended_rpm"][0]["St_nm"] == min(st)
    assert result["worst"]["St_nm"] == max(st)
    for confirmation in result["twin_confirmation"]:  # measured 1.1e-4 and 8.8e-4 apart
        assert confirmation["twin_St_nm"] == pytest.approx(confirmation["engine_St_nm"], rel=0.01)
    assert any(band["low_rpm"] <= 4104 <= band["high_rpm"] for band in result["avoid_rpm"])
    assert set(result["strategies"]) >= {"stiffness_plus_20pct", "forces_minus_20pct", "balanced", "as_is"}


SMALL = [4000.0, 4100.0, 4200.0]


def _small_case():
    return load_case("uprm", {**TABLE_6_3, "simulation": {"start": "steady"}})


def test_dask_local_cluster_matches_serial_bit_for_bit(tmp_path):
    from distributed import LocalCluster

    serial, _ = run_sweep(_small_case(), SMALL, [5.0], "exact", tmp_path / "serial")
    with LocalCluster(n_workers=1, threads_per_worker=2, processes=False, dashboard_address=None) as cluster:
        with connect(cluster.scheduler_address) as client:
            dask, computed = run_sweep(_small_case(), SMALL, [5.0], "exact", tmp_path / "dask", client=client)
    assert computed == len(SMALL) and dask == serial


def test_worker_processes_match_serial(tmp_path):
    serial, _ = run_sweep(_small_case(), SMALL, [5.0], "exact", tmp_path / "serial")
    pooled, _ = run_sweep(_small_case(), SMALL, [5.0], "exact", tmp_path / "pool", workers=2)
    assert pooled == serial


def test_interrupted_sweep_resumes_without_repeating_rows(tmp_path):
    out = tmp_path / "resume"
    seen = []

    def stop_after_two(row):
        seen.append(row)
        if len(seen) == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_sweep(_small_case(), SMALL, [3.0, 5.0], "exact", out, on_row=stop_after_two)
    assert len(read_rows(out)[0]) == 2
    rows, computed = run_sweep(_small_case(), SMALL, [3.0, 5.0], "exact", out)
    assert computed == 4 and len(read_rows(out)[0]) == 6
    fresh, _ = run_sweep(_small_case(), SMALL, [3.0, 5.0], "exact", tmp_path / "fresh")
    assert rows == fresh


def test_full_table_6_3_sweep_completes_with_st_maxima_at_the_tilt_orders(table_6_3_sweeps):
    """Issue 10: the 46 speeds × 5/10/20 µm, exact, from rest and from steady state, all
    rows computed. From rest St is highest at a tilt order n = f_tilt/SRF at every depth,
    and at 5 µm each of the three orders in range (18, 17, 16) is a maximum standing out
    of the ideal 21.95 nm; in the steady state St is the ideal cusp throughout."""
    for start, (case, rows, computed) in table_6_3_sweeps.items():
        assert computed == 138 and not any(r["error"] for r in rows)
        tilt = [r["speed_rpm"] for r in resonance_speeds(case, SPEEDS[0], SPEEDS[-1]) if r["mode"].startswith("tilt")]
        for depth in (5.0, 10.0, 20.0):
            st = np.array([r["St_nm"] for r in rows if r["depth_um"] == depth])
            if start == "steady":
                assert np.ptp(st) < 5e-4 * st.mean()
                continue
            assert min(abs(SPEEDS[int(np.argmax(st))] - t) for t in tilt) <= 20, depth
            if depth == 5.0:
                peaks = [SPEEDS[i] for i in local_maxima(st) if 0 < i < len(SPEEDS) - 1 and st[i] > np.median(st) + 0.1]
                assert len(peaks) == 3 and all(min(abs(s - t) for t in tilt) <= 20 for s in peaks), peaks


def test_st_counts_only_heights_inside_the_patch():
    """uprm at 4620 rpm, 5 µm: the highest point of the prediction window lies on its edge.
    Its peak refinement must not step past the edge onto the next line's ridge (it did:
    17.900 nm). Against the sampler's heights on 0.025 µm rows around the sampled highest
    and lowest points, all inside the patch, St agrees within its own sampling bound plus
    0.005 nm, and is at least the grid's range."""
    from surface.metrology.metrics import roughness_nm
    from surface.raster import layout, raster_surface
    from twin.studies.prediction import PREDICTION_PATCH, contact_states, tip_jacobian

    case = load_case("uprm", {"process": {"speed_rpm": 4620.0, "depth_um": 5.0}})
    patch = PREDICTION_PATCH["raster_milling"]
    plan = layout(case, patch)
    states = contact_states(case, "exact", plan.contacts_per_line * plan.lines)
    jac = tip_jacobian(case)
    surface = raster_surface(case, patch, states[:, :5] @ jac.T, states[:, 5:] @ jac.T)
    found = roughness_nm(surface)
    fine = 20  # 0.5 µm grid, 0.025 µm rows
    x = np.linspace(surface.x_m[0], surface.x_m[-1], fine * (len(surface.x_m) - 1) + 1)
    y = np.linspace(surface.y_m[0], surface.y_m[-1], fine * (len(surface.y_m) - 1) + 1)

    def dense_near(row: int, pick):
        band = y[max(0, fine * (row - 1)): fine * (row + 1) + 1]
        xx, yy = np.meshgrid(x, band)
        return pick(surface.sampler(xx.ravel(), yy.ravel()))

    high = dense_near(np.unravel_index(np.argmax(surface.z_m), surface.z_m.shape)[0], np.max)
    low = dense_near(np.unravel_index(np.argmin(surface.z_m), surface.z_m.shape)[0], np.min)
    dense_st = (high - low) * 1e9
    assert found["St_nm"] >= np.ptp(surface.z_m) * 1e9
    assert abs(found["St_nm"] - dense_st) <= 2 * found["S_peak_sampling_bound_nm"] + 0.005
