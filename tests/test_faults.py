"""Killed at any moment (SIGKILL, no clean-up code runs), a run folder is complete and
consistent or absent, and a killed sweep resumes to byte-identical files."""

import json
import os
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


def test_a_commit_killed_between_its_renames_gives_the_old_folder_back_to_the_next_writer(tmp_path):
    """The state a SIGKILL between `rename(folder, .old)` and `rename(staging, folder)`
    leaves: no folder, the old one hidden. The next writer restores it before anything."""
    from twin.core.io import OutputFolder

    out = tmp_path / "run"
    with OutputFolder(out) as folder:
        folder.commit({"summary.json": b'{"run": 1}\n'})
    hidden = tmp_path / ".run.old-12345"
    out.rename(hidden)
    (tmp_path / ".run.staging-12345").mkdir()  # the new one, half written
    with OutputFolder(out) as folder:
        assert (out / "summary.json").read_bytes() == b'{"run": 1}\n'
        folder.commit({"summary.json": b'{"run": 2}\n'})
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]


def test_out_naming_a_link_writes_the_folder_it_points_to_and_keeps_the_link(tmp_path):
    from twin.core.io import OutputFolder

    (tmp_path / "real").mkdir()
    (tmp_path / "link").symlink_to(tmp_path / "real")
    for run in (1, 2):
        with OutputFolder(tmp_path / "link") as folder:
            folder.commit({"summary.json": f'{{"run": {run}}}\n'.encode()})
    assert (tmp_path / "link").is_symlink() and (tmp_path / "real" / "summary.json").read_text() == '{"run": 2}\n'
    assert sorted(p.name for p in tmp_path.iterdir()) == ["link", "real"]


def test_a_command_that_fails_leaves_no_folder_it_created_and_keeps_one_it_found(tmp_path):
    from twin.core.errors import CaseError
    from twin.core.io import OutputFolder

    for out, existed in ((tmp_path / "new", False), (tmp_path / "old", True)):
        if existed:
            out.mkdir()
            (out / "sweep.jsonl").write_text("{}\n")
        try:
            with OutputFolder(out) as folder:
                folder.update({"sweep.jsonl": b"{}\n{}\n", "sweep_case.json": b"{}\n"})
                raise CaseError("found late: bad input")
        except CaseError:
            pass
        assert out.exists() == existed
    assert sorted(p.name for p in tmp_path.iterdir()) == ["old"]


def test_killing_a_sweeps_parent_ends_its_workers(tmp_path):
    psutil = __import__("psutil")
    argv = [SPINDLE_TWIN, "sweep", "uprm", "--speeds", "4000:4300:20", "--engine", "twin", "--workers", "2",
            "--quiet", "--out", str(tmp_path / "s")]
    process = subprocess.Popen(argv, cwd=tmp_path, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    parent = psutil.Process(process.pid)
    deadline = time.monotonic() + 60
    workers = []
    while time.monotonic() < deadline and len(workers) < 2:
        workers = [c for c in parent.children(recursive=True) if "spawn_main" in " ".join(c.cmdline())]
        time.sleep(0.2)
    assert len(workers) == 2, "the sweep started no workers"
    descendants = parent.children(recursive=True)  # the workers and multiprocessing's resource tracker
    process.send_signal(signal.SIGKILL)
    process.wait()
    _, alive = psutil.wait_procs(descendants, timeout=20)
    assert not alive, [" ".join(p.cmdline()) for p in alive]


def test_a_file_size_limit_below_the_outputs_exits_4_leaving_nothing(tmp_path):
    """The recording is built in memory, so a file-size limit meets only the output
    folder's writes: exit 4, no folder, no hidden staging copy, no temporary file."""
    command = (f"ulimit -f 400; {SPINDLE_TWIN} run updt --duration 0.01 --quiet --set '{PATCH}' "
               f"--out {tmp_path / 'run'}")
    done = subprocess.run(["bash", "-c", command], cwd=tmp_path, capture_output=True, text=True, timeout=300,
                          env={**os.environ, "TMPDIR": str(tmp_path)})
    assert done.returncode == 4 and "File too large" in done.stderr, done.stderr
    assert [p.name for p in tmp_path.iterdir() if p.name != "spindle-twin"] == []
