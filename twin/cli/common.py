"""The spindle-twin command.

Exit codes: 0 done; 1 validate ran and a check failed; 2 bad input (case, option or
file; nothing written); 3 the simulation left the modelled physics (non-finite state,
rotor beyond clearance); 4 an output folder could not be written (unwritable, full,
locked by another run); 5 `view`: the Rerun viewer failed; 70 an internal error (one line
here, the traceback in a log file).
"""

from __future__ import annotations

import functools
import gc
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

from twin.core.errors import CaseError, InputError, OutputError, TwinError
from twin.core.version import __version__
from twin.model.case import Case, load_case, safe_name
from twin.model.sections import MAX_SPEED_RPM

_IMPORTED = time.monotonic()


def waited_s() -> float:
    """Seconds since this process started (what the user has waited, interpreter start and
    imports included): from /proc on Linux, else since this module was imported."""
    try:
        start_ticks = float(Path("/proc/self/stat").read_text().rsplit(")", 1)[1].split()[19])
        uptime = float(Path("/proc/uptime").read_text().split()[0])
        return max(uptime - start_ticks / os.sysconf("SC_CLK_TCK"), 0.0)
    except (OSError, ValueError, IndexError):
        return time.monotonic() - _IMPORTED


EXIT_CHECK_FAILED = 1


EXIT_BAD_INPUT = InputError.exit_code


EXIT_OUTPUT = OutputError.exit_code


EXIT_VIEWER = 5


EXIT_INTERNAL = TwinError.exit_code


def fail(message: str, code: int) -> None:
    click.echo(f"spindle-twin: error: {message}", err=True)
    sys.exit(code)


def reporting(command):
    """The options every command that writes a result takes: --quiet (no progress bar, no
    closing message; warnings and errors still on stderr) and --json (the result's JSON
    file on stdout, for scripts; the message on stderr)."""
    command = click.option("--json", "as_json", is_flag=True,
                           help="Print the result's JSON to stdout; the message goes to stderr.")(command)
    return click.option("--quiet", is_flag=True, help="No progress bar and no closing message.")(command)


def figures(command):
    """--figure-format and --dpi for a command that writes figures: every figure it writes
    (and every figure of its report) goes out in that format and resolution."""
    from twin.core.rendering import DPI_RANGE, FIGURE_FORMATS, FigureStyle, figure_style

    @functools.wraps(command)
    def styled(*args, figure_format, dpi, **kwargs):
        with figure_style(figure_format, dpi):
            return command(*args, **kwargs)

    styled = click.option("--dpi", type=click.IntRange(*DPI_RANGE), default=FigureStyle.dpi, show_default=True,
                          help="Resolution of PNG figures (and of the images inside SVG/PDF ones).")(styled)
    return click.option("--figure-format", type=click.Choice(FIGURE_FORMATS), default=FigureStyle.format,
                        show_default=True, help="File format of the figures: png, or svg/pdf for a paper.")(styled)


def warn(warnings) -> None:
    """Warnings on stderr, one a line, whatever --quiet says."""
    for warning in warnings:
        click.echo(f"spindle-twin: warning: {warning}", err=True)


def report_done(message: str, out_dir: Path, main_file: str, as_json: bool) -> None:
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
        except TwinError as exc:  # each class carries its exit code (twin.core.errors)
            fail(str(exc), exc.exit_code)
        except OSError as exc:
            fail(f"{exc.filename or 'output'}: {exc.strerror or exc}", EXIT_OUTPUT)
        except MemoryError:
            fail("out of memory; coarsen surface.spacing_um or shorten the run", EXIT_BAD_INPUT)
        except Exception:  # noqa: BLE001 - the last line of defence: never a bare traceback
            try:
                where = f"the traceback is in {_crash_log()}"
            except OSError:
                where = "no log could be written"
            fail(f"internal error, please report it ({where})", EXIT_INTERNAL)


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


def load_case_options(case: str, assignments: tuple[str, ...], patch_name: str | None = None, **simulation) -> Case:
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
    from surface.generate import plan_patches

    loaded = load_case(case, overrides)
    plan_patches(loaded)  # a case the CLI accepts never fails later, at one of its patches
    warn(loaded.plausibility_warnings())
    return loaded


def out_path(out_dir: Path | None, stem: str) -> Path:
    """--out as given, or runs/<stem as a safe name>-<UTC time>."""
    if out_dir is not None:
        return Path(out_dir)
    stamp = datetime.now(timezone.utc).strftime("%Y%m%dT%H%M%S")
    return Path("runs") / f"{safe_name(stem)}-{stamp}"


def progress(total: int, quiet: bool, **options):
    from tqdm import tqdm

    return tqdm(total=total, disable=quiet, file=sys.stderr, **options)


def phase_progress(bar, phases: tuple[str, ...], then: str):
    """The on_phase of a study that reports each of its phases as it completes: the bar
    advances one phase and names the phase now running (the first one at once, `then`
    after the last)."""
    upcoming = iter([*phases[1:], then])
    bar.set_postfix_str(phases[0])

    def done(_finished: str) -> None:
        bar.update(1)
        bar.set_postfix_str(next(upcoming, then))

    return done


SET_HELP = "Override a case field: section.key=value, or section.table.key=value (repeatable)."


@click.group(cls=_Cli, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, "--version", prog_name="spindle-twin")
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


def number_list(text: str, option: str, lo: float, hi: float) -> list[float]:
    try:
        values = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        values = []
    if not values or not all(lo < v <= hi for v in values):
        raise CaseError(f"{option} {text!r}: expected a comma list of numbers, each in ({lo:g}, {hi:g}]")
    return values


MAX_SPEEDS = 10_000


def parse_speeds(text: str, lowest_rpm: float = 0.0, option: str = "--speeds") -> list[float]:
    """'start:stop:step' (stop included) or 'a,b,c', in rpm; each finite and within
    [lowest_rpm, MAX_SPEED_RPM], at most MAX_SPEEDS of them."""
    allowed = f"each speed in {lowest_rpm:g}..{MAX_SPEED_RPM:g} rpm, at most {MAX_SPEEDS} speeds"
    try:
        if ":" in text:
            start, stop, step = (float(v) for v in text.split(":"))
            if not all(math.isfinite(v) for v in (start, stop, step)) or step <= 0 or stop < start:
                raise ValueError
            count = math.floor((stop - start) / step + 1e-9) + 1
            if count > MAX_SPEEDS:
                raise CaseError(f"{option} {text!r}: {count} speeds; {allowed}")
            speeds = [start + i * step for i in range(count)]
        else:
            speeds = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise CaseError(f"{option} {text!r}: expected start:stop:step with step > 0 and stop >= start, "
                        "or a comma list, in rpm") from None
    if not speeds or len(speeds) > MAX_SPEEDS or not all(
            math.isfinite(v) and lowest_rpm <= v <= MAX_SPEED_RPM for v in speeds):
        raise CaseError(f"{option} {text!r}: {allowed}")
    return speeds
