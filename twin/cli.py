"""The spindle-twin command.

Exit codes: 0 done, 2 bad input (case, option or output folder; nothing written),
3 the simulation left the modelled physics (non-finite state, rotor beyond clearance).
"""

from __future__ import annotations

import json
import sys
import tomllib
from datetime import datetime, timezone
from pathlib import Path

import click
from tqdm import tqdm

from twin.case import Case, CaseError, load_case
from twin.io import atomic_write_bytes, check_writable, json_bytes, write_run_dir
from twin.mjcf import to_xml
from surface.heightmap import SurfaceError
from twin.job import planned_steps, run_job
from twin.simulate import SimulationError

EXIT_BAD_INPUT = 2
EXIT_SIMULATION = 3


def _fail(message: str, code: int) -> None:
    click.echo(f"spindle-twin: error: {message}", err=True)
    sys.exit(code)


def _parse_set(assignments: tuple[str, ...]) -> dict:
    """--set section.key=value (value in TOML syntax; bare words are strings)."""
    overrides: dict = {}
    for item in assignments:
        key, sep, raw = item.partition("=")
        section, dot, name = key.partition(".")
        if not sep or not dot or not name:
            raise CaseError(f"--set {item!r}: expected section.key=value, e.g. process.speed_rpm=5000")
        try:
            value = tomllib.loads(f"v = {raw}")["v"]
        except tomllib.TOMLDecodeError:
            value = raw
        overrides.setdefault(section, {})[name] = value
    return overrides


def _load(case: str, assignments: tuple[str, ...], **simulation) -> Case:
    overrides = _parse_set(assignments)
    extra = {k: v for k, v in simulation.items() if v is not None}
    if extra:
        overrides["simulation"] = {**overrides.get("simulation", {}), **extra}
    return load_case(case, overrides)


SET_HELP = "Override a case field: section.key=value (repeatable)."


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
def main() -> None:
    """Digital twin of an aerostatic-bearing UPM spindle and the surfaces it cuts.

    CASE, wherever a command takes one, is a preset (updt, uprm) or a case TOML file.

    \b
    Example:
      spindle-twin run                      # the updt preset, into runs/updt-<time>/
      spindle-twin run uprm --duration 0.2 --out runs/uprm
      spindle-twin mjcf updt -o updt.xml
    """


@main.command()
@click.argument("case", default="updt")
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
@click.option("--quiet", is_flag=True, help="No progress bar.")
@click.option("--json", "as_json", is_flag=True, help="Print summary.json to stdout.")
def run(case, out_dir, duration_s, dt_s, start, method, assignments, no_surface, no_rrd, quiet,
        as_json) -> None:
    """Simulate CASE; write trajectory.npz, summary.json, report.{html,md}, recording.rrd
    and, for every patch of the case's [surface] section, surface_<patch>.{npz,png,x3p,stl}
    (each patch is cut by a run of its own, started where the tool must enter the patch).

    \b
    Example:
      spindle-twin run updt --duration 0.1 --set process.speed_rpm=5000 --out runs/u5000
    """
    try:
        spec = _load(case, assignments, duration_s=duration_s, dt_s=dt_s, start=start, method=method)
    except CaseError as exc:
        _fail(str(exc), EXIT_BAD_INPUT)
    out_dir = _prepare_out(out_dir, spec.name)
    with_surfaces = not no_surface
    with tqdm(total=planned_steps(spec, with_surfaces), unit="step", disable=quiet, desc=spec.name,
              file=sys.stderr) as bar:
        try:
            result = run_job(spec, with_surfaces, not no_rrd, on_chunk=bar.update)
        except (CaseError, SurfaceError) as exc:
            _fail(str(exc), EXIT_BAD_INPUT)
        except SimulationError as exc:
            _fail(str(exc), EXIT_SIMULATION)
    write_run_dir(out_dir, result.files)
    if as_json:
        click.echo(json.dumps(result.summary, indent=2, sort_keys=True))
    elif not quiet:
        click.echo(f"wrote {out_dir}/ ({', '.join(sorted(result.files))}) in "
                   f"{result.summary['wall_time_s']:.1f} s")


def _prepare_out(out_dir: Path | None, default_name: str) -> Path:
    stamp = datetime.now(timezone.utc).strftime("%Y%m%dT%H%M%S")
    out_dir = out_dir or Path("runs") / f"{default_name}-{stamp}"
    try:
        check_writable(out_dir)
    except OSError as exc:
        _fail(f"--out {str(out_dir)!r}: cannot write there ({exc.strerror or exc})", EXIT_BAD_INPUT)
    return out_dir


@main.command()
@click.argument("case", default="updt")
@click.option("--out", "out_dir", type=click.Path(path_type=Path), default=None,
              help="Output folder (default runs/<case>-validate-<UTC time>).")
@click.option("--set", "assignments", multiple=True, help=SET_HELP)
def validate(case, out_dir, assignments) -> None:
    """Run twin, exact and thesis models on CASE; write validate.json and report.{md,html}.

    Exit code 0 only if every twin-vs-exact check passes (1 otherwise).

    \b
    Example:
      spindle-twin validate uprm --out runs/uprm-validate
    """
    # Subcommands import their machinery when used, so `--help` and `run` stay quick.
    from twin.report import report_files
    from twin.validate import report_blocks, validate as run_validation

    try:
        spec = _load(case, assignments)
    except CaseError as exc:
        _fail(str(exc), EXIT_BAD_INPUT)
    out_dir = _prepare_out(out_dir, f"{spec.name}-validate")
    try:
        result = run_validation(spec)
    except SimulationError as exc:
        _fail(str(exc), EXIT_SIMULATION)
    files = report_files(f"spindle-twin validation: {spec.name}", report_blocks(result))
    files["validate.json"] = json_bytes(result.as_dict())
    write_run_dir(out_dir, files)
    failed = [c.name for c in result.checks if not c.passed]
    click.echo(f"{'PASSED' if result.passed else 'FAILED'}: {len(result.checks) - len(failed)} of "
               f"{len(result.checks)} twin-vs-exact checks; wrote {out_dir}/"
               + (f"\nfailed: {', '.join(failed)}" if failed else ""))
    sys.exit(0 if result.passed else 1)


@main.command()
@click.argument("case", default="updt")
@click.option("--speeds", default="0:8000:500", show_default=True, help="rpm: start:stop:step or a,b,c.")
@click.option("--out", "out_dir", type=click.Path(path_type=Path), default=None,
              help="Output folder (default runs/<case>-campbell-<UTC time>).")
@click.option("--set", "assignments", multiple=True, help=SET_HELP)
def campbell(case, speeds, out_dir, assignments) -> None:
    """Campbell diagram of CASE: twin (identified), exact and thesis frequencies vs speed.

    \b
    Example:
      spindle-twin campbell updt --speeds 0:8000:500 --out runs/campbell
    """
    import csv
    import io

    from twin.campbell import campbell_rows, parse_speeds, table_points
    from twin.plots import campbell as campbell_png

    try:
        spec = _load(case, assignments)
        rows = campbell_rows(spec, parse_speeds(speeds))
    except CaseError as exc:
        _fail(str(exc), EXIT_BAD_INPUT)
    out_dir = _prepare_out(out_dir, f"{spec.name}-campbell")
    table = io.StringIO()
    writer = csv.DictWriter(table, fieldnames=list(rows[0]), lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    png = campbell_png(rows, table_points(), f"Campbell diagram, {spec.name} (inertial frame)")
    write_run_dir(out_dir, {"campbell.json": json_bytes(rows), "campbell.csv": table.getvalue().encode(),
                            "campbell.png": png})
    click.echo(f"wrote {out_dir}/ (campbell.json, campbell.csv, campbell.png)")


def _number_list(text: str, option: str) -> list[float]:
    try:
        return [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise CaseError(f"{option} {text!r}: expected a comma list of numbers") from None


ENGINE_OPTION = click.option("--engine", type=click.Choice(["exact", "twin", "thesis"]), default="exact",
                             show_default=True, help="Vibration model behind the prediction.")
WORKERS_OPTION = click.option("--workers", type=int, default=1, show_default=True,
                              help="Local worker processes.")
SCHEDULER_OPTION = click.option("--scheduler", default=None,
                                help="Dask distributed scheduler address (tcp://host:8786) to run on.")


@main.command()
@click.argument("case", default="updt")
@click.option("--speeds", default=None, help="rpm: start:stop:step or a,b,c (default: the case speed).")
@click.option("--depths-um", default=None, help="Depths of cut, µm, comma list (default: the case depth).")
@ENGINE_OPTION
@WORKERS_OPTION
@SCHEDULER_OPTION
@click.option("--out", "out_dir", type=click.Path(path_type=Path), default=None,
              help="Output folder; rerunning into it resumes (default runs/<case>-sweep-<UTC time>).")
@click.option("--set", "assignments", multiple=True, help=SET_HELP)
@click.option("--pile-up-feed-nm", type=float, default=0.0, help="Thesis 'modified' prediction: 1–2 nm.")
@click.option("--pile-up-raster-nm", type=float, default=0.0, help="Thesis 'modified' prediction: 12–15 nm.")
@click.option("--swelling-nm", type=float, default=0.0, help="Thesis 'modified' prediction: ~20 nm.")
@click.option("--quiet", is_flag=True, help="No progress bar.")
def sweep(case, speeds, depths_um, engine, workers, scheduler, out_dir, assignments, pile_up_feed_nm,
          pile_up_raster_nm, swelling_nm, quiet) -> None:
    """Predict roughness over spindle speeds × depths of cut: sweep.{csv,json,png}.

    \b
    Example:
      spindle-twin sweep uprm --speeds 4000:4900:20 --depths-um 5,10,20 --engine exact --out runs/s
    """
    from twin.campbell import parse_speeds
    from twin.predict import MaterialOffsets
    from twin.sweep import run_sweep, sweep_plot, table_files

    try:
        spec = _load(case, assignments)
        speed_list = parse_speeds(speeds) if speeds else [spec.process.speed_rpm]
        depth_list = _number_list(depths_um, "--depths-um") if depths_um else [spec.process.depth_um]
    except CaseError as exc:
        _fail(str(exc), EXIT_BAD_INPUT)
    out_dir = _prepare_out(out_dir, f"{spec.name}-sweep")
    with tqdm(total=len(speed_list) * len(depth_list), unit="point", disable=quiet, file=sys.stderr) as bar:
        try:
            offsets = MaterialOffsets(pile_up_feed_nm, pile_up_raster_nm, swelling_nm)
            rows, computed = run_sweep(spec, speed_list, depth_list, engine, out_dir, workers, scheduler,
                                       on_row=lambda _: bar.update(), offsets=offsets)
        except (CaseError, SurfaceError) as exc:
            _fail(str(exc), EXIT_BAD_INPUT)
    files = table_files(rows, "sweep")
    files["sweep.png"] = sweep_plot(rows, f"{spec.name}: predicted roughness ({engine}, {spec.simulation.start})")
    write_run_dir(out_dir, files)
    click.echo(f"{len(rows)} rows ({computed} computed now); wrote {out_dir}/")


@main.command()
@click.argument("case", default="uprm")
@click.option("--speed-range", default=None, help="rpm lo:hi (default ±10 % of the case speed).")
@click.option("--step", "step_rpm", type=float, default=20.0, show_default=True, help="Sweep step, rpm.")
@ENGINE_OPTION
@WORKERS_OPTION
@SCHEDULER_OPTION
@click.option("--no-twin", is_flag=True, help="Skip the twin's confirmation at the best and worst speeds.")
@click.option("--out", "out_dir", type=click.Path(path_type=Path), default=None,
              help="Output folder (default runs/<case>-optimize-<UTC time>).")
@click.option("--set", "assignments", multiple=True, help=SET_HELP)
@click.option("--quiet", is_flag=True, help="No progress bar.")
def optimize(case, speed_range, step_rpm, engine, workers, scheduler, no_twin, out_dir, assignments, quiet) -> None:
    """Recommend spindle speeds (lowest predicted St), bands to avoid, strategies: optimize.json.

    \b
    Example:
      spindle-twin optimize uprm --speed-range 4000:4900 --out runs/opt
    """
    from twin.optimize import optimize as run_optimize
    from twin.sweep import sweep_plot

    try:
        spec = _load(case, assignments)
        if speed_range:
            lo, hi = _number_list(speed_range.replace(":", ","), "--speed-range")
        else:
            lo, hi = 0.9 * spec.process.speed_rpm, 1.1 * spec.process.speed_rpm
        if not 0 < lo < hi or step_rpm <= 0:
            raise CaseError(f"--speed-range {lo:g}:{hi:g} --step {step_rpm:g}: need 0 < lo < hi and step > 0")
    except (CaseError, ValueError) as exc:
        _fail(str(exc), EXIT_BAD_INPUT)
    out_dir = _prepare_out(out_dir, f"{spec.name}-optimize")
    with tqdm(total=int((hi - lo) / step_rpm) + 1, unit="point", disable=quiet, file=sys.stderr) as bar:
        try:
            result, rows = run_optimize(spec, lo, hi, step_rpm, engine, out_dir, workers, scheduler,
                                        confirm_with_twin=not no_twin, on_row=lambda _: bar.update())
        except (CaseError, SurfaceError) as exc:
            _fail(str(exc), EXIT_BAD_INPUT)
        except SimulationError as exc:
            _fail(str(exc), EXIT_SIMULATION)
    write_run_dir(out_dir, {"optimize.json": json_bytes(result),
                            "optimize.png": sweep_plot(rows, f"{spec.name}: speed optimization ({engine})")})
    best = result["recommended_rpm"][0]
    click.echo(f"recommended {best['speed_rpm']:g} rpm (St {best['St_nm']:.3f} nm); wrote {out_dir}/")


@main.command()
@click.option("--quick", is_flag=True, help="Shorter runs: under a minute.")
@click.option("--out", "out_dir", type=click.Path(path_type=Path), default=None,
              help="Output folder (default runs/bench-<UTC time>).")
def bench(quick, out_dir) -> None:
    """Benchmark twin, exact and an RK45 baseline side by side: bench.json and a table.

    \b
    Example:
      spindle-twin bench --quick --out runs/bench
    """
    from twin.bench import run_bench, table

    out_dir = _prepare_out(out_dir, "bench")
    result = run_bench(quick)
    write_run_dir(out_dir, {"bench.json": json_bytes(result)})
    click.echo(table(result))
    click.echo(f"wrote {out_dir}/bench.json")


@main.command()
@click.argument("run_dir", type=click.Path(path_type=Path))
def view(run_dir) -> None:
    """Open RUN_DIR/recording.rrd in the Rerun viewer.

    \b
    Example:
      spindle-twin view runs/updt-20261214T120000
    """
    import shutil
    import subprocess

    recording = Path(run_dir) / "recording.rrd"
    if not recording.is_file():
        _fail(f"RUN_DIR {str(run_dir)!r}: no recording.rrd there (was the run made with --no-rrd?)",
              EXIT_BAD_INPUT)
    viewer = shutil.which("rerun")
    if viewer is None:
        _fail(f"no Rerun viewer on PATH; open {recording} in one (pip install rerun-sdk provides `rerun`)",
              EXIT_BAD_INPUT)
    sys.exit(subprocess.call([viewer, str(recording)]))


@main.command()
@click.argument("case")
@click.option("-o", "--output", type=click.Path(path_type=Path), required=True,
              help="Where to write the MJCF XML.")
@click.option("--set", "assignments", multiple=True, help=SET_HELP)
def mjcf(case, output, assignments) -> None:
    """Write the MuJoCo model (MJCF) of CASE.

    \b
    Example:
      spindle-twin mjcf uprm -o uprm.xml && python -m mujoco.viewer --mjcf uprm.xml
    """
    try:
        xml = to_xml(_load(case, assignments))
    except CaseError as exc:
        _fail(str(exc), EXIT_BAD_INPUT)
    try:
        atomic_write_bytes(output, xml.encode())
    except OSError as exc:
        _fail(f"-o {str(output)!r}: cannot write there ({exc.strerror or exc})", EXIT_BAD_INPUT)


@main.command()
@click.argument("case", default="updt")
@click.option("--set", "assignments", multiple=True, help=SET_HELP)
def check(case, assignments) -> None:
    """Validate CASE and print its SI parameters, time step and natural frequencies.

    \b
    Example:
      spindle-twin check my_spindle.toml
    """
    try:
        spec = _load(case, assignments)
    except CaseError as exc:
        _fail(str(exc), EXIT_BAD_INPUT)
    s = spec.spindle
    report = {
        "case": spec.name,
        "process": spec.process.kind,
        "dt_s": spec.dt,
        "steps": spec.n_steps,
        "tilt_stiffness_N_m_per_rad": s.k_tilt,
        "radial_damping_N_s_per_m": s.c_radial,
        "axial_damping_N_s_per_m": s.c_axial,
        "tilt_damping_N_m_s_per_rad": s.d_tilt,
        "natural_frequencies_Hz": s.natural_frequencies_Hz(spec.process.speed_rpm),
    }
    click.echo(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
