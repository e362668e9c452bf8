"""The run job: simulate the case, cut every patch of its [surface] section, collect the
files and the summary. Nothing is written here; the caller puts the files in place."""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Callable

from surface.export import mesh_bytes, png_bytes, x3p_bytes
from surface.generate import heightmap
from surface.heightmap import Heightmap
from surface.metrics import roughness_nm
from twin.case import Case
from twin.io import json_bytes
from twin.preflight import RunPlan, plan_run
from twin.record import recording_bytes
from twin.report import report_files
from twin.run_report import run_blocks
from twin.simulate import simulate
from twin.summary import run_summary
from twin.trajectory import Trajectory


@dataclass(frozen=True)
class RunResult:
    case: Case
    trajectory: Trajectory
    surfaces: dict[str, Heightmap]
    summary: dict
    files: dict[str, bytes]


def surface_files(name: str, surface: Heightmap, title: str) -> dict[str, bytes]:
    return {f"surface_{name}.npz": surface.npz_payload(), f"surface_{name}.png": png_bytes(surface, title),
            f"surface_{name}.x3p": x3p_bytes(surface), f"surface_{name}.stl": mesh_bytes(surface, "stl")}


def run_job(case: Case, with_surfaces: bool = True, with_recording: bool = True,
            on_chunk: Callable[[int], None] | None = None, plan: RunPlan | None = None) -> RunResult:
    began = time.perf_counter()
    plan = plan or plan_run(case, with_surfaces)
    trajectory = simulate(case, on_chunk=on_chunk)
    surfaces, runs, files = {}, {}, {"trajectory.npz": trajectory.npz_payload()}
    for patch in case.surface.patches if with_surfaces else []:
        cut = plan.patch_cases[patch.name]
        surfaces[patch.name] = heightmap(cut, simulate(cut, on_chunk=on_chunk), patch)
        runs[patch.name] = {"tool_radius_start_mm": getattr(cut.process, "tool_radius_mm", None),
                            "duration_s": cut.simulation.duration_s}
        files.update(surface_files(patch.name, surfaces[patch.name], f"{case.name}: {patch.name}"))
    summary = run_summary(case, trajectory, time.perf_counter() - began)
    if surfaces:
        by_patch = {name: {"roughness": roughness_nm(s), "run": runs[name],
                           "grid_points": int(s.z_m.size)} for name, s in surfaces.items()}
        summary["roughness"] = next(iter(by_patch.values()))["roughness"]
        summary["surfaces"] = by_patch
    files["summary.json"] = json_bytes(summary)
    pngs = {name: files[f"surface_{name}.png"] for name in surfaces}
    files.update(report_files(f"spindle-twin run: {case.name}",
                              run_blocks(case, trajectory, surfaces, summary, pngs)))
    if with_recording:
        files["recording.rrd"] = recording_bytes(case, trajectory, surfaces)
    return RunResult(case=case, trajectory=trajectory, surfaces=surfaces, summary=summary, files=files)
