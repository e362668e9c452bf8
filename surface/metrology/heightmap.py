"""The Heightmap: a machined patch on a regular grid, and the profiles one takes from it."""

from __future__ import annotations

import json
import zipfile
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from twin.core.errors import SurfaceError
from twin.core.io import npz_bytes
from twin.core.units import in_unit


@dataclass(frozen=True, eq=False)
class Heightmap:
    x_m: np.ndarray  # (nx,) column coordinates
    y_m: np.ndarray  # (ny,) row coordinates
    z_m: np.ndarray  # (ny, nx) heights
    meta: dict = field(default_factory=dict)
    # The generator's height function z(x, y) at any points of the patch, where the
    # surface was generated rather than measured: peak metrics refine extremes with it.
    sampler: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = field(default=None, repr=False)

    @property
    def spacing(self) -> tuple[float, float]:
        """(dx, dy); a profile (one row) reports dy = dx."""
        dx = float(self.x_m[1] - self.x_m[0])
        return dx, (float(self.y_m[1] - self.y_m[0]) if len(self.y_m) > 1 else dx)

    def levelled(self) -> "Heightmap":
        """Least-squares mean plane removed (ISO 25178 F-operation, plane)."""
        xx, yy = np.meshgrid(self.x_m - self.x_m.mean(), self.y_m - self.y_m.mean())
        design = np.column_stack([np.ones(xx.size), xx.ravel(), yy.ravel()])
        measured = np.isfinite(self.z_m.ravel())
        if measured.all():
            coef, *_ = np.linalg.lstsq(design, self.z_m.ravel(), rcond=None)
        else:  # missing points (NaN) stay missing and out of the fit
            coef, *_ = np.linalg.lstsq(design[measured], self.z_m.ravel()[measured], rcond=None)
        x0, y0 = self.x_m.mean(), self.y_m.mean()
        sampler = None
        if self.sampler is not None:
            base = self.sampler

            def sampler(x, y):
                return base(x, y) - (coef[0] + coef[1] * (x - x0) + coef[2] * (y - y0))
        return Heightmap(self.x_m, self.y_m, self.z_m - (design @ coef).reshape(self.z_m.shape), self.meta,
                         sampler)

    def row(self, y: float) -> tuple[np.ndarray, np.ndarray]:
        """Profile along x at the row nearest y: (positions, heights)."""
        i = int(np.argmin(np.abs(self.y_m - y)))
        return self.x_m, self.z_m[i]

    def column(self, x: float) -> tuple[np.ndarray, np.ndarray]:
        """Profile along y at the column nearest x."""
        j = int(np.argmin(np.abs(self.x_m - x)))
        return self.y_m, self.z_m[:, j]

    def circle(self, radius: float, samples: int = 4096) -> tuple[np.ndarray, np.ndarray]:
        """Profile round a circle centred on (0, 0): (angles, heights), bilinear."""
        angle = np.linspace(0, 2 * np.pi, samples, endpoint=False)
        points = np.column_stack([radius * np.sin(angle), radius * np.cos(angle)])
        inside = ((points[:, 0] >= self.y_m[0]) & (points[:, 0] <= self.y_m[-1])
                  & (points[:, 1] >= self.x_m[0]) & (points[:, 1] <= self.x_m[-1]))
        if not inside.all():
            raise SurfaceError(f"circle radius = {in_unit(radius, 'mm'):.4g} mm: leaves the patch")
        from scipy.interpolate import RegularGridInterpolator  # a third of a second to import: on use only

        interp = RegularGridInterpolator((self.y_m, self.x_m), self.z_m)
        return angle, interp(points)

    @classmethod
    def load(cls, path) -> "Heightmap":
        """A heightmap saved by npz_payload (x_m, y_m, z_m, meta_json)."""
        try:
            with np.load(path, allow_pickle=False) as data:
                return cls(x_m=data["x_m"], y_m=data["y_m"], z_m=data["z_m"], meta=json.loads(str(data["meta_json"])))
        except (OSError, KeyError, ValueError, EOFError, zipfile.BadZipFile) as exc:
            raise SurfaceError(f"{path}: not a spindle-twin heightmap ({type(exc).__name__})") from None

    def to_topography(self):
        """This patch as a SurfaceTopography Topography (heights and sizes in m), for its
        chain of analyses: `hm.to_topography().detrend().rms_height_from_area()`."""
        from SurfaceTopography import Topography

        # SurfaceTopography indexes heights [x, y]; ours are [row = y, column = x].
        nx, ny = len(self.x_m), len(self.y_m)
        dx, dy = self.spacing
        return Topography(np.ascontiguousarray(self.z_m.T), physical_sizes=(nx * dx, ny * dy), unit="m",
                          info={"spindle_twin": self.meta, "origin_m": [float(self.x_m[0]), float(self.y_m[0])]})

    @classmethod
    def from_topography(cls, topography, meta: dict | None = None) -> "Heightmap":
        """A Heightmap of a SurfaceTopography Topography (a uniform grid, heights in its
        unit), in metres."""
        from SurfaceTopography.Support.UnitConversion import get_unit_conversion_factor

        factor = get_unit_conversion_factor(topography.unit, "m")
        nx, ny = topography.nb_grid_pts
        sx, sy = (v * factor for v in topography.physical_sizes)
        info = getattr(topography, "info", {}) or {}
        x0, y0 = info.get("origin_m", (0.0, 0.0))
        return cls(x_m=x0 + np.arange(nx) * sx / nx, y_m=y0 + np.arange(ny) * sy / ny,
                   z_m=np.ascontiguousarray(topography.heights().T * factor),
                   meta={**info.get("spindle_twin", {}), **(meta or {})})

    def npz_payload(self) -> bytes:
        return npz_bytes({"x_m": self.x_m, "y_m": self.y_m, "z_m": self.z_m,
                          "meta_json": np.array(json.dumps(self.meta, sort_keys=True))})


def grid(start: float, stop: float, spacing: float) -> np.ndarray:
    count = int(np.floor((stop - start) / spacing + 1e-9)) + 1
    if count < 2:
        raise SurfaceError(f"patch: {stop - start:.4g} m is shorter than one grid spacing {spacing:.4g} m")
    return start + spacing * np.arange(count)
