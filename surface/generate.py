"""One entry point per patch: which run covers it, and the heightmap from a trajectory."""

from __future__ import annotations

from twin.case import Case, Patch, Turning, load_case_like
from twin.trajectory import Trajectory
from surface.heightmap import Heightmap
from surface.raster import raster_heightmap, raster_run_overrides
from surface.turning import turning_heightmap, turning_run_overrides


def patch_case(case: Case, patch: Patch) -> Case:
    """The case with the start radius (turning) and duration that sweep the patch."""
    overrides = (turning_run_overrides if isinstance(case.process, Turning) else raster_run_overrides)(case, patch)
    return load_case_like(case, overrides)


def heightmap(case: Case, trajectory: Trajectory, patch: Patch) -> Heightmap:
    generator = turning_heightmap if isinstance(case.process, Turning) else raster_heightmap
    return generator(case, trajectory, patch)
