"""Every documented path completes and every input is honoured or refused cleanly
(issue 10): the physical start of a cut, forces each engine honours or refuses, peak
metrics free of grid bias, checks defined for every case, hostile input, output faults."""

import json
import math
import os
import stat
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from surface.generate import heightmap, patch_case
from surface.metrology.metrics import roughness_nm
from surface.prescribed import prescribed_trajectory
from surface.raster import raster_cusp_height
from twin.cli import main
from twin.core.errors import CaseError
from twin.engines.exact import simulate_exact
from twin.engines.mujoco_twin import simulate
from twin.engines.thesis import simulate_thesis
from twin.model.case import load_case, load_case_like
from twin.model.sections import Patch
from twin.studies.checks import history_checks, steady_checks
from twin.studies.prediction import predict
from twin.studies.sweeps import read_rows, run_sweep

TABLE_6_3 = {"process": {"feed_mm_per_min": None, "feed_um_per_rev": 20.0, "depth_um": 5.0,
                         "swing_radius_mm": 28.48, "step_um": 10.0, "nose_radius_mm": 0.619}}


def _cli(*args):
    return CliRunner().invoke(main, list(args), catch_exceptions=False)


# --- the README sweep that stopped at 4620 rpm / 10 µm -----------------------------------

def test_raster_prediction_plans_its_contacts_from_the_cutting_layout():
    for speed, depth in ((4620.0, 10.0), (6160.0, 3.0), (6720.0, 3.0)):
        row = predict(load_case("uprm"), "exact", speed, depth).row()
        assert math.isfinite(row["St_nm"]) and row["St_nm"] > 0


def test_a_point_that_cannot_be_computed_is_a_row_with_its_reason(tmp_path):
    case = load_case("uprm", {**TABLE_6_3, "forces": {"main_N": 1000.0}})
    rows, computed = run_sweep(case, [4100.0], [5.0], "twin", tmp_path / "s")
    assert computed == 1 and rows[0]["speed_rpm"] == 4100.0 and rows[0].get("St_nm") is None
    assert "bearing clearance" in rows[0]["error"]


# --- start of the cut: a property of the case, not of a numerical margin ----------------

def test_st_from_rest_does_not_depend_on_the_planning_margin():
    base = load_case("uprm", {**TABLE_6_3, "simulation": {"start": "at_speed"}})
    st = [predict(load_case_like(base, {"surface": {"nose_margin_nm": m}}), "exact", 4100.0, 5.0).roughness["St_nm"]
          for m in (50.0, 200.0, 1000.0)]
    assert max(st) / min(st) - 1 <= 0.005


def test_material_before_the_patch_delays_the_cut_start_and_changes_the_transient():
    base = load_case("uprm", {**TABLE_6_3, "simulation": {"start": "at_speed"}})
    near = Patch(name="p", feed_mm=0.1, cross_mm=0.03)
    far = Patch(name="p", feed_mm=0.1, cross_mm=0.03, lead_in_mm=0.5)
    assert patch_case(base, far).simulation.duration_s > patch_case(base, near).simulation.duration_s


# --- every engine honours every force model, or refuses it --------------------------------

def _record(tmp_path, scale):
    t = np.linspace(0.0, 0.2, 2001)
    force = scale * np.column_stack([0.05 + 0.01 * np.sin(2 * np.pi * 900 * t), -0.003 * np.ones_like(t),
                                     -0.05 * np.ones_like(t)])
    path = tmp_path / f"record_{scale}.csv"
    np.savetxt(path, np.column_stack([t, force]), delimiter=",", header="t_s,Fx_N,Fy_N,Fz_N", comments="")
    return str(path)


def _forces(model, scale, tmp_path):
    if model == "constant":
        return {"model": "constant", "main_N": 0.05 * scale, "thrust_N": 0.05 * scale, "feed_N": 0.003 * scale}
    if model == "chip_area":
        return {"model": "chip_area", "specific_main_N_per_mm2": 1e3 * scale,
                "specific_thrust_N_per_mm2": 1e3 * scale, "specific_feed_N_per_mm2": 60 * scale}
    if model == "fluctuating":
        return {"model": "constant", "main_N": 0.05 * scale, "thrust_N": 0.05 * scale, "feed_N": 0.003 * scale,
                "fluctuation_rms_percent": 10.0}
    return {"model": "recorded", "record_file": _record(tmp_path, scale)}


ENGINES = {"twin": simulate, "exact": simulate_exact, "thesis": simulate_thesis}


@pytest.mark.parametrize("preset", ["updt", "uprm"])
@pytest.mark.parametrize("model", ["constant", "chip_area", "fluctuating", "recorded"])
def test_zero_force_gives_no_response_and_double_force_doubles_the_linear_response(preset, model, tmp_path):
    def case(scale):
        return load_case(preset, {"forces": _forces(model, scale, tmp_path), "spindle": {"unbalance_um": 0.0},
                                  "simulation": {"duration_s": 0.01}})

    for engine, run in ENGINES.items():
        if engine == "thesis" and model in ("recorded", "fluctuating"):
            with pytest.raises(CaseError, match="thesis engine"):
                run(case(1.0))
            continue
        if model != "chip_area":  # a chip-area force is never zero (K > 0)
            assert np.abs(run(case(0.0)).dofs).max() <= 1e-18, (engine, model)
        if engine != "twin":
            one, two = run(case(1.0)).dofs, run(case(2.0)).dofs
            np.testing.assert_allclose(two, 2 * one, rtol=1e-9, atol=1e-9 * np.abs(one).max())


def _long_record(tmp_path, scale, duration):
    t = np.linspace(0.0, duration, int(duration * 1e4) + 1)
    force = scale * np.column_stack([np.full_like(t, 0.05), np.full_like(t, 0.05), np.full_like(t, -0.003)])
    path = tmp_path / f"long_{scale}.npz"
    np.savez(path, t_s=t, Fx_N=force[:, 0], Fy_N=force[:, 1], Fz_N=force[:, 2])
    return str(path)


def test_raster_prediction_honours_a_recorded_force_or_refuses_it(tmp_path):
    from twin.studies.prediction import PREDICTION_PATCH

    shallow = {"process": {"depth_um": 0.5}}  # a short cut: the arc reaches ±0.15 mm
    duration = patch_case(load_case("uprm", shallow), PREDICTION_PATCH["raster_milling"]).simulation.duration_s + 0.01

    def recorded(scale):
        return load_case("uprm", {**shallow, "forces": {"model": "recorded",
                                                        "record_file": _long_record(tmp_path, scale, duration)}})

    assert predict(recorded(0.0), "exact").normal_at_contact_nm == 0.0
    one, two = predict(recorded(1.0), "exact"), predict(recorded(2.0), "exact")
    assert one.normal_at_contact_nm > 0.1
    # The tip is read in the workpiece frame, 0.18 m from the CoM: its round-off (4e-17 m)
    # is 3e-9 of this 12 nm vibration.
    assert two.normal_at_contact_nm == pytest.approx(2 * one.normal_at_contact_nm, rel=1e-8)
    with pytest.raises(CaseError, match="recorded"):
        predict(recorded(1.0), "thesis")


def test_summary_reports_the_recorded_force_not_the_defaults(tmp_path):
    case_file = tmp_path / "case.toml"
    case_file.write_text((Path(__file__).resolve().parents[1] / "twin/presets/updt.toml").read_text()
                         .replace('model = "constant"', f'model = "recorded"\nrecord_file = "{_record(tmp_path, 1.0)}"')
                         .replace("main_N = 0.05\n", "").replace("thrust_N = 0.05\n", "").replace("feed_N = 0.003\n", ""))
    out = tmp_path / "run"
    result = _cli("run", str(case_file), "--duration", "0.01", "--no-surface", "--no-rrd", "--quiet", "--out", str(out))
    assert result.exit_code == 0, result.output
    forces = json.loads((out / "summary.json").read_text())["forces"]
    assert forces["model"] == "recorded" and "main_N" not in forces
    # Step averages of the piecewise-linear record: just under its sampled peak, 0.0599 N.
    assert 0.0595 < forces["peak_force_N"]["x"] <= 0.06


# --- peak metrics are not biased low by the grid ----------------------------------------

def test_ideal_turning_scallop_for_random_grid_offsets_and_spiral_phases():
    rng = np.random.default_rng(10)
    case = load_case("updt", {"forces": {"model": "none"}, "spindle": {"unbalance_um": 0.0}})
    p = case.process
    ideal = p.nose_radius - math.sqrt(p.nose_radius**2 - p.feed_per_rev**2 / 4)
    for _ in range(20):
        patch = Patch(name="p", radius_mm=2 + rng.uniform(0, 0.01), feed_mm=0.04, cross_mm=0.03,
                      lead_in_mm=rng.uniform(0, 0.005))
        cut = patch_case(case, patch)
        r = roughness_nm(heightmap(cut, prescribed_trajectory(cut, []), patch))
        for key in ("Rt_nm", "Rz_nm", "St_nm", "Sz_nm"):
            assert r[key] == pytest.approx(ideal * 1e9, rel=0.005), key


def test_ideal_raster_cusp_eq_5_17_for_random_grid_offsets():
    from surface.raster import layout, raster_surface

    rng = np.random.default_rng(11)
    case = load_case("uprm", {"forces": {"model": "none"}})
    p = case.process
    ideal = raster_cusp_height(p.swing_radius, p.feed_per_rev, p.nose_radius, p.step, half_shift=False)
    for _ in range(20):
        patch = Patch(name="p", feed_mm=0.06 + rng.uniform(0, 0.01), cross_mm=0.03 + rng.uniform(0, 0.01))
        plan = layout(case, patch)
        still = np.zeros((plan.contacts_per_line * plan.lines, 3))  # no vibration at any contact
        assert roughness_nm(raster_surface(case, patch, still, still))["St_nm"] == pytest.approx(ideal * 1e9, rel=0.005)


# --- validation checks are defined for every valid case ----------------------------------

def test_validation_checks_hold_at_5000_rpm_and_with_no_force():
    for overrides in ({"process": {"speed_rpm": 5000.0}}, {"forces": {"model": "none"}}):
        case = load_case("updt", overrides)
        checks = history_checks(case)[0] + steady_checks(case)[0]
        assert all(math.isfinite(c.twin) and math.isfinite(c.tolerance) for c in checks)
        assert all(c.passed for c in checks), [c.as_dict() for c in checks if not c.passed]


def test_validate_uprm_shows_no_optoform_table(tmp_path):
    from twin.studies.checks import thesis_speed_table

    assert all(r["thesis_table_Hz"] is None for r in thesis_speed_table(load_case("uprm")))
    assert all(r["thesis_table_Hz"] for r in thesis_speed_table(load_case("updt")))


def test_optimize_never_recommends_a_speed_it_says_to_avoid(tmp_path):
    from twin.studies.optimization import optimize

    # The 705G's thesis tilt frequency puts its order-18 band at ~4104 rpm.
    result = optimize(load_case("uprm"), 4000.0, 4200.0, 20.0, "thesis", tmp_path, confirm_with_twin=False).result
    assert result["avoid_rpm"]
    for pick in result["recommended_rpm"]:
        assert not any(b["low_rpm"] <= pick["speed_rpm"] <= b["high_rpm"] for b in result["avoid_rpm"])


# --- hostile input ------------------------------------------------------------------------

@pytest.mark.parametrize("assignment, field", [
    ("spindle.mass_kg=inf", "spindle.mass_kg"), ("spindle.mass_kg=true", "spindle.mass_kg"),
    ('spindle.mass_kg="0.5"', "spindle.mass_kg"), ("spindle.radial_stiffness_N_per_um=inf", "radial_stiffness"),
    ("spindle.rotor_radius_mm=1e200", "rotor_radius_mm"), ("spindle.polar_inertia_g_m2=1e-300", "polar_inertia"),
    ("simulation.dt_s=5e-324", "simulation.dt_s"), ("simulation.duration_s=1e-9", "simulation.duration_s"),
    ("name.x=1", "name"), ("forces.fluctuation_rms_percent=5", "fluctuation_bandwidth_Hz"),
])
def test_hostile_values_exit_2_naming_the_field(assignment, field, tmp_path):
    extra = ["--set", "forces.fluctuation_bandwidth_Hz=100", "--duration", "0.005"] if "fluctuation" in assignment else []
    result = _cli("run", "updt", "--set", assignment, *extra, "--out", str(tmp_path / "o"), "--quiet")
    assert result.exit_code == 2 and field in result.output, result.output
    assert not (tmp_path / "o").exists()


def test_alternative_feed_keys_switch_with_set():
    case = load_case("uprm", {"process": {"feed_um_per_rev": 20.0}})
    assert case.process.feed_mm_per_min is None and case.process.feed_per_rev == pytest.approx(20e-6, rel=1e-12)


def test_unit_slips_are_warned_about(tmp_path):
    result = CliRunner().invoke(main, ["check", "updt", "--set", "spindle.mass_kg=500"])
    assert result.exit_code == 0 and "spindle.mass_kg = 500" in result.stderr and "unit" in result.stderr


def test_case_files_that_are_not_text_or_too_deep_are_refused(tmp_path):
    binary = tmp_path / "b.toml"
    binary.write_bytes(b"\xff\xfe[spindle]\n")
    deep = tmp_path / "d.toml"
    deep.write_text("x = " + "[" * 5000 + "]" * 5000)
    for path, words in ((binary, "UTF-8"), (deep, "nested")):
        result = _cli("check", str(path))
        assert result.exit_code == 2 and words in result.output


@pytest.mark.parametrize("content", ["", "t_s,Fx_N,Fy_N,Fz_N\n", "t_s,Fx_N\n0,1\n1,2\n"])
def test_bad_force_records_are_refused_with_the_field(content, tmp_path):
    record = tmp_path / "r.csv"
    record.write_text(content)
    result = _cli("check", "updt", "--set", "forces.model='recorded'", "--set", f"forces.record_file='{record}'")
    assert result.exit_code == 2 and "forces.record_file" in result.output


def test_truncated_npz_record_is_refused(tmp_path):
    record = tmp_path / "r.npz"
    record.write_bytes(b"PK\x03\x04 truncated")
    result = _cli("check", "updt", "--set", "forces.model='recorded'", "--set", f"forces.record_file='{record}'")
    assert result.exit_code == 2 and "forces.record_file" in result.output


@pytest.mark.parametrize("speeds", ["4000:inf:20", "nan", "0:1e12:1", "-5,4000"])
def test_speed_lists_outside_the_model_are_refused(speeds, tmp_path):
    for command in ("campbell", "sweep"):
        result = _cli(command, "updt", "--speeds", speeds, "--out", str(tmp_path / command))
        assert result.exit_code == 2 and "--speeds" in result.output


def test_a_patch_too_long_to_cut_names_the_patch_before_any_work(tmp_path):
    result = _cli("run", "updt", "--set", "process.feed_um_per_rev=0.01", "--out", str(tmp_path / "o"))
    assert result.exit_code == 2 and "surface.patches[" in result.output and not (tmp_path / "o").exists()


def test_a_run_over_the_memory_limit_is_refused_with_the_estimate(tmp_path):
    result = _cli("run", "updt", "--set", "surface.spacing_um=0.05", "--out", str(tmp_path / "o"))
    assert result.exit_code == 2 and "max-memory-gb" in result.output and "GiB" in result.output


def test_an_unreachable_scheduler_is_refused_quickly_leaving_nothing(tmp_path, monkeypatch):
    import twin.studies.sweeps

    monkeypatch.setattr(twin.studies.sweeps, "SCHEDULER_TIMEOUT_S", 1)
    result = _cli("sweep", "uprm", "--scheduler", "tcp://127.0.0.1:1", "--out", str(tmp_path / "s"))
    assert result.exit_code == 2 and "scheduler" in result.output and not (tmp_path / "s").exists()


def test_case_names_become_safe_path_parts(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    for name in ("../../escaped", "/abs/path"):
        result = _cli("run", "updt", "--set", f"name='{name}'", "--duration", "0.001", "--no-surface",
                      "--no-rrd", "--quiet")
        assert result.exit_code == 0, result.output
    written = [p.relative_to(tmp_path) for p in tmp_path.rglob("summary.json")]
    assert len(written) == 2 and all(p.parts[0] == "runs" and len(p.parts) == 3 for p in written)


def test_an_unexpected_failure_is_one_line_and_a_log(tmp_path, monkeypatch):
    import twin.outputs.summary

    monkeypatch.setenv("SPINDLE_TWIN_LOG_DIR", str(tmp_path / "logs"))
    monkeypatch.setattr(twin.outputs.summary, "run_summary", lambda *a: 1 / 0)
    result = CliRunner().invoke(main, ["run", "updt", "--duration", "0.001", "--no-surface", "--quiet",
                                                       "--out", str(tmp_path / "o")])
    assert result.exit_code == 70 and "internal error" in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1
    (log,) = (tmp_path / "logs").iterdir()
    assert "ZeroDivisionError" in log.read_text()


# --- outputs under faults -----------------------------------------------------------------

def test_rerun_replaces_the_whole_folder_with_usual_modes(tmp_path):
    out = tmp_path / "run"
    args = ["run", "updt", "--duration", "0.002", "--no-rrd", "--quiet", "--out", str(out), "--set",
            'surface.patches=[{name="p", radius_mm=1.0, feed_mm=0.01, cross_mm=0.01}]']
    assert _cli(*args).exit_code == 0 and (out / "surface_p.npz").exists()
    assert _cli(*args, "--no-surface").exit_code == 0
    assert not (out / "surface_p.npz").exists()
    umask = os.umask(0)
    os.umask(umask)
    assert stat.S_IMODE(out.stat().st_mode) == 0o777 & ~umask
    assert stat.S_IMODE((out / "summary.json").stat().st_mode) == 0o666 & ~umask
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]


def test_a_second_writer_is_refused_while_the_first_holds_the_folder(tmp_path):
    from twin.core.io import OutputFolder

    with OutputFolder(tmp_path / "run"):
        result = _cli("run", "updt", "--duration", "0.001", "--no-surface", "--out", str(tmp_path / "run"))
    assert result.exit_code == 4 and "another spindle-twin process" in result.output


def test_summary_json_is_strict_json(tmp_path):
    out = tmp_path / "run"
    assert _cli("run", "updt", "--set", "forces.model='none'", "--set", "spindle.unbalance_um=0",
                "--duration", "0.002", "--no-surface", "--no-rrd", "--quiet", "--out", str(out)).exit_code == 0
    json.loads((out / "summary.json").read_text(), parse_constant=lambda c: pytest.fail(f"non-strict {c}"))


def _small_sweep(out, speeds=(4000.0, 4100.0), **options):
    case = load_case("uprm", {**TABLE_6_3, "simulation": {"start": "steady"}})
    return run_sweep(case, list(speeds), [5.0], "exact", out, **options)


def test_resuming_with_another_case_is_refused_unless_fresh(tmp_path):
    out = tmp_path / "s"
    _small_sweep(out)
    other = load_case("uprm", {**TABLE_6_3, "spindle": {"mass_kg": 5.0}})
    with pytest.raises(CaseError, match="another case"):
        run_sweep(other, [4000.0], [5.0], "exact", out)
    rows, computed = run_sweep(other, [4000.0], [5.0], "exact", out, fresh=True)
    assert computed == 1 and len(read_rows(out)[0]) == 1


def test_a_damaged_row_file_is_repaired_not_duplicated(tmp_path):
    out = tmp_path / "s"
    reference, _ = _small_sweep(tmp_path / "ref", speeds=(4000.0, 4100.0, 4200.0))
    _small_sweep(out)
    text = (out / "sweep.jsonl").read_text()
    (out / "sweep.jsonl").write_text(text[: len(text) // 2 + 7] + "\n{}\n")  # cut mid-row, then junk
    rows, computed = _small_sweep(out, speeds=(4000.0, 4100.0, 4200.0))
    assert computed == 2 and rows == reference
    assert len((out / "sweep.jsonl").read_text().splitlines()) == 3


def test_resumed_sweep_files_keep_the_column_order_and_bytes(tmp_path):
    from twin.studies.sweeps import SweepResult

    def files(rows):
        return SweepResult("uprm", "exact", "steady", rows).files()

    whole, _ = _small_sweep(tmp_path / "a", speeds=(4000.0, 4100.0))
    _small_sweep(tmp_path / "b", speeds=(4000.0,))
    resumed, _ = _small_sweep(tmp_path / "b", speeds=(4000.0, 4100.0))
    assert files(whole) == files(resumed)
    header = files(resumed)["sweep.csv"].decode().splitlines()[0].split(",")
    assert header[:4] == ["speed_rpm", "depth_um", "engine", "start"] and header[-1] == "error"


def test_a_full_disk_is_found_before_the_work(tmp_path, monkeypatch):
    import shutil as shutil_module
    from collections import namedtuple

    usage = namedtuple("usage", "total used free")
    monkeypatch.setattr(shutil_module, "disk_usage", lambda path: usage(10**9, 10**9 - 1000, 1000))
    result = _cli("validate", "updt", "--out", str(tmp_path / "v"))
    assert result.exit_code == 4 and "MiB free" in result.output and not (tmp_path / "v").exists()
