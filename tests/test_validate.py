"""The validation and Campbell studies: every twin-vs-exact check passes on both presets,
and the outputs carry what the report promises."""

import base64
import json
import re

import numpy as np
import pytest
from click.testing import CliRunner

from twin.cli import main
from twin.core.io import strict_json
from twin.model.case import load_case
from twin.studies.validation import validate


@pytest.fixture(scope="module", params=["updt", "uprm"])
def validation(request):
    """The validation study on each preset, once (the CLI end to end: test_readme.py), with
    the phases it reported for progress."""
    phases = []
    result = validate(load_case(request.param), on_phase=phases.append)
    return result, phases


def test_validate_reports_each_phase_for_progress(validation):
    from twin.studies.validation import VALIDATION_PHASES

    assert validation[1] == list(VALIDATION_PHASES)


def test_validate_passes_on_the_presets(validation):
    report = validation[0].to_dict()
    assert report["passed"] is True
    checks = {c["name"]: c for c in report["checks"]}
    for c in checks.values():
        assert set(c) >= {"name", "quantity", "twin", "reference", "reference_kind", "abs_error",
                          "rel_error", "tolerance", "passed"}
    # Within 10x of the agreement measured on both presets (RK4 at the case's step): the
    # radial frequency 1.3e-7 relative, the forward whirl 3.5e-3 Hz; time histories 1.6e-6
    # (translations) and 4.2e-3 (tilts) of their range, steady drift 1.6e-6 and 4.7e-4.
    assert checks["frequency_radial_x"]["rel_error"] <= 1.5e-6
    assert checks["frequency_tilt_forward"]["abs_error"] <= 0.035
    for dof, history, drift in (("radial_x", 2e-5, 2e-5), ("radial_y", 2e-5, 2e-5), ("axial", 2e-5, 2e-5),
                                ("tilt_alpha", 0.02, 0.005), ("tilt_beta", 0.02, 0.005)):
        assert checks[f"history_{dof}"]["twin"] <= history
        assert checks[f"steady_drift_{dof}"]["twin"] <= drift
    for dof in ("tilt_alpha", "tilt_beta"):  # the tilt error is RK4's: halving the step gains 16x
        # (to 2 %: the next order and the round-off floor move it either way; third order: 8x)
        assert checks[f"halving_{dof}"]["twin"] == pytest.approx(16, rel=0.02)
    files = validation[0].files()
    assert json.loads(files["validate.json"]) == strict_json(report)  # what the file holds, NaN/inf as null
    html = files["report.html"].decode()
    images = re.findall(r"src='data:image/png;base64,([^']+)'", html)
    assert len(images) == 4 and all(len(base64.b64decode(i)) > 1000 for i in images)
    assert "inertial" in html and "rotating" in html


def test_validate_reports_thesis_tables_for_the_optoform_only(validation):
    report = validation[0].to_dict()
    if validation[0].case.name == "uprm":  # the 705G: no thesis table is its own
        assert report["thesis_checks"] == []
        return
    thesis = report["thesis_checks"]
    assert len(thesis) == 4 + 14 + 9 and all(c["passed"] for c in thesis)
    rows = {r["mode"]: r for r in report["frequencies"]}
    # At 3000 rpm the workpiece sees the forward whirl one SRF lower.
    assert rows["tilt_forward"]["exact_rotating_Hz"] == pytest.approx(rows["tilt_forward"]["exact_inertial_Hz"] - 50)


def test_campbell_writes_rows_for_every_speed_and_mode(tmp_path):
    out = tmp_path / "c"
    result = CliRunner().invoke(main, ["campbell", "updt", "--speeds", "0:4000:2000", "--out", str(out)],
                                catch_exceptions=False)
    assert result.exit_code == 0, result.output
    rows = json.loads((out / "campbell.json").read_text())["rows"]
    assert len(rows) == 3 * 5
    assert {r["mode"] for r in rows} == {"radial_x", "radial_y", "axial", "tilt_forward", "tilt_backward"}
    for r in rows:
        assert set(r) == {"speed_rpm", "mode", "whirl", "twin_Hz", "exact_Hz", "thesis_Hz", "damping_ratio",
                          "log_decrement"}
        assert abs(r["twin_Hz"] - r["exact_Hz"]) < 0.04  # 10x the 4.4e-3 Hz measured
    fwd = [r for r in rows if r["mode"] == "tilt_forward"]
    assert fwd[-1]["thesis_Hz"] - fwd[-1]["exact_Hz"] > 10  # the thesis's CTF split is far wider
    assert (out / "campbell.csv").read_text().startswith("speed_rpm,mode,whirl,twin_Hz,exact_Hz,thesis_Hz")
    assert (out / "campbell.png").stat().st_size > 10000


def test_campbell_bad_speeds_exit_2(tmp_path):
    result = CliRunner().invoke(main, ["campbell", "--speeds", "5:1:1", "--out", str(tmp_path / "c")])
    assert result.exit_code == 2 and "--speeds" in result.output
    assert not (tmp_path / "c").exists()


def test_campbell_shows_progress_on_stderr_and_quiet_silences_it(tmp_path):
    loud = CliRunner().invoke(main, ["campbell", "updt", "--speeds", "0,4000", "--out", str(tmp_path / "a")])
    quiet = CliRunner().invoke(main, ["campbell", "updt", "--speeds", "0,4000", "--quiet", "--out", str(tmp_path / "b")])
    assert loud.exit_code == quiet.exit_code == 0
    assert "2/2" in loud.stderr and "campbell" in loud.stderr
    assert "2/2" not in quiet.stderr


def test_every_command_that_writes_a_folder_can_print_its_json(tmp_path):
    writers = {name for name, command in main.commands.items() if any(p.name == "out_dir" for p in command.params)}
    assert writers >= {"run", "validate", "campbell", "frf", "error-motion", "sweep", "optimize", "analyze",
                       "compare", "identify", "calibrate", "bench"}
    assert all(any(p.name == "as_json" for p in main.commands[name].params) for name in writers)
    shown = CliRunner().invoke(main, ["campbell", "updt", "--speeds", "0,4000", "--quiet", "--json",
                                      "--out", str(tmp_path / "c")])
    assert shown.exit_code == 0
    assert json.loads(shown.stdout) == json.loads((tmp_path / "c" / "campbell.json").read_text())
    assert shown.stderr == ""  # --quiet: neither progress nor the closing message
    loud = CliRunner().invoke(main, ["campbell", "updt", "--speeds", "0,4000", "--json", "--out", str(tmp_path / "d")])
    assert json.loads(loud.stdout) == json.loads((tmp_path / "d" / "campbell.json").read_text())
    assert "wrote" in loud.stderr


def test_campbell_rrd_animates_each_mode_over_one_period_turning_as_its_whirl_says(tmp_path):
    """`campbell --rrd --mode-speed 6000`: a tab per mode; each rotor moves through 72
    frames of one damped period 1/f (f the exact frequency in campbell.json at that speed);
    the orbit its motion traces (rotor centre for a radial mode, the spin axis's (β, −α)
    for a tilt mode, read back from the logged quaternions) turns counter-clockwise (with
    the spin) for a forward whirl and clockwise for a backward one."""
    from rerun.chunk import RrdReader
    from scipy.spatial.transform import Rotation

    out = tmp_path / "m"
    result = CliRunner().invoke(main, ["campbell", "updt", "--speeds", "0:6000:3000", "--rrd", "--mode-speed", "6000",
                                       "--out", str(out), "--quiet"], catch_exceptions=False)
    assert result.exit_code == 0, result.output
    rows = {r["mode"]: r for r in json.loads((out / "campbell.json").read_text())["rows"] if r["speed_rpm"] == 6000}
    reader = RrdReader(out / "modes.rrd")
    (layout,) = reader.blueprints()
    views = {c.entity_path for c in reader.stream(store=layout)
             if c.entity_path.startswith("/view/") and c.entity_path.count("/") == 2}
    assert len(views) == 5
    motions = {}
    for chunk in reader.stream():
        if chunk.entity_path.startswith("/modes/") and chunk.entity_path.endswith("/rotor"):
            motions[chunk.entity_path.split("/")[2]] = chunk.to_record_batch()
    assert set(motions) == set(rows)
    senses = {}
    for mode, batch in motions.items():
        period = batch.column("mode_time").cast("int64").to_numpy() / 1e9
        data = batch.to_pydict()
        assert len(period) == 72
        assert period[-1] == pytest.approx(71 / 72 / rows[mode]["exact_Hz"], rel=1e-6)
        translation = np.array([t[0] for t in data["Transform3D:translation"]])
        alpha, beta, _ = Rotation.from_quat([q[0] for q in data["Transform3D:quaternion"]]).as_euler("XYZ").T
        orbit = np.column_stack([beta, -alpha]) if mode.startswith("tilt") else translation[:, :2]
        area = 0.5 * np.sum(orbit[:, 0] * np.roll(orbit[:, 1], -1) - np.roll(orbit[:, 0], -1) * orbit[:, 1])
        if rows[mode]["whirl"]:
            assert abs(area) > 1e-3 * np.ptp(orbit) ** 2, mode  # an orbit, not a line
            senses[mode] = "forward" if area > 0 else "backward"
    assert senses == {m: r["whirl"] for m, r in rows.items() if r["whirl"]}
    assert {"tilt_forward", "tilt_backward"} <= set(senses)
