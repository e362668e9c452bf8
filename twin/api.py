"""The Python API: one entry per study, each returning a frozen result object.

    import twin
    case = twin.Case.preset("updt").with_(process__speed_rpm=4000)
    run = twin.run(case)                      # RunResult: .summary, .trajectory, .surfaces
    run.to_dataframe()                        # DOFs in nm / µrad over time (pandas)
    run.surfaces["r3mm"].to_topography()      # SurfaceTopography, for its analyses
    run.plot_orbits()                         # a matplotlib Figure
    run.save("runs/u4000")                    # what `spindle-twin run` writes

Every result has to_dict(), save(dir) / load(dir), plot_*() (Figures) and, where it is a
table or a time series, to_dataframe(); the CLI writes exactly what save() writes.
"""

from __future__ import annotations

from pathlib import Path
from typing import Callable

from surface.analysis import Machining, analyze, compare
from surface.measured import read_measurement
from twin.benchmark import BenchResult, bench
from twin.calibration import CalibrationResult, calibration as calibrate
from twin.campbell_diagram import CampbellResult, campbell
from twin.case import Case, Patch
from twin.engines import engine
from twin.error_motion import ErrorMotionResult, from_signals, from_trajectory
from twin.frequency_response import FRFResult, frf
from twin.io import strict_json
from twin.identification import identify as identify_records
from twin.job import RunResult, run_job
from twin.optimization import OptimizeResult, optimize
from twin.prediction import MaterialOffsets, Prediction, predict
from twin.signals import read_signals
from twin.sweeps import SweepResult, sweep
from twin.trajectory import Trajectory
from twin.validation import Validation, validate

__all__ = ["Case", "Patch", "MaterialOffsets", "Machining", "run", "simulate", "cut", "validate", "campbell", "frf",
           "sweep", "optimize", "predict", "bench", "read_measurement", "analyze", "compare", "read_signals", "identify",
           "calibrate", "RunResult", "Validation", "CampbellResult", "SweepResult", "OptimizeResult", "Prediction",
           "BenchResult", "CalibrationResult", "FRFResult", "ErrorMotionResult", "error_motions", "Trajectory"]


def run(case: Case, surfaces: bool = True, recording: bool = False,
        on_chunk: Callable[[int], None] | None = None) -> RunResult:
    """The run study (`spindle-twin run`): the twin over the case, every [surface] patch
    cut by a run of its own, roughness, report; the Rerun recording when asked for."""
    return run_job(case, surfaces, recording, on_chunk)


def simulate(case: Case, engine_name: str = "twin") -> Trajectory:
    """One engine's Trajectory of the case ("twin", "exact" or "thesis")."""
    return engine(engine_name)(case)


def cut(case: Case, patch: Patch, engine_name: str = "twin"):
    """The Heightmap one engine's cut leaves on a patch (the run starts where the tool
    first engages the part)."""
    from surface.generate import heightmap, patch_case

    run_case = patch_case(case, patch)
    return heightmap(run_case, engine(engine_name)(run_case), patch)


def identify(records, case: Case) -> dict:
    """What `spindle-twin identify` writes to identify.json, as plain Python (floats, None
    for what could not be identified), from read records (twin.read_signals) and the case."""
    return strict_json(identify_records(records, case))


def error_motions(source) -> ErrorMotionResult:
    """ISO 230-7 error motions (`spindle-twin error-motion`) of a RunResult or a read
    probe record (twin.read_signals)."""
    if isinstance(source, RunResult):
        return from_trajectory(source.case, source.trajectory)
    return from_signals(source, "record")


def load(directory: str | Path):
    """A saved result folder, whichever study wrote it."""
    directory = Path(directory)
    for kind in (RunResult, Validation, CampbellResult, SweepResult, OptimizeResult, Prediction, BenchResult,
                 CalibrationResult, FRFResult, ErrorMotionResult):
        if (directory / kind.FILE).is_file():
            return kind.load(directory)
    from twin.errors import SurfaceError

    raise SurfaceError(f"{directory}: holds no spindle-twin result (summary.json, validate.json, ...)")
