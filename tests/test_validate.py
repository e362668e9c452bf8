"""`spindle-twin validate` and `campbell`: every twin-vs-exact check of the issue passes on
both presets, and the outputs carry what the report promises."""

import base64
import json
import re

import pytest
from click.testing import CliRunner

from twin.cli import main


@pytest.mark.parametrize("preset", ["updt", "uprm"])
def test_validate_passes_on_the_presets(preset, tmp_path):
    out = tmp_path / preset
    result = CliRunner().invoke(main, ["validate", preset, "--out", str(out)], catch_exceptions=False)
    assert result.exit_code == 0, result.output
    report = json.loads((out / "validate.json").read_text())
    assert report["passed"] is True
    checks = {c["name"]: c for c in report["checks"]}
    for c in checks.values():
        assert set(c) >= {"name", "quantity", "twin", "reference", "reference_kind", "abs_error",
                          "rel_error", "tolerance", "passed"}
    # The tolerances, as asserted by the checks themselves.
    assert checks["frequency_radial_x"]["rel_error"] <= 5e-4
    assert checks["frequency_tilt_forward"]["abs_error"] <= 0.05
    for dof in ("radial_x", "radial_y", "axial", "tilt_alpha", "tilt_beta"):
        assert checks[f"history_{dof}"]["twin"] <= 0.02
        assert checks[f"steady_drift_{dof}"]["twin"] <= 0.01
    for dof in ("tilt_alpha", "tilt_beta"):  # the tilt error is RK4's: halving the step gains 16x
        assert checks[f"halving_{dof}"]["twin"] >= 16
    html = (out / "report.html").read_text()
    images = re.findall(r"src='data:image/png;base64,([^']+)'", html)
    assert len(images) == 4 and all(len(base64.b64decode(i)) > 1000 for i in images)
    assert "inertial" in html and "rotating" in html


def test_validate_reports_thesis_tables_for_updt(tmp_path):
    out = tmp_path / "v"
    CliRunner().invoke(main, ["validate", "updt", "--out", str(out)], catch_exceptions=False)
    thesis = json.loads((out / "validate.json").read_text())["thesis_checks"]
    assert len(thesis) == 4 + 14 + 9 and all(c["passed"] for c in thesis)
    rows = {r["mode"]: r for r in json.loads((out / "validate.json").read_text())["frequencies"]}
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
        assert set(r) == {"speed_rpm", "mode", "twin_Hz", "exact_Hz", "thesis_Hz"}
        assert abs(r["twin_Hz"] - r["exact_Hz"]) < 0.05
    fwd = [r for r in rows if r["mode"] == "tilt_forward"]
    assert fwd[-1]["thesis_Hz"] - fwd[-1]["exact_Hz"] > 10  # the thesis's CTF split is far wider
    assert (out / "campbell.csv").read_text().startswith("speed_rpm,mode,twin_Hz,exact_Hz,thesis_Hz")
    assert (out / "campbell.png").stat().st_size > 10000


def test_campbell_bad_speeds_exit_2(tmp_path):
    result = CliRunner().invoke(main, ["campbell", "--speeds", "5:1:1", "--out", str(tmp_path / "c")])
    assert result.exit_code == 2 and "--speeds" in result.output
    assert not (tmp_path / "c").exists()
