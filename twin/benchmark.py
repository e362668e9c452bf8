"""Benchmarks, measured side by side in one run (machines are noisy: compare ratios).

twin (MuJoCo RK4, step loop and mujoco.rollout on 1 and 2 threads), exact (modal), and
the baseline a user would reach for, scipy's solve_ivp RK45 (the thesis's ode45,
Dormand–Prince) on the same linear equations, with the step-held forces integrated
segment by segment so that no step straddles a force jump. Errors are the largest
|q − q_exact| over each DOF's peak-to-peak, against the exact solution of the same input.
"""

from __future__ import annotations

import resource
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
from mujoco import rollout
from scipy.integrate import solve_ivp

from surface.generate import heightmap, patch_case
from twin.analytic.exact import exact_rotor, simulate_exact, unbalance, wrench_to_dof
from twin.case import Case, Patch, load_case, load_case_like
from twin.forces import StepForces, step_forces
from twin.mjcf import build_twin
from twin.prediction import contact_states
from twin.process import owner
from twin.results import Result
from twin.simulation import (ROLLOUT_CONTROL, full_state, initial_state, motor_command, rollout_control,
                           simulate)


def _timed(fn, *args, repeat: int = 1, **kwargs):
    best, result = float("inf"), None
    for _ in range(repeat):
        began = time.perf_counter()
        result = fn(*args, **kwargs)
        best = min(best, time.perf_counter() - began)
    return best, result


def max_rel_error(dofs: np.ndarray, reference: np.ndarray) -> float:
    scale = np.ptp(reference, axis=0)
    return float((np.abs(dofs - reference).max(axis=0) / scale).max())


def bench_forces(case: Case) -> StepForces:
    """The case's forces; for turning held at the start radius, so the baseline integrates
    one constant input plus the unbalance harmonic instead of a new force every step."""
    forces = step_forces(case, case.dt * np.arange(case.n_steps + 2))
    if owner(case).intermittent:
        return forces
    return StepForces(forces.t_edges, np.repeat(forces.force[:1], len(forces.force), 0),
                      np.repeat(forces.moment[:1], len(forces.moment), 0))


def rk45(case: Case, forces: StepForces, rtol: float) -> np.ndarray:
    """solve_ivp RK45 over each run of equal step forces, sampled on the twin's grid."""
    rotor = exact_rotor(case)
    a, b = rotor.state_matrix, rotor.input_matrix
    harmonics = unbalance(case)
    n = case.n_steps
    t = case.dt * np.arange(n + 1)
    drive = wrench_to_dof(forces.force[:n], forces.moment[:n])
    change = np.flatnonzero(np.any(np.diff(drive, axis=0) != 0, axis=1)) + 1
    bounds = np.concatenate([[0], change, [n]])
    x = np.zeros(10)
    out = np.empty((n + 1, 10))
    out[0] = x
    scale = 1e-12  # absolute tolerance floor: pm and prad, below every DOF's motion here

    def rhs(time_s, state, force):
        total = force + sum((h.at(time_s)[0] for h in harmonics), 0.0)
        return a @ state + b @ total

    for lo, hi in zip(bounds[:-1], bounds[1:]):
        sol = solve_ivp(rhs, (t[lo], t[hi]), x, method="RK45", rtol=rtol, atol=rtol * scale,
                        t_eval=t[lo + 1: hi + 1], args=(drive[lo],))
        out[lo + 1: hi + 1] = sol.y.T
        x = sol.y[:, -1]
    return out[:, :5]


def rollout_batch(case: Case, batch: int, threads: int, steps: int) -> float:
    """Wall time of `batch` rotors for `steps` steps through mujoco.rollout."""
    build = build_twin(case)
    model = build.model
    datas = [mujoco.MjData(model) for _ in range(threads)]
    forces = bench_forces(load_case_like(case, {"simulation": {"duration_s": steps * case.dt}}))
    start = initial_state(case, forces)
    data = datas[0]
    data.qpos[:], data.qvel[:] = start.qpos, start.qvel
    wrench = forces.wrench[:steps]
    control = rollout_control(model, build.rotor_id, wrench, motor_command(case, start, wrench))
    began = time.perf_counter()
    rollout.rollout(model, datas, np.tile(full_state(model, data), (batch, 1)),
                    np.tile(control, (batch, 1, 1)), control_spec=ROLLOUT_CONTROL)
    return time.perf_counter() - began


def _fit_exponent(x, y) -> float:
    return float(np.polyfit(np.log(x), np.log(y), 1)[0])


def engine_figures(preset: str, duration: float) -> dict:
    case = load_case(preset, {"simulation": {"duration_s": duration}})
    forces = bench_forces(case)
    simulated = case.n_steps * case.dt
    twin_time, twin = _timed(simulate, case, forces=forces, method="loop")
    batch_time, _ = _timed(simulate, case, forces=forces, method="rollout")
    exact_time, exact = _timed(simulate_exact, case, forces, repeat=3)
    figures = {
        "twin": {"us_per_step": twin_time / case.n_steps * 1e6, "rtf": simulated / twin_time,
                 "wall_s": twin_time, "rollout_rtf": simulated / batch_time,
                 "max_rel_error": max_rel_error(twin.dofs, exact.dofs)},
        "exact": {"rtf": simulated / exact_time, "wall_s": exact_time},
    }
    # RK45 solves the linear equations without the (e/a ~ 1e-5) CoM-offset terms: its
    # reference is the exact solution of exactly those.
    rotor = exact_rotor(case)
    n = case.n_steps
    lti = rotor.response(case.dt * np.arange(n + 1), np.zeros(10),
                         wrench_to_dof(forces.force[:n], forces.moment[:n]), unbalance(case))[:, :5]
    for rtol in (1e-6, 1e-9):
        took, q = _timed(rk45, case, forces, rtol)
        figures.setdefault("rk45", {})[f"rtol_{rtol:.0e}".replace("e-0", "e-")] = {
            "rtf": simulated / took, "wall_s": took, "max_rel_error": max_rel_error(q, lti)}
    # The modal solution's own error, against RK45 run far tighter than either baseline.
    figures["exact"]["max_rel_error"] = max_rel_error(lti, rk45(case, forces, 1e-12))
    if owner(case).intermittent:
        contacts = int(simulated * case.omega / (2 * np.pi))
        took, _ = _timed(contact_states, case, "exact", contacts, repeat=3)
        figures["exact"]["contact_map_rtf"] = simulated / took
    figures["ratios"] = _ratios(figures)
    return figures


def _ratios(figures: dict) -> dict:
    """Speed-ups over the cheapest RK45 run that is at least as accurate."""
    runs = [figures["rk45"][k] for k in ("rtol_1e-6", "rtol_1e-9")]

    def over(product):
        # Where no RK45 run is as accurate, the tightest one stands in (and flatters RK45).
        fair = [r for r in runs if r["max_rel_error"] <= product["max_rel_error"]] or runs[-1:]
        return min(r["wall_s"] for r in fair) / product["wall_s"]

    return {"twin_over_rk45": over(figures["twin"]), "exact_over_rk45": over(figures["exact"])}


def surface_figures(quick: bool) -> dict:
    out = {}
    spacing = 1.0 if quick else 0.5
    for preset, patch in (("updt", Patch(name="b", radius_mm=3.0, feed_mm=0.05, cross_mm=0.5)),
                          ("uprm", Patch(name="b", feed_mm=0.1, cross_mm=0.04))):
        case = patch_case(load_case(preset, {"surface": {"spacing_um": spacing}}), patch)
        traj = simulate_exact(case)
        took, surface = _timed(heightmap, case, traj, patch, repeat=2)
        out[f"{preset}_points_per_s"] = surface.z_m.size / took
    return out


def scaling_figures(quick: bool) -> dict:
    durations = (0.05, 0.1, 0.2) if quick else (0.1, 0.2, 0.4, 0.8)
    walls = [_timed(simulate, load_case("updt", {"simulation": {"duration_s": d}}))[0] for d in durations]
    spacings = (2.0, 1.0, 0.5) if quick else (1.0, 0.5, 0.25)
    patch = Patch(name="b", radius_mm=3.0, feed_mm=0.05, cross_mm=0.5)
    cut = patch_case(load_case("updt"), patch)
    traj = simulate_exact(cut)
    points, grid_walls = [], []
    for spacing in spacings:
        case = load_case_like(cut, {"surface": {"spacing_um": spacing}})
        took, surface = _timed(heightmap, case, traj, patch)
        points.append(surface.z_m.size)
        grid_walls.append(took)
    case = load_case("updt")
    batches = (1, 2, 4) if quick else (1, 2, 4, 8)
    steps = 1000 if quick else 4000
    batch = {f"threads_{n}": [rollout_batch(case, b, n, steps) for b in batches] for n in (1, 2)}
    return {"durations_s": list(durations), "duration_wall_s": walls,
            "duration_exponent": _fit_exponent(durations, walls),
            "grid_points": points, "grid_wall_s": grid_walls, "grid_exponent": _fit_exponent(points, grid_walls),
            "batch_sizes": list(batches), "batch_wall_s": batch,
            "batch_speedup_2_threads": batch["threads_1"][-1] / batch["threads_2"][-1]}


def main_job_memory_mb() -> float:
    """Peak resident memory of `spindle-twin run` (the default case) in a child process."""
    with tempfile.TemporaryDirectory() as scratch:
        subprocess.run([sys.executable, "-m", "twin.cli", "run", "--quiet", "--out", str(Path(scratch) / "r")],
                       check=True, cwd=scratch)
    return resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024


@dataclass(frozen=True, eq=False)
class BenchResult(Result):
    """bench.json: every figure of one benchmark run (nested keys, ratios under `ratios`)."""

    FILE = "bench.json"
    figures: dict

    def to_dict(self) -> dict:
        return self.figures

    @classmethod
    def from_dict(cls, data: dict) -> "BenchResult":
        return cls(data)

    def to_dataframe(self):
        """One row per leaf figure: key path and value."""
        import pandas as pd

        return pd.json_normalize(self.figures, sep=".").T.rename(columns={0: "value"})

    def table(self) -> str:
        return table(self.figures)

    def headline(self):
        f = self.figures
        return [("twin RTF (UPDT, step loop)", f["twin"]["rtf"]), ("exact RTF (UPDT)", f["exact"]["rtf"]),
                ("twin over RK45", f["ratios"]["twin_over_rk45"])]


def bench(quick: bool = False) -> BenchResult:
    return BenchResult(run_bench(quick))


def run_bench(quick: bool = False) -> dict:
    duration = 0.1 if quick else 0.5
    result = {"quick": quick, "mujoco_version": mujoco.__version__}
    result["updt"] = engine_figures("updt", duration)
    result["uprm"] = engine_figures("uprm", duration)
    # Headline keys (the UPDT preset) as the issue names them.
    for key in ("twin", "exact", "rk45", "ratios"):
        result[key] = result["updt"][key]
    result["surface"] = surface_figures(quick)
    result["surface"]["points_per_s"] = min(result["surface"].values())
    result["scaling"] = scaling_figures(quick)
    result["memory"] = {"main_job_peak_mb": main_job_memory_mb()}
    return result


def table(result: dict) -> str:
    lines = [f"{'engine':<22}{'preset':<7}{'RTF':>10}{'µs/step':>10}{'max rel err':>13}"]
    for preset in ("updt", "uprm"):
        f = result[preset]
        lines.append(f"{'twin (step loop)':<22}{preset:<7}{f['twin']['rtf']:>10.3g}{f['twin']['us_per_step']:>10.1f}"
                     f"{f['twin']['max_rel_error']:>13.2e}")
        lines.append(f"{'twin (rollout)':<22}{preset:<7}{f['twin']['rollout_rtf']:>10.3g}{'':>10}{'':>13}")
        lines.append(f"{'exact (modal)':<22}{preset:<7}{f['exact']['rtf']:>10.3g}{'':>10}{f['exact']['max_rel_error']:>13.2e}")
        if "contact_map_rtf" in f["exact"]:
            lines.append(f"{'exact (contact map)':<22}{preset:<7}{f['exact']['contact_map_rtf']:>10.3g}")
        for tol in ("1e-6", "1e-9"):
            r = f["rk45"][f"rtol_{tol}"]
            lines.append(f"{'RK45 rtol ' + tol:<22}{preset:<7}{r['rtf']:>10.3g}{'':>10}{r['max_rel_error']:>13.2e}")
        lines.append(f"  speed-up at equal or better accuracy: twin {f['ratios']['twin_over_rk45']:.3g}x, "
                     f"exact {f['ratios']['exact_over_rk45']:.3g}x")
    s, sc = result["surface"], result["scaling"]
    lines.append(f"surface: {s['updt_points_per_s']:.3g} points/s (UPDT), {s['uprm_points_per_s']:.3g} (UPRM)")
    lines.append(f"scaling: time ∝ duration^{sc['duration_exponent']:.2f}, ∝ grid^{sc['grid_exponent']:.2f}; "
                 f"rollout batch 2 threads vs 1: {sc['batch_speedup_2_threads']:.2f}x")
    lines.append(f"main job peak memory: {result['memory']['main_job_peak_mb']:.0f} MB")
    return "\n".join(lines)

