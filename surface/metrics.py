"""Roughness the way a metrology lab reports it.

Profile (ISO 4287, after least-squares line levelling): Ra, Rq, Rp, Rv, Rt (max peak to
valley over the evaluation length), Rz (ISO: mean over five sampling lengths of the
highest peak plus the deepest valley), and the thesis's ten-point height Rz_JIS (mean of
the five highest peaks and five deepest valleys).
Areal (ISO 25178, after least-squares plane levelling): Sa, Sq, Sp, Sv, Sz = Sp + Sv;
the thesis's St (its maximum peak-to-valley, numerically ISO's Sz) and its five-point
height S10z (five highest local peaks and five deepest local pits).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.ndimage import maximum_filter, minimum_filter

from surface.heightmap import Heightmap, SurfaceError

SAMPLING_LENGTHS = 5
TEN_POINT = 5


def level_profile(z: np.ndarray) -> np.ndarray:
    x = np.arange(len(z))
    return z - np.polyval(np.polyfit(x, z, 1), x)


def _local_extrema(z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    inner = z[1:-1]
    peaks = inner[(inner > z[:-2]) & (inner >= z[2:])]
    valleys = inner[(inner < z[:-2]) & (inner <= z[2:])]
    return peaks, valleys


def _ten_point(peaks: np.ndarray, valleys: np.ndarray) -> float | None:
    """None where the profile or patch holds fewer than five peaks or valleys."""
    if len(peaks) < TEN_POINT or len(valleys) < TEN_POINT:
        return None
    return float(np.mean(np.sort(peaks)[-TEN_POINT:]) - np.mean(np.sort(valleys)[:TEN_POINT]))


def profile_roughness(z: np.ndarray) -> dict[str, float | None]:
    """Profile parameters in metres."""
    if len(z) < 2 * SAMPLING_LENGTHS:
        raise SurfaceError(f"profile: {len(z)} points, need at least {2 * SAMPLING_LENGTHS}")
    r = level_profile(np.asarray(z, dtype=float))
    segments = np.array_split(r, SAMPLING_LENGTHS)
    return {
        "Ra": float(np.mean(np.abs(r))),
        "Rq": float(np.sqrt(np.mean(r**2))),
        "Rp": float(r.max()),
        "Rv": float(-r.min()),
        "Rt": float(np.ptp(r)),
        "Rz": float(np.mean([s.max() - s.min() for s in segments])),
        "Rz_JIS": _ten_point(*_local_extrema(r)),
    }


def areal_roughness(surface: Heightmap, level: bool = True) -> dict[str, float | None]:
    """Areal parameters in metres. level=False keeps the heights as generated: a simulated
    patch is already measured from the nominal plane, which a least-squares plane over a
    patch holding a fraction of a vibration cycle would tilt."""
    z = surface.levelled().z_m if level else surface.z_m - surface.z_m.mean()
    sp, sv = float(z.max()), float(-z.min())
    peaks = z[(z == maximum_filter(z, size=3, mode="nearest"))]
    pits = z[(z == minimum_filter(z, size=3, mode="nearest"))]
    return {
        "Sa": float(np.mean(np.abs(z))),
        "Sq": float(np.sqrt(np.mean(z**2))),
        "Sp": sp,
        "Sv": sv,
        "Sz": sp + sv,
        "St": float(np.ptp(z)),
        "S10z": _ten_point(peaks, pits),
    }


def roughness_nm(surface: Heightmap) -> dict[str, float | None]:
    """summary.json's roughness: the feed-direction profile through the patch centre and
    the areal parameters, in nm."""
    _, profile = feed_profile(surface)
    values = {**profile_roughness(profile), **areal_roughness(surface)}
    return {f"{name}_nm": None if value is None else value * 1e9 for name, value in values.items()}


def feed_profile(surface: Heightmap) -> tuple[np.ndarray, np.ndarray]:
    """The profile along the feed direction through the middle of the patch."""
    if surface.meta.get("process") == "turning":
        return surface.column(float(np.median(surface.x_m)))
    return surface.row(float(np.median(surface.y_m)))


def phase_shift(frequency_Hz: float, speed_rpm: float) -> tuple[int, float]:
    """Eq. 5-6, α + ε = f_i / f: radial patterns per revolution α and the shift ε."""
    ratio = frequency_Hz / (speed_rpm / 60)
    whole = math.floor(ratio + 1e-9)
    return whole, ratio - whole


def pattern_count(surface: Heightmap, radius: float) -> int:
    """Radial patterns per revolution: the strongest circumferential harmonic round a
    circle of the given radius about the face centre."""
    _, z = surface.circle(radius)
    spectrum = np.abs(np.fft.rfft(z - z.mean()))
    return int(np.argmax(spectrum[1:]) + 1)
