"""Killed at any moment (SIGKILL, no clean-up code runs), a run folder is complete and
consistent or absent, and a killed sweep resumes to byte-identical files."""

import json
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

SPINDLE_TWIN = str(Path(sys.executable).parent / "spindle-twin")
PATCH = 'surface.patches=[{name="p", radius_mm=1.0, feed_mm=0.01, cross_mm=0.01}]'
RUN_FILES = {"summary.json", "trajectory.npz", "report.html", "report.md", "surface_p.npz", "surface_p.png",
             "surface_p.x3p", "surface_p.stl"}


def _run(out: Path, duration: str) -> list[str]:
    return [SPINDLE_TWIN, "run", "updt", "--duration", duration, "--no-rrd", "--quiet", "--set", PATCH,
            "--out", str(out)]


def _killed(argv: list[str], after_s: float, cwd: Path) -> None:
    process = subprocess.Popen(argv, cwd=cwd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    time.sleep(after_s)
    process.send_signal(signal.SIGKILL)
    process.wait()


def _complete_run(out: Path) -> float:
    """The simulated duration of the run in `out`, after checking that every file is there
    and readable and that they belong to one run."""
    assert RUN_FILES <= {p.name for p in out.iterdir()}
    summary = json.loads((out / "summary.json").read_text())
    with np.load(out / "trajectory.npz") as data:
        assert len(data["t_s"]) == summary["steps"] + 1
    with np.load(out / "surface_p.npz") as data:
        assert np.isfinite(data["z_m"]).all()
    return summary["duration_s"]


def test_a_killed_rerun_leaves_the_old_or_the_new_folder_whole(tmp_path):
    rng = random.Random(0)
    out = tmp_path / "run"
    _killed(_run(out, "0.002"), rng.uniform(0.5, 3.0), tmp_path)
    assert not out.exists() or _complete_run(out) == 0.002
    assert subprocess.run(_run(out, "0.002"), cwd=tmp_path).returncode == 0
    for _ in range(2):
        _killed(_run(out, "0.004"), rng.uniform(0.5, 4.0), tmp_path)
        assert _complete_run(out) in (0.002, 0.004)
    # The next run removes what the killed ones left beside the folder.
    assert subprocess.run(_run(out, "0.002"), cwd=tmp_path).returncode == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]


def _sweep(out: Path) -> list[str]:
    return [SPINDLE_TWIN, "sweep", "uprm", "--speeds", "4000:4100:20", "--depths-um", "5", "--engine", "exact",
            "--set", "process.feed_um_per_rev=20", "--set", "process.depth_um=5", "--set", "process.swing_radius_mm=28.48",
            "--set", "process.nose_radius_mm=0.619", "--quiet", "--out", str(out)]


def test_a_killed_sweep_resumes_to_byte_identical_files(tmp_path):
    whole = tmp_path / "whole"
    assert subprocess.run(_sweep(whole), cwd=tmp_path).returncode == 0
    rng = random.Random(1)
    resumed = tmp_path / "resumed"
    for _ in range(3):
        _killed(_sweep(resumed), rng.uniform(1.0, 3.5), tmp_path)
        if (resumed / "sweep.csv").exists():  # looks finished: then it is
            assert (resumed / "sweep.csv").read_bytes() == (whole / "sweep.csv").read_bytes()
    assert subprocess.run(_sweep(resumed), cwd=tmp_path).returncode == 0
    for name in ("sweep.csv", "sweep.json", "sweep.png"):
        assert (resumed / name).read_bytes() == (whole / name).read_bytes(), name
