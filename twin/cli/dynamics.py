"""The spindle's dynamics at chosen speeds: `campbell`, `frf`, `error-motion`."""

from __future__ import annotations

import math
from pathlib import Path

import click

from twin.cli.common import (SET_HELP, figures, load_case_options, main, out_path, parse_speeds, progress, report_done,
                             reporting)
from twin.core.errors import CaseError
from twin.core.io import OutputFolder
from twin.core.rendering import figure_name
from twin.model.case import safe_name
from twin.model.sections import MAX_SPEED_RPM


@main.command("error-motion")
@click.argument("source", type=click.Path(path_type=Path))
@click.option("--second-mm", type=float, default=None,
              help="A run's second target, mm from the CoM (default 100 mm behind the tool).")
@click.option("--out", "out_dir", type=click.Path(path_type=Path), default=None,
              help="Output folder (default runs/<source>-error-motion-<UTC time>).")
@reporting
@figures
def error_motion(source, second_mm, out_dir, as_json, quiet) -> None:
    """ISO 230-7 error motions of a run folder (its trajectory) or a probe record (.toml).

    Radial (fixed and rotating sensitive direction) at two axial positions, tilt, axial and
    face: total, synchronous and asynchronous values, 1× removed where the standard says;
    polar plots and the spectrum with the SRF harmonics.

    \b
    Example:
      spindle-twin error-motion runs/updt --out runs/updt-error-motion
    """
    from twin.model.signals import read_signals
    from twin.studies.error_motion import from_signals, from_trajectory
    from twin.studies.job import RunResult

    if second_mm is not None and not (math.isfinite(second_mm) and abs(second_mm) <= 1000):
        raise CaseError(f"--second-mm {second_mm}: must be in -1000..1000 mm from the CoM")
    if source.is_dir():
        run = RunResult.load(source)
        result = from_trajectory(run.case, run.trajectory, second_mm)
    else:
        result = from_signals(read_signals(source), source.stem)
    out_dir = out_path(out_dir, f"{safe_name(source.stem or source.name)}-error-motion")
    with OutputFolder(out_dir) as folder:
        folder.commit(result.files())
    report_done(f"wrote {out_dir}/ (error_motion.json, {figure_name('error_motion_polar')}, "
                f"{figure_name('error_motion_spectrum')})", out_dir,
          "error_motion.json", as_json)


@main.command()
@click.argument("case_name", metavar="[CASE]", default="updt")
@click.option("--speeds", default="0,5000", show_default=True, help="rpm: start:stop:step or a,b,c (at most 10).")
@click.option("--site", "where", default="tool", show_default=True,
              help="'tool' (the tool tip, spindle at angle 0) or 'axis:H' (spin axis, H mm from the CoM).")
@click.option("--direction", type=click.Choice(["x", "y", "z"]), default=None,
              help="Force and displacement direction (default: the machined surface's normal).")
@click.option("--out", "out_dir", type=click.Path(path_type=Path), default=None,
              help="Output folder (default runs/<case>-frf-<UTC time>).")
@click.option("--set", "assignments", multiple=True, help=SET_HELP)
@reporting
@figures
def frf(case_name, speeds, where, direction, out_dir, assignments, quiet, as_json) -> None:
    """Dynamic compliance FRF of CASE at a site: exact (analytic) and twin (impulse + matrix
    pencil), magnitude/phase and real/imaginary, at rest and at speed.

    \b
    Example:
      spindle-twin frf updt --speeds 0,5000 --site axis:60 --direction x --out runs/frf
    """
    from twin.studies.frequency_response import axis_height_mm
    from twin.studies.frequency_response import frf as run_frf

    case = load_case_options(case_name, assignments)
    speed_list = parse_speeds(speeds)
    if len(speed_list) > 10:
        raise CaseError(f"--speeds {speeds!r}: {len(speed_list)} speeds; at most 10 curves in one FRF plot")
    axis_height_mm(where)  # a bad site is refused before the folder is touched
    out_dir = out_path(out_dir, f"{case.name}-frf")
    with OutputFolder(out_dir) as folder, progress(len(speed_list), quiet, unit="speed", desc="FRF") as bar:
        folder.commit(run_frf(case, speed_list, where, direction, on_speed=lambda: bar.update(1)).files())
    report_done(f"wrote {out_dir}/ (frf.json, frf.csv, {figure_name('frf')})", out_dir, "frf.json", as_json)


@main.command()
@click.argument("case_name", metavar="[CASE]", default="updt")
@click.option("--speeds", default="0:8000:500", show_default=True, help="rpm: start:stop:step or a,b,c.")
@click.option("--out", "out_dir", type=click.Path(path_type=Path), default=None,
              help="Output folder (default runs/<case>-campbell-<UTC time>).")
@click.option("--set", "assignments", multiple=True, help=SET_HELP)
@click.option("--rrd", "with_modes", is_flag=True,
              help="Also write modes.rrd: each mode shape animated over one period (spindle-twin view DIR opens it).")
@click.option("--mode-speed", "mode_speed_rpm", type=click.FloatRange(0, MAX_SPEED_RPM), default=None,
              help="Speed of the mode shapes, rpm (default the case's process.speed_rpm).")
@reporting
@figures
def campbell(case_name, speeds, out_dir, assignments, with_modes, mode_speed_rpm, quiet, as_json) -> None:
    """Campbell diagram of CASE: twin (identified), exact and thesis frequencies vs speed.

    \b
    Example:
      spindle-twin campbell updt --speeds 0:8000:500 --out runs/campbell
      spindle-twin campbell updt --rrd --mode-speed 6000 --out runs/modes
    """
    from twin.engines.exact import exact_rotor, rotor_modes
    from twin.studies.campbell_diagram import campbell as run_campbell

    case = load_case_options(case_name, assignments)
    speed_list = parse_speeds(speeds)
    out_dir = out_path(out_dir, f"{case.name}-campbell")
    with OutputFolder(out_dir) as folder, progress(len(speed_list), quiet, unit="speed", desc="campbell") as bar:
        files = run_campbell(case, speed_list, on_speed=lambda: bar.update(1)).files()
        if with_modes:
            from twin.outputs.recording import mode_shapes_bytes

            speed = case.process.speed_rpm if mode_speed_rpm is None else mode_speed_rpm
            files["modes.rrd"] = mode_shapes_bytes(case, speed, rotor_modes(exact_rotor(case, speed)), out_dir.name)
        folder.commit(files)
    report_done(f"wrote {out_dir}/ (campbell.json, campbell.csv, {figure_name('campbell')})", out_dir, "campbell.json", as_json)
