"""Identification from a measured record (issue 13, first part): a tap test on the twin,
probed and noisy at 30 dB, gives back the exact model's frequencies and damping ratios."""

import json
from pathlib import Path

import pytest
from click.testing import CliRunner
from signal_records import displacement, tap_record, write_record

from twin.cli import main
from twin.core.errors import RecordError
from twin.model.signals import read_signals
from twin.model.trajectory import Trajectory
from twin.studies.identification import identify_record, modes_with_uncertainty
from twin.studies.optimization import exact_mode_frequencies_Hz

ROOT = Path(__file__).resolve().parents[1]


def test_a_tap_test_at_speed_gives_back_frequencies_damping_and_the_whirl_pair(tmp_path):
    case = tap_record(tmp_path, speed_rpm=5000.0, duration=0.2, snr_db=30.0)
    at_speed = case.with_(process__speed_rpm=5000.0)
    exact = exact_mode_frequencies_Hz(at_speed)
    result = identify_record(read_signals(tmp_path / "tap.toml"), at_speed, max_samples=1200)
    radial = result["channels"]["front_x"]["modes"][0]
    assert radial["frequency_Hz"] == pytest.approx(exact["radial_x"], abs=0.1)
    assert radial["damping_ratio"] == pytest.approx(case.spindle.linear_damping_ratio, rel=0.1)
    assert result["channels"]["axial"]["modes"][0]["frequency_Hz"] == pytest.approx(exact["axial"], rel=1e-3)
    whirl = result["whirl"]["50_mm"]
    forward = max(whirl["forward"], key=lambda m: m["frequency_Hz"])
    backward = max(whirl["backward"], key=lambda m: m["frequency_Hz"])
    assert forward["frequency_Hz"] == pytest.approx(exact["tilt_forward"], abs=0.05)
    assert backward["frequency_Hz"] == pytest.approx(exact["tilt_backward"], abs=0.05)
    for tilt in (forward, backward):  # ξ = 5e-5, from a 0.2 s ring-down
        assert tilt["damping_ratio"] == pytest.approx(case.spindle.angular_damping_ratio, rel=0.1)
    assert radial["frequency_std_Hz"] > 0 and forward["damping_ratio_std"] > 0


def test_identify_command_and_bad_records(tmp_path):
    tap_record(tmp_path, duration=0.05)
    result = CliRunner().invoke(main, ["identify", str(tmp_path / "tap.toml"), "--out", str(tmp_path / "i")])
    assert result.exit_code == 0, result.output
    assert result.exit_code == 0, result.output
    assert (tmp_path / "i" / "identify.json").stat().st_size > 100
    calibrated = CliRunner().invoke(main, ["calibrate", "updt", "--signal", str(tmp_path / "tap.toml"),
                                           "--out", str(tmp_path / "c")])
    assert calibrated.exit_code == 0, calibrated.output
    assert {"calibrated.toml", "calibration.json", "calibration.png", "report.html"} <= {
        p.name for p in (tmp_path / "c").iterdir()}
    import numpy as np
    import x3pio

    x3pio.Surface.from_array(np.zeros((8, 8)), x_scale=1e-6, y_scale=1e-6).save(tmp_path / "face.x3p")
    turned = CliRunner().invoke(main, ["calibrate", "updt", "--surface", str(tmp_path / "face.x3p"),
                                       "--surface-speed-rpm", "3000", "--out", str(tmp_path / "t")])
    assert turned.exit_code == 2 and "raster milling" in turned.output and not (tmp_path / "t").exists()
    (tmp_path / "bad.toml").write_text((tmp_path / "tap.toml").read_text().replace('"front_x_um"', '"nope"'))
    with pytest.raises(RecordError, match="channels.front_x.column"):
        read_signals(tmp_path / "bad.toml")
    (tmp_path / "unit.toml").write_text((tmp_path / "tap.toml").read_text().replace('unit = "um"', 'unit = "N"', 1))
    with pytest.raises(RecordError, match="channels.front_x.unit"):
        read_signals(tmp_path / "unit.toml")


HIDDEN = {"radial_stiffness_N_per_um": 21.0, "axial_stiffness_N_per_um": 24.0, "linear_damping_ratio": 0.03,
          "angular_damping_ratio": 8e-5, "polar_inertia_g_m2": 0.06}


def test_calibration_recovers_a_hidden_spindle_from_tap_tests_at_two_speeds(tmp_path):
    """The twin rings with a spindle 5 % stiffer radially, 4 % softer axially, 20 % more
    damped, ξ 60 % higher and J_p 20 % larger than the preset; the fit from the preset
    recovers stiffness within 1 %, damping within 10 %, J_p/J_t within 5 %, and the
    calibrated case file passes `check`."""
    from twin.model.case import load_case
    from twin.studies.calibration import calibrated_case, fit_parameters, to_toml

    prior = load_case("updt")
    identified = []
    for speed in (4000.0, 8000.0):
        tap_record(tmp_path, speed_rpm=speed, duration=0.2, spindle=HIDDEN, name=f"r{speed:.0f}")
        identified.append(identify_record(read_signals(tmp_path / f"r{speed:.0f}.toml"), prior, max_samples=1000))
    result = fit_parameters(prior, identified)
    fitted = {name: p["fitted"] for name, p in result["parameters"].items()}
    for name in ("radial_stiffness_N_per_um", "axial_stiffness_N_per_um"):
        assert fitted[name] == pytest.approx(HIDDEN[name], rel=0.01), name
    k_tilt = 2 * 21e6 * (0.05**2 + 0.05**2) + 24e6 * 0.025**2  # the hidden spindle's kθ
    assert fitted["tilt_stiffness_N_m_per_rad"] == pytest.approx(k_tilt, rel=0.01)
    for name in ("linear_damping_ratio", "angular_damping_ratio"):
        assert fitted[name] == pytest.approx(HIDDEN[name], rel=0.1), name
    assert fitted["polar_inertia_g_m2"] / 1.4 == pytest.approx(0.06 / 1.4, rel=0.05)
    assert any("transverse_inertia" in n for n in result["not_determined"])
    (tmp_path / "calibrated.toml").write_text(to_toml(calibrated_case(prior, result)))
    check = CliRunner().invoke(main, ["check", str(tmp_path / "calibrated.toml")])
    assert check.exit_code == 0, check.output
    assert json.loads(check.output)["tilt_stiffness_N_m_per_rad"] == pytest.approx(k_tilt, rel=0.01)
    # A run of the calibrated case (the cut's force step rings every mode) shows the measured
    # spectrum peaks at 4000 rpm within 3 standard uncertainties of each measured peak.
    run = CliRunner().invoke(main, ["run", str(tmp_path / "calibrated.toml"), "--duration", "0.2", "--set",
                                    "process.speed_rpm=4000", "--no-surface", "--no-rrd", "--quiet",
                                    "--out", str(tmp_path / "run")])
    assert run.exit_code == 0, run.output
    dofs = Trajectory.load(tmp_path / "run" / "trajectory.npz").dofs[::5]
    dt = 5 * calibrated_case(prior, result).with_(process__speed_rpm=4000.0).dt
    signals = {"radial_x": dofs[:, 0], "radial_y": dofs[:, 1], "axial": dofs[:, 2], "tilt": dofs[:, 4] - 1j * dofs[:, 3]}
    peaks = {name: [m["frequency_Hz"] for m in modes_with_uncertainty(y - y.mean(), dt)] for name, y in signals.items()}
    for f in (f for f in result["features"] if f["speed_rpm"] == 4000.0):
        pool = peaks["tilt"] if f["mode"].startswith("tilt") else peaks[f["mode"]]
        pool = [abs(p) for p in pool if (p < 0) == (f["mode"] == "tilt_backward")]
        assert min(abs(p - f["frequency_Hz"]) for p in pool) < 3 * f["frequency_std_Hz"], f


def test_an_operating_record_gives_the_unbalance_response_at_1x(tmp_path):
    """At 5000 rpm with e = 1 µm, the twin's steady orbit (probed in the CoM plane, 30 dB)
    gives back the closed-form unbalance amplitude e·Ω²/√((ωn² − Ω²)² + (2μΩωn)²) within
    5 %, with its standard uncertainty."""
    import numpy as np

    from twin.engines.mujoco_twin import simulate
    from twin.engines.thesis import unbalance_amplitude
    from twin.model.case import load_case

    case = load_case("updt", {"forces": {"model": "none"}, "spindle": {"unbalance_um": 1.0},
                              "process": {"speed_rpm": 5000.0}, "simulation": {"duration_s": 0.05, "start": "steady"}})
    run = simulate(case)
    rng = np.random.default_rng(1)
    x = run.position_m[:, 0]
    noisy = (x - x.mean() + rng.normal(0, np.std(x) / 10 ** 1.5, len(x))) * 1e9
    write_record(tmp_path, "op", "operating", {"t_s": run.t_s, "x_nm": noisy}, {"x": displacement("x_nm", "x", "nm")},
                 speed_rpm=5000.0)
    found = identify_record(read_signals(tmp_path / "op.toml"), case)["channels"]["x"]["one_per_revolution_m"]
    expected = unbalance_amplitude(case.spindle, 5000.0)
    assert found["amplitude"] == pytest.approx(expected, rel=0.05)
    assert 0 < found["amplitude_std"] < 0.05 * expected


def test_calibration_takes_the_unbalance_from_an_operating_record(tmp_path):
    """A tap test plus an operating record of a rotor whose CoM sits 1.5 µm off the axis
    (the preset says 1 µm): the fitted unbalance is within 5 % of 1.5 µm."""
    import numpy as np

    from twin.engines.mujoco_twin import simulate
    from twin.model.case import load_case
    from twin.studies.calibration import fit_parameters

    prior = load_case("updt")
    tap_record(tmp_path, speed_rpm=5000.0, duration=0.2, name="tap")
    spinning = load_case("updt", {"forces": {"model": "none"}, "spindle": {"unbalance_um": 1.5},
                                  "process": {"speed_rpm": 5000.0}, "simulation": {"duration_s": 0.05, "start": "steady"}})
    run = simulate(spinning)
    x = run.position_m[:, 0]
    noisy = (x - x.mean() + np.random.default_rng(2).normal(0, np.std(x) / 10 ** 1.5, len(x))) * 1e9
    write_record(tmp_path, "op", "operating", {"t_s": run.t_s, "x_nm": noisy}, {"x": displacement("x_nm", "x", "nm")},
                 speed_rpm=5000.0)
    identified = [identify_record(read_signals(tmp_path / "tap.toml"), prior, max_samples=1000),
                  identify_record(read_signals(tmp_path / "op.toml"), prior)]
    result = fit_parameters(prior, identified)
    assert result["parameters"]["unbalance_um"]["fitted"] == pytest.approx(1.5, rel=0.05)
    assert result["parameters"]["unbalance_um"]["standard_uncertainty"] < 0.05 * 1.5


def test_reported_95_percent_intervals_cover_the_truth_in_90_to_99_percent_of_200_noisy_records():
    """Two damped modes in closed form (the radial mode, ζ = 0.025, and a tilt mode, ζ = 5e-5),
    0.02 s at 20 kHz and 20 dB, 200 noise seeds: each frequency's and damping ratio's
    ±1.96σ interval holds the true value in 90–99 % of records."""
    import math

    import numpy as np

    from twin.studies.identification import modes_with_uncertainty

    dt, n = 5e-5, 400
    t = np.arange(n) * dt
    truth = [(1006.27, 0.025, 1.0), (1975.2, 5e-5, 0.6)]
    clean = sum(a * np.exp(-z * 2 * math.pi * f / math.sqrt(1 - z * z) * t) * np.cos(2 * math.pi * f * t + 0.3)
                for f, z, a in truth)
    inside = np.zeros((2, 2))
    seeds = 200
    for seed in range(seeds):
        y = clean + np.random.default_rng(seed).normal(0, np.std(clean) / 10, n)
        found = modes_with_uncertainty(y - y.mean(), dt)
        for k, (f, zeta, _) in enumerate(truth):
            mode = min(found, key=lambda m: abs(m["frequency_Hz"] - f))
            inside[k] += [abs(mode["frequency_Hz"] - f) < 1.96 * mode["frequency_std_Hz"],
                          abs(mode["damping_ratio"] - zeta) < 1.96 * mode["damping_ratio_std"]]
    coverage = inside / seeds
    assert np.all((coverage >= 0.90) & (coverage <= 0.99)), coverage


def test_raster_surfaces_cut_by_a_hidden_spindle_at_two_speeds_give_back_its_tilt_whirls(tmp_path):
    """The twin cuts a raster patch (one line, 0.6 mm of feed) at 4300 and 4700 rpm with a
    spindle whose kθ is 6 % above the preset's and J_p 20 % above; the surfaces, written as
    .x3p, are read back. The scallop bottoms along the feed sample the vibration at the SRF;
    the aliases resolved across the two speeds give the hidden forward and backward tilt
    whirls within 0.5 % (the preset's are 3 % off, one alias step away), and `calibrate
    --surface` recovers kθ within 1 % and J_p (from the whirl split) within 5 %."""
    from surface.generate import heightmap, patch_case
    from surface.metrology.export import x3p_bytes
    from twin.engines.registry import engine
    from twin.model.case import load_case
    from twin.model.sections import Patch

    prior = load_case("uprm")
    hidden = {"tilt_stiffness_N_m_per_rad": 1.06 * prior.spindle.k_tilt, "polar_inertia_g_m2": 0.3}
    case = load_case("uprm", {"spindle": hidden, "process": {"depth_um": 1.0, "step_um": 50.0},
                              "simulation": {"dt_s": 2e-5}})
    patch = Patch(name="feed", feed_mm=0.6, cross_mm=0.02)
    args = ["calibrate", "uprm", "--out", str(tmp_path / "cal")]
    for speed in (4300.0, 4700.0):
        cut = patch_case(case.with_(process__speed_rpm=speed), patch)
        (tmp_path / f"s{speed:.0f}.x3p").write_bytes(x3p_bytes(heightmap(cut, engine("twin")(cut), patch)))
        args += ["--surface", str(tmp_path / f"s{speed:.0f}.x3p"), "--surface-speed-rpm", str(speed)]
    result = CliRunner().invoke(main, args)
    assert result.exit_code == 0, result.output
    calibration = json.loads((tmp_path / "cal" / "calibration.json").read_text())
    seen = [f for f in calibration["features"] if f.get("source") == "surface"]
    assert {(f["speed_rpm"], f["mode"]) for f in seen} == {(s, m) for s in (4300.0, 4700.0)
                                                           for m in ("tilt_forward", "tilt_backward")}
    for f in seen:
        truth = exact_mode_frequencies_Hz(case.with_(process__speed_rpm=f["speed_rpm"]))[f["mode"]]
        assert f["frequency_Hz"] == pytest.approx(truth, rel=0.005)
        assert abs(truth - exact_mode_frequencies_Hz(prior.with_(process__speed_rpm=f["speed_rpm"]))[f["mode"]]) > 0.02 * truth
    fitted = calibration["parameters"]["tilt_stiffness_N_m_per_rad"]["fitted"]
    assert fitted == pytest.approx(hidden["tilt_stiffness_N_m_per_rad"], rel=0.01)
    assert calibration["parameters"]["polar_inertia_g_m2"]["fitted"] == pytest.approx(0.3, rel=0.05)
    assert "radial_stiffness_N_per_um" in " ".join(calibration["not_determined"])


def test_a_single_probes_blend_of_the_tilt_whirl_pair_is_marked_unresolved(tmp_path):
    """tap.toml at speed: the tilt whirls are 3 Hz apart, closer than 2/T of its 0.1 s
    record. The x/y whirl analysis separates them; a single channel's one mode there is
    their blend (damping far above either) and says so; the degenerate radial pair (one
    frequency) stays a resolved mode. With one probe only, the case's modes mark it."""
    import shutil

    example = ROOT / "docs" / "examples"
    out = tmp_path / "id"
    assert CliRunner().invoke(main, ["identify", str(example / "tap.toml"), "--out", str(out), "--quiet"]).exit_code == 0
    found = json.loads((out / "identify.json").read_text())
    whirl = [m["frequency_Hz"] for side in found["whirl"]["50_mm"].values() for m in side if m["frequency_Hz"] > 1900]
    tilt = [m for c in found["channels"].values() for m in c["modes"] if m["frequency_Hz"] > 1900]
    assert tilt and all(not m["resolved"] for m in tilt)
    assert all(sorted(m["close_pair_Hz"]) == pytest.approx(sorted(whirl)) for m in tilt)
    radial = [m for c in found["channels"].values() for m in c["modes"] if 990 < m["frequency_Hz"] < 1020]
    assert radial and all(m["resolved"] for m in radial)
    single = tmp_path / "single"
    single.mkdir()
    shutil.copy(example / "tap.csv", single / "tap.csv")
    text = (example / "tap.toml").read_text()
    (single / "tap.toml").write_text(text[: text.index("[channels.front_x]")] + text[text.index("[channels.front_y]"):])
    assert CliRunner().invoke(main, ["identify", str(single / "tap.toml"), "--out", str(out / "s"), "--quiet"]).exit_code == 0
    one = json.loads((out / "s" / "identify.json").read_text())
    tilt = [m for c in one["channels"].values() for m in c["modes"] if m["frequency_Hz"] > 1900]
    assert tilt and not tilt[0]["resolved"]
