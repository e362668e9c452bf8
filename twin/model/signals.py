"""Measured time records from the shop floor: the documented input of `spindle-twin identify`.

A record is a TOML file that describes a data file (CSV with a header row, or NPZ) beside
it, units in the key names as in cases:

    kind = "free_decay"            # free_decay (impact / tap test) | operating (at speed_rpm)
    speed_rpm = 0.0
    data_file = "tap.csv"          # a column t_s, and one column per channel, in this folder
                                   # (data_file_outside_folder = true lets it lie elsewhere)
    [channels.front_x]
    column = "front_x_um"          # the data file's column
    quantity = "displacement"      # displacement | force
    direction = "x"                # x | y | z, spindle frame
    axial_position_mm = 50.0       # from the CoM along the spin axis
    unit = "um"                    # m mm um nm (displacement), N (force)

Probes at two or more axial positions, x and y at one position (a whirl pair), an axial
probe and dynamometer forces all fit this shape; so do an encoder's angle (quantity =
"angle", unit rad or deg) and a once-per-revolution trigger (quantity =
"once_per_revolution", unit V), which `error-motion` takes the spindle angle from.
"""

from __future__ import annotations

import csv
import math
import tomllib
from pathlib import Path
from typing import Annotated, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from twin.core.errors import RecordError
from twin.core.units import SI_PER

UNIT_SI = {**{u: SI_PER[u] for u in ("m", "mm", "um", "nm", "rad")}, "N": 1.0, "deg": math.pi / 180, "V": 1.0}
UNITS_OF = {"displacement": ("m", "mm", "um", "nm"), "force": ("N",), "angle": ("rad", "deg"),
            "once_per_revolution": ("V",)}


class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, strict=True, allow_inf_nan=False)


class Channel(_Section):
    column: Annotated[str, Field(min_length=1, max_length=200)]
    # angle: an encoder's spindle angle; once_per_revolution: a trigger whose rising edges
    # mark angle 0 (its unit is whatever the digitiser wrote: V)
    quantity: Literal["displacement", "force", "angle", "once_per_revolution"]
    direction: Literal["x", "y", "z"] = "z"
    axial_position_mm: Annotated[float, Field(ge=-1e4, le=1e4)] = 0.0
    # a z probe off the axis reads the face: its distance from the spin axis
    radial_position_mm: Annotated[float, Field(ge=0, le=1e4)] = 0.0
    unit: Literal["m", "mm", "um", "nm", "N", "rad", "deg", "V"]


class SignalRecord(_Section):
    kind: Literal["free_decay", "operating"]
    speed_rpm: Annotated[float, Field(ge=0, le=1e5)] = 0.0
    data_file: Annotated[str, Field(min_length=1)]
    # a data file outside the record's folder only when the record says so
    data_file_outside_folder: bool = False
    channels: Annotated[dict[str, Channel], Field(min_length=1)]


# The sampling a probe record can have: from a 100 MHz digitiser to one sample a second.
DT_RANGE_S = (1e-8, 1.0)
CSV_FIELD_LIMIT = 1024


class Signals:
    """A read record: time, each channel's samples in SI, and the description."""

    def __init__(self, record: SignalRecord, t: np.ndarray, data: dict[str, np.ndarray]):
        self.record, self.t, self.data = record, t, data

    @property
    def dt(self) -> float:
        return float(self.t[1] - self.t[0])


def read_signals(path: str | Path) -> Signals:
    """Read a measured time record: a TOML describing its CSV/NPZ data file and channels.

    Parameters
    ----------
    path : str or Path
        The record's TOML file.

    Returns
    -------
    Signals
        The record (kind, speed in rpm, channels) and its data in SI units (s, m, rad).

    Raises
    ------
    RecordError
        Naming the field or file for anything that is not a usable record.
    """
    path = Path(path)
    try:
        record = SignalRecord.model_validate(tomllib.loads(path.read_text(encoding="utf-8")))
    except FileNotFoundError:
        raise RecordError(f"signal record {str(path)!r}: no such file") from None
    except (UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise RecordError(f"signal record {str(path)!r}: not TOML ({exc})") from None
    except ValidationError as exc:
        problems = "; ".join(f"{'.'.join(str(p) for p in e['loc'])}: {e['msg']}" for e in exc.errors())
        raise RecordError(f"signal record {str(path)!r}: {problems}") from None
    data_path = (path.parent / record.data_file).resolve()
    if not record.data_file_outside_folder and not data_path.is_relative_to(path.parent.resolve()):
        raise RecordError(f"data_file = {record.data_file!r}: outside the record's folder {str(path.parent)!r}; "
                          "put the data beside the record, or set data_file_outside_folder = true")
    columns = _read_columns(data_path)
    if "t_s" not in columns:
        raise RecordError(f"{data_path}: needs a t_s column")
    t = columns["t_s"]
    steps = np.diff(t)
    if len(t) < 16 or not np.all(np.isfinite(t)) or not np.all(steps > 0) or np.ptp(steps) > 1e-6 * np.mean(steps):
        raise RecordError(f"{data_path}: t_s must be evenly spaced and increasing, >= 16 samples")
    lo, hi = DT_RANGE_S
    if not lo <= steps[0] <= hi:
        raise RecordError(f"{data_path}: t_s step = {steps[0]:.3g} s; allowed {lo:g} <= step <= {hi:g} s")
    data = {}
    for name, channel in record.channels.items():
        if channel.column not in columns:
            raise RecordError(f"channels.{name}.column = {channel.column!r}: not in {data_path.name} "
                              f"(columns: {', '.join(sorted(columns))})")
        if channel.unit not in UNITS_OF[channel.quantity]:
            raise RecordError(f"channels.{name}.unit = {channel.unit!r}: a {channel.quantity} needs "
                              f"{' or '.join(UNITS_OF[channel.quantity])}")
        values = columns[channel.column] * UNIT_SI[channel.unit]
        if len(values) != len(t):
            raise RecordError(f"channels.{name}: {len(values)} samples in {channel.column!r}, t_s has {len(t)}")
        if not np.all(np.isfinite(values)):
            raise RecordError(f"channels.{name}: non-finite samples in {channel.column!r}")
        data[name] = values
    if all(np.ptp(v) == 0 for v in data.values()):
        raise RecordError(f"{data_path}: every channel is constant: the record holds no signal")
    return Signals(record, t, data)


def _read_columns(path: Path) -> dict[str, np.ndarray]:
    """The data file's columns as float arrays; RecordError naming the file, the row and the
    column (never the file's contents) for anything else."""
    try:
        if path.suffix.lower() == ".npz":
            with np.load(path, allow_pickle=False) as archive:
                arrays = {k: np.asarray(archive[k]) for k in archive.files}
            for name, values in arrays.items():
                if values.ndim != 1 or not np.issubdtype(values.dtype, np.number) or np.iscomplexobj(values):
                    raise RecordError(f"data_file {str(path)!r}: array {name!r} is not one column of real numbers "
                                      f"({values.dtype}, shape {values.shape})")
            return {k: v.astype(float) for k, v in arrays.items()}
        limit = csv.field_size_limit(CSV_FIELD_LIMIT)  # a number is short: a huge field is not data
        try:
            with path.open(newline="", encoding="utf-8") as handle:
                rows = list(csv.reader(handle))
        finally:
            csv.field_size_limit(limit)
        header, body = rows[0], [r for r in rows[1:] if r]
        for number, row in enumerate(body, start=2):
            if len(row) != len(header):
                raise RecordError(f"data_file {str(path)!r}: line {number} has {len(row)} fields, the header {len(header)}")
        try:
            table = np.array(body, dtype=float)
        except ValueError:
            bad = next((number, column) for number, row in enumerate(body, start=2) for column, cell in zip(header, row)
                       if not _is_number(cell))
            raise RecordError(f"data_file {str(path)!r}: line {bad[0]}, column {bad[1].strip()!r} is not a number") from None
        return {name.strip(): table[:, i] for i, name in enumerate(header)}
    except RecordError:
        raise
    except FileNotFoundError:
        raise RecordError(f"data_file {str(path)!r}: no such file") from None
    except UnicodeDecodeError:
        raise RecordError(f"data_file {str(path)!r}: not UTF-8 text") from None
    except csv.Error:
        raise RecordError(f"data_file {str(path)!r}: not CSV (a field longer than {CSV_FIELD_LIMIT} characters, "
                          "or a broken quote)") from None
    except (OSError, ValueError, IndexError, EOFError) as exc:
        raise RecordError(f"data_file {str(path)!r}: cannot be read as columns ({type(exc).__name__})") from None


def _is_number(cell: str) -> bool:
    try:
        float(cell)
    except ValueError:
        return False
    return True
