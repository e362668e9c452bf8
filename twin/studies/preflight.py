"""Before the long work: every run a command will make, what it will cost, and whether
the machine and the inputs allow it. A run that cannot finish is refused here, in seconds,
with the field to change, instead of failing (or filling the disk) minutes later.
"""

from __future__ import annotations

import math
import shutil
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from surface.generate import patch_case
from twin.core.errors import CaseError, OutputError
from twin.core.units import to_si
from twin.model.case import Case
from twin.model.forces import recorded_force
from twin.model.line_cycle import line_plan

# Measured on the 2-core reference machine (scripts/bench.py), rounded up: the estimate
# is for refusing hopeless runs, not for timing.
SECONDS_PER_STEP = 15e-6
SECONDS_PER_GRID_POINT = 1.5e-6
# Per stored sample: 17 trajectory floats plus the engine's working copies (MuJoCo
# qpos/qvel, the step wrench and controls): ~60 floats.
BYTES_PER_STEP = 480
# Per grid point: heights, the envelope's chunked temporaries, the STL mesh (two faces,
# normals, trimesh's caches), the PNG and x3p buffers.
BYTES_PER_GRID_POINT = 400
DISK_BYTES_PER_SAMPLE = 17 * 8
DISK_BYTES_PER_GRID_POINT = 8 + 8 + 100
DEFAULT_MAX_MEMORY_GB = 4.0


@dataclass(frozen=True)
class RunPlan:
    case: Case
    patch_cases: dict  # patch name -> the case of the run that cuts it
    steps: int
    grid_points: int
    memory_bytes: int
    disk_bytes: int
    seconds: float

    def describe(self) -> str:
        return (f"{self.steps:,} steps, {self.grid_points:,} surface points: about "
                f"{self.seconds:.0f} s, {self.memory_bytes / 2**30:.2f} GiB of memory and "
                f"{self.disk_bytes / 2**20:.0f} MiB on disk")


def _grid_points(case: Case) -> int:
    spacing = to_si(case.surface.spacing_um, "um")
    return sum((math.floor(to_si(p.feed_mm, "mm") / spacing) + 1) * (math.floor(to_si(p.cross_mm, "mm") / spacing) + 1)
               for p in case.surface.patches)


def cuts_patches(case: Case) -> bool:
    """Whether `run` cuts the case's patches: not with a line cycle, whose patches lie
    minutes into the cut (predict, sweep and optimize evaluate them by the pulse map)."""
    return line_plan(case) is None


def plan_run(case: Case, with_surfaces: bool = True) -> RunPlan:
    """The runs of `spindle-twin run` and their cost; CaseError for any that is invalid."""
    with_surfaces = with_surfaces and cuts_patches(case)
    patches = {p.name: patch_case(case, p) for p in case.surface.patches} if with_surfaces else {}
    for run in (case, *patches.values()):
        if run.forces.model == "recorded":
            # Reads and range-checks the record for this run's duration now.
            recorded_force(run, np.array([0.0, (run.n_steps + 1) * run.dt]))
    steps = case.n_steps + sum(c.n_steps for c in patches.values())
    samples = case.n_steps // case.simulation.output_every + sum(
        c.n_steps // c.simulation.output_every for c in patches.values())
    points = _grid_points(case) if with_surfaces else 0
    return RunPlan(case=case, patch_cases=patches, steps=steps, grid_points=points,
                   memory_bytes=int(max(c.n_steps for c in (case, *patches.values())) * BYTES_PER_STEP
                                    + points * BYTES_PER_GRID_POINT),
                   disk_bytes=int(samples * DISK_BYTES_PER_SAMPLE + points * DISK_BYTES_PER_GRID_POINT),
                   seconds=steps * SECONDS_PER_STEP + points * SECONDS_PER_GRID_POINT)


def check_budget(plan: RunPlan, out_dir: Path, max_memory_gb: float = DEFAULT_MAX_MEMORY_GB) -> None:
    """Refuse a run that would need more memory than allowed, or more disk than is free."""
    if plan.memory_bytes > max_memory_gb * 2**30:
        raise CaseError(f"this run needs {plan.describe()}, over the --max-memory-gb limit of "
                        f"{max_memory_gb:g} GiB; coarsen surface.spacing_um, shrink the patches or the "
                        "duration, or raise --max-memory-gb")
    probe = Path(out_dir)
    while not probe.exists() and probe != probe.parent:
        probe = probe.parent
    free = shutil.disk_usage(probe).free
    if plan.disk_bytes > free:
        raise OutputError(f"{out_dir}: this run writes about {plan.disk_bytes / 2**20:.0f} MiB, "
                          f"{free / 2**20:.0f} MiB are free there")
