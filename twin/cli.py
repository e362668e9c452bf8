"""The spindle-twin command.

Exit codes: 0 done; 1 validate ran and a check failed; 2 bad input (case, option or
file; nothing written); 3 the simulation left the modelled physics (non-finite state,
rotor beyond clearance); 4 an output folder could not be written (unwritable, full,
locked by another run); 5 `view`: the Rerun viewer failed; 70 an internal error (one line
here, the traceback in a log file).
"""

from __future__ import annotations

import gc
import json
import math
import os
import sys
import tempfile
import time
import tomllib
import traceback
from datetime import datetime, timezone
from pathlib import Path

import click

from twin.case import Case, load_case, safe_name
from twin.engines import ENGINES, require_supported
from twin.errors import CaseError, OutputError, SimulationError, SurfaceError
from twin.io import OutputFolder, json_bytes

_IMPORTED = time.monotonic()


def _waited_s() -> float:
    """Seconds since this process started (what the user has waited, interpreter start and
    imports included): from /proc on Linux, else since this module was imported."""
    try:
        start_ticks = float(Path("/proc/self/stat").read_text().rsplit(")", 1)[1].split()[19])
        uptime = float(Path("/proc/uptime").read_text().split()[0])
        return max(uptime - start_ticks / os.sysconf("SC_CLK_TCK"), 0.0)
    except (OSError, ValueError, IndexError):
        return time.monotonic() - _IMPORTED


EXIT_CHECK_FAILED = 1
EXIT_BAD_INPUT = 2
EXIT_SIMULATION = 3
EXIT_OUTPUT = 4
EXIT_VIEWER = 5
EXIT_INTERNAL = 70


def _fail(message: str, code: int) -> None:
    click.echo(f"spindle-twin: error: {message}", err=True)
    sys.exit(code)


def _reporting(command):
    """The options every command that writes a result takes: --quiet (no progress bar, no
    closing message; warnings and errors still on stderr) and --json (the result's JSON
    file on stdout, for scripts; the message on stderr)."""
    command = click.option("--json", "as_json", is_flag=True,
                           help="Print the result's JSON to stdout; the message goes to stderr.")(command)
    return click.option("--quiet", is_flag=True, help="No progress bar and no closing message.")(command)


def _warn(warnings) -> None:
    """Warnings on stderr, one a line, whatever --quiet says."""
    for warning in warnings:
        click.echo(f"spindle-twin: warning: {warning}", err=True)


def _done(message: str, out_dir: Path, main_file: str, as_json: bool) -> None:
    if as_json:
        click.echo((Path(out_dir) / main_file).read_text(), nl=False)
    if not click.get_current_context().params.get("quiet"):
        click.echo(message, err=as_json)


def _crash_log() -> Path:
    folder = Path(os.environ.get("SPINDLE_TWIN_LOG_DIR", Path(tempfile.gettempdir()) / "spindle-twin"))
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"crash-{datetime.now(timezone.utc):%Y%m%dT%H%M%S}-{os.getpid()}.log"
    path.write_text(f"spindle-twin {' '.join(sys.argv[1:])}\n\n{traceback.format_exc()}")
    return path


class _Cli(click.Group):
    """Maps the library's errors to exit codes, once for every command."""

    def invoke(self, ctx):
        try:
            return super().invoke(ctx)
        except (click.exceptions.Exit, click.ClickException, click.exceptions.Abort):
            raise
        except (CaseError, SurfaceError) as exc:
            _fail(str(exc), EXIT_BAD_INPUT)
        except SimulationError as exc:
            _fail(str(exc), EXIT_SIMULATION)
        except OutputError as exc:
            _fail(str(exc), EXIT_OUTPUT)
        except OSError as exc:
            _fail(f"{exc.filename or 'output'}: {exc.strerror or exc}", EXIT_OUTPUT)
        except MemoryError:
            _fail("out of memory; coarsen surface.spacing_um or shorten the run", EXIT_BAD_INPUT)
        except Exception:  # noqa: BLE001 - the last line of defence: never a bare traceback
            try:
                where = f"the traceback is in {_crash_log()}"
            except OSError:
                where = "no log could be written"
            _fail(f"internal error, please report it ({where})", EXIT_INTERNAL)


def _parse_set(assignments: tuple[str, ...]) -> dict:
    """--set section.key=value, or a deeper dotted path into a sub-table
    (spindle.bearings.front_radial_stiffness_N_per_um=12); the value in TOML syntax, bare
    words are strings."""
    overrides: dict = {}
    for item in assignments:
        key, sep, raw = item.partition("=")
        path = key.split(".")
        if not sep or not all(path):
            raise CaseError(f"--set {item!r}: expected section.key=value, e.g. process.speed_rpm=5000 "
                            "(or name=value for the case's name and description)")
        try:
            value = tomllib.loads(f"v = {raw}")["v"]
        except tomllib.TOMLDecodeError:
            value = raw
        except RecursionError:
            raise CaseError(f"--set {item!r}: the value is nested too deeply") from None
        table = overrides
        for depth, part in enumerate(path[:-1]):
            if not isinstance(table.setdefault(part, {}), dict):
                raise CaseError(f"--set {item!r}: {'.'.join(path[:depth + 1])} was set to a value above, not a table")
            table = table[part]
        table[path[-1]] = value
    return overrides


def _load(case: str, assignments: tuple[str, ...], patch_name: str | None = None, **simulation) -> Case:
    overrides = _parse_set(assignments)
    if patch_name is not None:
        if not isinstance(overrides.get("surface", {}), dict):
            raise CaseError("--set surface=...: surface is a table")
        overrides["surface"] = {**overrides.get("surface", {}), "evaluate_patch": patch_name}
    extra = {k: v for k, v in simulation.items() if v is not None}
    if extra:
        if not isinstance(overrides.get("simulation", {}), dict):
            raise CaseError("--set simulation=...: simulation is a table")
        overrides["simulation"] = {**overrides.get("simulation", {}), **extra}
    loaded = load_case(case, overrides)
    _warn(loaded.plausibility_warnings())
    return loaded


def _out_path(out_dir: Path | None, stem: str) -> Path:
    """--out as given, or runs/<stem as a safe name>-<UTC time>."""
    if out_dir is not None:
        return Path(out_dir)
    stamp = datetime.now(timezone.utc).strftime("%Y%m%dT%H%M%S")
    return Path("runs") / f"{safe_name(stem)}-{stamp}"


def _progress(total: int, quiet: bool, **options):
    from tqdm import tqdm

    return tqdm(total=total, disable=quiet, file=sys.stderr, **options)


CHECK_DIGITS = 12  # what a derived SI parameter carries of its inputs (3-6 figures) with room
SET_HELP = "Override a case field: section.key=value, or section.table.key=value (repeatable)."


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("spindle-twin")
    except PackageNotFoundError:
        return "unknown"


@click.group(cls=_Cli, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(_version(), "--version", prog_name="spindle-twin")
def main() -> None:
    """Digital twin of an aerostatic-bearing UPM spindle and the surfaces it cuts.

    CASE, wherever a command takes one, is a preset (updt, uprm) or a case TOML file.

    \b
    Example:
      spindle-twin run                      # the updt preset, into runs/updt-<time>/
      spindle-twin run uprm --duration 0.2 --out runs/uprm
      spindle-twin mjcf updt -o updt.xml
    """


def console() -> None:
    """The `spindle-twin` console script: the CLI, whose outputs are written and closed by
    the time it exits, then an exit without the interpreter's last garbage collections
    over every object the loaded libraries hold (a third of a second after a run with
    matplotlib, SciPy, MuJoCo and Rerun loaded): frozen objects are left to the OS."""
    try:
        main()
    finally:
        gc.freeze()


@main.command()
@click.argument("case_name", metavar="[CASE]", default="updt")
@click.option("--out", "out_dir", type=click.Path(path_type=Path), default=None,
              help="Run folder (default runs/<case>-<UTC time>).")
@click.option("--duration", "duration_s", type=float, default=None, help="Simulated time, s.")
@click.option("--dt", "dt_s", type=float, default=None, help="Time step, s (default T_min/50).")
@click.option("--start", type=click.Choice(["at_speed", "standstill", "steady"]), default=None,
              help="at_speed: spinning, no vibration yet (a cut starting); standstill: spun up by the motor; steady: the periodic steady state of the exact linear model.")
@click.option("--method", type=click.Choice(["loop", "rollout"]), default=None,
              help="Step loop with a force callback, or mujoco.rollout with precomputed forces.")
@click.option("--set", "assignments", multiple=True, help=SET_HELP)
@click.option("--no-surface", is_flag=True, help="Skip the [surface] patches.")
@click.option("--no-rrd", is_flag=True, help="Skip the Rerun recording.")
@click.option("--compress", is_flag=True, help="Write trajectory.npz deflated (smaller, slower to write).")
@click.option("--max-memory-gb", type=click.FloatRange(min=0.01), default=4.0, show_default=True,
              help="Refuse a run whose estimated memory exceeds this.")
@click.option("--quiet", is_flag=True, help="No progress bar.")
@click.option("--json", "as_json", is_flag=True, help="Print summary.json to stdout.")
def run(case_name, out_dir, duration_s, dt_s, start, method, assignments, no_surface, no_rrd, compress,
        max_memory_gb, quiet, as_json) -> None:
    """Simulate CASE; write trajectory.npz, summary.json, report.{html,md}, recording.rrd
    and, for every patch of the case's [surface] section, surface_<patch>.{npz,png,x3p,stl}
    (each patch is cut by a run of its own, started where the tool first engages the part).

    \b
    Example:
      spindle-twin run updt --duration 0.1 --set process.speed_rpm=5000 --out runs/u5000
    """
    from twin.job import run_job
    from twin.preflight import check_budget, plan_run

    case = _load(case_name, assignments, duration_s=duration_s, dt_s=dt_s, start=start, method=method)
    with_surfaces = not no_surface
    plan = plan_run(case, with_surfaces)
    out_dir = _out_path(out_dir, case.name)
    check_budget(plan, out_dir, max_memory_gb)
    with OutputFolder(out_dir) as folder:
        with _progress(plan.steps, quiet, unit="step", desc=case.name) as bar:
            result = run_job(case, with_surfaces, not no_rrd, on_chunk=bar.update, plan=plan,
                             on_phase=bar.set_postfix_str, compress=compress)
            bar.set_postfix_str("writing")
            folder.commit(result.files())
    if as_json:
        click.echo(json.dumps(result.summary, indent=2, sort_keys=True))
    elif not quiet:
        click.echo(f"wrote {out_dir}/ ({len(result.files())} files) in {_waited_s():.1f} s; "
                   f"open {out_dir / 'report.html'}")


@main.command()
@click.argument("case_name", metavar="[CASE]", default="updt")
@click.option("--out", "out_dir", type=click.Path(path_type=Path), default=None,
              help="Output folder (default runs/<case>-validate-<UTC time>).")
@click.option("--set", "assignments", multiple=True, help=SET_HELP)
@_reporting
def validate(case_name, out_dir, assignments, quiet, as_json) -> None:
    """Run twin, exact and thesis models on CASE; write validate.json and report.{md,html}.

    Exit code 0 only if every twin-vs-exact check passes (1 otherwise).

    \b
    Example:
      spindle-twin validate uprm --out runs/uprm-validate
    """
    # Subcommands import their machinery when used, so `--help` and `run` stay quick.
    from twin.validation import VALIDATION_PHASES, validate as run_validation

    case = _load(case_name, assignments)
    out_dir = _out_path(out_dir, f"{case.name}-validate")
    with OutputFolder(out_dir) as folder:
        with _progress(len(VALIDATION_PHASES) + 1, quiet, unit="phase", desc="validate") as bar:
            result = run_validation(case, on_phase=lambda name: (bar.set_postfix_str(name), bar.update(1)))
            bar.set_postfix_str("report and figures")
            folder.commit(result.files())
            bar.update(1)
    failed = [c.name for c in result.checks if not c.passed]
    _done(f"{'PASSED' if result.passed else 'FAILED'}: {len(result.checks) - len(failed)} of "
          f"{len(result.checks)} twin-vs-exact checks; wrote {out_dir}/; open {out_dir / 'report.html'}"
          + (f"\nfailed: {', '.join(failed)}" if failed else ""), out_dir, "validate.json", as_json)
    sys.exit(0 if result.passed else EXIT_CHECK_FAILED)


@main.command("error-motion")
@click.argument("source", type=click.Path(path_type=Path))
@click.option("--second-mm", type=float, default=None,
              help="A run's second target, mm from the CoM (default 100 mm behind the tool).")
@click.option("--out", "out_dir", type=click.Path(path_type=Path), default=None,
              help="Output folder (default runs/<source>-error-motion-<UTC time>).")
@_reporting
def error_motion(source, second_mm, out_dir, as_json, quiet) -> None:
    """ISO 230-7 error motions of a run folder (its trajectory) or a probe record (.toml).

    Radial (fixed and rotating sensitive direction) at two axial positions, tilt, axial and
    face: total, synchronous and asynchronous values, 1× removed where the standard says;
    polar plots and the spectrum with the SRF harmonics.

    \b
    Example:
      spindle-twin error-motion runs/updt --out runs/updt-error-motion
    """
    from twin.error_motion import from_signals, from_trajectory
    from twin.job import RunResult
    from twin.signals import read_signals

    if second_mm is not None and not (math.isfinite(second_mm) and abs(second_mm) <= 1000):
        raise CaseError(f"--second-mm {second_mm}: must be in -1000..1000 mm from the CoM")
    if source.is_dir():
        run = RunResult.load(source)
        result = from_trajectory(run.case, run.trajectory, second_mm)
    else:
        result = from_signals(read_signals(source), source.stem)
    out_dir = _out_path(out_dir, f"{safe_name(source.stem or source.name)}-error-motion")
    with OutputFolder(out_dir) as folder:
        folder.commit(result.files())
    _done(f"wrote {out_dir}/ (error_motion.json, error_motion_polar.png, error_motion_spectrum.png)", out_dir,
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
@_reporting
def frf(case_name, speeds, where, direction, out_dir, assignments, quiet, as_json) -> None:
    """Dynamic compliance FRF of CASE at a site: exact (analytic) and twin (impulse + matrix
    pencil), magnitude/phase and real/imaginary, at rest and at speed.

    \b
    Example:
      spindle-twin frf updt --speeds 0,5000 --site axis:60 --direction x --out runs/frf
    """
    from twin.campbell_diagram import parse_speeds
    from twin.frequency_response import axis_height_mm, frf as run_frf

    case = _load(case_name, assignments)
    speed_list = parse_speeds(speeds)
    if len(speed_list) > 10:
        raise CaseError(f"--speeds {speeds!r}: {len(speed_list)} speeds; at most 10 curves in one FRF plot")
    axis_height_mm(where)  # a bad site is refused before the folder is touched
    out_dir = _out_path(out_dir, f"{case.name}-frf")
    with OutputFolder(out_dir) as folder, _progress(len(speed_list), quiet, unit="speed", desc="FRF") as bar:
        folder.commit(run_frf(case, speed_list, where, direction, on_speed=lambda: bar.update(1)).files())
    _done(f"wrote {out_dir}/ (frf.json, frf.csv, frf.png)", out_dir, "frf.json", as_json)


@main.command()
@click.argument("case_name", metavar="[CASE]", default="updt")
@click.option("--speeds", default="0:8000:500", show_default=True, help="rpm: start:stop:step or a,b,c.")
@click.option("--out", "out_dir", type=click.Path(path_type=Path), default=None,
              help="Output folder (default runs/<case>-campbell-<UTC time>).")
@click.option("--set", "assignments", multiple=True, help=SET_HELP)
@_reporting
def campbell(case_name, speeds, out_dir, assignments, quiet, as_json) -> None:
    """Campbell diagram of CASE: twin (identified), exact and thesis frequencies vs speed.

    \b
    Example:
      spindle-twin campbell updt --speeds 0:8000:500 --out runs/campbell
    """
    from twin.campbell_diagram import campbell as run_campbell, parse_speeds

    case = _load(case_name, assignments)
    speed_list = parse_speeds(speeds)
    out_dir = _out_path(out_dir, f"{case.name}-campbell")
    with OutputFolder(out_dir) as folder, _progress(len(speed_list), quiet, unit="speed", desc="campbell") as bar:
        folder.commit(run_campbell(case, speed_list, on_speed=lambda: bar.update(1)).files())
    _done(f"wrote {out_dir}/ (campbell.json, campbell.csv, campbell.png)", out_dir, "campbell.json", as_json)


def _number_list(text: str, option: str, lo: float, hi: float) -> list[float]:
    try:
        values = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        values = []
    if not values or not all(lo < v <= hi for v in values):
        raise CaseError(f"{option} {text!r}: expected a comma list of numbers, each in ({lo:g}, {hi:g}]")
    return values


ENGINE_OPTION = click.option("--engine", type=click.Choice(list(ENGINES)), default="exact",
                             show_default=True, help="Vibration model behind the prediction.")
WORKERS_OPTION = click.option("--workers", type=click.IntRange(1, 256), default=None,
                              help="Local worker processes [default: every core for --engine twin, 1 otherwise].")
SCHEDULER_OPTION = click.option("--scheduler", default=None,
                                help="Dask distributed scheduler address (tcp://host:8786) to run on.")
REFINE_OPTION = click.option("--refine", is_flag=True,
                             help="Also sweep every tilt whirl crossing in range (the Campbell critical speeds), "
                                  "resolved to its half-power width ξ·n each side out to 8 widths.")
PATCH_OPTION = click.option("--patch", "patch_name", default=None, metavar="NAME",
                            help="Evaluate the case's [[surface.patches]] NAME (its size, lead-ins and place in the "
                                 "cut) instead of the built-in window at the start of the cut.")
FRESH_OPTION = click.option("--fresh", is_flag=True,
                            help="Discard rows already in --out (another case or options) and start over.")


def _client(scheduler: str | None):
    if scheduler is None:
        return None
    from twin.sweeps import connect

    return connect(scheduler)


@main.command()
@click.argument("case_name", metavar="[CASE]", default="updt")
@click.option("--speeds", default=None, help="rpm: start:stop:step or a,b,c (default: the case speed).")
@click.option("--depths-um", default=None, help="Depths of cut, µm, comma list (default: the case depth).")
@ENGINE_OPTION
@WORKERS_OPTION
@SCHEDULER_OPTION
@click.option("--out", "out_dir", type=click.Path(path_type=Path), default=None,
              help="Output folder; rerunning into it resumes (default runs/<case>-sweep-<UTC time>).")
@click.option("--set", "assignments", multiple=True, help=SET_HELP)
@click.option("--pile-up-feed-nm", type=click.FloatRange(0, 1000), default=0.0,
              help="Thesis 'modified' prediction: 1–2 nm.")
@click.option("--pile-up-raster-nm", type=click.FloatRange(0, 1000), default=0.0,
              help="Thesis 'modified' prediction: 12–15 nm.")
@click.option("--swelling-nm", type=click.FloatRange(0, 1000), default=0.0, help="Thesis 'modified' prediction: ~20 nm.")
@PATCH_OPTION
@REFINE_OPTION
@FRESH_OPTION
@_reporting
def sweep(case_name, speeds, depths_um, engine, workers, scheduler, out_dir, assignments, pile_up_feed_nm,
          pile_up_raster_nm, swelling_nm, patch_name, refine, fresh, quiet, as_json) -> None:
    """Predict roughness over spindle speeds × depths of cut: sweep.{csv,json,png}.

    A point the models cannot compute gets a row whose `error` says why; the sweep goes on.

    \b
    Example:
      spindle-twin sweep uprm --speeds 4000:4900:20 --depths-um 5,10,20 --engine exact --out runs/s
    """
    from twin.campbell_diagram import parse_speeds
    from twin.prediction import MaterialOffsets
    from twin.sweeps import SweepResult, run_sweep

    case = _load(case_name, assignments, patch_name)
    speed_list = parse_speeds(speeds, lowest_rpm=1.0) if speeds else [case.process.speed_rpm]
    if refine:
        from twin.optimization import crossing_points

        speed_list = sorted(set(speed_list) | set(crossing_points(case, min(speed_list), max(speed_list))))
    depth_list = _number_list(depths_um, "--depths-um", 0, 1e4) if depths_um else [case.process.depth_um]
    offsets = MaterialOffsets(pile_up_feed_nm, pile_up_raster_nm, swelling_nm)
    require_supported(case, engine)
    out_dir = _out_path(out_dir, f"{case.name}-sweep")
    client = _client(scheduler)
    try:
        with OutputFolder(out_dir) as folder, _progress(len(speed_list) * len(depth_list), quiet,
                                                         unit="point") as bar:
            rows, computed = run_sweep(case, speed_list, depth_list, engine, out_dir, workers, client,
                                       on_row=lambda _: bar.update(), offsets=offsets, fresh=fresh)
            result = SweepResult(case.name, engine, case.simulation.start, rows, computed)
            folder.update(result.files())
    finally:
        if client is not None:
            client.close()
    failed = sum(1 for r in rows if r.get("error"))
    _done(f"{len(rows)} rows ({computed} computed now" + (f", {failed} failed: see the error column"
                                                          if failed else "") + f"); wrote {out_dir}/",
          out_dir, SweepResult.FILE, as_json)


@main.command()
@click.argument("case_name", metavar="[CASE]", default="uprm")
@click.option("--speed-range", default=None, help="rpm lo:hi (default ±10 % of the case speed).")
@click.option("--step", "step_rpm", type=click.FloatRange(min=0.01, max=10000), default=20.0, show_default=True,
              help="Sweep step, rpm.")
@ENGINE_OPTION
@WORKERS_OPTION
@SCHEDULER_OPTION
@click.option("--no-twin", is_flag=True, help="Skip the twin's confirmation at the best and worst speeds.")
@click.option("--out", "out_dir", type=click.Path(path_type=Path), default=None,
              help="Output folder (default runs/<case>-optimize-<UTC time>).")
@click.option("--set", "assignments", multiple=True, help=SET_HELP)
@click.option("--calibration", "calibration_file", type=click.Path(path_type=Path), default=None,
              help="A calibration.json: optimise across its parameters' uncertainties (CASE: its calibrated.toml).")
@PATCH_OPTION
@REFINE_OPTION
@FRESH_OPTION
@_reporting
def optimize(case_name, speed_range, step_rpm, engine, workers, scheduler, no_twin, out_dir, assignments,
             calibration_file, patch_name, refine, fresh, quiet, as_json) -> None:
    """Recommend spindle speeds (lowest predicted St), bands to avoid, strategies: optimize.json.

    With --calibration or an [uncertainty] section in CASE, also the robust recommendation:
    expected and worst St over Monte Carlo spindles, per speed, and a sensitivity table.

    \b
    Examples:
      spindle-twin optimize uprm --speed-range 4000:4900 --out runs/opt
      spindle-twin optimize runs/cal/calibrated.toml --calibration runs/cal/calibration.json
    """
    from twin.campbell_diagram import MAX_SPEEDS
    from twin.case import MAX_SPEED_RPM
    from twin.optimization import optimize as run_optimize, optimize_speeds, sweep_points

    case = _load(case_name, assignments, patch_name)
    calibration = None
    if calibration_file is not None:
        try:
            calibration = json.loads(Path(calibration_file).read_text())
        except (OSError, ValueError) as exc:
            raise CaseError(f"--calibration {str(calibration_file)!r}: cannot be read ({exc})") from None
        if not isinstance(calibration, dict) or not {"parameters", "correlations"} <= set(calibration):
            raise CaseError(f"--calibration {str(calibration_file)!r}: not a calibration.json "
                            "(needs its parameters and correlations)")
    if speed_range:
        bounds = speed_range.replace(":", ",").split(",")
        lo, hi = _number_list(speed_range.replace(":", ","), "--speed-range", 0, MAX_SPEED_RPM) \
            if len(bounds) == 2 else (0.0, 0.0)
    else:
        lo, hi = 0.9 * case.process.speed_rpm, min(1.1 * case.process.speed_rpm, MAX_SPEED_RPM)
    if not 1 <= lo < hi or (hi - lo) / step_rpm + 1 > MAX_SPEEDS:
        raise CaseError(f"--speed-range {lo:g}:{hi:g} --step {step_rpm:g}: need 1 <= lo < hi <= "
                        f"{MAX_SPEED_RPM:g} rpm and at most {MAX_SPEEDS} speeds")
    require_supported(case, engine)
    out_dir = _out_path(out_dir, f"{case.name}-optimize")
    client = _client(scheduler)
    try:
        points = sweep_points(case, len(optimize_speeds(case, lo, hi, step_rpm, refine)), calibration)
        with OutputFolder(out_dir) as folder, _progress(points, quiet, unit="point") as bar:
            result = run_optimize(case, lo, hi, step_rpm, engine, out_dir, workers, client,
                                  confirm_with_twin=not no_twin, on_row=lambda _: bar.update(), fresh=fresh,
                                  calibration=calibration, refine=refine)
            folder.update(result.files())
    finally:
        if client is not None:
            client.close()
    _warn(result.result["warnings"])
    best = result.result["recommended_rpm"][0]
    robust = result.result.get("uncertainty", {}).get("robust_recommended_rpm", [{}])[0]
    shown = f"; robust {robust['speed_rpm']:g} rpm (expected St {robust['St_expected_nm']:.3f} nm)" if robust else ""
    _done(f"recommended {best['speed_rpm']:g} rpm (St {best['St_nm']:.3f} nm){shown}; wrote {out_dir}/", out_dir,
          result.FILE, as_json)


@main.command()
@click.argument("file", type=click.Path(path_type=Path))
@click.option("--lc-mm", type=click.FloatRange(min=0, max=100), default=None,
              help="λc cut-off, mm (default: ISO 4288's choice from the surface; 0: off).")
@click.option("--ls-um", type=click.FloatRange(min=0, max=10000), default=None,
              help="λs cut-off, µm (default: ISO 3274's for λc; 0: off).")
@click.option("--form", default="plane", show_default=True,
              help="Form removal: none, plane, sphere, cylinder, poly1..poly10.")
@click.option("--spacing-um", type=click.FloatRange(min=1e-6, max=1e6), default=None,
              help="Grid spacing, µm, for a file that carries none (a plain matrix).")
@click.option("--height-unit", type=click.Choice(["m", "mm", "um", "nm"]), default=None,
              help="Height unit, for a file that carries none.")
@click.option("--lateral-unit", type=click.Choice(["m", "mm", "um", "nm"]), default=None,
              help="Unit of a profile table's positions, where the file names none [default: the height unit].")
@click.option("--process", type=click.Choice(["turning", "raster_milling"]), default=None,
              help="How the surface was cut: read its patterns as vibrations (needs --speed-rpm, --feed-um-per-rev).")
@click.option("--speed-rpm", type=click.FloatRange(min=1, max=1e5), default=None, help="Spindle speed of the cut.")
@click.option("--feed-um-per-rev", type=click.FloatRange(min=1e-3, max=1e4), default=None, help="Feed of the cut.")
@click.option("--centre-mm", default=None, help="Turning: the face centre x,y in the file's coordinates, mm.")
@click.option("--radius-mm", type=click.FloatRange(min=0, max=1e4), default=None,
              help="Turning: the radius of the patch's middle, mm (maps wavelengths along the cut to Hz).")
@click.option("--step-um", type=click.FloatRange(min=1e-3, max=1e4), default=None,
              help="Raster milling: the line step (with --line-period-s: ribbon stripes as vibrations).")
@click.option("--line-period-s", type=click.FloatRange(min=1e-6, max=1e5), default=None,
              help="Raster milling: the time from one line to the next, s.")
@click.option("--case", "case_name", default=None,
              help="The case (preset or TOML) that cut it: process, speed and feed unless given, and the spindle's "
                   "modes and CTFs marked on the PSD.")
@click.option("--out", "out_dir", type=click.Path(path_type=Path), default=None,
              help="Output folder (default runs/<file>-analysis-<UTC time>).")
@click.option("--set", "assignments", multiple=True, help="With --case: " + SET_HELP)
@_reporting
def analyze(file, lc_mm, ls_um, form, spacing_um, height_unit, lateral_unit, process, speed_rpm, feed_um_per_rev, centre_mm,
            radius_mm, step_um, line_period_s, case_name, out_dir, assignments, as_json, quiet) -> None:
    """ISO metrology of a measured (or simulated) surface or profile: analysis.json, PNGs, report.

    FILE: .opd, .opdx, .dat, .datx, .x3p, .plu, .sur, .frt, .tmd, Mitutoyo .xlsx, matrix
    text, a profile table as profilometers export it (CSV or text, preamble and units in
    the header or on a line of their own) or a spindle-twin surface .npz. Missing points
    stay missing through the filters and parameters.

    \b
    Example:
      spindle-twin analyze runs/updt/surface_r3mm.x3p --out runs/analysis
    """
    from surface.analysis import Machining, analysis_files, analyze as run_analysis, feed_marks, headline
    from surface.iso import check_form
    from surface.measured import read_measurement

    machining, modes = None, {}
    if case_name:
        from twin.run_report import characteristic_marks

        cut_by = _load(case_name, assignments)
        process = process or cut_by.process.kind
        speed_rpm = speed_rpm or cut_by.process.speed_rpm
        feed_um_per_rev = feed_um_per_rev or cut_by.process.feed_per_rev * 1e6
        modes = characteristic_marks(cut_by.with_(process__speed_rpm=speed_rpm))
    if process:
        if speed_rpm is None or feed_um_per_rev is None:
            raise CaseError("--process: give --speed-rpm and --feed-um-per-rev with it")
        centre = _number_list(centre_mm, "--centre-mm", -1e6, 1e6) if centre_mm else None
        if centre is not None and len(centre) != 2:
            raise CaseError(f"--centre-mm {centre_mm!r}: expected x,y in mm")
        machining = Machining(process, speed_rpm, feed_um_per_rev,
                              None if centre is None else (centre[0] * 1e-3, centre[1] * 1e-3),
                              None if radius_mm is None else radius_mm * 1e-3, step_um, line_period_s)
    surface = read_measurement(file, None if spacing_um is None else spacing_um * 1e-6, height_unit, lateral_unit)
    check_form(form)  # an unknown --form is refused before any work
    out_dir = _out_path(out_dir, f"{Path(file).stem}-analysis")
    with OutputFolder(out_dir) as folder:
        result = run_analysis(surface, lc_mm, ls_um, form, machining=machining,
                              source={"file": str(file), "format": surface.meta.get("format", Path(file).suffix)})
        folder.commit(analysis_files(surface, result, Path(file).name, feed_marks(machining, modes) or None))
    _warn(result.filter["warnings"])
    _done(f"{headline(result.roughness)}; wrote {out_dir}/; open {out_dir / 'report.html'}", out_dir, "analysis.json", as_json)


@main.command()
@click.argument("run_dir", type=click.Path(path_type=Path))
@click.argument("file", type=click.Path(path_type=Path))
@click.option("--patch", default=None, help="The run's patch to compare (default: its first).")
@click.option("--lc-mm", type=click.FloatRange(min=0, max=100), default=None, help="λc, mm (default: ISO 4288's).")
@click.option("--ls-um", type=click.FloatRange(min=0, max=10000), default=None, help="λs, µm (default: ISO 3274's).")
@click.option("--form", default="plane", show_default=True, help="Form removal for both.")
@click.option("--out", "out_dir", type=click.Path(path_type=Path), default=None, help="Output folder.")
@_reporting
def compare(run_dir, file, patch, lc_mm, ls_um, form, out_dir, as_json, quiet) -> None:
    """A simulated patch of RUN_DIR beside the measured surface FILE: compare.{json,png}, report.

    \b
    Example:
      spindle-twin compare runs/updt measured.opd --out runs/compare
    """
    from surface.analysis import Machining, compare as run_compare, comparison_files, feed_marks
    from surface.heightmap import Heightmap
    from surface.measured import read_measurement
    from twin.job import read_summary

    summary = read_summary(run_dir)
    patches = list(summary.get("surfaces") or {})
    if not patches:
        raise CaseError(f"RUN_DIR {str(run_dir)!r}: the run cut no surface patch (made with --no-surface?)")
    name = patch or patches[0]
    if name not in patches:
        raise CaseError(f"--patch {name!r}: not one of the run's patches ({', '.join(patches)})")
    simulated = Heightmap.load(Path(run_dir) / f"surface_{name}.npz")
    measured = read_measurement(file)
    try:
        cut = summary["case"]["process"]
        speed_rpm = float(cut["speed_rpm"])
        feed = cut.get("feed_um_per_rev") or cut["feed_mm_per_min"] * 1e3 / speed_rpm
    except (KeyError, TypeError, ValueError):
        raise SurfaceError(f"{Path(run_dir) / 'summary.json'}: damaged (no process of the cut); run the case again") \
            from None
    drawn = simulated.meta.get("patch", {})
    machining = Machining(cut.get("kind", "turning"), speed_rpm, feed,
                          radius_m=(drawn.get("radius_mm") or None) and drawn["radius_mm"] * 1e-3)
    out_dir = _out_path(out_dir, f"{Path(file).stem}-compare")
    with OutputFolder(out_dir) as folder:
        names = (Path(file).name, f"simulated {name}")
        result = run_compare(simulated, measured, names[1], names[0], lc_mm, ls_um, form, machining)
        modes = summary.get("natural_frequencies_Hz") or {}
        folder.commit(comparison_files(simulated, measured, result, names, feed_marks(machining, modes)))
    _done(f"wrote {out_dir}/; open {out_dir / 'report.html'}", out_dir, "compare.json", as_json)


@main.command()
@click.argument("record", type=click.Path(path_type=Path))
@click.option("--case", "case_name", default="updt", show_default=True,
              help="The spindle's case (its modes are listed beside the identified ones).")
@click.option("--out", "out_dir", type=click.Path(path_type=Path), default=None, help="Output folder.")
@click.option("--set", "assignments", multiple=True, help="With --case: " + SET_HELP)
@_reporting
def identify(record, case_name, out_dir, assignments, as_json, quiet) -> None:
    """Modal frequencies, damping ratios, whirl pairs (free decay) or the 1× component
    (operating) of a measured record, with standard uncertainties: identify.json.

    RECORD is a signal-record TOML (format: twin/signals.py, README "Measured signals").

    \b
    Example:
      spindle-twin identify tap.toml --case my_spindle.toml --out runs/tap
    """
    from twin.identification import identify as run_identify
    from twin.signals import read_signals

    case = _load(case_name, assignments)
    signals = read_signals(record)
    out_dir = _out_path(out_dir, f"{Path(record).stem}-identify")
    with OutputFolder(out_dir) as folder:
        result = run_identify(signals, case)
        folder.commit({"identify.json": json_bytes(result)})
    _done(f"wrote {out_dir}/identify.json", out_dir, "identify.json", as_json)


@main.command()
@click.argument("case_name", metavar="CASE")
@click.option("--signal", "signals", multiple=True, type=click.Path(path_type=Path),
              help="A measured signal record (repeatable: several speeds fix J_p).")
@click.option("--surface", "surfaces", multiple=True, type=click.Path(path_type=Path),
              help="A raster-milled surface cut with CASE's process (repeatable; two or more speeds).")
@click.option("--surface-speed-rpm", "surface_speeds", multiple=True, type=click.FloatRange(min=1, max=1e5),
              help="The spindle speed each --surface was cut at, in the same order.")
@click.option("--out", "out_dir", type=click.Path(path_type=Path), default=None, help="Output folder.")
@click.option("--set", "assignments", multiple=True, help=SET_HELP)
@_reporting
def calibrate(case_name, signals, surfaces, surface_speeds, out_dir, assignments, as_json, quiet) -> None:
    """Fit CASE's spindle to the features identified from measured records: calibrated.toml
    (a case every command accepts) and calibration.json (prior, fitted, standard
    uncertainty per parameter; residual per feature; the fit's condition).

    \b
    Examples:
      spindle-twin calibrate updt --signal tap_4000.toml --signal tap_8000.toml --out runs/cal
      spindle-twin calibrate uprm --surface a.x3p --surface-speed-rpm 4300 --surface b.x3p --surface-speed-rpm 4700
    """
    from surface.measured import read_measurement
    from twin.calibration import calibration
    from twin.signals import read_signals

    prior = _load(case_name, assignments)
    records = [read_signals(path) for path in signals]
    measured = [read_measurement(path) for path in surfaces]
    out_dir = _out_path(out_dir, f"{prior.name}-calibration")
    with OutputFolder(out_dir) as folder:
        result = calibration(prior, records, measured, surface_speeds)
        folder.commit(result.files())
    shown = ", ".join(f"{k} {v['fitted']:.5g} ± {v['standard_uncertainty']:.2g}"
                      for k, v in result.result["parameters"].items())
    _done(f"{shown}; wrote {out_dir}/calibrated.toml; open {out_dir / 'report.html'}", out_dir, "calibration.json",
          as_json)


@main.command()
@click.option("--quick", is_flag=True, help="Shorter runs: 1-2 minutes on two cores (longer when they are busy).")
@click.option("--out", "out_dir", type=click.Path(path_type=Path), default=None,
              help="Output folder (default runs/bench-<UTC time>).")
@_reporting
def bench(quick, out_dir, quiet, as_json) -> None:
    """Benchmark twin, exact and an RK45 baseline side by side: bench.json and a table.

    \b
    Example:
      spindle-twin bench --quick --out runs/bench
    """
    from twin.benchmark import BENCH_PHASES, bench as run_bench

    out_dir = _out_path(out_dir, "bench")
    with OutputFolder(out_dir) as folder, _progress(len(BENCH_PHASES), quiet, unit="phase", desc="bench") as bar:
        result = run_bench(quick, on_phase=lambda name: (bar.set_postfix_str(name), bar.update(1)))
        folder.commit(result.files())
    click.echo(result.table(), err=as_json)
    _done(f"wrote {out_dir}/bench.json", out_dir, "bench.json", as_json)


@main.command()
@click.argument("run_dir", type=click.Path(path_type=Path))
@click.option("--web", is_flag=True, help="Serve the web viewer on localhost instead of opening a window.")
@click.option("--port", type=click.IntRange(1024, 65534), default=9090, show_default=True,
              help="With --web: the web viewer's HTTP port (its data port is the next one).")
def view(run_dir, web, port) -> None:
    """Open RUN_DIR/recording.rrd in the Rerun viewer (a window, or with --web a browser tab).

    \b
    Examples:
      spindle-twin view runs/updt-20261214T120000
      spindle-twin view runs/updt-20261214T120000 --web      (then open http://127.0.0.1:9090)
    """
    import subprocess

    recording = Path(run_dir) / "recording.rrd"
    if not recording.is_file():
        _fail(f"RUN_DIR {str(run_dir)!r}: no recording.rrd there (was the run made with --no-rrd?)",
              EXIT_BAD_INPUT)
    if not web and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")) and sys.platform == "linux":
        _fail("no display here (neither DISPLAY nor WAYLAND_DISPLAY is set): use `spindle-twin view RUN_DIR --web` "
              "and open http://127.0.0.1:9090 in a browser (over ssh: ssh -L 9090:127.0.0.1:9090 -L 9091:127.0.0.1:9091)",
              EXIT_BAD_INPUT)
    viewer = _rerun_viewer()
    if viewer is None:
        _fail(f"no Rerun viewer next to {sys.executable} or on PATH; open {recording} in one "
              "(pip install rerun-sdk provides `rerun`)", EXIT_BAD_INPUT)
    command = [viewer, str(recording)]
    if web:
        for taken in (port, port + 1):
            if not _port_free(taken):
                _fail(f"--port {port}: 127.0.0.1:{taken} is in use (the viewer needs --port and the next one); "
                      "choose another --port in 1024..65534", EXIT_BAD_INPUT)
        # Bound to localhost: a recording is not for the whole network.
        command += ["--web-viewer", "--bind", "127.0.0.1", "--web-viewer-port", str(port), "--port", str(port + 1)]
        click.echo(f"serving {recording} at http://127.0.0.1:{port} (Ctrl-C stops)", err=True)
    code = subprocess.call(command)
    if code not in (0, -2, 130):  # Ctrl-C ends a served viewer
        _fail(f"the Rerun viewer stopped with exit status {code}", EXIT_VIEWER)


def _port_free(port: int) -> bool:
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
        try:
            probe.bind(("127.0.0.1", port))
        except OSError:
            return False
    return True


def _rerun_viewer() -> str | None:
    """The `rerun` of this interpreter's environment (found without activating it), else PATH's."""
    import shutil

    return shutil.which("rerun", path=str(Path(sys.executable).parent)) or shutil.which("rerun")


@main.command()
@click.argument("case_name", metavar="CASE")
@click.option("-o", "--output", type=click.Path(path_type=Path), default=Path("-"), show_default=True,
              help="Where to write the MJCF XML ('-': standard output).")
@click.option("--set", "assignments", multiple=True, help=SET_HELP)
def mjcf(case_name, output, assignments) -> None:
    """Write the MuJoCo model (MJCF) of CASE.

    \b
    Example:
      spindle-twin mjcf uprm -o uprm.xml && python -m mujoco.viewer --mjcf uprm.xml
    """
    from twin.io import atomic_write_bytes
    from twin.mjcf import to_xml

    xml = to_xml(_load(case_name, assignments))
    if str(output) == "-":
        click.echo(xml, nl=False)
    else:
        atomic_write_bytes(output, xml.encode())


@main.command()
@click.argument("case_name", metavar="[CASE]", default="updt")
@click.option("--set", "assignments", multiple=True, help=SET_HELP)
def check(case_name, assignments) -> None:
    """Validate CASE and print its SI parameters, time step, natural frequencies and what
    `run` will cost (every patch's run planned, a recorded force read).

    \b
    Example:
      spindle-twin check my_spindle.toml
    """
    from twin.preflight import plan_run

    case = _load(case_name, assignments)
    plan = plan_run(case)
    s = case.spindle
    report = {
        "case": case.name,
        "process": case.process.kind,
        "dt_s": case.dt,
        "steps": case.n_steps,
        "tilt_stiffness_N_m_per_rad": s.k_tilt,
        "radial_damping_N_s_per_m": s.c_radial,
        "axial_damping_N_s_per_m": s.c_axial,
        "tilt_damping_N_m_s_per_rad": s.d_tilt,
        "natural_frequencies_Hz": s.natural_frequencies_Hz(case.process.speed_rpm),
        "run_estimate": {"steps": plan.steps, "surface_points": plan.grid_points,
                         "memory_GiB": plan.memory_bytes / 2**30, "disk_MiB": plan.disk_bytes / 2**20,
                         "time_s": plan.seconds},
        "warnings": case.plausibility_warnings(),
    }
    click.echo(json.dumps(_significant(report), indent=2))


def _significant(payload, digits: int = CHECK_DIGITS):
    """Floats to `digits` significant figures (a parameter derived in SI reads 899375, not
    899375.0000000001), numpy scalars as Python numbers."""
    from twin.io import strict_json

    payload = strict_json(payload)
    if isinstance(payload, float):
        return float(f"{payload:.{digits}g}")
    if isinstance(payload, dict):
        return {k: _significant(v, digits) for k, v in payload.items()}
    if isinstance(payload, list):
        return [_significant(v, digits) for v in payload]
    return payload


if __name__ == "__main__":
    console()
