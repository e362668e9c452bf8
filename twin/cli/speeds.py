"""Roughness against spindle speed: `sweep` and `optimize`."""

from __future__ import annotations

import json
from pathlib import Path

import click

from twin.cli.common import (MAX_SPEEDS, SET_HELP, figures, load_case_options, main, number_list, out_path,
                             parse_speeds, progress, report_done, reporting, warn)
from twin.core.errors import CaseError
from twin.core.io import OutputFolder
from twin.engines.registry import ENGINES, require_supported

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
    from twin.studies.sweeps import connect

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
@reporting
@figures
def sweep(case_name, speeds, depths_um, engine, workers, scheduler, out_dir, assignments, pile_up_feed_nm,
          pile_up_raster_nm, swelling_nm, patch_name, refine, fresh, quiet, as_json) -> None:
    """Predict roughness over spindle speeds × depths of cut: sweep.{csv,json,png}.

    A point the models cannot compute gets a row whose `error` says why; the sweep goes on.

    \b
    Example:
      spindle-twin sweep uprm --speeds 4000:4900:20 --depths-um 5,10,20 --engine exact --out runs/s
    """
    from twin.studies.prediction import MaterialOffsets
    from twin.studies.sweeps import SweepResult, run_sweep

    case = load_case_options(case_name, assignments, patch_name)
    speed_list = parse_speeds(speeds, lowest_rpm=1.0) if speeds else [case.process.speed_rpm]
    if refine:
        from twin.studies.optimization import crossing_points

        speed_list = sorted(set(speed_list) | set(crossing_points(case, min(speed_list), max(speed_list))))
    depth_list = number_list(depths_um, "--depths-um", 0, 1e4) if depths_um else [case.process.depth_um]
    offsets = MaterialOffsets(pile_up_feed_nm, pile_up_raster_nm, swelling_nm)
    require_supported(case, engine)
    out_dir = out_path(out_dir, f"{case.name}-sweep")
    client = _client(scheduler)
    try:
        with OutputFolder(out_dir) as folder, progress(len(speed_list) * len(depth_list), quiet,
                                                         unit="point") as bar:
            rows, computed = run_sweep(case, speed_list, depth_list, engine, out_dir, workers, client,
                                       on_row=lambda _: bar.update(), offsets=offsets, fresh=fresh)
            result = SweepResult(case.name, engine, case.simulation.start, rows, computed)
            folder.update(result.files())
    finally:
        if client is not None:
            client.close()
    failed = sum(1 for r in rows if r.get("error"))
    report_done(f"{len(rows)} rows ({computed} computed now" + (f", {failed} failed: see the error column"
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
@reporting
@figures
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
    from twin.model.sections import MAX_SPEED_RPM
    from twin.studies.optimization import optimize as run_optimize
    from twin.studies.optimization import optimize_speeds, sweep_points

    case = load_case_options(case_name, assignments, patch_name)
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
        lo, hi = number_list(speed_range.replace(":", ","), "--speed-range", 0, MAX_SPEED_RPM) \
            if len(bounds) == 2 else (0.0, 0.0)
    else:
        lo, hi = 0.9 * case.process.speed_rpm, min(1.1 * case.process.speed_rpm, MAX_SPEED_RPM)
    if not 1 <= lo < hi or (hi - lo) / step_rpm + 1 > MAX_SPEEDS:
        raise CaseError(f"--speed-range {lo:g}:{hi:g} --step {step_rpm:g}: need 1 <= lo < hi <= "
                        f"{MAX_SPEED_RPM:g} rpm and at most {MAX_SPEEDS} speeds")
    require_supported(case, engine)
    out_dir = out_path(out_dir, f"{case.name}-optimize")
    client = _client(scheduler)
    try:
        points = sweep_points(case, len(optimize_speeds(case, lo, hi, step_rpm, refine)), calibration)
        with OutputFolder(out_dir) as folder, progress(points, quiet, unit="point") as bar:
            result = run_optimize(case, lo, hi, step_rpm, engine, out_dir, workers, client,
                                  confirm_with_twin=not no_twin, on_row=lambda _: bar.update(), fresh=fresh,
                                  calibration=calibration, refine=refine)
            folder.update(result.files())
    finally:
        if client is not None:
            client.close()
    warn(result.result["warnings"])
    best = result.result["recommended_rpm"][0]
    robust = result.result.get("uncertainty", {}).get("robust_recommended_rpm", [{}])[0]
    shown = f"; robust {robust['speed_rpm']:g} rpm (expected St {robust['St_expected_nm']:.3f} nm)" if robust else ""
    report_done(f"recommended {best['speed_rpm']:g} rpm (St {best['St_nm']:.3f} nm){shown}; wrote {out_dir}/", out_dir,
          result.FILE, as_json)
