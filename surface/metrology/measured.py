"""Measured surfaces and profiles in: any file SurfaceTopography reads (Wyko/Veeco .opd,
Bruker .opdx, Zygo MetroPro .dat and .datx, .x3p, Sensofar .plu, Digital Surf .sur, FRT,
TrueMap, Mitutoyo .xlsx, plain matrix text, ...), stylus and profiler text exports (surface.metrology.profile_text:
preamble sections, units in the header or on a line of their own, missing points) and our
own .npz, as a Heightmap in metres with its physical sizes.

Missing points stay NaN, through filtering and parameters (surface.metrology.iso). A profile is a
one-row Heightmap, also where the instrument stored it as a one-row (or one-column) map.
A profile sampled at uneven positions is resampled linearly onto an even grid
(profile_text.even_profile; ISO 16610 filters are defined on one), and says so in its meta. Where the
file carries the instrument's own roughness parameters and cut-off, they are kept in
meta["instrument"] for the analysis to report beside ours.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from surface.metrology.heightmap import Heightmap
from surface.metrology.profile_text import UNITS_M, even_profile, read_text_profile, text_table, unit_m
from twin.core.errors import MeasurementError, SurfaceError
from twin.core.units import in_unit


def read_measurement(path: str | Path, spacing_m: float | None = None, height_unit: str | None = None,
                     lateral_unit: str | None = None) -> Heightmap:
    """Read a measured surface or profile (what SurfaceTopography reads, .x3p of either
    revision, profile text tables, our .npz).

    Parameters
    ----------
    path : str or Path
        The instrument's file.
    spacing_m : float, optional
        The grid spacing, m, for a file that does not carry it (a plain matrix).
    height_unit, lateral_unit : str, optional
        m, mm, um, nm (µm, Å, in) for files without units; the lateral default is the
        height unit. A file that carries its own units is read with its own.

    Returns
    -------
    Heightmap
        Heights and coordinates in m, missing points as NaN, the file's metadata.

    Raises
    ------
    MeasurementError
        For a file that cannot be read as a surface or profile (exit 2 at the CLI).
    """
    path = Path(path)
    if not path.is_file():
        raise MeasurementError(f"{path}: no such file")
    if path.suffix.lower() == ".npz":
        try:
            return Heightmap.load(path)
        except SurfaceError:
            pass  # not ours: SurfaceTopography reads numpy containers too
    table = text_table(path)
    if table is not None:
        return read_text_profile(path, table, height_unit, lateral_unit)
    try:
        return _as_profile(_read_topography(path, spacing_m, height_unit))
    except MeasurementError:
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
        raise MeasurementError(f"{path}: not a readable .x3p file ({type(exc).__name__}: {exc})") from None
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
                raise MeasurementError(f"{path}: the file carries no {'lateral size' if channel.physical_sizes is None else 'unit'}: "
                                       "give --spacing-um and --height-unit (m, mm, um, nm)")
            given = {"physical_sizes": tuple(n * spacing_m / unit_m("--height-unit", height_unit) for n in channel.nb_grid_pts),
                     "unit": height_unit}
        topography = channel.topography(**given)
        factor = get_unit_conversion_factor(topography.unit, "m")
        heights = topography.heights()
    except MeasurementError:
        raise
    except Exception as exc:  # noqa: BLE001 - the readers raise anything on a foreign file
        detail = " ".join(str(exc).split())
        raise MeasurementError(f"{path}: not a surface file SurfaceTopography can read "
                               f"({type(exc).__name__}: {detail[:240]}{'…' if len(detail) > 240 else ''})") from None
    heights = np.ma.filled(np.ma.masked_invalid(np.ma.asarray(heights, dtype=float)), np.nan) * factor
    sizes = np.atleast_1d(topography.physical_sizes).astype(float) * factor
    counts = np.atleast_1d(topography.nb_grid_pts)
    meta = {"source": path.name, "format": type(reader).__name__.removesuffix("Reader"),
            "unit_in_file": topography.unit, **_instrument(channel.info)}
    if heights.ndim == 1:
        if not topography.is_uniform:
            return even_profile(np.asarray(topography.positions(), dtype=float) * factor, heights, meta, str(path))
        x = np.arange(counts[0]) * sizes[0] / counts[0]
        return Heightmap(x_m=x, y_m=np.array([0.0]), z_m=heights[None, :], meta={**meta, "feed_axis": "x"})
    # An x3p's axis offsets place the patch on the part (SurfaceTopography keeps them raw).
    axes = (topography.info.get("raw_metadata") or {}).get("Record1", {}).get("Axes", {})
    x0, y0 = (float(axes.get(a, {}).get("Offset") or 0.0) for a in ("CX", "CY"))
    # SurfaceTopography indexes heights [x, y]; a Heightmap's rows are y.
    x = x0 + np.arange(counts[0]) * sizes[0] / counts[0]
    y = y0 + np.arange(counts[1]) * sizes[1] / counts[1]
    return Heightmap(x_m=x, y_m=y, z_m=np.ascontiguousarray(heights.T), meta=meta)


def _as_profile(surface: Heightmap) -> Heightmap:
    """A one-row or one-column map is the profile it holds."""
    if surface.z_m.ndim == 2 and surface.z_m.shape[1] == 1 and surface.z_m.shape[0] > 1:
        return Heightmap(x_m=surface.y_m - surface.y_m[0], y_m=np.array([0.0]), z_m=surface.z_m.T.copy(),
                         meta={**surface.meta, "feed_axis": "x", "stored_as": "one-column map"})
    if surface.z_m.shape[0] == 1 and "feed_axis" not in surface.meta:
        return Heightmap(surface.x_m, surface.y_m, surface.z_m, {**surface.meta, "feed_axis": "x",
                                                                 "stored_as": "one-row map"})
    return surface


def _instrument(info: dict | None) -> dict:
    """The instrument's own results where the reader passes them on (Mitutoyo's
    roughness_metrics and cut-off): parameters in metres, λc in mm."""
    raw = (info or {}).get("raw_metadata") or {}
    found = {}
    for entry in raw.get("roughness_metrics") or []:
        try:
            found[str(entry["key"])] = float(entry["value"]) * UNITS_M[str(entry["unit"]).strip().lower()]
        except (KeyError, TypeError, ValueError):
            continue  # a parameter without a length unit (Rsk, Rmr) is not compared
    cut_off = raw.get("cut_off") or {}
    out = {}
    if found:
        out["parameters_m"] = found
    try:
        out["lc_mm"] = in_unit(float(cut_off["value"]) * UNITS_M[str(cut_off["unit"]).strip().lower()], "mm")
    except (KeyError, TypeError, ValueError):
        pass
    vendor = ((info or {}).get("instrument") or {}).get("vendor")
    return {"instrument": {**out, **({"vendor": vendor} if vendor else {})}} if out or vendor else {}
