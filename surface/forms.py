"""Part forms: the design surface z(x, y) an optic is cut to (SPEC §14), with its slope and
curvature from the same closed forms.

- Even asphere (ISO 10110-12): z(r) = c·r² / (1 + √(1 − (1+k)·c²·r²)) + Σ A_2i·r^2i,
  c = 1/R (R = ∞: a flat), k the conic constant (0 a sphere, −1 a paraboloid). With
  s = √(1 − (1+k)c²r²) the conic term's slope is c·r/s and its second derivative c/s³.
  A conic has real sag only where (1+k)c²r² ≤ 1: a form whose clear aperture reaches past
  that radius is refused, naming it.
- Freeform: a base asphere plus Zernike terms in the ISO 24157 / ANSI Z80.28 convention
  (single index j = (n(n+2) + m)/2, orthonormal over the unit disk: unit RMS), over a
  normalisation radius; the terms are the form metrology's compiled ones, their
  radial/azimuthal derivatives prysm's (`prysm.polynomials`, MIT), whose ANSI ordering and
  normalisation the tests check against ours.

Heights are positive towards the tool (+z out of the part); x, y from the part's axis,
which the decentre moves. SI units throughout.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import numpy as np

from twin.core.errors import SurfaceError
from twin.core.units import in_unit
from twin.model.sections import EVEN_ORDERS, Part, conic_reach


@dataclass(frozen=True)
class EvenAsphere:
    """An ISO 10110-12 even asphere (a sphere with conic 0 and no coefficients, a flat
    with radius inf) over a clear aperture (a radius), its axis at `decentre`."""

    radius: float = np.inf  # vertex radius of curvature R, m (positive: centre of curvature towards +z)
    conic: float = 0.0
    coefficients: dict[int, float] = field(default_factory=dict)  # order 2i -> A_2i, m^(1−2i)
    aperture: float = 6.35e-3  # clear-aperture radius, m
    decentre: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self):
        bad = sorted(set(self.coefficients) - set(EVEN_ORDERS))
        if bad:
            raise SurfaceError(f"part.coefficients: orders {bad} are not even asphere terms (A4 … A20)")
        if not (np.isfinite(self.aperture) and self.aperture > 0):
            raise SurfaceError(f"part.clear_aperture: {self.aperture!r} m must be a positive radius")
        reach = self.real_sag_radius
        if reach < self.aperture:
            raise SurfaceError(f"part.conic = {self.conic:g} with radius {self.radius:g} m has real sag only out to "
                               f"r = {in_unit(reach, 'mm'):.6g} mm, inside the clear aperture {in_unit(self.aperture, 'mm'):.6g} mm")

    @property
    def curvature(self) -> float:
        return 0.0 if np.isinf(self.radius) else 1.0 / self.radius

    @property
    def real_sag_radius(self) -> float:
        return conic_reach(self.radius, self.conic)

    @classmethod
    def of(cls, part: Part) -> "EvenAsphere":
        """The base form of a case's [part] (its Zernike terms apart: design_of)."""
        return cls(part.radius, part.conic, part.coefficients, part.aperture)

    def profile(self, r: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(z, dz/dr, d²z/dr²) at radii r from the axis."""
        r = np.asarray(r, dtype=float)
        c = self.curvature
        s = np.sqrt(np.maximum(1.0 - (1.0 + self.conic) * c * c * r * r, 0.0))
        z, dz, d2z = c * r * r / (1.0 + s), np.divide(c * r, s, out=np.zeros_like(r), where=s > 0), c / s ** 3
        for order, a in self.coefficients.items():
            z = z + a * r ** order
            dz = dz + order * a * r ** (order - 1)
            d2z = d2z + order * (order - 1) * a * r ** (order - 2)
        return z, dz, d2z

    def principal_curvatures(self, r: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(meridional, sagittal) curvature of the surface of revolution at r, 1/m:
        z''/(1+z'²)^{3/2} and z'/(r·√(1+z'²)) (on the axis both z''(0))."""
        r = np.asarray(r, dtype=float)
        _, dz, d2z = self.profile(r)
        w = np.sqrt(1.0 + dz * dz)
        sagittal = np.divide(dz, r * w, out=np.array(d2z, dtype=float), where=r > 0)
        return d2z / w ** 3, sagittal

    def sag(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        return self.profile(np.hypot(np.asarray(x) - self.decentre[0], np.asarray(y) - self.decentre[1]))[0]

    def gradient(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        dx, dy = np.asarray(x) - self.decentre[0], np.asarray(y) - self.decentre[1]
        r = np.hypot(dx, dy)
        dz = self.profile(r)[1]
        ratio = np.divide(dz, r, out=np.zeros_like(r), where=r > 0)
        return ratio * dx, ratio * dy


def zernike_nm(j: int) -> tuple[int, int]:
    """(n, m) of the ISO 24157 / ANSI single index j."""
    from prysm.polynomials import ansi_j_to_nm

    return ansi_j_to_nm(j)


@dataclass(frozen=True)
class ZernikeFreeform:
    """A base asphere plus Σ c_j·Z_j(r/ρ, θ) (ANSI j, orthonormal Z_j, c_j in m) over the
    normalisation radius ρ (default the clear aperture)."""

    base: EvenAsphere
    terms: dict[int, float]
    normalisation_radius: float | None = None

    @property
    def rho(self) -> float:
        return self.base.aperture if self.normalisation_radius is None else self.normalisation_radius

    @property
    def aperture(self) -> float:
        return self.base.aperture

    def _polar(self, x, y):
        dx, dy = np.asarray(x, float) - self.base.decentre[0], np.asarray(y, float) - self.base.decentre[1]
        return np.hypot(dx, dy) / self.rho, np.arctan2(dy, dx)

    def departure(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Σ c_j·Z_j at (x, y): the sag less the base's (the compiled terms of the form metrology)."""
        from surface.metrology.form import zernike_basis

        x, y = np.broadcast_arrays(np.asarray(x, float), np.asarray(y, float))
        js = sorted(self.terms)
        u = (x.ravel() - self.base.decentre[0]) / self.rho
        v = (y.ravel() - self.base.decentre[1]) / self.rho
        basis = zernike_basis([zernike_nm(j) for j in js], u, v)
        return (basis @ np.array([self.terms[j] for j in js])).reshape(x.shape)

    def sag(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        return self.base.sag(x, y) + self.departure(x, y)

    @property
    def orders(self) -> tuple[int, ...]:
        """The azimuthal orders |m| of the terms."""
        return tuple(sorted({abs(zernike_nm(j)[1]) for j in self.terms}))

    def gradient(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """∂z/∂x, ∂z/∂y: the base's plus each term's (∂Z/∂ρ, ∂Z/∂θ) from prysm turned into x, y."""
        from prysm.polynomials import zernike_nm_der

        gx, gy = self.base.gradient(x, y)
        rho, theta = self._polar(x, y)
        for j, c in self.terms.items():
            d_rho, d_theta = zernike_nm_der(*zernike_nm(j), rho, theta, norm=True)
            d_r = d_rho / self.rho
            d_t = np.divide(d_theta, rho * self.rho, out=np.zeros_like(rho), where=rho > 0)
            gx = gx + c * (d_r * np.cos(theta) - d_t * np.sin(theta))
            gy = gy + c * (d_r * np.sin(theta) + d_t * np.cos(theta))
        return gx, gy


ORDER_SHARE = 1e-3  # an azimuthal order counts where its amplitude exceeds this share of the largest
ORDER_RADII, ORDER_ANGLES = 16, 512  # circles and points a circle the orders are read on


def _centred(heights) -> tuple[np.ndarray, np.ndarray]:
    """A map's x and y from its middle (where a sag map puts the part's axis)."""
    return (heights.x_m - (heights.x_m[0] + heights.x_m[-1]) / 2,
            heights.y_m - (heights.y_m[0] + heights.y_m[-1]) / 2)


@dataclass(frozen=True)
class SagMap:
    """A design given as a sag map (a Heightmap read from a file, its middle on the part's
    axis) over a base asphere the X–Z path follows: the departure is the map less the base,
    interpolated bicubically (scipy's RectBivariateSpline)."""

    base: EvenAsphere
    heights: object  # Heightmap

    @property
    def aperture(self) -> float:
        return self.base.aperture

    @functools.cached_property
    def _spline(self):
        from scipy.interpolate import RectBivariateSpline

        x, y = _centred(self.heights)
        xx, yy = np.meshgrid(x, y)
        return RectBivariateSpline(y, x, self.heights.z_m - self.base.sag(xx, yy), kx=3, ky=3)

    def departure(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        x, y = np.broadcast_arrays(np.asarray(x, float), np.asarray(y, float))
        return self._spline(y.ravel(), x.ravel(), grid=False).reshape(x.shape)

    def sag(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        return self.base.sag(x, y) + self.departure(x, y)

    @property
    def orders(self) -> tuple[int, ...]:
        """The azimuthal orders the departure holds: along ORDER_RADII circles inside the
        aperture, those whose Fourier amplitude exceeds ORDER_SHARE of the largest."""
        r = self.aperture * np.arange(1, ORDER_RADII + 1) / ORDER_RADII
        phi = 2 * np.pi * np.arange(ORDER_ANGLES) / ORDER_ANGLES
        rings = self.departure(np.outer(r, np.cos(phi)), np.outer(r, np.sin(phi)))
        amplitude = np.abs(np.fft.rfft(rings, axis=1)).max(axis=0)
        return tuple(int(m) for m in np.flatnonzero(amplitude > ORDER_SHARE * amplitude.max()))

    @classmethod
    def read(cls, part: Part) -> "SagMap":
        """The part's sag_file, refused (SurfaceError naming part.sag_file) without sizes and
        units, short of the clear aperture, or with a missing point inside it."""
        from surface.metrology.measured import read_measurement

        try:
            heights = read_measurement(part.sag_file)
        except SurfaceError as exc:
            raise SurfaceError(f"part.sag_file: {exc}") from None
        half = min(np.ptp(heights.x_m), np.ptp(heights.y_m)) / 2
        if half < part.aperture:
            raise SurfaceError(f"part.sag_file: the map spans ±{in_unit(half, 'mm'):.6g} mm about its middle; the clear "
                               f"aperture needs ±{in_unit(part.aperture, 'mm'):.6g} mm")
        xx, yy = np.meshgrid(*_centred(heights))
        missing = int((~np.isfinite(heights.z_m) & (np.hypot(xx, yy) <= part.aperture)).sum())
        if missing:
            raise SurfaceError(f"part.sag_file: {missing} missing points inside the clear aperture; a design needs none")
        return cls(EvenAsphere.of(part), heights)


FREEFORMS = (ZernikeFreeform, SagMap)  # the designs that are no surface of revolution


def design_of(part: Part) -> EvenAsphere | ZernikeFreeform | SagMap:
    """A case's [part]: its even asphere, plus its Zernike terms or its sag map where given."""
    base = EvenAsphere.of(part)
    if part.sag_file is not None:
        return SagMap.read(part)
    return ZernikeFreeform(base, part.zernike) if part.zernike else base
