"""Measured surfaces and profiles in: any file SurfaceTopography reads (Wyko/Veeco .opd,
Zygo MetroPro .dat and .datx, .x3p, Sensofar .plu, Digital Surf .sur, plain matrix and xyz
text, ...), stylus-profilometer CSV (Dektak's layout: a lateral column and a height column,
units in the header) and our own .npz, as a Heightmap in metres with its physical sizes.
Missing points stay NaN; a profile is a one-row Heightmap.
"""

from __future__ import annotations

import csv
import io
import re
from pathlib import Path

import numpy as np

from surface.heightmap import Heightmap
from twin.errors import SurfaceError

# Length units as profilometers write them in CSV headers, in metres.
UNITS_M = {"m": 1.0, "mm": 1e-3, "um": 1e-6, "µm": 1e-6, "μm": 1e-6, "nm": 1e-9, "a": 1e-10, "å": 1e-10,
           "angstrom": 1e-10, "ang": 1e-10}


def read_measurement(path: str | Path, spacing_m: float | None = None, height_unit: str | None = None) -> Heightmap:
    """The surface or profile in the file, heights and coordinates in metres; SurfaceError
    (exit 2 at the CLI) for a file that cannot be read as one. spacing_m and height_unit
    are for files that do not carry them (a plain matrix of numbers)."""
    path = Path(path)
    if not path.is_file():
        raise SurfaceError(f"{path}: no such file")
    if path.suffix.lower() == ".npz":
        try:
            return Heightmap.load(path)
        except SurfaceError:
            pass  # not ours: SurfaceTopography reads numpy containers too
    if path.suffix.lower() == ".csv":
        return read_profile_csv(path)
    try:
        return _read_topography(path, spacing_m, height_unit)
    except SurfaceError:
        if path.suffix.lower() != ".x3p":
            raise
        return _read_x3p(path)  # SurfaceTopography reads only the ISO5436-2000 revision


def _read_x3p(path: Path) -> Heightmap:
    import x3pio

    try:
        record = x3pio.read(path)
        layer = record.layers[0]
        z = np.where(np.asarray(layer.valid, dtype=bool), np.asarray(layer.z, dtype=float), np.nan)
        dx, dy = record.header.x.increment, record.header.y.increment
    except Exception as exc:  # noqa: BLE001 - any reader failure is a file we cannot take
        raise SurfaceError(f"{path}: not a readable .x3p file ({type(exc).__name__}: {exc})") from None
    offset = record.placement.offset if record.placement is not None else (0.0, 0.0, 0.0)
    x = offset[0] + dx * np.arange(z.shape[1])
    y = offset[1] + dy * np.arange(z.shape[0])
    return Heightmap(x_m=x, y_m=y, z_m=z, meta={"source": path.name, "format": f"x3p ({record.revision.value})"})


def _read_topography(path: Path, spacing_m: float | None, height_unit: str | None) -> Heightmap:
    from SurfaceTopography import open_topography
    from SurfaceTopography.Support.UnitConversion import get_unit_conversion_factor

    try:
        reader = open_topography(str(path))
        channel = reader.default_channel
        given = {}
        if channel.physical_sizes is None or channel.unit is None:
            if spacing_m is None or height_unit is None:
                raise SurfaceError(f"{path}: the file carries no {'lateral size' if channel.physical_sizes is None else 'unit'}: "
                                   "give --spacing-um and --height-unit (m, mm, um, nm)")
            given = {"physical_sizes": tuple(n * spacing_m / UNITS_M[height_unit] for n in channel.nb_grid_pts),
                     "unit": height_unit}
        topography = channel.topography(**given)
        factor = get_unit_conversion_factor(topography.unit, "m")
        heights = topography.heights()
    except SurfaceError:
        raise
    except Exception as exc:  # noqa: BLE001 - the readers raise anything on a foreign file
        detail = " ".join(str(exc).split())
        raise SurfaceError(f"{path}: not a surface file SurfaceTopography can read "
                           f"({type(exc).__name__}: {detail[:240]}{'…' if len(detail) > 240 else ''})") from None
    heights = np.ma.filled(np.ma.masked_invalid(np.ma.asarray(heights, dtype=float)), np.nan) * factor
    sizes = np.atleast_1d(topography.physical_sizes).astype(float) * factor
    counts = np.atleast_1d(topography.nb_grid_pts)
    meta = {"source": path.name, "format": type(reader).__name__.removesuffix("Reader"),
            "unit_in_file": topography.unit}
    if heights.ndim == 1:
        x = np.arange(counts[0]) * sizes[0] / counts[0]
        return Heightmap(x_m=x, y_m=np.array([0.0]), z_m=heights[None, :], meta={**meta, "feed_axis": "x"})
    # An x3p's axis offsets place the patch on the part (SurfaceTopography keeps them raw).
    axes = (topography.info.get("raw_metadata") or {}).get("Record1", {}).get("Axes", {})
    x0, y0 = (float(axes.get(a, {}).get("Offset") or 0.0) for a in ("CX", "CY"))
    # SurfaceTopography indexes heights [x, y]; a Heightmap's rows are y.
    x = x0 + np.arange(counts[0]) * sizes[0] / counts[0]
    y = y0 + np.arange(counts[1]) * sizes[1] / counts[1]
    return Heightmap(x_m=x, y_m=y, z_m=np.ascontiguousarray(heights.T), meta=meta)


def _unit_of(header: str) -> float | None:
    found = re.search(r"[\(\[]\s*([A-Za-zµμÅå]+)\s*[\)\]]", header)
    return UNITS_M.get(found.group(1).lower()) if found else None


def read_profile_csv(path: Path) -> Heightmap:
    """A stylus profile: the last header row naming at least two columns with units in
    brackets, e.g. Dektak's `Lateral(µm),Total Profile(Å)`; the first such pair is
    (lateral, height). Preamble rows before it are skipped."""
    try:
        text = path.read_text(encoding="utf-8-sig", errors="replace")
    except OSError as exc:
        raise SurfaceError(f"{path}: cannot be read ({exc.strerror or exc})") from None
    rows = list(csv.reader(io.StringIO(text)))
    for start, row in enumerate(rows):
        units = [_unit_of(cell) for cell in row]
        if sum(u is not None for u in units) >= 2:
            break
    else:
        raise SurfaceError(f"{path}: no header row with a lateral and a height column and their units "
                           "in brackets, e.g. Lateral(um),Height(nm)")
    lateral, height = [i for i, u in enumerate(units) if u is not None][:2]
    values = []
    for row in rows[start + 1:]:
        try:
            values.append((float(row[lateral]), float(row[height]) if row[height].strip() else np.nan))
        except (ValueError, IndexError):
            continue  # footers and blank lines
    if len(values) < 3:
        raise SurfaceError(f"{path}: fewer than 3 numeric rows under its header")
    data = np.array(values)
    x = data[:, 0] * units[lateral]
    spacing = np.diff(x)
    if not np.all(spacing > 0) or np.ptp(spacing) > 1e-6 * np.mean(spacing):
        raise SurfaceError(f"{path}: the lateral column must be evenly spaced and increasing")
    return Heightmap(x_m=x - x[0], y_m=np.array([0.0]), z_m=data[None, :, 1] * units[height],
                     meta={"source": path.name, "format": "profile CSV", "feed_axis": "x"})
