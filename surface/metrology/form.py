"""Form metrology of an optic, as interferometer software reports it: the surface minus
its design over the clear aperture, after a best-fit alignment (piston and tilt always;
power optional, stated), as PV, RMS, robust PVr, Zernike coefficients and the ISO 10110-5
form tolerance 3/A(B/C).

- Zernike polynomials: ISO 24157 / ANSI Z80.28 single index j = (n(n+2) + m)/2,
  orthonormal over the unit disk (c_j is that term's RMS), evaluated by prysm
  (`prysm.polynomials.zernike_nm_sequence`, MIT); the fit is ours: least squares on the
  clear aperture through the normal equations, accumulated in blocks so that 5 M points
  never hold the whole design matrix.
- PVr (Evans 2009): PV of the 36-term Fringe Zernike fit (Fringe Z1…Z36, prysm's
  Fringe ↔ (n, m) table) plus 3 × the RMS of what the fit leaves.
- ISO 10110-5 3/A(B/C) in fringes of λ/2 at the stated wavelength (632.8 nm unless told):
  A the sagitta error, the PV of the best-fit power term over the aperture (2√3·c₄),
  signed as the power coefficient; B the irregularity, PV left after piston, tilt and
  power; C its rotationally symmetric part (the m = 0 terms of order n ≥ 4 of the fit).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from twin.core.errors import SurfaceError

HE_NE_M = 632.8e-9
BLOCK = 262_144  # points per block of the normal equations: 37 terms × 2 MB
REMOVABLE = {"piston": (0,), "tilt": (1, 2), "power": (4,)}  # ANSI j


def ansi_nm(j: int) -> tuple[int, int]:
    from prysm.polynomials import ansi_j_to_nm

    return ansi_j_to_nm(j)


def fringe_nm(index: int) -> tuple[int, int]:
    """(n, m) of the Fringe (University of Arizona) index, Z1 = piston."""
    from prysm.polynomials import fringe_to_nm

    return fringe_to_nm(index)


def _basis(nms: list[tuple[int, int]], rho: np.ndarray, theta: np.ndarray) -> np.ndarray:
    from prysm.polynomials import zernike_nm_sequence

    return np.array(list(zernike_nm_sequence(nms, rho, theta, norm=True)))


def _on_aperture(x, y, z, aperture: float, centre=(0.0, 0.0)):
    x, y, z = (np.asarray(v, dtype=float).ravel() for v in np.broadcast_arrays(x, y, z))
    rho = np.hypot(x - centre[0], y - centre[1]) / aperture
    keep = (rho <= 1.0) & np.isfinite(z)
    if keep.sum() < 3:
        raise SurfaceError(f"form: {int(keep.sum())} measured points inside the clear aperture "
                           f"({aperture * 1e3:.6g} mm radius); a fit needs more")
    return rho[keep], np.arctan2(y[keep] - centre[1], x[keep] - centre[0]), z[keep]


def fit(rho: np.ndarray, theta: np.ndarray, z: np.ndarray, nms: list[tuple[int, int]]) -> tuple[np.ndarray, np.ndarray]:
    """Least-squares coefficients of the orthonormal Zernike terms nms, and the residual z − fit."""
    gram, rhs = np.zeros((len(nms), len(nms))), np.zeros(len(nms))
    for start in range(0, len(z), BLOCK):
        part = slice(start, start + BLOCK)
        basis = _basis(nms, rho[part], theta[part])
        gram += basis @ basis.T
        rhs += basis @ z[part]
    coefficients = np.linalg.solve(gram, rhs)
    residual = np.empty_like(z)
    for start in range(0, len(z), BLOCK):
        part = slice(start, start + BLOCK)
        residual[part] = z[part] - coefficients @ _basis(nms, rho[part], theta[part])
    return coefficients, residual


@dataclass(frozen=True)
class FormError:
    """Surface minus design on the clear aperture after the stated alignment (m)."""

    removed: tuple[str, ...]
    pv: float
    rms: float
    pvr: float
    zernike: dict[int, float]  # ANSI j -> coefficient (m, RMS of the term), of the aligned map
    sagitta_fringes: float  # ISO 10110-5 A
    irregularity_fringes: float  # B
    symmetric_irregularity_fringes: float  # C
    wavelength: float
    points: int

    @property
    def notation(self) -> str:
        return (f"3/{self.sagitta_fringes:.2g}({self.irregularity_fringes:.2g}/"
                f"{self.symmetric_irregularity_fringes:.2g}) at λ = {self.wavelength * 1e9:.1f} nm")

    def to_dict(self) -> dict:
        return {"removed": list(self.removed), "PV_nm": self.pv * 1e9, "RMS_nm": self.rms * 1e9,
                "PVr_nm": self.pvr * 1e9, "zernike_ansi_nm": {str(j): c * 1e9 for j, c in self.zernike.items()},
                "iso_10110_5": {"notation": self.notation, "A_sagitta_fringes": self.sagitta_fringes,
                                "B_irregularity_fringes": self.irregularity_fringes,
                                "C_rotationally_symmetric_fringes": self.symmetric_irregularity_fringes,
                                "wavelength_nm": self.wavelength * 1e9},
                "points": self.points}


def form_error(x: np.ndarray, y: np.ndarray, deviation: np.ndarray, aperture: float,
               remove: tuple[str, ...] = ("piston", "tilt"), terms: int = 37, wavelength: float = HE_NE_M,
               centre: tuple[float, float] = (0.0, 0.0)) -> FormError:
    """The form error of `deviation` (surface − design, m, at x, y) inside the clear aperture
    of radius `aperture` about `centre`: `remove` (piston, tilt, power) taken out by least
    squares, then PV, RMS, PVr, the first `terms` ANSI Zernike coefficients of what is
    left, and ISO 10110-5's A, B, C."""
    unknown = sorted(set(remove) - set(REMOVABLE))
    if unknown or not {"piston", "tilt"} <= set(remove):
        raise SurfaceError(f"form remove={list(remove)}: piston and tilt always, power optional "
                           f"(allowed: {', '.join(REMOVABLE)})")
    if not 4 <= terms <= 231:
        raise SurfaceError(f"form terms={terms}: from 4 to 231 (radial order 20)")
    rho, theta, z = _on_aperture(x, y, deviation, aperture, centre)
    js = list(range(terms))
    coefficients, _ = fit(rho, theta, z, [ansi_nm(j) for j in js])
    # The aligned map: the removed terms' share taken out of the data (their fitted
    # coefficients: orthonormal terms on a well-sampled disk separate, and where the
    # sampling leaves them coupled the joint fit is the least-squares alignment).
    dropped = [j for name in remove for j in REMOVABLE[name]]
    aligned = z - np.array([coefficients[j] for j in dropped]) @ _basis([ansi_nm(j) for j in dropped], rho, theta)
    zernike = {j: (0.0 if j in dropped else float(c)) for j, c in zip(js, coefficients)}
    half = wavelength / 2
    _, fringe_residual = fit(rho, theta, aligned, [fringe_nm(i) for i in range(1, 37)])
    fringe_fit = aligned - fringe_residual
    power = float(coefficients[4])
    irregular = aligned if "power" in remove else aligned - power * _basis([ansi_nm(4)], rho, theta)[0]
    symmetric_js = [j for j in js if ansi_nm(j)[1] == 0 and ansi_nm(j)[0] >= 4]
    symmetric = (np.array([coefficients[j] for j in symmetric_js]) @ _basis([ansi_nm(j) for j in symmetric_js], rho, theta)
                 if symmetric_js else np.zeros_like(z))
    return FormError(
        removed=tuple(remove), pv=float(np.ptp(aligned)), rms=float(np.sqrt(np.mean((aligned - aligned.mean()) ** 2))),
        pvr=float(np.ptp(fringe_fit) + 3 * np.sqrt(np.mean(fringe_residual ** 2))), zernike=zernike,
        sagitta_fringes=float(np.sign(power) * 2 * np.sqrt(3) * abs(power) / half),
        irregularity_fringes=float(np.ptp(irregular) / half),
        symmetric_irregularity_fringes=float(np.ptp(symmetric) / half),
        wavelength=wavelength, points=int(z.size))
