"""The run job: simulate the case, cut every patch of its [surface] section, collect the
files and the summary into a RunResult. Nothing is written here; `RunResult.save(dir)`
(or the CLI) puts the files in place."""

from __future__ import annotations

import contextlib
import json
import os
import time
import zipfile
from concurrent.futures import ThreadPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from surface.generate import heightmap
from surface.metrology.heightmap import Heightmap
from twin.core.errors import CaseError, ResultFolderError
from twin.core.io import json_bytes, npz_bytes
from twin.core.results import Result, rows_dataframe
from twin.engines.mujoco_twin import simulate
from twin.model.case import Case, parse_case
from twin.model.trajectory import Trajectory
from twin.studies.preflight import RunPlan, plan_run

# The figures, the report and the surface files load inside run_job once the cuts have
# started (matplotlib and SciPy take most of a second to import, which the cuts' GIL-free
# rollouts use on the other core), and in the plot methods on use.


@dataclass(frozen=True, eq=False)
class RunResult(Result):
    """A run: its case, trajectory, surfaces (name -> Heightmap), summary (summary.json)
    and every output file (name -> bytes), as `spindle-twin run` writes them."""

    FILE = "summary.json"
    case: Case
    trajectory: Trajectory
    surfaces: dict[str, Heightmap]
    summary: dict
    outputs: dict[str, bytes]

    def to_dict(self) -> dict:
        return self.summary

    def files(self) -> dict[str, bytes]:
        return self.outputs

    @classmethod
    def load(cls, directory) -> "RunResult":
        """The run a folder holds; SurfaceError (exit 2) naming the file for a damaged one."""
        directory = Path(directory)
        summary = read_summary(directory)
        surfaces = {name: Heightmap.load(directory / f"surface_{name}.npz") for name in summary.get("surfaces", {})}
        outputs = {p.name: p.read_bytes() for p in sorted(directory.iterdir()) if p.is_file()}
        try:
            case = parse_case(summary["case"])
        except (KeyError, TypeError, CaseError) as exc:
            raise ResultFolderError(f"{directory / cls.FILE}: its case cannot be read ({type(exc).__name__})") from None
        try:
            trajectory = Trajectory.load(directory / "trajectory.npz")
        except (OSError, ValueError, KeyError, TypeError, EOFError, zipfile.BadZipFile) as exc:
            raise ResultFolderError(f"{directory / 'trajectory.npz'}: missing or damaged ({type(exc).__name__})") from None
        return cls(case=case, trajectory=trajectory, surfaces=surfaces, summary=summary, outputs=outputs)

    def to_dataframe(self, length_unit: str = "nm", angle_unit: str = "urad"):
        """The five DOFs over time, in the chosen units."""
        return self.trajectory.to_dataframe(length_unit, angle_unit)

    def roughness_dataframe(self):
        """One row per patch: its roughness parameters (nm)."""
        return rows_dataframe([{"patch": name, **entry["roughness"]}
                               for name, entry in self.summary.get("surfaces", {}).items()])

    def plot_time_histories(self):
        from twin.outputs import plots

        return plots.time_histories({"twin": self.trajectory}, self.case.name)

    def plot_spectra(self):
        from twin.outputs import plots
        from twin.outputs.run_report import characteristic_marks

        return plots.spectra({"twin": self.trajectory}, characteristic_marks(self.case), self.case.name)

    def plot_orbits(self):
        from twin.outputs import plots

        return plots.orbits({"twin": self.trajectory}, self.case.name)

    def plot_surface(self, name: str):
        from surface.metrology.export import surface_figure

        return surface_figure(self.surfaces[name], f"{self.case.name}: {name}")

    def headline(self):
        rows = [("case", self.case.name), ("speed (rpm)", self.summary["speed_rpm"]),
                ("simulated (s)", self.summary["duration_s"])]
        for name, entry in self.summary.get("surfaces", {}).items():
            r = entry["roughness"]
            rows.append((f"{name}: Ra / Sa / St (nm)", f"{r['Ra_nm']:.4g} / {r['Sa_nm']:.4g} / {r['St_nm']:.4g}"))
        return rows


def read_summary(directory: Path) -> dict:
    """A run folder's summary.json; SurfaceError (exit 2) where it is missing or damaged."""
    path = Path(directory) / RunResult.FILE
    try:
        summary = json.loads(path.read_text())
    except FileNotFoundError:
        raise ResultFolderError(f"{directory}: not a run folder (no {RunResult.FILE})") from None
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise ResultFolderError(f"{path}: damaged ({type(exc).__name__}); run the case again") from None
    if not isinstance(summary, dict):
        raise ResultFolderError(f"{path}: damaged (not a JSON object); run the case again")
    return summary



def surface_data_files(name: str, surface: Heightmap, title: str,
                       exaggeration: float | None = None) -> tuple[dict[str, bytes], float]:
    """A patch's files but its image (matplotlib, which wants one thread), and the STL's
    vertical exaggeration."""
    from surface.metrology.export import stl_bytes, x3p_bytes

    stl, factor = stl_bytes(surface, exaggeration)
    return {f"surface_{name}.npz": surface.npz_payload(), f"surface_{name}.x3p": x3p_bytes(surface, title),
            f"surface_{name}.stl": stl}, factor


def _patch_run(cut: Case) -> dict:
    """What summary.json says of a patch's own run."""
    return {"tool_radius_start_mm": getattr(cut.process, "tool_radius_mm", None),
            "duration_s": cut.simulation.duration_s}


@contextlib.contextmanager
def _cancelled_on_error(pool: ThreadPoolExecutor):
    """A failed run (or Ctrl-C) drops the cuts not yet started instead of waiting for them."""
    try:
        yield
    except BaseException:
        pool.shutdown(wait=False, cancel_futures=True)
        raise


def run_job(case: Case, with_surfaces: bool = True, with_recording: bool = True,
            on_chunk: Callable[[int], None] | None = None, plan: RunPlan | None = None,
            on_phase: Callable[[str], None] | None = None, compress: bool = False,
            run_name: str | None = None) -> RunResult:
    """on_chunk(steps) as the simulations advance (from several threads); on_phase(name) as
    each phase starts (the simulations, each patch's files, the report, the recording), for
    progress; compress: trajectory.npz deflated; run_name: the recording's id (the output
    folder's name; default the case's)."""
    began = time.perf_counter()
    phase = on_phase or (lambda name: None)
    plan = plan or plan_run(case, with_surfaces)
    patches = [p for p in case.surface.patches if p.name in plan.patch_cases]

    def cut(patch):
        run = simulate(plan.patch_cases[patch.name], on_chunk=on_chunk)
        surface = heightmap(plan.patch_cases[patch.name], run, patch)
        return surface, *surface_data_files(patch.name, surface, f"{case.name}: {patch.name}",
                                            case.surface.stl_vertical_exaggeration)

    # The case and each patch's cut are independent runs: the cuts run on the other cores
    # (MuJoCo's rollout, the heightmaps' numpy and the archives' zlib release the GIL; each
    # result is the same whichever finishes first) while this thread simulates the case and
    # draws the figures, each surface's as soon as its cut is done (each figure on its own canvas).
    phase("simulating the case and cutting the patches" if patches else "simulating the case")
    with ThreadPoolExecutor(max(1, min(os.cpu_count() or 1, len(patches)))) as pool, _cancelled_on_error(pool):
        cuts = {patch.name: pool.submit(cut, patch) for patch in patches}
        simulation_began = time.perf_counter()
        trajectory = simulate(case, on_chunk=on_chunk)
        simulation_s = time.perf_counter() - simulation_began
        from surface.metrology.export import surface_figure
        from surface.metrology.metrics import roughness_nm
        from twin.core.markup import figure_block, report_files
        from twin.outputs.run_report import form_blocks, motion_figures, run_blocks
        from twin.outputs.summary import run_summary

        phase("figures")
        motion = motion_figures(case, trajectory)
        if with_recording:
            # Rerun and the meshes load only for a recording, here while the cuts still run.
            from twin.outputs.recording import recording_bytes
        # Each surface's image is drawn as its cut finishes; the files go in patch order.
        images = {}
        names = {future: name for name, future in cuts.items()}
        for future in as_completed(names):
            name = names[future]
            phase(f"surface {name}")
            images[name] = figure_block(f"surface_{name}", f"surface {name} (levelled, nm)",
                                        surface_figure(future.result()[0], f"{case.name}: {name}"))
        surfaces, exaggeration, files = {}, {}, {"trajectory.npz": trajectory.npz_payload(compress)}
        for patch in patches:
            surfaces[patch.name], data_files, exaggeration[patch.name] = cuts[patch.name].result()
            files.update(data_files)
        recording = pool.submit(recording_bytes, case, trajectory, surfaces, run_name) if with_recording else None
        form, form_figures = None, []
        if case.part is not None:
            from twin.outputs.plots import form_map, zernike_bars
            from twin.studies.lens_form import part_form

            phase("cutting the part")
            lens = part_form(case, trajectory, next(iter(surfaces.values()), None))
            form = lens.summary()
            form_figures = [figure_block("form_map", "Form error map (surface − design, aligned)",
                                         form_map(lens.x, lens.y, lens.deviation, f"{case.name}: form error")),
                            figure_block("zernike", "Zernike terms of the form error (ANSI, nm RMS)",
                                         zernike_bars(lens.form.zernike, f"{case.name}: Zernike terms",
                                                      lens.form.removed_terms))]
        summary = run_summary(case, trajectory, time.perf_counter() - began, simulation_s)
        if surfaces:
            by_patch = {name: {"roughness": roughness_nm(s), "run": _patch_run(plan.patch_cases[name]),
                               "grid_points": int(s.z_m.size),
                               "stl": {"unit": "mm", "vertical_exaggeration": exaggeration[name]}}
                        for name, s in surfaces.items()}
            summary["roughness"] = next(iter(by_patch.values()))["roughness"]
            summary["surfaces"] = by_patch
        if form is not None:
            summary["form"] = form
            files["form_map.npz"] = npz_bytes({"x_m": lens.x, "y_m": lens.y, "deviation_m": lens.deviation})
        files["summary.json"] = json_bytes(summary)
        phase("report")
        files.update(report_files(f"spindle-twin run: {case.name}", run_blocks(case, summary, surfaces, images, motion,
                                                                             form_blocks(case, form, form_figures) if form else None)))
        if recording is not None:
            phase("recording")
            files["recording.rrd"] = recording.result()
    return RunResult(case=case, trajectory=trajectory, surfaces=surfaces, summary=summary, outputs=files)
