"""Batch sweeps over spindle speed × depth of cut, and the speed optimizer.

Points run serially, on local worker processes, or on a Dask distributed cluster; each
point is a pure function of (case, engine, speed, depth), so every way gives the same
numbers. Finished rows are appended to sweep.jsonl as they come in (flushed and synced),
which is what makes a sweep resumable: a rerun into the same folder skips them.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
from concurrent.futures import ProcessPoolExecutor, as_completed
from multiprocessing import get_context
from pathlib import Path
from typing import Callable

import numpy as np

from twin import plots
from twin.analytic.exact import MODES, classify_modes, exact_rotor
from twin.case import Case, CaseError, parse_case
from twin.predict import ENGINES, MaterialOffsets, predict

ROW_FILE = "sweep.jsonl"
METRICS = ("Ra_nm", "Rq_nm", "Rz_nm", "Rt_nm")


def evaluate(case_data: dict, engine: str, speed_rpm: float, depth_um: float,
             offsets: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> dict:
    """One sweep row; module-level and fed plain data so that it pickles to any worker."""
    return predict(parse_case(case_data), engine, speed_rpm, depth_um, MaterialOffsets(*offsets)).row()


def _key(row: dict) -> tuple:
    return (float(row["speed_rpm"]), float(row["depth_um"]), row["engine"])


def read_rows(out_dir: Path) -> list[dict]:
    path = Path(out_dir) / ROW_FILE
    if not path.exists():
        return []
    rows = []
    for line in path.read_text().splitlines():
        try:
            rows.append(json.loads(line))
        except json.JSONDecodeError:
            break  # a line cut short by an interrupted write: everything before it stands
    return rows


def _append(out_dir: Path, row: dict) -> None:
    with open(Path(out_dir) / ROW_FILE, "a") as handle:
        handle.write(json.dumps(row, sort_keys=True) + "\n")
        handle.flush()
        os.fsync(handle.fileno())


def _futures(pending, case_data, engine, workers: int, scheduler: str | None, offsets: tuple):
    """Yield finished rows, by whichever executor was asked for."""
    if scheduler:
        # Imported on demand: Dask's import alone costs a second to every other command.
        from distributed import Client, as_completed as dask_completed

        with Client(scheduler) as client:
            futures = [client.submit(evaluate, case_data, engine, s, d, offsets, pure=True) for s, d in pending]
            for future in dask_completed(futures):
                yield future.result()
    elif workers > 1:
        with ProcessPoolExecutor(max_workers=workers, mp_context=get_context("spawn")) as pool:
            futures = [pool.submit(evaluate, case_data, engine, s, d, offsets) for s, d in pending]
            for future in as_completed(futures):
                yield future.result()
    else:
        for s, d in pending:
            yield evaluate(case_data, engine, s, d, offsets)


def run_sweep(case: Case, speeds: list[float], depths: list[float], engine: str, out_dir: Path,
              workers: int = 1, scheduler: str | None = None,
              on_row: Callable[[dict], None] | None = None,
              offsets: MaterialOffsets = MaterialOffsets()) -> tuple[list[dict], int]:
    """All rows (finished earlier or now), sorted by depth then speed, and how many were
    computed now."""
    if engine not in ENGINES:
        raise CaseError(f"--engine {engine!r}: must be one of {', '.join(ENGINES)}")
    if workers < 1:
        raise CaseError(f"--workers {workers}: must be >= 1")
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    done = {_key(r): r for r in read_rows(out_dir)}
    wanted = [(float(s), float(d)) for d in depths for s in speeds]
    pending = [(s, d) for s, d in wanted if (s, d, engine) not in done]
    case_data = case.model_dump(mode="json", exclude_none=True)
    computed = 0
    offset_values = (offsets.pile_up_feed_nm, offsets.pile_up_raster_nm, offsets.swelling_nm)
    for row in _futures(pending, case_data, engine, workers, scheduler, offset_values):
        _append(out_dir, row)
        done[_key(row)] = row
        computed += 1
        if on_row is not None:
            on_row(row)
    rows = [done[(s, d, engine)] for s, d in wanted]
    return sorted(rows, key=lambda r: (r["depth_um"], r["speed_rpm"])), computed


def table_files(rows: list[dict], stem: str) -> dict[str, bytes]:
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=list(rows[0]), lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    return {f"{stem}.csv": buffer.getvalue().encode(),
            f"{stem}.json": (json.dumps(rows, indent=2, sort_keys=True) + "\n").encode()}


def sweep_plot(rows: list[dict], title: str) -> bytes:
    fig, axes = plots.plt.subplots(2, 2, figsize=(11, 7), sharex=True)
    for ax, metric in zip(axes.ravel(), METRICS):
        for depth in sorted({r["depth_um"] for r in rows}):
            series = [r for r in rows if r["depth_um"] == depth]
            ax.plot([r["speed_rpm"] for r in series], [r[metric] for r in series], "o-", ms=3,
                    label=f"{depth:g} µm")
        ax.set(ylabel=metric.replace("_nm", " (nm)"))
        ax.grid(alpha=0.3)
    for ax in axes[1]:
        ax.set_xlabel("spindle speed (rpm)")
    axes[0, 0].legend(title="depth of cut")
    fig.suptitle(title)
    return plots.figure_png(fig)


# --- optimization ---------------------------------------------------------------------------

def mode_frequencies_Hz(case: Case) -> dict[str, float]:
    return {mode: f for mode, (f, _) in classify_modes(exact_rotor(case)).items()}


def resonance_speeds(case: Case, lo: float, hi: float, modes: tuple[str, ...] = MODES) -> list[dict]:
    """Speeds in [lo, hi] where a mode frequency is a whole multiple of the SRF."""
    found = []
    for mode, f in mode_frequencies_Hz(case).items():
        if mode not in modes:
            continue
        for n in range(max(1, math.ceil(60 * f / hi)), math.floor(60 * f / lo) + 1):
            found.append({"mode": mode, "order": n, "speed_rpm": 60 * f / n})
    return sorted(found, key=lambda r: r["speed_rpm"])


def half_period_speeds(case: Case, lo: float, hi: float, mode: str = "tilt_forward") -> list[float]:
    """Eq. 5-24: T = (n + ½)·T_mode, the speeds where each pulse meets the mode in anti-phase."""
    f = mode_frequencies_Hz(case)[mode]
    return [60 * f / (n + 0.5) for n in range(max(0, math.ceil(60 * f / hi - 0.5)), math.floor(60 * f / lo - 0.5) + 1)]


def local_minima(values: np.ndarray) -> list[int]:
    inner = [i for i in range(1, len(values) - 1) if values[i] <= values[i - 1] and values[i] <= values[i + 1]]
    edges = [i for i in (0, len(values) - 1) if len(values) > 1 and
             values[i] <= values[1 if i == 0 else -2]]
    return sorted(set(inner + edges))


def local_maxima(values: np.ndarray) -> list[int]:
    return local_minima(-np.asarray(values))
