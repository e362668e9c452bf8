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

from surface.metrology.analysis import Analysis, Comparison, Machining, analyze, compare
from surface.metrology.measured import read_measurement
from twin.engines.registry import engine
from twin.model.case import Case
from twin.model.sections import Patch
from twin.model.signals import read_signals
from twin.model.trajectory import Trajectory
from twin.studies.benchmark import BenchResult, bench
from twin.studies.calibration import CalibrationResult, calibrate
from twin.studies.campbell_diagram import CampbellResult, campbell
from twin.studies.error_motion import ErrorMotionResult, from_signals, from_trajectory
from twin.studies.frequency_response import FRFResult, frf
from twin.studies.identification import Identification, identify
from twin.studies.job import RunResult, run_job
from twin.studies.optimization import OptimizeResult, optimize
from twin.studies.prediction import MaterialOffsets, Prediction, predict
from twin.studies.sweeps import SweepResult, sweep
from twin.studies.validation import Validation, validate

__all__ = ["Case", "Patch", "MaterialOffsets", "Machining", "run", "simulate", "cut", "validate", "campbell", "frf",
           "sweep", "optimize", "predict", "bench", "read_measurement", "analyze", "compare", "read_signals", "identify",
           "calibrate", "RunResult", "Validation", "CampbellResult", "SweepResult", "OptimizeResult", "Prediction",
           "BenchResult", "CalibrationResult", "FRFResult", "ErrorMotionResult", "error_motions", "Trajectory",
           "Analysis", "Comparison", "Identification"]


def run(case: Case, surfaces: bool = True, recording: bool = False,
        on_chunk: Callable[[int], None] | None = None) -> RunResult:
    """The run study (`spindle-twin run`): the MuJoCo twin over the case, every [surface]
    patch cut by a run of its own, roughness, report.

    Parameters
    ----------
    case : Case
        The spindle and cut (simulation.duration_s of simulated time).
    surfaces : bool
        Cut the case's patches (a line-cycle case's patches are evaluated by predict).
    recording : bool
        Also build the Rerun recording.
    on_chunk : callable, optional
        Called with the steps done, as the simulations advance (from several threads).

    Returns
    -------
    RunResult
        summary (vibration in nm/µrad, natural frequencies in Hz, roughness in nm),
        trajectory (SI), surfaces (Heightmaps, m), plots and the report.
    """
    return run_job(case, surfaces, recording, on_chunk)


def simulate(case: Case, engine_name: str = "twin") -> Trajectory:
    """One engine's trajectory of the case.

    Parameters
    ----------
    case : Case
        The spindle and cut.
    engine_name : {"twin", "exact", "thesis"}
        The MuJoCo twin, the exact linear model or the thesis's equations.

    Returns
    -------
    Trajectory
        Time (s), DOFs (m, rad) and velocities, the tool tip in the workpiece frame (m).
    """
    return engine(engine_name)(case)


def cut(case: Case, patch: Patch, engine_name: str = "twin"):
    """The surface one engine's cut leaves on a patch; the run starts where the tool first
    engages the part.

    Parameters
    ----------
    case : Case
        The spindle and cut.
    patch : Patch
        The patch (mm: its size, radius or lead-ins).
    engine_name : {"twin", "exact", "thesis"}
        The engine that cuts it.

    Returns
    -------
    Heightmap
        Heights and coordinates in m on the case's grid (surface.spacing_um).
    """
    from surface.generate import heightmap, patch_case

    run_case = patch_case(case, patch)
    return heightmap(run_case, engine(engine_name)(run_case), patch)


def error_motions(source) -> ErrorMotionResult:
    """ISO 230-7 error motions of a run or of a probe record.

    Parameters
    ----------
    source : RunResult or Signals
        A run (its trajectory) or a read probe record (twin.read_signals).

    Returns
    -------
    ErrorMotionResult
        Total, synchronous and asynchronous radial, tilt, axial and face error motions
        (nm, µrad) and the tool tip along the surface normal.
    """
    if isinstance(source, RunResult):
        return from_trajectory(source.case, source.trajectory)
    return from_signals(source, "record")


def load(directory: str | Path):
    """A saved result folder, whichever study wrote it.

    Parameters
    ----------
    directory : str or Path
        A folder a result's save() (or the CLI) wrote.

    Returns
    -------
    Result
        The result of the study that wrote it.

    Raises
    ------
    ResultFolderError
        When the folder holds no complete, readable result.
    """
    directory = Path(directory)
    for kind in (RunResult, Validation, CampbellResult, SweepResult, OptimizeResult, Prediction, BenchResult,
                 CalibrationResult, FRFResult, ErrorMotionResult, Analysis, Comparison, Identification):
        if (directory / kind.FILE).is_file():
            return kind.load(directory)
    from twin.core.errors import ResultFolderError

    raise ResultFolderError(f"{directory}: holds no spindle-twin result (summary.json, validate.json, ...)")
