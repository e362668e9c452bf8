"""The spindle-twin command: outputs on success, exit 2 and nothing written on bad input."""

import json

import numpy as np
import pytest
from click.testing import CliRunner

from twin.cli import main
from twin.model.trajectory import Trajectory


def _run(*args):
    return CliRunner().invoke(main, list(args), catch_exceptions=False)


def test_run_writes_trajectory_and_summary(tmp_path):
    out = tmp_path / "run"
    result = _run("run", "updt", "--duration", "0.01", "--out", str(out), "--quiet", "--no-surface")
    assert result.exit_code == 0, result.output
    summary = json.loads((out / "summary.json").read_text())
    assert summary["case"]["name"] == "updt" and summary["speed_rpm"] == 3000
    assert summary["duration_s"] == 0.01 and summary["dt_s"] == 1e-5 and summary["steps"] == 1000
    promised = {"wall_time_s", "real_time_factor", "natural_frequencies_Hz"}
    assert promised <= set(summary)
    # Eq. 5-6 for the axial mode: √(k1/m)/2π = 1125.40 Hz over a 50 Hz SRF = 22.508
    axial = summary["surface_patterns"]["axial"]
    assert axial["per_revolution"] == 22 and abs(axial["phase_shift"] - 0.50791) < 1e-4
    vibration = summary["vibration_steady"]
    assert set(vibration) == {"radial_x", "radial_y", "axial", "tilt_alpha", "tilt_beta"}
    assert "amplitude_nm" in vibration["radial_x"] and "amplitude_urad" in vibration["tilt_beta"]
    traj = Trajectory.load(out / "trajectory.npz")
    assert len(traj.t_s) == 1001
    # The summary's static x offset is the trajectory's, in nm.
    tail = traj.window(0.5).position_m[:, 0]
    assert vibration["radial_x"]["mean_nm"] == np.mean(tail) * 1e9
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]  # no staging left behind


def test_run_cuts_the_case_patches_and_reports_roughness(tmp_path):
    out = tmp_path / "run"
    result = _run("run", "updt", "--duration", "0.005", "--out", str(out), "--quiet",
                  "--set", 'surface.patches=[{name="p", radius_mm=1.0, feed_mm=0.02, cross_mm=0.05}]')
    assert result.exit_code == 0, result.output
    summary = json.loads((out / "summary.json").read_text())
    assert set(summary["roughness"]) >= {"Ra_nm", "Rq_nm", "Rt_nm", "Rz_nm", "Sa_nm", "Sq_nm", "Sz_nm"}
    for suffix in ("npz", "png", "x3p", "stl"):
        assert (out / f"surface_p.{suffix}").stat().st_size > 1000
    with np.load(out / "surface_p.npz") as data:
        assert data["z_m"].shape == (len(data["y_m"]), len(data["x_m"]))
        # Sa of the written heights, measured from their mean (a generated patch has its
        # nominal plane; no levelling), is the summary's.
        z = data["z_m"]
        assert summary["roughness"]["Sa_nm"] == pytest.approx(np.mean(np.abs(z - z.mean())) * 1e9, rel=1e-9)


def test_json_flag_prints_the_summary(tmp_path):
    result = _run("run", "uprm", "--duration", "0.005", "--out", str(tmp_path / "r"), "--json", "--quiet",
                  "--no-surface")
    assert result.exit_code == 0
    assert json.loads(result.output)["forces"]["contact_time_s"] > 0


def test_bad_case_exits_2_and_writes_nothing(tmp_path):
    out = tmp_path / "run"
    result = _run("run", "updt", "--set", "spindle.mass_kg=-1", "--out", str(out))
    assert result.exit_code == 2
    assert "spindle.mass_kg = -1" in result.output
    assert not out.exists() and list(tmp_path.iterdir()) == []


def test_bad_set_syntax_and_unknown_preset_exit_2(tmp_path):
    assert _run("run", "--set", "mass_kg=1", "--out", str(tmp_path / "a")).exit_code == 2
    result = _run("run", "nosuchcase", "--out", str(tmp_path / "b"))
    assert result.exit_code == 2 and "not a preset" in result.output
    assert list(tmp_path.iterdir()) == []


def test_unwritable_output_exits_4_before_any_work(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    result = _run("run", "updt", "--duration", "0.001", "--out", str(blocker / "run"))
    assert result.exit_code == 4 and "cannot write there" in result.output


def test_simulation_failure_exits_3_without_output(tmp_path):
    out = tmp_path / "run"
    result = _run("run", "updt", "--set", "forces.main_N=200", "--out", str(out), "--quiet", "--no-surface")
    assert result.exit_code == 3 and "bearing clearance" in result.output
    assert not out.exists()


def test_mjcf_command_writes_the_preset(tmp_path):
    target = tmp_path / "updt.xml"
    assert _run("mjcf", "updt", "-o", str(target)).exit_code == 0
    assert target.read_text().startswith('<mujoco model="spindle_twin_updt">')


def test_check_prints_frequencies():
    result = _run("check", "updt", "--set", "process.speed_rpm=5000")
    assert result.exit_code == 0
    report = json.loads(result.output)
    assert round(report["natural_frequencies_Hz"]["tilt_forward"], 2) == 1976.66


def test_a_twin_run_with_its_surfaces_never_loads_the_compiler(tmp_path):
    """numba costs the main job ~0.4 s of its 5 (import and cache load, under the GIL):
    the twin's path, surfaces and figures included, must not need it."""
    import subprocess
    import sys

    script = ("import sys; from twin.cli import main\n"
              "try:\n    main(['run', 'updt', '--duration', '0.02', '--quiet', '--no-rrd', '--out', sys.argv[1]])\n"
              "except SystemExit as done:\n    assert done.code == 0, done.code\n"
              "print(sorted(m for m in sys.modules if m.split('.')[0] == 'numba')[:3])")
    found = subprocess.run([sys.executable, "-c", script, str(tmp_path / "run")], capture_output=True, text=True,
                           check=True)
    assert found.stdout.strip() == "[]", found.stdout


def test_a_phase_bar_names_the_phase_running_not_the_one_just_done():
    from twin.cli.common import phase_progress

    class Bar:
        def __init__(self):
            self.shown, self.count = [], 0

        def set_postfix_str(self, text):
            self.shown.append((self.count, text))

        def update(self, n):
            self.count += n

    bar = Bar()
    done = phase_progress(bar, ("modes", "histories"), "writing")
    assert bar.shown == [(0, "modes")]  # at once, before any phase completes
    done("modes")
    done("histories")
    assert bar.shown == [(0, "modes"), (1, "histories"), (2, "writing")]
