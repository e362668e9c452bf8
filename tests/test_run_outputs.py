"""What a user meets first: the main job's folder, its recording and its report."""

import base64
import json
import re
import subprocess
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner
from rerun.chunk import RrdReader

from twin.cli import main

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def main_job(tmp_path_factory):
    """`spindle-twin run` with no arguments, as the README has it, in a fresh folder."""
    cwd = tmp_path_factory.mktemp("fresh")
    result = subprocess.run(["spindle-twin", "run", "--quiet"], cwd=cwd, capture_output=True, text=True,
                            timeout=300)
    assert result.returncode == 0, result.stderr
    (run_dir,) = (cwd / "runs").iterdir()
    return run_dir


def test_main_job_writes_the_promised_files(main_job):
    assert main_job.name.startswith("updt-")
    for name in ("summary.json", "trajectory.npz", "recording.rrd", "report.html", "report.md",
                 "surface_r3mm.npz", "surface_r3mm.x3p", "surface_centre.png"):
        assert (main_job / name).stat().st_size > 0, name
    summary = json.loads((main_job / "summary.json").read_text())
    assert set(summary["surfaces"]) == {"r3mm", "centre"}


def test_the_readme_table_names_every_file_the_main_job_writes(main_job):
    section = (ROOT / "README.md").read_text().split("## What the main job writes", 1)[1].split("\n## ", 1)[0]
    named = set()
    for cell in re.findall(r"^\| ([^|]+) \|", section, flags=re.M):
        for name in re.findall(r"`([^`]+)`", cell):
            stem, _, ext = name.partition(".{")
            names = [f"{stem}.{e}" for e in ext.rstrip("}").split(",")] if ext else [name]
            named |= {n.replace("<patch>", patch) for n in names for patch in ("r3mm", "centre")}
    written = {p.name for p in main_job.iterdir()}
    assert len(written) == 17 and written <= named, written - named


def test_recording_holds_every_entity_over_the_simulated_interval(main_job):
    summary = json.loads((main_job / "summary.json").read_text())
    spans, static, timelines = {}, set(), set()
    for chunk in RrdReader(main_job / "recording.rrd").stream():
        batch = chunk.to_record_batch()
        timelines |= set(chunk.timeline_names)
        if "sim_time" in batch.schema.names:
            times = batch.column("sim_time").cast("int64").to_numpy() / 1e9
            lo, hi = spans.get(chunk.entity_path, (float("inf"), float("-inf")))
            spans[chunk.entity_path] = (min(lo, times.min()), max(hi, times.max()))
        else:
            static.add(chunk.entity_path)
    assert {"sim_time", "revolution"} <= timelines
    timed = ["/dof/translation/radial_x_nm", "/dof/translation/radial_y_nm", "/dof/translation/axial_nm",
             "/dof/tilt/tilt_alpha_urad", "/dof/tilt/tilt_beta_urad", "/spin/rate_rpm", "/force/Fx_N", "/force/Fz_N",
             "/machine/rotor", "/orbit/centre_nm", "/orbit/tilt_urad"]
    for entity in timed:
        lo, hi = spans[entity]
        assert lo == 0.0 and hi == pytest.approx(summary["duration_s"], abs=2e-4), entity
    for entity in ("/machine/rotor/shaft", "/machine/rotor/workpiece", "/machine/frame/housing", "/machine/frame/tool_tip",
                   "/machine/magnification", "/workpiece/tool_tip_um", "/surface/r3mm/mesh/um_x1000",
                   "/surface/r3mm/height_nm", "/surface/centre/height_nm"):
        assert entity in static, entity


def _series_of(path: Path, entity: str) -> tuple[np.ndarray, np.ndarray]:
    """(sim_time in s, values) of a scalar entity, read back through the pinned SDK."""
    times, values = [], []
    for chunk in RrdReader(path).stream():
        if chunk.entity_path == entity:
            batch = chunk.to_record_batch()
            column = next(n for n in batch.schema.names if n.endswith(":scalars"))
            times.append(batch.column("sim_time").cast("int64").to_numpy())
            values.append(np.concatenate(batch.column(column).to_pylist()))
    return np.concatenate(times) / 1e9, np.concatenate(values)


def test_the_recording_reads_back_with_its_layout_and_the_trajectorys_own_bits(main_job):
    """Through rerun.chunk.RrdReader: the run's recording with its blueprint beside it, the
    application id every run shares, and the radial x series equal, bit for bit, to
    trajectory.npz's position_m[:, 0] in nm."""
    reader = RrdReader(main_job / "recording.rrd")
    (recording,), (layout,) = reader.recordings(), reader.blueprints()
    assert recording.application_id == layout.application_id == "spindle_twin"
    assert recording.recording_id == main_job.name  # the run's own name
    chunks = list(reader.stream(store=layout))
    views = {c.entity_path for c in chunks if c.entity_path.startswith("/view/") and c.entity_path.count("/") == 2}
    # machine, 2 orbits, 4 series, the tool path, the MJCF model, and per patch its height image and mesh
    assert len(views) == 9 + 2 * 2
    names = " ".join(str(c.to_record_batch().to_pydict()) for c in chunks)
    assert "machine (mm), vibration × 100000" in names and "rotor-centre orbit (nm)" in names
    t, radial_x = _series_of(main_job / "recording.rrd", "/dof/translation/radial_x_nm")
    trajectory = np.load(main_job / "trajectory.npz")
    assert np.array_equal(radial_x, trajectory["position_m"][:, 0] * 1e9)
    assert np.array_equal(t, np.round(trajectory["t_s"] * 1e9) / 1e9)


def test_the_recordings_mjcf_is_the_models_own_and_its_rotor_follows_the_trajectory(main_job):
    """rerun.mjcf's reading of the run's MJCF (the file `spindle-twin mjcf` writes): the
    rotor's shaft radius and the frames as MuJoCo compiles them, and the free joint's
    translation at each frame equal (float32) to the rotor's rest position plus the
    trajectory's displacement × the stated magnification."""
    import mujoco

    from twin.model.case import load_case
    from twin.model.mjcf import to_xml
    from twin.outputs.recording import DEFAULT_MAGNIFICATION

    model = mujoco.MjModel.from_xml_string(to_xml(load_case("updt")))
    rest = model.body("rotor").pos
    shaft = model.geom("shaft")
    assert shaft.type[0] == mujoco.mjtGeom.mjGEOM_CYLINDER
    geometry, joint = {}, None
    for chunk in RrdReader(main_job / "recording.rrd").stream():
        if chunk.entity_path.startswith("/mjcf/spindle_twin_updt/visual_geometries/rotor/"):
            geometry[chunk.entity_path.rsplit("/", 1)[1]] = chunk.to_record_batch().to_pydict()
        elif chunk.entity_path == "/mjcf/joints/rotor_free":
            joint = chunk.to_record_batch().to_pydict()
    assert {"shaft", "thrust_disk", "chuck", "workpiece"} <= set(geometry)
    (radius,) = [r[0] for r in geometry["shaft"]["Cylinders3D:radii"] if r]
    assert radius == pytest.approx(shaft.size[0], rel=1e-6)
    translations = np.array([row[0] for row in joint["Transform3D:translation"]])
    trajectory = np.load(main_job / "trajectory.npz")
    k = int(np.ceil(len(trajectory["t_s"]) / 4000))
    expected = rest + trajectory["position_m"][::k] * DEFAULT_MAGNIFICATION
    assert np.allclose(translations, expected, rtol=0, atol=1e-7 * np.abs(expected).max())
    assert set(joint["Transform3D:child_frame"][0]) == {"rotor"}


def test_two_runs_of_one_case_are_two_recordings(tmp_path):
    ids = []
    for name in ("first", "second"):
        result = CliRunner().invoke(main, ["run", "updt", "--duration", "0.002", "--no-surface", "--quiet",
                                           "--out", str(tmp_path / name)], catch_exceptions=False)
        assert result.exit_code == 0, result.output
        (recording,) = RrdReader(tmp_path / name / "recording.rrd").recordings()
        ids.append(recording.recording_id)
    assert ids[0] != ids[1]


def test_report_embeds_every_image_and_the_summary_frequencies(main_job):
    html = (main_job / "report.html").read_text()
    images = re.findall(r"src='data:image/png;base64,([^']+)'", html)
    assert len(images) == 3 + 2 + 1  # histories, spectra, orbits; two surfaces; profile PSD
    assert all(base64.b64decode(i).startswith(b"\x89PNG") and len(i) > 2000 for i in images)
    summary = json.loads((main_job / "summary.json").read_text())
    for mode, f in summary["natural_frequencies_Hz"].items():
        assert f"<td>{mode}</td><td>{f:.6g}</td>" in html


def test_readme_starts_with_the_two_commands_ci_runs():
    readme = (ROOT / "README.md").read_text()
    block = re.search(r"```\n(.*?)```", readme, re.S).group(1).strip().splitlines()
    assert block == ["pip install . && spindle-twin run", "pip install '.[test]' && python -m pytest -q"]
    assert block[1] in (ROOT / ".ci" / "run").read_text()


def test_view_without_a_recording_exits_2(tmp_path):
    result = CliRunner().invoke(main, ["view", str(tmp_path)])
    assert result.exit_code == 2 and "no recording.rrd" in result.output


def _tiny_recording(folder):
    import rerun as rr

    stream = rr.RecordingStream("spindle-twin-test")
    stream.save(str(folder / "recording.rrd"))
    stream.log("rotor/axis", rr.Points3D([[0.0, 0.0, 0.0]]))
    stream.flush()


def test_view_without_a_display_says_to_use_the_web_viewer(tmp_path, monkeypatch):
    _tiny_recording(tmp_path)
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    result = CliRunner().invoke(main, ["view", str(tmp_path)])
    assert result.exit_code == 2 and "--web" in result.output and "DISPLAY" in result.output


def _free_port_pair() -> int:
    import socket

    from twin.cli.run import _port_free

    while True:
        with socket.socket() as probe:
            probe.bind(("127.0.0.1", 0))
            port = probe.getsockname()[1]
        if port < 65534 and _port_free(port + 1):  # its data port is the next one
            return port


def test_view_web_prints_the_recordings_address_and_sigterm_stops_every_server(tmp_path):
    """`view --web` started as a user would (the interpreter's own rerun, no activated
    venv) on two runs: the URL it prints names the data server that holds them (the bare
    port is Rerun's welcome page), the page and the data server answer on 127.0.0.1, and
    a SIGTERM to the command alone (not its group) leaves no viewer process and both ports
    free."""
    import os
    import signal
    import socket
    import sys
    import time
    import urllib.parse
    import urllib.request

    for run in ("a", "b"):
        (tmp_path / run).mkdir()
        _tiny_recording(tmp_path / run)
    port = _free_port_pair()
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    env["PATH"] = "/usr/bin:/bin"  # not the venv's bin: the viewer is found next to the interpreter
    server = subprocess.Popen([sys.executable, "-m", "twin.cli", "view", str(tmp_path / "a"), str(tmp_path / "b"),
                               "--web", "--port", str(port)],
                              env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        line = server.stderr.readline()
        url = re.search(r"open (\S+)", line).group(1)
        data = urllib.parse.parse_qs(urllib.parse.urlparse(url).query)["url"][0]
        assert data == f"rerun+http://127.0.0.1:{port + 1}/relay", line
        page = ""
        for _ in range(60):
            try:
                page = urllib.request.urlopen(url, timeout=1).read().decode()
                break
            except OSError:
                time.sleep(0.25)
        assert "<html" in page.lower() and "rerun" in page.lower()
        with socket.create_connection(("127.0.0.1", port + 1), timeout=5):
            pass  # the data server the URL names is listening
        viewers = subprocess.run(["pgrep", "-f", "--", f"--web-viewer-port {port}"], capture_output=True, text=True)
        assert viewers.stdout.split(), "no viewer process to stop"
    finally:
        server.send_signal(signal.SIGTERM)
        server.wait(timeout=20)
    assert server.returncode == 0, server.stderr.read()
    left = subprocess.run(["pgrep", "-f", "--", f"--web-viewer-port {port}"], capture_output=True, text=True)
    assert not left.stdout.split(), f"viewer processes left: {left.stdout}"
    for taken in (port, port + 1):  # nothing listens there any more (the fetch's own TIME_WAIT aside)
        with pytest.raises(ConnectionRefusedError):
            socket.create_connection(("127.0.0.1", taken), timeout=5).close()


def test_run_report_is_self_contained_headline_first(main_job, tmp_path):
    """report.html needs nothing beside it (every figure an embedded PNG that decodes) and
    puts the roughness table the user came for before the vibration and the case table."""
    import base64
    import io

    from PIL import Image

    page = (main_job / "report.html").read_text()
    assert page.index("<h2>Roughness") < page.index("<h2>Vibration") < page.index("<h2>Case")
    images = re.findall(r"src='data:image/png;base64,([^']+)'", page)
    assert len(images) >= 5 and not re.search(r"src=['\"](?!data:)", page)
    for data in images:
        assert min(Image.open(io.BytesIO(base64.b64decode(data))).size) > 100


def test_the_run_report_renders_in_headless_chromium(main_job, tmp_path):
    """Headless Chromium draws report.html: text and figures on screen. The browser is a
    test requirement (Debian package `chromium`; .ci/run installs it), not an option."""
    import shutil

    from PIL import Image

    browser = shutil.which("chromium") or shutil.which("chromium-browser") or shutil.which("google-chrome")
    assert browser, "no Chromium on this machine: install the Debian package `chromium` to draw the report"
    shot = tmp_path / "report.png"
    flags = ["--headless", "--no-sandbox", "--disable-gpu", "--no-first-run", "--disable-background-networking",
             "--disable-component-update", "--disable-sync", f"--user-data-dir={tmp_path / 'profile'}",
             "--window-size=1000,1200", f"--screenshot={shot}"]
    subprocess.run([browser, *flags, (main_job / "report.html").as_uri()], capture_output=True, timeout=120)
    image = np.asarray(Image.open(shot).convert("L"))
    assert image.shape == (1200, 1000) and (image < 128).mean() > 0.01


def test_run_progress_names_each_phase_after_the_simulation(tmp_path):
    shown = CliRunner().invoke(main, ["run", "updt", "--duration", "0.01", "--no-surface", "--out", str(tmp_path / "r")])
    assert shown.exit_code == 0
    for phase in ("simulating the case", "report", "recording", "writing"):
        assert phase in shown.stderr, phase


def test_a_long_line_is_drawn_as_its_envelope_with_every_peak():
    from twin.outputs.plots import envelope

    t = np.linspace(0, 1, 1_000_003)
    y = np.sin(2 * np.pi * 7 * t) + 0.3 * np.sin(2 * np.pi * 911 * t)
    y[123_457] = 5.0  # one spike
    td, yd = envelope(t, y, 20_000)
    assert len(yd) <= 20_100 and yd.max() == 5.0 and yd.min() == y.min()
    assert np.all(np.diff(td) >= 0)  # still a line in time order


def test_spectra_use_the_longest_fast_fft_length_that_fits():
    """2^a·3^b·5^c ≤ n and no longer such length below n+1: brute force over a range."""
    from twin.outputs.plots import fast_length

    def smooth(m):
        for q in (2, 3, 5):
            while m % q == 0:
                m //= q
        return m == 1

    for n in [*range(1, 400), 20001, 99991, 1000001]:
        assert fast_length(n) == max(m for m in range(max(1, n - 3000), n + 1) if smooth(m)), n
    assert fast_length(1000001) == 1000000 and fast_length(20001) == 20000


def test_the_printed_run_time_is_what_the_user_waited(tmp_path):
    """Orderings, not thresholds (a loaded machine moves every duration): the printed time
    includes the simulation summary.json times and is no more than the caller waited."""
    import time

    began = time.perf_counter()
    done = subprocess.run(["spindle-twin", "run", "--duration", "0.01", "--no-surface", "--no-rrd", "--out",
                           str(tmp_path / "r")], capture_output=True, text=True, timeout=120)
    waited = time.perf_counter() - began
    printed = float(re.search(r" in ([\d.]+) s;", done.stdout).group(1))
    summary = json.loads((tmp_path / "r" / "summary.json").read_text())
    assert summary["wall_time_s"] < printed <= waited + 0.05  # the message rounds to 0.01 s
    # the real-time factor is the engine's own: the simulated time over the case's simulation
    assert summary["real_time_factor"] == summary["duration_s"] / summary["simulation_wall_time_s"]
    report = (tmp_path / "r" / "report.md").read_text()
    assert "engine's wall time" in report and "surfaces included" not in report and "cuts" not in report


def test_compressed_trajectory_reads_back_the_same_arrays(tmp_path):
    from twin.model.trajectory import Trajectory

    plain, packed = tmp_path / "plain", tmp_path / "packed"
    for folder, extra in ((plain, []), (packed, ["--compress"])):
        done = CliRunner().invoke(main, ["run", "updt", "--duration", "0.01", "--no-surface", "--no-rrd", "--quiet",
                                         *extra, "--out", str(folder)])
        assert done.exit_code == 0 and done.stderr == ""  # --quiet: no progress either
    a, b = Trajectory.load(plain / "trajectory.npz"), Trajectory.load(packed / "trajectory.npz")
    assert np.array_equal(a.dofs, b.dofs) and np.array_equal(a.tool_tip_wp_m, b.tool_tip_wp_m)
    assert (packed / "trajectory.npz").stat().st_size < 0.95 * (plain / "trajectory.npz").stat().st_size
