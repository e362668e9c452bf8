"""One entry point per patch: which run covers it, and the heightmap from a trajectory."""

from __future__ import annotations

from twin.case import Case, Patch, Turning, load_case_like
from twin.errors import CaseError
from twin.trajectory import Trajectory
from surface.heightmap import Heightmap
from surface.raster import raster_heightmap, raster_run_overrides
from surface.turning import turning_heightmap, turning_run_overrides


def patch_case(case: Case, patch: Patch) -> Case:
    """The case with the start radius (turning) and duration that sweep the patch."""
    turning = isinstance(case.process, Turning)
    overrides = (turning_run_overrides if turning else raster_run_overrides)(case, patch)
    try:
        return load_case_like(case, overrides, plan_patches=False)
    except CaseError as exc:
        duration = overrides["simulation"]["duration_s"]
        raise CaseError(f"surface.patches[{patch.name}]: the run that cuts this patch ({duration:.4g} s at "
                        f"{case.process.speed_rpm:g} rpm) is not a valid case: {exc}. Make the patch "
                        "smaller or the feed coarser") from None


def heightmap(case: Case, trajectory: Trajectory, patch: Patch) -> Heightmap:
    generator = turning_heightmap if isinstance(case.process, Turning) else raster_heightmap
    return generator(case, trajectory, patch)
