"""Case files: presets load with the thesis values; every bad field is named with its value."""

import math
from importlib import resources

import pytest

from twin.model.case import CaseError, load_case, nice_floor, parse_case, read_case_toml


def test_updt_preset_carries_thesis_tables(updt):
    s = updt.spindle
    assert s.m == 0.5 and s.k_radial == 20e6 and s.k_axial == 25e6
    # kθ = (k2+k3)(l1²+l2²) + k1 R² = 4e7·5e-3 + 2.5e7·6.25e-4
    assert s.k_tilt == pytest.approx(215625.0, rel=1e-12)
    assert updt.process.speed_rpm == 3000 and updt.process.nose_radius == pytest.approx(0.762e-3)
    assert updt.dt == pytest.approx(1e-5)  # SPEC §6: the UPDT default step


def test_uprm_preset_carries_thesis_tables(uprm):
    p = uprm.process
    assert p.feed_per_rev == pytest.approx(60e-3 / 4000)  # 60 mm/min at 4000 rpm
    # τ = 60·arccos((d1 − d0)/d1)/(π n)
    assert p.contact_time == pytest.approx(60 * math.acos((23e-3 - 3e-6) / 23e-3) / (math.pi * 4000))
    assert uprm.spindle.J_t == pytest.approx(15.03e-3)


def test_default_step_is_largest_nice_value_below_T_over_50(updt):
    t_min = 1 / updt.spindle.highest_natural_frequency_Hz(updt.process.speed_rpm)
    assert updt.dt <= t_min / 50 < 2 * updt.dt
    assert nice_floor(0.0049) == pytest.approx(0.002) and nice_floor(7.3e-6) == pytest.approx(5e-6)


def _error(section, key, value, preset="updt"):
    data = read_case_toml(preset)
    data.setdefault(section, {})[key] = value
    with pytest.raises(CaseError) as info:
        parse_case(data)
    return str(info.value)


@pytest.mark.parametrize("section,key,value", [
    ("spindle", "mass_kg", -0.5),
    ("spindle", "mass_kg", 0.0),
    ("spindle", "radial_stiffness_N_per_um", 0.0),
    ("spindle", "axial_stiffness_N_per_um", -3.0),
    ("spindle", "transverse_inertia_g_m2", 0.0),
    ("spindle", "polar_inertia_g_m2", -1.0),
    ("spindle", "linear_damping_ratio", 1.0),
    ("spindle", "linear_damping_ratio", -0.01),
    ("spindle", "angular_damping_ratio", 1.5),
    ("process", "feed_um_per_rev", 0.0),
    ("process", "nose_radius_mm", -0.762),
    ("process", "speed_rpm", 25000.0),
    ("simulation", "duration_s", 0.0),
])
def test_out_of_range_field_is_named_with_value_and_range(section, key, value):
    message = _error(section, key, value)
    assert f"{section}.{key} = {value!r}" in message
    assert "allowed:" in message and "value" in message


def test_depth_at_or_beyond_swing_radius_is_refused():
    message = _error("process", "depth_um", 23000.0, preset="uprm")
    assert "process.depth_um = 23000.0" in message and "swing_radius_mm" in message


def test_feed_wider_than_nose_chord_is_refused():
    message = _error("process", "feed_um_per_rev", 400.0)
    assert "process.feed_um_per_rev = 400.0" in message and "chord" in message


def test_unknown_key_is_named():
    message = _error("spindle", "colour", "red")
    assert "spindle.colour: unknown key" in message


def test_wrong_unit_suggests_the_key_with_the_right_unit():
    message = _error("spindle", "mass_g", 500.0)
    assert "spindle.mass_g" in message and "'mass_kg'" in message


def test_time_step_too_coarse_for_the_tilt_mode():
    message = _error("simulation", "dt_s", 1e-4)
    # Forward tilt whirl at 3000 rpm, [J_pΩ + √((J_pΩ)² + 4 J_t kθ)] / (4π J_t)
    jw = 0.05e-3 * 2 * math.pi * 50
    forward = (jw + math.sqrt(jw**2 + 4 * 1.4e-3 * 215625)) / (2 * 1.4e-3) / (2 * math.pi)
    assert "simulation.dt_s = 0.0001" in message
    assert f"highest natural frequency {forward:.1f} Hz" in message


def test_polar_inertia_breaking_the_triangle_inequality():
    message = _error("spindle", "polar_inertia_g_m2", 3.0)
    assert "spindle.polar_inertia_g_m2 = 3.0" in message and "triangle" in message


def test_both_raster_feeds_given_is_refused():
    message = _error("process", "feed_um_per_rev", 15.0, preset="uprm")
    assert "exactly one of feed_um_per_rev or feed_mm_per_min" in message


def test_every_problem_is_listed_at_once():
    data = read_case_toml("updt")
    data["spindle"]["mass_kg"] = -1
    data["process"]["depth_um"] = -2
    with pytest.raises(CaseError) as info:
        parse_case(data)
    assert "spindle.mass_kg" in str(info.value) and "process.depth_um" in str(info.value)


def test_missing_file_and_bad_toml(tmp_path):
    with pytest.raises(CaseError, match="no such file, and not a preset"):
        load_case(tmp_path / "nope.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[spindle\nmass_kg = 1")
    with pytest.raises(CaseError, match="not valid TOML"):
        load_case(bad)


def test_recorded_force_file_is_resolved_next_to_the_case(tmp_path):
    text = (resources.files("twin.presets").joinpath("updt.toml").read_text()
            .replace('model = "constant"', 'model = "recorded"\nrecord_file = "dyno.csv"'))
    (tmp_path / "case.toml").write_text(text)
    with pytest.raises(CaseError, match="no such file"):
        load_case(tmp_path / "case.toml")
    (tmp_path / "dyno.csv").write_text("t_s,Fx_N,Fy_N,Fz_N\n0,0,0,0\n1,0,0,0\n")
    case = load_case(tmp_path / "case.toml")
    assert case.forces.record_file == str((tmp_path / "dyno.csv").resolve())
