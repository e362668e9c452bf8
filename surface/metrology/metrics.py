"""Roughness the way a metrology lab reports it.

Profile (ISO 4287, after least-squares line levelling of a measured profile): Ra, Rq, Rp, Rv, Rt (max peak to
valley over the evaluation length), Rz (ISO: mean over five sampling lengths of the
highest peak plus the deepest valley), and the thesis's ten-point height Rz_JIS (mean of
the five highest peaks and five deepest valleys).
Areal (ISO 25178, after least-squares plane levelling of a measured surface): Sa, Sq, Sp, Sv, Sz = Sp + Sv;
the thesis's St (its maximum peak-to-valley, numerically ISO's Sz) and its five-point
height S10z (five highest local peaks and five deepest local pits).

Peak metrics and sampling. A grid misses the cusps of a machined surface (the lower
envelope peaks between two cuts): on a 0.5 µm grid an ideal 4.10 nm turning scallop reads
3.3–4.1 nm, depending on where the grid falls. Where the surface carries its generator's
height function, every sampled local extreme is refined by golden-section search within
±1 grid spacing of it (the envelope is unimodal there: one cusp or one cut bottom), so
Rp, Rv, Rt, Rz, Rz_JIS, Sp, Sv, Sz, St and S10z are the surface's own. `peak_sampling_bound`
states what is left: the position tolerance times the steepest slope on the grid (refined),
or half the largest neighbour step (a measured surface, not refined). Ra, Rq, Sa, Sq are
grid means, whose sampling error is second order in the spacing.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.ndimage import maximum_filter, minimum_filter

from surface.metrology.heightmap import Heightmap, SurfaceError
from twin.core.units import in_unit, rpm_to_Hz

SAMPLING_LENGTHS = 5
TEN_POINT = 5
GOLDEN = (math.sqrt(5) - 1) / 2
REFINE_ITERATIONS = 20  # ±1 spacing shrinks to 2·0.618^20 ≈ 1.3e-4 spacing
# Areal: along x, then along y. Turning ridges run along x (the cut), raster cusps along
# both axes: one round finds the crest; the height varies along a ridge on the scale of the
# vibration's wavelength, far beyond a grid step.
AREAL_CANDIDATES = 64
POLAR_ROUNDS = 2


def parabola_vertex(a, b, c):
    """The vertex of the parabola through (−1, a), (0, b), (1, c): its offset (in steps) and
    its value; offset 0 and value b where the three do not curve."""
    a, b, c = np.asarray(a, dtype=float), np.asarray(b, dtype=float), np.asarray(c, dtype=float)
    curvature = a - 2 * b + c
    shift = np.where(curvature != 0, 0.5 * (a - c) / np.where(curvature != 0, curvature, 1.0), 0.0)
    return shift, b - 0.25 * (a - c) * shift


def level_profile(z: np.ndarray) -> np.ndarray:
    x = np.arange(len(z))
    return z - np.polyval(np.polyfit(x, z, 1), x)


def golden_extreme(f, lo: np.ndarray, hi: np.ndarray, maximize) -> tuple[np.ndarray, np.ndarray]:
    """Vectorised golden-section search of a unimodal f on each [lo, hi] for its maximum
    where `maximize` (a bool, or one per interval) holds, else its minimum: (position, value)."""
    sign = np.where(maximize, -1.0, 1.0)
    a, b = np.asarray(lo, dtype=float).copy(), np.asarray(hi, dtype=float).copy()
    c, d = b - GOLDEN * (b - a), a + GOLDEN * (b - a)
    fc, fd = sign * f(c), sign * f(d)
    for _ in range(REFINE_ITERATIONS):
        left = fc < fd  # the extreme lies in [a, d]
        a, b = np.where(left, a, c), np.where(left, d, b)
        new = np.where(left, b - GOLDEN * (b - a), a + GOLDEN * (b - a))
        fnew = sign * f(new)
        c, d, fc, fd = (np.where(left, new, d), np.where(left, c, new),
                        np.where(left, fnew, fd), np.where(left, fc, fnew))
    better = fc <= fd
    return np.where(better, c, d), sign * np.where(better, fc, fd)


def _steepest(z: np.ndarray, spacing: float) -> float:
    """The largest height step between neighbouring measured points, over the spacing."""
    steps = [np.nanmax(np.abs(np.diff(z, axis=axis)), initial=0.0) for axis in range(z.ndim) if z.shape[axis] > 1]
    return float(max(steps)) / spacing


def _local_extrema_index(z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Samples above (below) their left and not below (above) their right neighbour; a
    comparison with a missing point is false, so no extreme sits beside a gap."""
    inner = z[1:-1]
    peaks = np.flatnonzero((inner > z[:-2]) & (inner >= z[2:])) + 1
    valleys = np.flatnonzero((inner < z[:-2]) & (inner <= z[2:])) + 1
    return peaks, valleys


def _ten_point(peaks: np.ndarray, valleys: np.ndarray) -> float | None:
    """None where the profile or patch holds fewer than five peaks or valleys."""
    if len(peaks) < TEN_POINT or len(valleys) < TEN_POINT:
        return None
    return float(np.mean(np.sort(peaks)[-TEN_POINT:]) - np.mean(np.sort(valleys)[:TEN_POINT]))


def profile_roughness(z: np.ndarray, x: np.ndarray | None = None, sampler=None,
                      level: bool = True) -> dict[str, float | None]:
    """Profile parameters in metres; with positions x and the height function sampler(x),
    the extremes are refined between the samples (see the module docstring). level=False
    measures from the mean height instead of the least-squares line."""
    z = np.asarray(z, dtype=float)
    if len(z) < 2 * SAMPLING_LENGTHS:
        raise SurfaceError(f"profile: {len(z)} points, need at least {2 * SAMPLING_LENGTHS}")
    x = np.arange(len(z), dtype=float) if x is None else np.asarray(x, dtype=float)
    spacing = float(x[1] - x[0])
    measured = np.isfinite(z)
    coef = (np.polyfit(x[measured], z[measured], 1) if level else np.array([0.0, float(np.nanmean(z))]))
    r = z - np.polyval(coef, x)
    peak_i, valley_i = _local_extrema_index(r)
    peaks, valleys = r[peak_i], r[valley_i]
    if sampler is not None:
        def levelled(u):
            return sampler(u) - np.polyval(coef, u)

        both = np.concatenate([peak_i, valley_i])
        upward = np.arange(len(both)) < len(peak_i)
        _, refined = golden_extreme(levelled, x[both - 1], x[both + 1], upward)
        peaks = np.maximum(peaks, refined[upward])
        valleys = np.minimum(valleys, refined[~upward])
        bound = _steepest(r, spacing) * 2 * spacing * GOLDEN**REFINE_ITERATIONS
    else:
        bound = 0.5 * _steepest(r, spacing) * spacing
    top = max(float(np.nanmax(r)), float(peaks.max(initial=-np.inf)))
    bottom = min(float(np.nanmin(r)), float(valleys.min(initial=np.inf)))
    segments = np.array_split(np.arange(len(r)), SAMPLING_LENGTHS)

    def segment_range(index: np.ndarray) -> float:
        lo, hi = index[0], index[-1]
        seg_peaks = peaks[(peak_i >= lo) & (peak_i <= hi)]
        seg_valleys = valleys[(valley_i >= lo) & (valley_i <= hi)]
        return (max(np.nanmax(r[index], initial=-np.inf), seg_peaks.max(initial=-np.inf))
                - min(np.nanmin(r[index], initial=np.inf), seg_valleys.min(initial=np.inf)))

    return {
        "Ra": float(np.nanmean(np.abs(r))),
        "Rq": float(np.sqrt(np.nanmean(r**2))),
        "Rp": top,
        "Rv": -bottom,
        "Rt": top - bottom,
        "Rz": float(np.mean([h for h in map(segment_range, segments) if np.isfinite(h)])),
        "Rz_JIS": _ten_point(peaks, valleys),
        "R_peak_sampling_bound": bound,
    }


def _candidates(surface: Heightmap, z: np.ndarray, maximize: bool) -> tuple[np.ndarray, np.ndarray]:
    """The values of the 3×3 local extremes of z, and the order and flat indices of the
    most extreme of them, those that can hold the surface's extreme."""
    filt = maximum_filter if maximize else minimum_filter
    # a missing point is never the extreme: −∞ to a maximum filter, +∞ to a minimum one
    ranked = np.where(np.isfinite(z), z, -np.inf if maximize else np.inf) if np.isnan(z).any() else z
    index = np.flatnonzero((ranked == filt(ranked, size=3, mode="nearest")) & np.isfinite(ranked))
    values = z.ravel()[index]
    # The true extreme lies within a grid step of a sample no more than one steepest step
    # (in x plus in y) from the sampled extreme; only those can hold it.
    reach = 2 * _steepest(z, min(surface.spacing)) * max(surface.spacing)
    if maximize:
        within = np.flatnonzero(values >= values.max() - reach)
        order = within[np.argsort(-values[within], kind="stable")][:AREAL_CANDIDATES]
    else:
        within = np.flatnonzero(values <= values.min() + reach)
        order = within[np.argsort(values[within], kind="stable")][:AREAL_CANDIDATES]
    return values, order, index[order]


def _areal_extremes(surface: Heightmap, z: np.ndarray, offset: float) -> tuple[np.ndarray, np.ndarray, bool]:
    """Peak and pit heights (less offset): the 3×3 local extremes of z, the most extreme
    of them refined where the surface has its height function; and whether the refined
    highest peak and deepest pit are the surface's own local extremes (no point a quarter
    step away in any of 8 directions beyond them: true where the ridges run along x or y,
    as off-centre turning and raster cusps do; false on the curved ridges about a turned
    face's centre, where a search along x then y stops short of the crest)."""
    peaks, peak_order, peak_at = _candidates(surface, z, True)
    pits, pit_order, pit_at = _candidates(surface, z, False)
    if surface.sampler is None:
        return peaks, pits, False
    rows, cols = np.unravel_index(np.concatenate([peak_at, pit_at]), z.shape)
    upward = np.arange(len(rows)) < len(peak_at)
    dx, dy = surface.spacing
    px, py = surface.x_m[cols], surface.y_m[rows]
    # strictly inside the patch: a step beyond its edge would count a neighbour's ridge
    x0, x1, y0, y1 = surface.x_m[0], surface.x_m[-1], surface.y_m[0], surface.y_m[-1]
    px, _ = golden_extreme(lambda u: surface.sampler(u, py), np.maximum(px - dx, x0), np.minimum(px + dx, x1), upward)
    py, refined = golden_extreme(lambda v: surface.sampler(px, v), np.maximum(py - dy, y0), np.minimum(py + dy, y1),
                               upward)
    tolerance = _steepest(z, min(dx, dy)) * 2 * min(dx, dy) * GOLDEN**REFINE_ITERATIONS
    verified = _own_extremes(surface, px, py, refined, upward, tolerance)
    if not verified and surface.meta.get("process") == "turning":
        qx, qy, polar = _polar_refined(surface, px, py, upward, min(dx, dy))
        verified = _own_extremes(surface, qx, qy, polar, upward, tolerance)
        refined = np.where(upward, np.maximum(refined, polar), np.minimum(refined, polar))
    refined = refined - offset
    peaks, pits = peaks.copy(), pits.copy()
    if surface.meta.get("lines_offset_along_feed"):
        crest = _crease_peak(surface, z, rows[upward]) - offset
        top = peak_order[int(np.argmax(refined[upward]))]
        peaks[top] = max(peaks[top], crest)
    peaks[peak_order] = np.maximum(peaks[peak_order], refined[upward])
    pits[pit_order] = np.minimum(pits[pit_order], refined[~upward])
    return peaks, pits, verified


def _crease_peak(surface: Heightmap, z: np.ndarray, rows: np.ndarray) -> float:
    """A raster patch's highest point followed along the creases between lines. Where the
    lines' contacts sit at different places along the feed (a shift between lines, zig-zag
    return lines: the surface's meta says so), a crease's height varies along it and its top is where one line is
    at an arc cusp and the next at an arc bottom: off the grid's rows (the crease runs
    between them, with slopes of s/2R each side, so a row 0.1 µm off reads ~1 nm low), and
    away from the grid's highest points, so that a search along x then y from those stops
    on the crease where the lines' heights are equal. Each crease (a row of peak
    candidates) is searched at every arc cusp of its two lines (their rows' maxima along
    x), along the feed within a step, and across it, to the crest, for every position."""
    dx, dy = surface.spacing
    y0, y1 = surface.y_m[0], surface.y_m[-1]
    creases = np.unique(rows)
    u, v = [], []
    for r in creases:
        for beside in {max(r - 1, 0), min(r + 1, len(surface.y_m) - 1)}:
            line = z[beside]
            cusps = np.flatnonzero((line[1:-1] >= line[:-2]) & (line[1:-1] >= line[2:])) + 1
            u.append(surface.x_m[cusps])
            v.append(np.full(len(cusps), surface.y_m[r]))
    u, v = np.concatenate(u), np.concatenate(v)
    if len(u) == 0:
        return -np.inf
    low, high = np.maximum(v - dy, y0), np.minimum(v + dy, y1)

    def across(x):
        return golden_extreme(lambda y: surface.sampler(x, y), low, high, True)[1]

    _, crest = golden_extreme(across, np.maximum(u - dx, surface.x_m[0]), np.minimum(u + dx, surface.x_m[-1]), True)
    return float(crest.max())


def _own_extremes(surface: Heightmap, px, py, refined, upward, tolerance: float) -> bool:
    """Whether the highest refined peak and the deepest refined pit are local extremes of
    the height function: nothing a quarter step away in 8 directions goes beyond them."""
    dx, dy = surface.spacing
    angles = np.arange(8) * (math.pi / 4)
    for side, sign in ((upward, 1.0), (~upward, -1.0)):
        best = int(np.argmax(sign * refined[side]))
        around = surface.sampler(px[side][best] + 0.25 * dx * np.cos(angles), py[side][best] + 0.25 * dy * np.sin(angles))
        if np.any(sign * (around - refined[side][best]) > tolerance):
            return False
    return True


def _polar_refined(surface: Heightmap, px, py, upward, step: float):
    """A turned face's extremes refined along its own lay: about the face centre (0, 0) the
    ridges are circles, so a search along the radius finds a crest and one along the arc
    follows it; two rounds, the spiral's drift between them being a feed per turn."""
    radius, theta = np.hypot(px, py), np.arctan2(py, px)
    for _ in range(POLAR_ROUNDS):
        radius, _ = golden_extreme(lambda r: surface.sampler(r * np.cos(theta), r * np.sin(theta)),
                                   np.maximum(radius - step, 0.0), radius + step, upward)
        arc = step / np.maximum(radius, step)
        theta, refined = golden_extreme(lambda a: surface.sampler(radius * np.cos(a), radius * np.sin(a)),
                                        theta - arc, theta + arc, upward)
    return radius * np.cos(theta), radius * np.sin(theta), refined


def areal_roughness(surface: Heightmap, level: bool = True) -> dict[str, float | None]:
    """Areal parameters in metres. level=False keeps the heights as generated: a simulated
    patch is already measured from the nominal plane, which a least-squares plane over a
    patch holding a fraction of a vibration cycle would tilt.

    S_peak_sampling_bound, per extreme: the refinement's tolerance where its extremes are
    verified as the surface's own (_areal_extremes); else what a grid can miss of a
    surface whose slope is at most √2 times the steepest neighbour step over the spacing:
    that slope over half a cell's diagonal (a measured surface: half a step, as before)."""
    source = surface.levelled() if level else surface
    offset = 0.0 if level else float(np.nanmean(surface.z_m))
    z = source.z_m - offset
    peaks, pits, verified = _areal_extremes(source, z, offset)
    spacing = min(surface.spacing)
    steepest = _steepest(z, spacing)
    if source.sampler is None:
        bound = 0.5 * steepest * spacing
    elif verified:
        bound = steepest * 2 * spacing * GOLDEN**REFINE_ITERATIONS
    else:
        bound = math.sqrt(2) * steepest * 0.5 * math.hypot(*surface.spacing)
    sp, sv = max(float(np.nanmax(z)), float(peaks.max())), -min(float(np.nanmin(z)), float(pits.min()))
    return {
        "Sa": float(np.nanmean(np.abs(z))),
        "Sq": float(np.sqrt(np.nanmean(z**2))),
        "Sp": sp,
        "Sv": sv,
        "Sz": sp + sv,
        "St": sp + sv,
        "S10z": _ten_point(peaks, pits),
        "S_peak_sampling_bound": bound,
    }


def roughness_nm(surface: Heightmap, level: bool | None = None) -> dict[str, float | None]:
    """summary.json's roughness: the feed-direction profile through the patch centre and
    the areal parameters, in nm.

    level (default: only a surface without its generator, i.e. a measured one): remove the
    least-squares line/plane. A generated patch is measured from its nominal plane, as the
    thesis does: it has no form or set-up tilt to remove, and a least-squares line through
    a whole number of cusps plus a part of one tilts by a grid-dependent amount (+0.7 % on
    Rt, +1.5 % on St for the default UPDT scallop)."""
    level = surface.sampler is None if level is None else level
    positions, profile, sampler = feed_profile(surface)
    values = {**profile_roughness(profile, positions, sampler, level), **areal_roughness(surface, level)}
    return {f"{name}_nm": None if value is None else in_unit(value, "nm") for name, value in values.items()}


def feed_profile(surface: Heightmap):
    """The profile along the feed direction through the middle of the patch: positions,
    heights and, for a generated surface, the height function along it."""
    if surface.meta.get("feed_axis", "x") == "y":
        x0 = float(surface.x_m[int(np.argmin(np.abs(surface.x_m - np.median(surface.x_m))))])
        positions, heights = surface.column(x0)
        along = None if surface.sampler is None else (lambda u: surface.sampler(np.full_like(u, x0), u))
    else:
        y0 = float(surface.y_m[int(np.argmin(np.abs(surface.y_m - np.median(surface.y_m))))])
        positions, heights = surface.row(y0)
        along = None if surface.sampler is None else (lambda u: surface.sampler(u, np.full_like(u, y0)))
    return positions, heights, along


def phase_shift(frequency_Hz: float, speed_rpm: float) -> tuple[int, float]:
    """Eq. 5-6, α + ε = f_i / f: radial patterns per revolution α and the shift ε."""
    ratio = frequency_Hz / rpm_to_Hz(speed_rpm)
    whole = math.floor(ratio + 1e-9)
    return whole, ratio - whole


def pattern_count(surface: Heightmap, radius: float) -> int:
    """Radial patterns per revolution: the strongest circumferential harmonic round a
    circle of the given radius about the face centre."""
    _, z = surface.circle(radius)
    spectrum = np.abs(np.fft.rfft(z - z.mean()))
    return int(np.argmax(spectrum[1:]) + 1)


def radial_patterns(surface: Heightmap, feed_per_rev: float, outer_radius: float, circles: int = 8) -> dict:
    """The thesis's radial patterns read from a turned face alone (Eq. 5-6, α + ε = f/SRF):
    α, the strongest circumferential harmonic round circles about the face centre, and ε,
    the phase shift per revolution of that harmonic between circles one feed apart.

    The tool meets angle θ of the face at t = −θ/Ω + k/SRF on its k-th revolution, so a
    vibration sin(2πft) leaves sin(−(α+ε)θ + 2π(α+ε)k) there: one feed inward (one
    revolution later) the α-th harmonic's phase turns by −2πε. Circles from outer_radius
    inward, `circles` feeds apart in all."""
    radii = outer_radius - feed_per_rev * np.arange(circles + 1)
    if radii[-1] <= 0:
        raise SurfaceError(f"radial patterns: {circles} feeds inward of {in_unit(outer_radius, 'mm'):.4g} mm pass the centre")
    spectra = [np.fft.rfft(z - z.mean()) for z in (surface.circle(r)[1] for r in radii)]
    # A circle holds α + ε cycles; its strongest harmonic is the nearest whole number.
    harmonic = int(np.argmax(np.mean([np.abs(s[1:]) for s in spectra], axis=0)) + 1)
    turns = np.angle(np.array([s[harmonic] for s in spectra]))
    steps = np.mod(-np.diff(turns) / (2 * math.pi), 1.0)
    # ε near 0 ≡ 1: average the steps on the circle, not on the line
    epsilon = float(np.mod(np.angle(np.mean(np.exp(2j * math.pi * steps))) / (2 * math.pi), 1.0))
    ratio = harmonic + (epsilon if epsilon < 0.5 else epsilon - 1.0)
    return {"per_revolution": int(math.floor(ratio + 1e-9)), "phase_shift": epsilon, "frequency_per_srf": ratio,
            "phase_shift_spread": float(np.abs(np.angle(np.exp(2j * math.pi * (steps - epsilon)))).max() / (2 * math.pi))}
