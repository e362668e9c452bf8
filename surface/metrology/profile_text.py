"""Profiles as instruments export them in text: stylus profilometers (Dektak, Talysurf,
Mitutoyo, KLA), optical profilers' line exports and two-column x,z files.

What they write varies with the instrument and its firmware, so nothing is assumed about
the layout beyond a numeric table of two or three columns:
- the encoding: UTF-8 (with or without BOM), UTF-16 with BOM, or Windows-1252 (a Dektak's µ
  is byte 0xB5);
- preamble sections before the table (`Meta Data`, `Scan Parameters`, `Results` … as
  name, value[, unit] rows), whose roughness results (Ra, Rq, Rz, Rt, …) are kept as the
  instrument's own parameters;
- the header: column names with their units in brackets or parentheses (`Lateral(µm)`,
  `Height [nm]`), after "in" (`x in µm`) or after a space, or a line of units alone
  (`µm µm`), or none (then the user says the unit); a line holding a single number (a point
  count) is passed over;
- delimiters: comma, semicolon (then a decimal comma is read too), tab or spaces, with the
  empty trailing cells some exporters add;
- missing points: empty cells, NaN, `-`, `---`, `*` or `NA` stay missing (NaN);
- the lateral column must increase; unevenly spaced positions are resampled linearly onto
  an even grid at 1/8 of their median spacing (meta["resampled"] says from how many points
  and at which measured spacing, the one that sampling checks read).
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from surface.metrology.heightmap import Heightmap
from twin.core.errors import MeasurementError
from twin.core.units import SI_PER

# Length units as instruments spell them, in metres.
UNITS_M = {**{u: SI_PER[u] for u in ("m", "mm", "um", "nm")}, **dict.fromkeys(("µm", "μm", "micron", "microns", "microm"), SI_PER["um"]),
           "a": 1e-10, "å": 1e-10, "Å": 1e-10, "angstrom": 1e-10,
           "angstroms": 1e-10, "ang": 1e-10, "pm": 1e-12, "in": 0.0254, "mil": 2.54e-5,
           "uin": 2.54e-8, "µin": 2.54e-8}
MISSING = {"", "nan", "-", "--", "---", "*", "na", "n/a", "null", "invalid", "nodata"}
# Column names (lower case, unit stripped) for the lateral position and for the height.
LATERAL_NAMES = ("lateral", "x", "position", "distance", "length", "scan", "pos", "abscissa")
HEIGHT_NAMES = ("total profile", "profile", "height", "z", "raw", "primary", "y", "value", "ordinate")
INDEX_NAMES = ("index", "#", "no", "no.", "n", "point", "pt", "i")
# A parameter the instrument reports, as the preamble names it (the first word of its name).
INSTRUMENT_PARAMETER = re.compile(r"^(R|P|W)(a|q|z|t|p|v|c|zjis|z_jis|max)$", re.IGNORECASE)
UNIT_PATTERNS = (r"[\(\[]\s*([^\)\]\s]+)\s*[\)\]]",  # Lateral(µm), Height [nm]
                 r"\bin\s+(\S+)\s*$",               # x in µm
                 r"\s(\S+)\s*$")                    # Height nm
TABLE_COLUMNS = (2, 3)
RESAMPLE_REFINEMENT = 8
# an uneven profile spans at most this many median spacings per point (a real one: about 1)
UNEVEN_LIMIT = 4
MAX_BYTES = 256 * 2**20


@dataclass(frozen=True)
class TextTable:
    """The numeric table of a text export: its rows (NaN where missing), the header's
    column names and units (None where not given), and the preamble's name → value cells."""

    values: np.ndarray
    names: tuple[str | None, ...]
    units: tuple[float | None, ...]
    preamble: tuple[tuple[str, ...], ...]


def _decode(raw: bytes) -> str | None:
    """The text of a text file, None for a binary one."""
    if raw.startswith((b"\xff\xfe", b"\xfe\xff")):
        return raw.decode("utf-16", errors="replace")
    if b"\x00" in raw[:65536]:
        return None
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError:
        return raw.decode("cp1252", errors="replace")


def _cells(line: str) -> list[str]:
    line = line.strip()
    for delimiter in ("\t", ";", ","):
        if delimiter in line:
            cells = [c.strip() for c in line.split(delimiter)]
            break
    else:
        cells = line.split()
    while cells and not cells[-1]:
        cells.pop()  # exporters that close every row with a delimiter
    return cells


def _number(cell: str, decimal_comma: bool) -> float | None:
    """The cell's value; NaN for a missing-point marker; None for text."""
    text = cell.strip().strip('"').strip()
    if text.lower() in MISSING:
        return np.nan
    try:
        return float(text.replace(",", ".") if decimal_comma else text)
    except ValueError:
        return None


def _row(line: str) -> list[float] | None:
    """A data row's numbers, or None for a text line."""
    numbers = [_number(c, ";" in line) for c in _cells(line)]
    if not numbers or any(n is None for n in numbers) or all(np.isnan(n) for n in numbers):
        return None
    return numbers


def _unit(text: str) -> float | None:
    for pattern in UNIT_PATTERNS:
        found = re.search(pattern, text.strip())
        if found and found.group(1).strip().lower() in UNITS_M:
            return UNITS_M[found.group(1).strip().lower()]
    return UNITS_M.get(text.strip().lower())


def _name(text: str) -> str:
    return re.sub(r"[\(\[].*?[\)\]]|\bin\s+\S+\s*$", "", text).strip().strip('"').lower()


def text_table(path: Path) -> TextTable | None:
    """The numeric table of a text file with two or three columns, or None where the file
    is binary or holds no such table (a matrix of heights, an XYZ point cloud: left to
    SurfaceTopography)."""
    try:
        if path.stat().st_size > MAX_BYTES:
            return None
        text = _decode(path.read_bytes())
    except OSError as exc:
        raise MeasurementError(f"{path}: cannot be read ({exc.strerror or exc})") from None
    if text is None:
        return None
    lines = text.splitlines()
    rows = [_row(line) for line in lines]
    # The table: the longest run of rows of two or three numbers; inside it, a row short of
    # the run's width has lost its last cells to missing points.
    best, start, width = (0, 0, 0), None, 0
    for i in range(len(rows) + 1):
        row = rows[i] if i < len(rows) else None
        if start is not None and not (row is not None and len(row) <= width):
            if i - start > best[1] - best[0]:
                best = (start, i, width)
            start = None
        if start is None and row is not None and len(row) in TABLE_COLUMNS:
            start, width = i, len(row)
    first, last, width = best
    if last - first < 3:
        return None
    values = np.array([row + [np.nan] * (width - len(row)) for row in rows[first:last]], dtype=float)
    if width == 3 and not _has_index_column(values):
        return None  # x, y, z: an areal point cloud
    header_at = next((i for i in range(first - 1, -1, -1) if lines[i].strip() and _single_number(lines[i]) is None),
                     None)
    names: list[str | None] = [None] * width
    units: list[float | None] = [None] * width
    preamble_end = first
    if header_at is not None:
        header = _cells(lines[header_at])
        if len(header) >= width or all(_unit(c) is not None for c in header):
            header = (header + [""] * width)[:width]
            names = [None if _name(c) in UNITS_M else (_name(c) or None) for c in header]
            units = [_unit(c) for c in header]
            preamble_end = header_at
    preamble = tuple(tuple(_cells(line)) for line in lines[:preamble_end] if _cells(line))
    return TextTable(values, tuple(names), tuple(units), preamble)


def _single_number(line: str) -> float | None:
    cells = _cells(line)
    return _number(cells[0], False) if len(cells) == 1 else None


def _has_index_column(values: np.ndarray) -> bool:
    first = values[:, 0]
    return bool(np.all(np.isfinite(first)) and np.all(np.diff(first) == 1) and first[0] == np.round(first[0]))


def _columns(table: TextTable) -> tuple[int, int]:
    """(lateral, height) column indices: by their names where the header gives them, else
    the last two columns (a first column counting 0, 1, 2, … is an index)."""
    names = [n or "" for n in table.names]

    def find(candidates, exclude=()):
        for candidate in candidates:
            for i, name in enumerate(names):
                if i not in exclude and (name == candidate or name.startswith(candidate + " ")):
                    return i
        return None

    lateral = find(LATERAL_NAMES)
    height = find(HEIGHT_NAMES, exclude=(lateral,))
    if lateral is not None and height is not None:
        return lateral, height
    width = table.values.shape[1]
    return width - 2, width - 1


def instrument_parameters(preamble: tuple[tuple[str, ...], ...]) -> dict[str, float]:
    """Roughness results the instrument wrote in its preamble (`Ra,12.3,nm`, `Ra (Å),123`,
    `Ra 0.018 µm`), in metres."""
    found = {}
    for cells in preamble:
        parts = list(cells) if len(cells) > 1 else cells[0].split() if cells else []
        if len(parts) < 2:
            continue
        key = _name(parts[0]).replace(" ", "")
        if not INSTRUMENT_PARAMETER.match(key):
            continue
        value = _number(parts[1], False)
        if value is None or not np.isfinite(value):
            continue
        unit = _unit(parts[0]) or (_unit(parts[2]) if len(parts) > 2 else None)
        if unit is not None:
            found[parts[0].split("(")[0].split("[")[0].strip()] = value * unit
    return found


def even_profile(x: np.ndarray, z: np.ndarray, meta: dict, where: str) -> Heightmap:
    """A profile on an even grid from increasing positions x (metres): as it is where the
    spacing is even to 1e-4 of itself (what a printed position's rounding leaves), else
    resampled linearly at 1/RESAMPLE_REFINEMENT of the median spacing, fine enough that the
    grid's means are the piecewise-linear profile's integrals (Rq within 1e-3 of them)."""
    spacing = np.diff(x)
    if not np.isfinite(z).any():
        raise MeasurementError(f"{where}: no measured point in the height column")
    if not np.all(spacing > 0):
        raise MeasurementError(f"{where}: the lateral positions must increase from row to row")
    step = float(np.median(spacing))
    if np.ptp(spacing) <= 1e-4 * step:
        return Heightmap(x_m=x - x[0], y_m=np.array([0.0]), z_m=np.asarray(z, dtype=float)[None, :],
                         meta={**meta, "feed_axis": "x"})
    measured = np.isfinite(z)
    span = (x[-1] - x[0]) / step
    if not span <= UNEVEN_LIMIT * len(x):
        raise MeasurementError(f"{where}: the positions are too uneven to resample (spacings from {spacing.min():.3g} to "
                               f"{spacing.max():.3g} m): a profile's sampling varies by a few per cent, not by factors")
    count = int(round(span * RESAMPLE_REFINEMENT)) + 1
    grid = x[0] + np.arange(count) * ((x[-1] - x[0]) / (count - 1))
    heights = np.interp(grid, x[measured], z[measured])
    # a resampled point between two measured ones only: none bridges a missing point
    gap = np.interp(grid, x, (~measured).astype(float)) > 0
    heights[gap] = np.nan
    return Heightmap(x_m=grid - grid[0], y_m=np.array([0.0]), z_m=heights[None, :],
                     meta={**meta, "feed_axis": "x",
                           "resampled": {"from_points": int(len(x)), "median_spacing_m": step,
                                         "spacing_m": float(grid[1] - grid[0]),
                                         "method": f"linear, at 1/{RESAMPLE_REFINEMENT} of the median spacing"}})


def unit_m(option: str, unit: str) -> float:
    """A unit the user names, in metres; MeasurementError naming the option otherwise."""
    if unit.strip().lower() not in UNITS_M:
        raise MeasurementError(f"{option} {unit!r}: one of m, mm, um, nm (or µm, Å, in)")
    return UNITS_M[unit.strip().lower()]


def read_text_profile(path: Path, table: TextTable, height_unit: str | None = None,
                      lateral_unit: str | None = None) -> Heightmap:
    """The profile of a text table in metres. Units from the file where it gives them;
    where it does not, height_unit (and lateral_unit, default the height unit) must."""
    lateral, height = _columns(table)
    given = {option: unit_m(option, unit) for option, unit in (("--height-unit", height_unit),
                                                               ("--lateral-unit", lateral_unit)) if unit is not None}
    z_unit = table.units[height] or given.get("--height-unit")
    # a file without any unit: the positions in the height's unit unless told otherwise
    x_unit = table.units[lateral] or given.get("--lateral-unit") or (
        given.get("--height-unit") if table.units[height] is None else None)
    if z_unit is None or x_unit is None:
        raise MeasurementError(f"{path}: the file names no unit for its {'height' if z_unit is None else 'lateral'} "
                               "column: give --height-unit (and --lateral-unit where the positions are in another unit)")
    x = table.values[:, lateral] * x_unit
    if not np.all(np.isfinite(x)):
        raise MeasurementError(f"{path}: a row has no lateral position")
    names = {"lateral": table.names[lateral], "height": table.names[height]}
    meta = {"source": path.name, "format": "profile text", "columns": names}
    found = instrument_parameters(table.preamble)
    if found:
        meta["instrument"] = {"parameters_m": found}
    return even_profile(x, table.values[:, height] * z_unit, meta, str(path))
