"""ISO 230-7 error motions against an independent reading of the standard: the polar plot
drawn on a base circle, its least-squares circle fitted (Kåsa), and the values read as
radial differences about that centre."""

import json
import math
import subprocess
import sys

import numpy as np
import pytest
from click.testing import CliRunner
from signal_records import displacement, write_record

from twin.cli import main
from twin.engines.mujoco_twin import simulate
from twin.model.case import load_case
from twin.studies.error_motion import axis_motions, error_values, per_revolution, remove_fundamental

REVS, PER_REV = 24, 720
BASE = 1e-3  # a 1 mm base circle: the nm motion is a deviation on it


def _lsc_values(phi, d, per_rev):
    """Total, synchronous, asynchronous from the polar plot's least-squares circle."""
    def radii_about_lsc(angles, values):
        r = BASE + values
        x, y = r * np.cos(angles), r * np.sin(angles)
        (a, b, _), *_ = np.linalg.lstsq(np.column_stack([2 * x, 2 * y, np.ones_like(x)]), x * x + y * y, rcond=None)
        return np.hypot(x - a, y - b), (a, b)

    radii, _ = radii_about_lsc(phi, d)
    sync = d.reshape(-1, per_rev).mean(axis=0)
    sync_radii, centre = radii_about_lsc(phi[:per_rev], sync)
    r = BASE + d
    band = np.hypot(r * np.cos(phi) - centre[0], r * np.sin(phi) - centre[1]).reshape(-1, per_rev)
    return {"total": np.ptp(radii), "synchronous": np.ptp(sync_radii), "asynchronous": np.ptp(band, axis=0).max()}


def _record(offset=0.0, seed=1):
    rng = np.random.default_rng(seed)
    phi = 2 * math.pi * np.arange(REVS * PER_REV) / PER_REV
    sync = sum(rng.uniform(1, 5) * 1e-9 / k * np.cos(k * phi + rng.uniform(0, 2 * math.pi)) for k in range(2, 16))
    tones = 3e-9 * np.cos(7.37 * phi + 0.4) + 2e-9 * np.sin(23.1 * phi)
    noise = 0.5e-9 * rng.standard_normal(phi.size)
    return phi, sync + tones + noise + offset * np.cos(phi - 0.7)


def test_error_values_match_the_least_squares_circle_reading():
    phi, d = _record()
    ours = error_values(remove_fundamental(per_revolution(phi, d, PER_REV)))
    reference = _lsc_values(phi, d, PER_REV)
    for key in ("total", "synchronous", "asynchronous"):
        assert ours[key] == pytest.approx(reference[key], rel=0.01), key
    assert ours["asynchronous"] > 0.5 * ours["synchronous"]  # both kinds of content are present


def test_removing_the_fundamental_makes_the_values_blind_to_centring():
    phi, d = _record()
    _, shifted = _record(offset=20e-6)  # a 20 µm centring error, 1e4 × the motion
    plain = error_values(remove_fundamental(per_revolution(phi, d, PER_REV)))
    centred = error_values(remove_fundamental(per_revolution(phi, shifted, PER_REV)))
    for key in plain:
        assert centred[key] == pytest.approx(plain[key], rel=1e-6)
    assert error_values(per_revolution(phi, shifted, PER_REV))["total"] > 1000 * plain["total"]


def test_rotating_sensitive_direction_differs_from_fixed_as_the_standard_defines():
    phi = 2 * math.pi * np.arange(8 * PER_REV) / PER_REV
    rho = 5e-9
    # A forward 2× whirl reads 2× in a fixed direction but 1× (a centring error) in the
    # rotating one; a backward 2× whirl reads 3× there.
    forward = {0.06: (rho * np.cos(2 * phi), rho * np.sin(2 * phi))}
    backward = {0.06: (rho * np.cos(2 * phi), -rho * np.sin(2 * phi))}
    fwd = {m.name: m.values["total"] for m in axis_motions(phi, forward)}
    bwd = {m.name: m.values["total"] for m in axis_motions(phi, backward)}
    assert fwd["radial_fixed_x_at_60mm"] == pytest.approx(2 * rho, rel=1e-3)
    assert fwd["radial_rotating_at_60mm"] < 1e-4 * rho
    assert bwd["radial_rotating_at_60mm"] == pytest.approx(2 * rho, rel=1e-3)


def test_error_motion_of_a_probe_record_through_the_cli(tmp_path):
    phi, d = _record()
    speed = 3000.0
    t = phi / (2 * math.pi * speed / 60)
    _, d_rear = _record(seed=2)
    _, axial = _record(seed=3)
    write_record(tmp_path, "probes", "operating",
                 {"t_s": t, "fx_um": d * 1e6, "fy_um": 0 * d, "rx_um": d_rear * 1e6, "ry_um": 0 * d, "z_um": axial * 1e6},
                 {n: displacement(f"{n}_um", n[-1], axial_position_mm=h)
                  for n, h in (("fx", 60.0), ("fy", 60.0), ("rx", -40.0), ("ry", -40.0), ("z", 0.0))}, speed_rpm=speed)
    out = tmp_path / "em"
    done = subprocess.run([sys.executable, "-m", "twin.cli", "error-motion", str(tmp_path / "probes.toml"),
                           "--out", str(out)], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    import json

    motions = json.loads((out / "error_motion.json").read_text())["motions"]
    reference = _lsc_values(phi, d, PER_REV)
    assert motions["radial_fixed_x_at_60mm"]["total_nm"] == pytest.approx(reference["total"] * 1e9, rel=0.01)
    # Axial keeps its fundamental: its total is the plain peak-to-valley.
    assert motions["axial"]["total_nm"] == pytest.approx(np.ptp(axial) * 1e9, rel=0.01)
    tilt = (d - d_rear) / 0.1
    assert motions["tilt_fixed_x"]["total_urad"] == pytest.approx(_lsc_values(phi, tilt * 1e-3, PER_REV)["total"]
                                                                 * 1e3 * 1e6, rel=0.01)
    assert (out / "error_motion_polar.png").stat().st_size > 0
    import twin

    again = twin.load(out)
    assert again.to_dict() == json.loads((out / "error_motion.json").read_text())


def test_twin_tilt_error_motion_is_the_rotor_tilt():
    case = load_case("uprm", {"simulation": {"duration_s": 0.09, "start": "steady"}})
    from twin.studies.error_motion import from_trajectory, motion

    run = simulate(case)
    result = from_trajectory(case, run)
    tilt = {m.name: m for m in result.motions}["tilt_fixed_x"]
    beta = motion("beta", "rad", run.spin_angle_rad, run.tilt_rad[:, 1])
    for key, value in beta.values.items():
        assert tilt.values[key] == pytest.approx(value, rel=0.01), key
    # A steady pulsed cut repeats every revolution: the motion is synchronous.
    radial = {m.name: m for m in result.motions}["radial_fixed_x_at_180mm"].values
    assert radial["synchronous"] > 0 and radial["asynchronous"] < 0.05 * radial["synchronous"]


def _probe_record(folder, extra_channels=None, true_rpm=3000.3, declared_rpm=3000.0, revolutions=100, per_rev=256):
    """x/y probes at the tool's plane of a spindle turning at true_rpm whose record says
    declared_rpm: a 400 nm centring offset, 2 nm of 3× and 5× synchronous motion, 0.3 nm of
    noise; an encoder angle and a 5 V once-per-revolution trigger beside them."""
    rng = np.random.default_rng(1)
    dt = 60 / true_rpm / per_rev
    t = np.arange(revolutions * per_rev) * dt
    phi = 2 * math.pi * true_rpm / 60 * t
    x = 400e-9 * np.cos(phi - 0.7) + 2e-9 * np.cos(3 * phi + 0.2) + 0.3e-9 * rng.standard_normal(t.size)
    y = 400e-9 * np.sin(phi - 0.7) + 2e-9 * np.sin(5 * phi) + 0.3e-9 * rng.standard_normal(t.size)
    columns = {"t_s": t, "x_um": x * 1e6, "y_um": y * 1e6, "trigger_V": 5.0 * (np.mod(phi, 2 * math.pi) < 0.2),
               "encoder_rad": np.mod(phi, 2 * math.pi)}
    return write_record(folder, "r", "operating", columns,
                        {**{d: displacement(f"{d}_um", d) for d in "xy"}, **(extra_channels or {})},
                        speed_rpm=declared_rpm, data="npz")


ENCODER = {"encoder": {"column": "encoder_rad", "quantity": "angle", "unit": "rad"}}
TRIGGER = {"pulse": {"column": "trigger_V", "quantity": "once_per_revolution", "unit": "V"}}


def _motions(tmp_path, record, name):
    result = CliRunner().invoke(main, ["error-motion", str(record), "--out", str(tmp_path / name), "--quiet"])
    assert result.exit_code == 0, result.output
    return json.loads((tmp_path / name / "error_motion.json").read_text())


def test_a_record_whose_speed_is_off_by_0_01_percent_is_read_at_the_speed_its_fundamental_shows(tmp_path):
    """With the declared speed a 400 nm centring offset turns into ~16 nm of false
    asynchronous motion (rotating direction); the estimated speed gives the encoder's
    values, and the report says both."""
    encoder = _motions(tmp_path, _probe_record(tmp_path / "e", ENCODER), "e")
    plain = _motions(tmp_path, _probe_record(tmp_path / "p"), "p")
    angle = plain["spindle_angle"]
    assert angle["source"] == "estimated from the record's fundamental"
    assert abs(angle["speed_rpm"] - 3000.3) < 3 * angle["speed_std_rpm"] < 1e-3
    assert angle["relative_speed_error"] == pytest.approx(-1e-4, rel=1e-2)
    assert encoder["spindle_angle"]["speed_rpm"] == pytest.approx(3000.3, rel=1e-9)
    for name, values in encoder["motions"].items():
        assert plain["motions"][name]["asynchronous_nm"] == pytest.approx(values["asynchronous_nm"], rel=0.02)
        false = angle["asynchronous_with_declared_speed"][f"{name}_nm"]
        assert false > 5 * values["asynchronous_nm"]
    assert angle["asynchronous_with_declared_speed"]["radial_rotating_at_0mm_nm"] == pytest.approx(16, rel=0.1)


def test_a_once_per_revolution_trigger_gives_the_speed_and_the_encoders_error_motions(tmp_path):
    encoder = _motions(tmp_path, _probe_record(tmp_path / "e", ENCODER), "e")
    trigger = _motions(tmp_path, _probe_record(tmp_path / "t", TRIGGER), "t")
    # a sampled edge is known to half a sample (1/512 of a turn); 99 of them fix the speed
    # to ~1e-5 and the angle's drift over 100 turns to ~1e-3 rad: < 0.5 nm at 400 nm offset
    assert trigger["spindle_angle"]["speed_rpm"] == pytest.approx(3000.3, rel=1e-5)
    assert trigger["spindle_angle"]["pulses"] == 99
    for name, values in encoder["motions"].items():
        assert abs(trigger["motions"][name]["asynchronous_nm"] - values["asynchronous_nm"]) < 0.5


def test_the_estimated_speeds_95_percent_interval_covers_the_truth_in_90_to_99_percent_of_80_records():
    """Speeds within ±0.05 % of the declared, random centring phase and synchronous
    harmonics (2×–7×, 0.5–3 nm), 1 nm white noise, 40 revolutions at 64 samples."""
    from twin.studies.error_motion import fundamental_speed

    inside, seeds = 0, 80
    for seed in range(seeds):
        rng = np.random.default_rng(seed)
        true_rpm = 3000 * (1 + rng.uniform(-5e-4, 5e-4))
        t = np.arange(40 * 64) * (60 / 3000 / 64)
        phi = 2 * math.pi * true_rpm / 60 * t
        x = (400e-9 * np.cos(phi + rng.uniform(0, 2 * math.pi))
             + sum(rng.uniform(0.5, 3) * 1e-9 * np.cos(k * phi + rng.uniform(0, 2 * math.pi)) for k in range(2, 8))
             + 1e-9 * rng.standard_normal(t.size))
        speed, std = fundamental_speed(t, [x], 3000.0)
        inside += abs(speed - true_rpm) < 1.96 * std
    assert 0.90 <= inside / seeds <= 0.99, inside / seeds
