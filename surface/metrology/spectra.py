"""Spectra of a surface and the vibrations behind its patterns (thesis §5.2, §6.3, App. VIII).

  2-D PSD          |FFT|² of the mean-removed heights, in nm²·mm² over (kx, ky) in mm⁻¹
  circumferential  the harmonics per revolution round a circle about a turned face's centre
  along the cut    turning: a vibration f leaves wavelength v/f along the cut, v = Ω·r; a
                   spatial frequency k there is the vibration v·k
  raster aliasing  one contact per revolution samples a vibration f at the SRF: along the
                   feed it shows as δ = the distance of f/SRF to the nearest whole number,
                   one pattern period every feed/δ (the thesis's lattice); from one δ the
                   candidate vibrations are (n ± δ)·SRF
  contact bottoms  raster: each contact's scallop bottom along the feed is the tool's height
                   at that contact, so the bottoms in feed order are the vibration sampled
                   once per revolution: a time record at 1/SRF (identified in
                   twin.studies.identification)
  ribbon stripes   across the raster lines: the phase a vibration gains between lines, i.e.
                   (f·T_line) modulo 1 with T_line the time from one line to the next
"""

from __future__ import annotations

import math

import numpy as np

from surface.metrology.heightmap import Heightmap, SurfaceError
from surface.metrology.metrics import feed_profile, parabola_vertex
from twin.core.units import in_unit, rpm_to_Hz, rpm_to_rad_per_s


def psd_2d(surface: Heightmap) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(kx per mm, ky per mm, PSD in nm²·mm²), zero frequency in the middle."""
    z = in_unit(np.nan_to_num(surface.z_m - np.nanmean(surface.z_m)), "nm")
    dx, dy = (in_unit(s, "mm") for s in surface.spacing)
    power = np.abs(np.fft.fftshift(np.fft.fft2(z))) ** 2 * dx * dy / z.size
    return (np.fft.fftshift(np.fft.fftfreq(z.shape[1], dx)), np.fft.fftshift(np.fft.fftfreq(z.shape[0], dy)), power)


def circumferential_spectrum(surface: Heightmap, radius: float, harmonics: int = 200) -> dict:
    """Amplitude (nm) of each harmonic per revolution round the circle of `radius` about
    the face centre (0, 0), and the strongest one."""
    _, z = surface.circle(radius)
    amplitude = in_unit(2 * np.abs(np.fft.rfft(z - z.mean())) / len(z), "nm")
    amplitude = amplitude[: harmonics + 1]
    return {"radius_mm": in_unit(radius, "mm"), "amplitude_nm": amplitude[1:].tolist(),
            "strongest_per_revolution": int(np.argmax(amplitude[1:]) + 1)}


def cutting_speed(speed_rpm: float, radius: float) -> float:
    """The tool's speed over a turned face at a radius, m/s."""
    return rpm_to_rad_per_s(speed_rpm) * radius


def vibration_from_cut_wavelength(wavelength: float, speed_rpm: float, radius: float) -> float:
    """Turning: the vibration (Hz) whose wavelength along the cut at `radius` this is."""
    return cutting_speed(speed_rpm, radius) / wavelength


def raster_alias(frequency_Hz: float, speed_rpm: float) -> float:
    """δ: the distance of f/SRF to the nearest whole number (0 … 0.5)."""
    ratio = frequency_Hz / rpm_to_Hz(speed_rpm)
    return abs(ratio - round(ratio))


def raster_feed_wavelength(frequency_Hz: float, speed_rpm: float, feed_per_rev: float) -> float:
    """Along the feed of a raster-milled surface: the period (m) of the pattern a vibration
    leaves, one contact per revolution (inf where f is a whole multiple of the SRF)."""
    delta = raster_alias(frequency_Hz, speed_rpm)
    return math.inf if delta == 0 else feed_per_rev / delta


def raster_candidates(feed_wavelength: float, speed_rpm: float, feed_per_rev: float, upto_Hz: float) -> list[float]:
    """The vibrations (Hz, up to upto_Hz) that leave this pattern period along the feed."""
    delta = feed_per_rev / feed_wavelength
    srf = rpm_to_Hz(speed_rpm)
    found = {round((n + s * delta) * srf, 9) for n in range(int(upto_Hz / srf) + 2) for s in (-1, 1)}
    return sorted(f for f in found if 0 < f <= upto_Hz)


def ribbon_phase(frequency_Hz: float, line_period_s: float) -> float:
    """Across raster lines: the fraction of a vibration period gained from line to line;
    near 0 or 1 the lines line up, near 0.5 they alternate (ribbon stripes)."""
    return (frequency_Hz * line_period_s) % 1.0


def contact_bottoms(surface: Heightmap, feed_per_rev: float) -> np.ndarray:
    """Raster milling: the height of each scallop bottom along the feed through the middle
    of the patch, in feed order (+x or +y). A scallop's bottom is the lowest point of one
    contact's arc: the sampled minimum refined by the parabola through it and its
    neighbours (exact for the arc's circle to O(spacing²/R²))."""
    positions, z, _ = feed_profile(surface)
    spacing = float(np.median(np.diff(positions)))
    if feed_per_rev < 4 * spacing:
        raise SurfaceError(f"contact bottoms: the feed {in_unit(feed_per_rev, 'um'):.4g} µm/rev spans fewer than 4 grid "
                           f"steps of {in_unit(spacing, 'um'):.4g} µm")
    z = np.asarray(z, dtype=float)
    low = np.flatnonzero((z[1:-1] < z[:-2]) & (z[1:-1] <= z[2:])) + 1
    # one bottom per feed pitch: the lowest sampled point of each pitch-long stretch
    pitch = np.floor((positions[low] - positions[low[0]]) / feed_per_rev + 0.5).astype(int)
    keep = [group[np.argmin(z[group])] for group in np.split(low, np.flatnonzero(np.diff(pitch)) + 1) if len(group)]
    i = np.array(keep)
    return parabola_vertex(z[i - 1], z[i], z[i + 1])[1]
