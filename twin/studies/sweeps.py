"""Batch sweeps over spindle speed × depth of cut.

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
import os
import signal
import sys
import tempfile
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from multiprocessing import get_context
from pathlib import Path
from typing import Callable

from twin.core.errors import CaseError, TwinError
from twin.core.io import atomic_write_bytes, json_bytes, strict_json
from twin.core.rendering import FIGURE_FORMATS, figure_bytes, figure_name
from twin.core.results import Result, rows_dataframe
from twin.engines.registry import ENGINES, require_supported
from twin.model.case import Case, parse_case
from twin.outputs import plots
from twin.studies.prediction import MaterialOffsets, predict

ROW_FILE = "sweep.jsonl"
CASE_FILE = "sweep_case.json"
RESULT_FILES = ("sweep.csv", "sweep.json", *(f"sweep.{f}" for f in FIGURE_FORMATS))
METRICS = ("Ra_nm", "Rq_nm", "Rz_nm", "Rt_nm")
# A line-cycle sweep shows the areal St (the thesis's "Rt" of a milled surface) as cut and
# in the periodic line cycle, in place of the profile Rt.
LINE_CYCLE_METRICS = ("Ra_nm", "Rq_nm", "Rz_nm", "St_nm")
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


PR_SET_PDEATHSIG = 1  # linux/prctl.h


def _die_with_parent(parent: int) -> None:
    """A worker's initializer: it ends with the sweep that started it. A pool's workers
    otherwise wait on their task queue for ever once the sweep is killed outright (its
    pipe's other end lives on in every worker); on Linux the kernel sends them SIGTERM
    when their parent dies."""
    if sys.platform.startswith("linux"):
        import ctypes

        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)
    if os.getppid() != parent:  # the sweep died before the signal was armed
        os._exit(1)


def _futures(pending, case_data, engine, workers: int, client, offsets: tuple):
    """Yield finished rows, by whichever executor was asked for."""
    if client is not None:
        from distributed import as_completed as dask_completed

        futures = [client.submit(evaluate, case_data, engine, s, d, offsets, pure=True) for s, d in pending]
        for future in dask_completed(futures):
            yield future.result()
    elif workers > 1:
        with ProcessPoolExecutor(max_workers=workers, mp_context=get_context("spawn"), initializer=_die_with_parent,
                                 initargs=(os.getpid(),)) as pool:
            futures = [pool.submit(evaluate, case_data, engine, s, d, offsets) for s, d in pending]
            for future in as_completed(futures):
                yield future.result()
    else:
        for s, d in pending:
            yield evaluate(case_data, engine, s, d, offsets)


def default_workers(engine: str) -> int:
    """Every core for the twin, whose points take seconds each; one process for the linear
    engines, whose points take milliseconds (a worker's start-up would outweigh them)."""
    return (os.cpu_count() or 1) if engine == "twin" else 1


def run_sweep(case: Case, speeds: list[float], depths: list[float], engine: str, out_dir: Path,
              workers: int | None = None, client=None,
              on_row: Callable[[dict], None] | None = None,
              offsets: MaterialOffsets = MaterialOffsets(), fresh: bool = False) -> tuple[list[dict], int]:
    """All rows (finished earlier or now), sorted by depth then speed, and how many were
    computed now. The folder keeps the rows (sweep.jsonl) and what they were computed for
    (sweep_case.json): resuming with another case or other options is refused unless
    `fresh`, which starts over. While rows are missing, the finished-sweep files are
    removed, so a folder holding sweep.csv always holds a finished sweep."""
    if engine not in ENGINES:
        raise CaseError(f"--engine {engine!r}: must be one of {', '.join(ENGINES)}")
    require_supported(case, engine)  # one refusal, not an error row per point
    workers = default_workers(engine) if workers is None else workers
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


def csv_bytes(rows: list[dict]) -> bytes:
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=columns(rows), lineterminator="\n", restval="")
    writer.writeheader()
    writer.writerows({k: ("" if v is None else v) for k, v in r.items()} for r in rows)
    return buffer.getvalue().encode()


@dataclass(frozen=True, eq=False)
class SweepResult(Result):
    """Predicted roughness and contact vibration per (speed, depth of cut): one row each,
    with `error` set where a point could not be computed."""

    FILE = "sweep.json"
    case_name: str
    engine: str
    start: str
    rows: list[dict]
    computed: int = 0  # rows computed by this call (the rest were resumed)

    def to_dict(self) -> dict:
        names = columns(self.rows)
        return {"case": self.case_name, "engine": self.engine, "start": self.start,
                "rows": [{k: r.get(k) for k in names} for r in self.rows]}

    @classmethod
    def from_dict(cls, data: dict) -> "SweepResult":
        return cls(data["case"], data["engine"], data["start"], data["rows"])

    def to_dataframe(self):
        return rows_dataframe(self.to_dict()["rows"])

    @property
    def failed(self) -> list[dict]:
        return [r for r in self.rows if r.get("error")]

    def plot(self):
        metrics = LINE_CYCLE_METRICS if any("steady_St_nm" in r for r in self.rows) else METRICS
        return plots.sweep(self.rows, metrics, f"{self.case_name}: predicted roughness ({self.engine}, {self.start})")

    def files(self) -> dict[str, bytes]:
        # sweep.csv last: written in this order, a folder holding it holds a finished sweep.
        return {figure_name("sweep"): figure_bytes(self.plot()), self.FILE: json_bytes(self.to_dict(), sort_keys=False),
                "sweep.csv": csv_bytes(self.rows)}

    def headline(self):
        done = [r for r in self.rows if not r.get("error")]
        best = min(done, key=lambda r: r["St_nm"]) if done else None
        return [("case", self.case_name), ("engine", self.engine), ("points", len(self.rows)),
                ("failed", len(self.failed)),
                ("lowest St (nm)", f"{best['St_nm']:.4g} at {best['speed_rpm']:g} rpm, {best['depth_um']:g} µm"
                 if best else "—")]


def sweep(case: Case, speeds: list[float], depths: list[float] | None = None, engine: str = "exact",
          out_dir: Path | None = None, workers: int | None = None, client=None, on_row=None,
          offsets: MaterialOffsets = MaterialOffsets(), fresh: bool = False) -> SweepResult:
    """Predicted roughness over spindle speeds × depths of cut.

    Parameters
    ----------
    case : Case
        The spindle and cut.
    speeds : list of float
        Spindle speeds, rpm.
    depths : list of float, optional
        Depths of cut, µm (default: the case's).
    engine : {"exact", "twin", "thesis"}
        The vibration model behind each point.
    out_dir : Path, optional
        Folder keeping the rows for resuming (a scratch folder if None).
    workers : int, optional
        Local worker processes; client: a Dask client instead.
    on_row : callable, optional
        Called with each row as it is computed.
    offsets : MaterialOffsets
        Pile-up and swelling (nm) for the thesis's "modified" values.
    fresh : bool
        Discard rows already in out_dir.

    Returns
    -------
    SweepResult
        One row per point: R- and S-parameters (nm), peak vibration at the contacts
        (nm, µrad), the evaluated patch and when it is cut (s).
    """
    depths = depths or [case.process.depth_um]
    with tempfile.TemporaryDirectory() as scratch:
        rows, computed = run_sweep(case, speeds, depths, engine, Path(out_dir or scratch), workers, client, on_row,
                                   offsets, fresh)
    return SweepResult(case.name, engine, case.simulation.start, rows, computed)
