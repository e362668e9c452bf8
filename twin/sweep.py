"""Batch sweeps over spindle speed × depth of cut, and the speed optimizer.

Points run serially, on local worker processes, or on a Dask distributed cluster; each
point is a pure function of (case, engine, speed, depth), so every way gives the same
numbers. Finished rows are appended to sweep.jsonl as they come in (flushed and synced),
which is what makes a sweep resumable: a rerun into the same folder skips them.
"""

from __future__ import annotations

import csv
import hashlib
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
from twin.case import Case, parse_case
from twin.errors import CaseError, TwinError
from twin.io import atomic_write_bytes, json_bytes, strict_json
from twin.units import Hz_to_rpm
from twin.predict import ENGINES, MaterialOffsets, predict

ROW_FILE = "sweep.jsonl"
CASE_FILE = "sweep_case.json"
RESULT_FILES = ("sweep.csv", "sweep.json", "sweep.png")
METRICS = ("Ra_nm", "Rq_nm", "Rz_nm", "Rt_nm")
KEY_COLUMNS = ("speed_rpm", "depth_um", "engine")
SCHEDULER_TIMEOUT_S = 5


def evaluate(case_data: dict, engine: str, speed_rpm: float, depth_um: float,
             offsets: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> dict:
    """One sweep row; module-level and fed plain data so that it pickles to any worker.

    A point the models cannot compute (its case is invalid, its surface cannot be cut,
    the rotor leaves the film) gives a row that says why, so one point never stops a
    sweep: its metrics are null and `error` holds the reason."""
    try:
        row = predict(parse_case(case_data), engine, speed_rpm, depth_um, MaterialOffsets(*offsets)).row()
        return {**row, "error": None}
    except TwinError as exc:
        return {"speed_rpm": float(speed_rpm), "depth_um": float(depth_um), "engine": engine,
                "error": " ".join(str(exc).split())}


def _key(row: dict) -> tuple:
    return (float(row["speed_rpm"]), float(row["depth_um"]), row["engine"])


def fingerprint(case: Case, engine: str, offsets: MaterialOffsets) -> dict:
    """What decides every row's numbers (the grid aside): a resumed sweep must match it."""
    identity = {"case": case.model_dump(mode="json"), "engine": engine,
                "offsets_nm": [offsets.pile_up_feed_nm, offsets.pile_up_raster_nm, offsets.swelling_nm]}
    digest = hashlib.sha256(json.dumps(identity, sort_keys=True).encode()).hexdigest()
    return {"fingerprint_sha256": digest, **identity}


def read_rows(out_dir: Path) -> tuple[list[dict], bool]:
    """The rows stored in the folder, and whether the file needs repair (a line cut short
    by an interrupted write, or any line that is not a row, is skipped)."""
    path = Path(out_dir) / ROW_FILE
    if not path.exists():
        return [], False
    text = path.read_text(errors="replace")
    rows, damaged = [], bool(text) and not text.endswith("\n")
    for line in text.splitlines():
        try:
            row = json.loads(line)
            _key(row)
        except (json.JSONDecodeError, KeyError, TypeError, ValueError):
            damaged = True
            continue
        rows.append(row)
    return rows, damaged


def _append(out_dir: Path, row: dict) -> None:
    with open(Path(out_dir) / ROW_FILE, "a") as handle:
        handle.write(json.dumps(strict_json(row)) + "\n")
        handle.flush()
        os.fsync(handle.fileno())


def connect(scheduler: str):
    """A Dask client for the scheduler, or CaseError within SCHEDULER_TIMEOUT_S."""
    try:
        from distributed import Client
    except ImportError:
        raise CaseError(f"--scheduler {scheduler}: needs Dask (pip install 'spindle-twin[cluster]')") from None
    try:
        return Client(scheduler, timeout=f"{SCHEDULER_TIMEOUT_S}s")
    except (OSError, TimeoutError, ValueError, TypeError) as exc:
        raise CaseError(f"--scheduler {scheduler!r}: cannot reach a Dask scheduler there "
                        f"({type(exc).__name__}: {exc})") from None


def _futures(pending, case_data, engine, workers: int, client, offsets: tuple):
    """Yield finished rows, by whichever executor was asked for."""
    if client is not None:
        from distributed import as_completed as dask_completed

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
              workers: int = 1, client=None,
              on_row: Callable[[dict], None] | None = None,
              offsets: MaterialOffsets = MaterialOffsets(), fresh: bool = False) -> tuple[list[dict], int]:
    """All rows (finished earlier or now), sorted by depth then speed, and how many were
    computed now. The folder keeps the rows (sweep.jsonl) and what they were computed for
    (sweep_case.json): resuming with another case or other options is refused unless
    `fresh`, which starts over. While rows are missing, the finished-sweep files are
    removed, so a folder holding sweep.csv always holds a finished sweep."""
    if engine not in ENGINES:
        raise CaseError(f"--engine {engine!r}: must be one of {', '.join(ENGINES)}")
    if workers < 1:
        raise CaseError(f"--workers {workers}: must be >= 1")
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    identity = fingerprint(case, engine, offsets)
    stored_identity = out_dir / CASE_FILE
    if fresh:
        for name in (ROW_FILE, CASE_FILE, *RESULT_FILES):
            (out_dir / name).unlink(missing_ok=True)
    if stored_identity.exists():
        try:
            stored = json.loads(stored_identity.read_text()).get("fingerprint_sha256")
        except (json.JSONDecodeError, AttributeError):
            stored = None
        if stored != identity["fingerprint_sha256"]:
            raise CaseError(f"--out {out_dir}: holds a sweep of another case or other options "
                            f"({CASE_FILE} differs); choose another folder, or --fresh to start over")
    elif (out_dir / ROW_FILE).exists():
        raise CaseError(f"--out {out_dir}: holds sweep rows without {CASE_FILE}, so they cannot be "
                        "checked against this case; --fresh to start over")
    else:
        atomic_write_bytes(stored_identity, json_bytes(identity))
    stored_rows, damaged = read_rows(out_dir)
    done = {}
    for row in stored_rows:
        done.setdefault(_key(row), row)
    if damaged or len(done) < len(stored_rows):
        atomic_write_bytes(out_dir / ROW_FILE, b"".join(
            (json.dumps(strict_json(r)) + "\n").encode() for r in done.values()))
    wanted = list(dict.fromkeys((float(s), float(d)) for d in depths for s in speeds))
    pending = [(s, d) for s, d in wanted if (s, d, engine) not in done]
    if pending:
        for name in RESULT_FILES:
            (out_dir / name).unlink(missing_ok=True)
    case_data = case.model_dump(mode="json", exclude_none=True)
    computed = 0
    offset_values = (offsets.pile_up_feed_nm, offsets.pile_up_raster_nm, offsets.swelling_nm)
    for row in _futures(pending, case_data, engine, workers, client, offset_values):
        _append(out_dir, row)
        done[_key(row)] = row
        computed += 1
        if on_row is not None:
            on_row(row)
    rows = [done[(s, d, engine)] for s, d in wanted]
    return sorted(rows, key=lambda r: (r["depth_um"], r["speed_rpm"])), computed


def columns(rows: list[dict]) -> list[str]:
    """Every key of the rows, in the order a computed row has them (failed rows have
    fewer), `error` last."""
    ordered = sorted(rows, key=lambda r: -len(r))
    names = list(dict.fromkeys(k for r in ordered for k in r if k != "error"))
    return names + ["error"]


def table_files(rows: list[dict], stem: str) -> dict[str, bytes]:
    buffer = io.StringIO()
    names = columns(rows)
    writer = csv.DictWriter(buffer, fieldnames=names, lineterminator="\n", restval="")
    writer.writeheader()
    writer.writerows({k: ("" if v is None else v) for k, v in r.items()} for r in rows)
    return {f"{stem}.csv": buffer.getvalue().encode(),
            f"{stem}.json": json_bytes([{k: r.get(k) for k in names} for r in rows], sort_keys=False)}


def sweep_plot(rows: list[dict], title: str) -> bytes:
    fig, axes = plots.plt.subplots(2, 2, figsize=(11, 7), sharex=True)
    for ax, metric in zip(axes.ravel(), METRICS):
        for depth in sorted({r["depth_um"] for r in rows}):
            series = [r for r in rows if r["depth_um"] == depth]
            values = [np.nan if r.get(metric) is None else r[metric] for r in series]
            ax.plot([r["speed_rpm"] for r in series], values, "o-", ms=3, label=f"{depth:g} µm")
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
        for n in range(max(1, math.ceil(Hz_to_rpm(f) / hi)), math.floor(Hz_to_rpm(f) / lo) + 1):
            found.append({"mode": mode, "order": n, "speed_rpm": Hz_to_rpm(f) / n})
    return sorted(found, key=lambda r: r["speed_rpm"])


def half_period_speeds(case: Case, lo: float, hi: float, mode: str = "tilt_forward") -> list[float]:
    """Eq. 5-24: T = (n + ½)·T_mode, the speeds where each pulse meets the mode in anti-phase."""
    f = mode_frequencies_Hz(case)[mode]
    rpm = Hz_to_rpm(f)
    return [rpm / (n + 0.5) for n in range(max(0, math.ceil(rpm / hi - 0.5)), math.floor(rpm / lo - 0.5) + 1)]


def local_minima(values: np.ndarray) -> list[int]:
    inner = [i for i in range(1, len(values) - 1) if values[i] <= values[i - 1] and values[i] <= values[i + 1]]
    edges = [i for i in (0, len(values) - 1) if len(values) > 1 and
             values[i] <= values[1 if i == 0 else -2]]
    return sorted(set(inner + edges))


def local_maxima(values: np.ndarray) -> list[int]:
    return local_minima(-np.asarray(values))
