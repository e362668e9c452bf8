"""Surface files: false-colour PNG, ISO 25178-72 .x3p (x3pio), triangle mesh (trimesh)."""

from __future__ import annotations

import io
import math
import os
from datetime import datetime, timezone
from typing import TYPE_CHECKING

import numpy as np
import x3pio

from surface.metrology.heightmap import Heightmap
from twin.core.rendering import subplots
from twin.core.units import SCALES, in_unit

if TYPE_CHECKING:
    import trimesh

MESH_MAX_SIDE = 400  # points per side: a mesh is for looking at, the npz/x3p keep every point


CLIP_PERCENT = 0.5  # colour scale from this percentile to 100 minus it: one spike does not take it
MIN_ASPECT = 0.25  # a patch narrower than this (height / width) is drawn stretched, and says so


def y_stretch(surface: Heightmap) -> float:
    """How much a drawing stretches the patch's y over its x: 1 (equal aspect) unless the
    patch is narrower than MIN_ASPECT, then so much that it is drawn MIN_ASPECT tall."""
    ratio = max(np.ptp(surface.y_m), surface.spacing[1]) / max(np.ptp(surface.x_m), surface.spacing[0])
    return max(1.0, MIN_ASPECT / ratio)


def stretch_note(stretch: float) -> str:
    return f" (y stretched {stretch:.2g}×)" if stretch > 1.0 else ""


def surface_figure(surface: Heightmap, title: str):
    """Heights in nm over the patch in µm: the colour scale clipped to the 0.5–99.5 %
    percentiles (stated in the title), a long thin patch stretched to stay readable (stated in
    the title) and drawn antialiased (no moiré from a grid finer than the pixels), a colour
    bar as tall as the image and a scale bar along x."""
    z = in_unit(surface.levelled().z_m, "nm")
    x, y = in_unit(surface.x_m, "um"), in_unit(surface.y_m, "um")
    ratio = np.ptp(y) / max(np.ptp(x), 1e-12)
    stretch = y_stretch(surface)
    # "compressed": the layout for fixed-aspect images, the colour bar kept beside the image.
    fig, ax = subplots(figsize=(9, 1.6 + 7.5 * max(ratio, MIN_ASPECT)), layout="compressed")
    low, high = np.percentile(z, [CLIP_PERCENT, 100 - CLIP_PERCENT])
    image = ax.imshow(z, origin="lower", extent=(x[0], x[-1], y[0], y[-1]), cmap="viridis", vmin=low, vmax=high,
                      aspect=stretch, interpolation="antialiased")
    clipped = (z < low).mean() + (z > high).mean()
    # The clipped share goes in the title: a colour-bar label taller than a thin patch would
    # make the layout shrink the image.
    fig.colorbar(image, ax=ax, fraction=0.025, pad=0.015, label="height (nm)")
    bar = 10 ** np.floor(np.log10(np.ptp(x) / 4))
    ax.plot([x[0] + 0.05 * np.ptp(x), x[0] + 0.05 * np.ptp(x) + bar], [y[0] + 0.15 * np.ptp(y)] * 2,
            color="white", lw=3)
    ax.annotate(f"{bar:g} µm", (x[0] + 0.05 * np.ptp(x) + bar / 2, y[0] + 0.15 * np.ptp(y)), xytext=(0, 3),
                textcoords="offset points", color="white", ha="center", va="bottom", fontsize=8)
    ax.set(xlabel=f"{surface.meta.get('x_axis', 'x')} (µm)", ylabel=f"{surface.meta.get('y_axis', 'y')} (µm)",
           title=title + stretch_note(stretch) + (f"; colours clip {clipped:.1%} of the points" if clipped else ""))
    return fig


def _record_date() -> datetime:
    """Now, or SOURCE_DATE_EPOCH where set (reproducible builds' convention: then equal
    surfaces give equal files)."""
    epoch = os.environ.get("SOURCE_DATE_EPOCH")
    return datetime.fromtimestamp(int(epoch), tz=timezone.utc) if epoch else datetime.now(timezone.utc)


def x3p_bytes(surface: Heightmap, comment: str = "") -> bytes:
    """ISO 5436-2 / ISO 25178-72 file of the heights in metres, in the 'ISO5436 - 2000'
    revision every reader takes (SurfaceTopography, x3pio, verity-x3p), with Record2 (creator
    spindle-twin and its version, date, comment) and the patch's true position as the axis
    offsets."""
    from twin.core.version import __version__

    dx, dy = surface.spacing
    metadata = x3pio.Metadata(date=_record_date(), creator=f"spindle-twin {__version__}",
                              instrument=x3pio.Instrument(manufacturer="spindle-twin", model="simulation",
                                                          serial="none", version=__version__),
                              comment=comment or None)
    layer = x3pio.Surface.from_array(surface.z_m, x_scale=dx, y_scale=dy, revision=x3pio.Revision.ISO5436_2000,
                                     metadata=metadata, coordinate_system=x3pio.CoordinateSystem.VIEW,
                                     placement=x3pio.Placement(offset=[float(surface.x_m[0]), float(surface.y_m[0]), 0.0]))
    buffer = io.BytesIO()
    layer.save(buffer)
    return buffer.getvalue()


STL_UNIT_SCALE = SCALES["mm"]  # STL carries no unit; CAD viewers read millimetres
STL_RELIEF = 0.05  # auto exaggeration: the height range drawn as 5 % of the shorter side


def stl_exaggeration(surface: Heightmap) -> float:
    """The 1-2-5 vertical exaggeration that draws the height range (nm) at about STL_RELIEF
    of the patch's shorter side (mm): nm heights on a mm plate are invisible at 1:1."""
    side = min(np.ptp(surface.x_m), np.ptp(surface.y_m))
    relief = float(np.ptp(surface.z_m))
    if relief == 0 or side == 0:
        return 1.0
    wanted = STL_RELIEF * side / relief
    exponent = math.floor(math.log10(wanted))
    return max(m * 10.0**exponent for m in (1.0, 2.0, 5.0) if m * 10.0**exponent <= wanted)


def mesh(surface: Heightmap, exaggeration: float = 1.0, unit_scale: float = 1.0) -> trimesh.Trimesh:
    """Triangulated patch, subsampled to at most MESH_MAX_SIDE points a side; lengths times
    unit_scale (1: metres), heights also times exaggeration."""
    sy = max(1, int(np.ceil(len(surface.y_m) / MESH_MAX_SIDE)))
    sx = max(1, int(np.ceil(len(surface.x_m) / MESH_MAX_SIDE)))
    x, y, z = surface.x_m[::sx], surface.y_m[::sy], surface.z_m[::sy, ::sx]
    xx, yy = np.meshgrid(x, y)
    vertices = np.column_stack([xx.ravel(), yy.ravel(), z.ravel() * exaggeration]) * unit_scale
    ny, nx = z.shape
    corner = (np.arange(ny - 1)[:, None] * nx + np.arange(nx - 1)[None, :]).ravel()
    faces = np.vstack([np.column_stack([corner, corner + 1, corner + nx + 1]),
                       np.column_stack([corner, corner + nx + 1, corner + nx])])
    import trimesh  # ~0.5 s of imports, for the runs that write a mesh

    return trimesh.Trimesh(vertices=vertices, faces=faces, process=False)


def stl_bytes(surface: Heightmap, exaggeration: float | None = None) -> tuple[bytes, float]:
    """Binary STL in millimetres with heights exaggerated (default stl_exaggeration), and the
    factor, which the 80-byte header also states."""
    factor = stl_exaggeration(surface) if exaggeration is None else exaggeration
    data = bytearray(mesh(surface, factor, STL_UNIT_SCALE).export(file_type="stl"))
    # A binary header must not begin with "solid" (readers would take it for ASCII).
    data[:80] = f"spindle-twin surface, unit mm, heights x{factor:g}".encode().ljust(80)[:80]
    return bytes(data), factor
