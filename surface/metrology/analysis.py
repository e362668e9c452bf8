"""The metrology of one surface (`spindle-twin analyze`): the ISO filters chosen as the
standards say (or as asked), R-, P- and S-parameters, the thesis's unfiltered values beside
them, the profile PSD and the surface's dominant wavelengths and lay.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from surface.metrology import iso, spectra
from surface.metrology.heightmap import Heightmap
from surface.metrology.metrics import areal_roughness, parabola_vertex, profile_roughness, radial_patterns
from surface.metrology.psd import psd
from twin.core.errors import SurfaceError
from twin.core.results import Result
from twin.core.units import SCALES, in_unit, rpm_to_Hz, to_si

PEAKS = 5
SPIKE_SIGMAS = 10
# a kurtosis no machined or polished surface reaches (a Gaussian's is 3): spikes
OUTLIER_KURTOSIS = 20
# the instrument's parameter and ours agree where they differ by at most this share
INSTRUMENT_AGREEMENT = 0.05
# Aliased raster patterns name every (n ± δ)·SRF: list those up to beyond the spindle modes.
CANDIDATES_UP_TO_HZ = 3000.0


def _nm(values: dict) -> dict:
    """Heights in nm, lengths (RSm, Sal, the evaluation length) in µm, the rest as they are."""
    out = {}
    for key, value in values.items():
        if key in ("RSm", "Sal", "evaluation_length"):
            out[f"{key}_um"] = None if value is None else in_unit(value, "um")
        elif key in ("Rsk", "Rku", "Psk", "Pku", "Ssk", "Sku", "Sdr", "Str", "sampling_lengths", "Std_deg"):
            out[key if key != "Sdr" else "Sdr_ratio"] = value
        elif key == "Sdq":
            out["Sdq_rad"] = value
        else:
            out[f"{key}_nm"] = None if value is None else in_unit(value, "nm")
    return out


def feed_direction_profile(surface: Heightmap) -> tuple[np.ndarray, float]:
    """The profile the standards evaluate: across the lay (along the feed) through the
    middle of the patch, with its spacing. A generated patch knows its feed axis; for a
    measured one it is the axis along which the heights change fastest (RMS slope). Where
    points are missing, the line with the most measured points, the nearest the middle of
    those."""
    axis = surface.meta.get("feed_axis")
    if axis is None and len(surface.y_m) > 2:
        dx, dy = surface.spacing
        slope_x = np.nanmean(np.diff(surface.z_m, axis=1) ** 2) / dx**2
        slope_y = np.nanmean(np.diff(surface.z_m, axis=0) ** 2) / dy**2
        axis = "y" if slope_y > slope_x else "x"
    along_y = axis == "y" and len(surface.y_m) > 1
    lines = surface.z_m.T if along_y else surface.z_m
    measured = np.isfinite(lines).sum(axis=1)
    index = np.arange(len(lines))
    chosen = int(np.lexsort((np.abs(index - len(lines) // 2), -measured))[0])
    return lines[chosen], surface.spacing[1 if along_y else 0]


def longest_measured_run(profile: np.ndarray) -> np.ndarray:
    """The longest stretch of a profile without a missing point (spectra need one)."""
    measured = np.concatenate([[False], np.isfinite(profile), [False]])
    edges = np.flatnonzero(np.diff(measured.astype(int)))
    starts, ends = edges[::2], edges[1::2]
    longest = int(np.argmax(ends - starts))
    return profile[starts[longest]: ends[longest]]


def spike_points(z: np.ndarray) -> int:
    """Points that stand out of their neighbourhood as no machined or polished surface
    does: further from the median of their 3 (profile) or 3 × 3 (surface) neighbours than
    both SPIKE_SIGMAS robust standard deviations of that difference (1.4826 × its median
    absolute deviation) and the surface's whole 0.5–99.5 % height range (a cusp's crest
    stands out of its neighbours by less than the cusp height)."""
    from scipy.ndimage import median_filter

    values = np.asarray(z, dtype=float)
    measured = np.isfinite(values)
    if measured.sum() < 9:
        return 0
    # a missing neighbour counts as the surface's median height
    local = median_filter(np.where(measured, values, np.nanmedian(values)), size=3, mode="nearest")
    residual = np.abs(values - local)[measured]
    sigma = 1.4826 * np.median(np.abs(residual - np.median(residual)))
    low, high = np.percentile(values[measured], [0.5, 99.5])
    return int(np.count_nonzero(residual > max(SPIKE_SIGMAS * sigma, high - low)))


def dominant_wavelengths(z: np.ndarray, spacing: float, count: int = PEAKS) -> list[dict]:
    """The strongest spatial wavelengths of a profile (Hamming-smoothed periodogram, peaks
    refined by a parabola through the three bins around each)."""
    f, p = psd(z[np.isfinite(z)], spacing)
    peaks = [i for i in range(1, len(p) - 1) if p[i] >= p[i - 1] and p[i] > p[i + 1]]
    peaks = sorted(peaks, key=lambda i: -p[i])[:count]
    found = []
    for i in peaks:
        shift = float(parabola_vertex(*np.log(p[i - 1: i + 2] + 1e-300))[0])
        frequency = f[i] + shift * (f[1] - f[0])
        found.append({"wavelength_um": SCALES["um"] / frequency, "spatial_frequency_per_mm": in_unit(frequency, "per_mm"),
                      "psd_nm2_mm": in_unit(float(p[i]), "nm2_mm")})
    return found


def _st_psd(profile: np.ndarray, spacing: float) -> dict:
    """SurfaceTopography's reading of the same profile: C¹ᴰ(q), q = 2π/λ, log-binned."""
    from SurfaceTopography import UniformLineScan

    q, c = UniformLineScan(profile - np.mean(profile), len(profile) * spacing, unit="m").power_spectrum_from_profile()
    keep = ~np.ma.getmaskarray(q) & ~np.ma.getmaskarray(c)
    return {"method": "SurfaceTopography power_spectrum_from_profile (C1D, log-binned)",
            "q_per_m": np.asarray(q)[keep].tolist(), "C1D_m3": np.asarray(c)[keep].tolist()}


@dataclass(frozen=True)
class Analysis(Result):
    """ISO metrology of one surface or profile (`spindle-twin analyze`, `twin.analyze`):
    where it came from, the filters applied, R-/P-/S-parameters (nm, lengths in µm), the
    thesis's unfiltered values, the feed-direction PSD and the patterns. Saved as the CLI
    writes it (analysis.json, and with the surface its figures and report)."""

    FILE = "analysis.json"
    source: dict
    filter: dict
    roughness: dict
    unfiltered: dict
    psd: dict
    patterns: dict
    # what was analysed and its name, for the figures (not part of analysis.json)
    surface: Heightmap | None = field(default=None, compare=False, repr=False)
    name: str = "surface"

    def to_dict(self) -> dict:
        return {"source": self.source, "filter": self.filter, "roughness": self.roughness,
                "unfiltered": self.unfiltered, "psd": self.psd, "patterns": self.patterns}

    @classmethod
    def from_dict(cls, data: dict) -> "Analysis":
        return cls(**{key: data[key] for key in ("source", "filter", "roughness", "unfiltered", "psd", "patterns")})

    def files(self) -> dict[str, bytes]:
        return super().files() if self.surface is None else analysis_files(self.surface, self, self.name)

    def headline(self):
        r = self.roughness
        return [("filter", self.filter["standard"]), ("λc (mm)", self.filter["lc_mm"]),
                ("Sa / Sq (nm)" if "Sa_nm" in r else "Ra / Rq (nm)",
                 f"{r.get('Sa_nm', r.get('Ra_nm')):.4g} / {r.get('Sq_nm', r.get('Rq_nm')):.4g}")]

    def plot_psd(self, marks: dict[str, float] | None = None, ax=None):
        """The feed-direction profile PSD, marks (mm⁻¹) drawn; into `ax` where given."""
        return psd_figure(self, self.name, marks, ax)

    def plot_surface(self):
        """The analysed surface, levelled, in nm (only where it was kept: analyze's result)."""
        from surface.metrology.export import surface_figure

        if self.surface is None:
            raise SurfaceError(f"{self.name}: a loaded analysis holds no surface to draw")
        return surface_figure(self.surface, self.name)


@dataclass(frozen=True)
class Comparison(Result):
    """A simulated patch beside a measured surface through the same filters
    (`spindle-twin compare`, `twin.compare`): the filters, each parameter of both with
    differences, the patterns found in each; `analyses` holds both Analysis results."""

    FILE = "compare.json"
    filter: dict
    roughness: list
    unfiltered: list
    patterns: dict
    analyses: dict = field(default_factory=dict, compare=False, repr=False)

    def to_dict(self) -> dict:
        return {"filter": self.filter, "roughness": self.roughness, "unfiltered": self.unfiltered,
                "patterns": self.patterns}

    @classmethod
    def from_dict(cls, data: dict) -> "Comparison":
        return cls(**{key: data[key] for key in ("filter", "roughness", "unfiltered", "patterns")})

    def files(self) -> dict[str, bytes]:
        if len(self.analyses) != 2:
            return super().files()
        (meas_name, measured), (sim_name, simulated) = self.analyses.items()
        return comparison_files(simulated.surface, measured.surface, self, (meas_name, sim_name))

    def headline(self):
        return [("filter", self.filter["standard"]),
                *[(f"{r['parameter']} difference", r["difference"]) for r in self.roughness
                  if r["parameter"] in ("Sa_nm", "Sq_nm", "Ra_nm")]]


@dataclass(frozen=True)
class Machining:
    """How a surface was cut, for reading its patterns as vibrations: the process, the
    spindle speed and feed, and for a turned face its centre in the surface's coordinates
    (None: the patch does not hold it) and the radius of the patch's middle."""

    process: str  # "turning" | "raster_milling"
    speed_rpm: float
    feed_um_per_rev: float
    centre_m: tuple[float, float] | None = None
    radius_m: float | None = None
    step_um: float | None = None  # raster: the line step
    line_period_s: float | None = None  # raster: the time from one line to the next


def vibration_patterns(surface: Heightmap, machining: Machining, waves: list[dict]) -> dict:
    """The vibrations the surface's patterns point to (see surface.metrology.spectra)."""
    feed = to_si(machining.feed_um_per_rev, "um")
    found: dict = {"process": machining.process, "speed_rpm": machining.speed_rpm}
    if machining.process == "raster_milling":
        found["feed_wavelengths"] = [
            {"wavelength_um": w["wavelength_um"],
             "candidate_vibrations_Hz": spectra.raster_candidates(to_si(w["wavelength_um"], "um"), machining.speed_rpm, feed,
                                                                   upto_Hz=CANDIDATES_UP_TO_HZ)}
            for w in waves if to_si(w["wavelength_um"], "um") > 1.5 * feed]
        if machining.step_um and machining.line_period_s and len(surface.y_m) > 2:
            # Ribbon stripes: across the lines a vibration advances by (f·T_line) mod 1 of a
            # period per line, so a stripe period of `step/δ` names f = (n ± δ)/T_line.
            step = to_si(machining.step_um, "um")
            feed_along_x = surface.meta.get("feed_axis", "x") == "x"
            across = surface.z_m[:, len(surface.x_m) // 2] if feed_along_x else surface.z_m[len(surface.y_m) // 2]
            position = surface.y_m if feed_along_x else surface.x_m
            # Each line's bottom: the vibration's height at that line, one sample per line.
            line = np.round((position - position[0]) / step).astype(int)
            bottoms = np.array([np.nanmin(across[line == j]) for j in range(line.max() + 1) if (line == j).any()])
            if len(bottoms) >= 8:
                waves_per_line = dominant_wavelengths(bottoms - bottoms.mean(), 1.0, 1)
                if waves_per_line:
                    lines = to_si(waves_per_line[0]["wavelength_um"], "um")  # dominant_wavelengths works in metres
                    found["ribbon_stripes"] = {
                        "period_lines": lines, "wavelength_um": in_unit(lines * step, "um"),
                        "candidate_vibrations_Hz": spectra.raster_candidates(lines * step, 60 / machining.line_period_s,
                                                                             step, upto_Hz=CANDIDATES_UP_TO_HZ)}
        return found
    if machining.centre_m is not None:
        cx, cy = machining.centre_m
        centred = Heightmap(surface.x_m - cx, surface.y_m - cy, surface.z_m, surface.meta)
        reach = min(abs(centred.x_m[[0, -1]]).min(), abs(centred.y_m[[0, -1]]).min())
        circles = min(8, int(0.8 * reach / feed) - 1)
        if circles >= 2:
            radial = radial_patterns(centred, feed, 0.8 * reach, circles)
            found["radial_patterns"] = {**radial, "vibration_Hz": radial["frequency_per_srf"] * rpm_to_Hz(machining.speed_rpm)}
            circumferential = spectra.circumferential_spectrum(centred, 0.8 * reach)
            found["circumferential_spectrum"] = {**circumferential,
                                                 "amplitude_nm": circumferential["amplitude_nm"][:60]}
    if machining.radius_m:
        along = surface.z_m[len(surface.y_m) // 2] if surface.meta.get("feed_axis") == "y" else surface.z_m[:, 0]
        cut = dominant_wavelengths(np.nan_to_num(along - np.nanmean(along)), surface.spacing[0], 3)
        found["along_the_cut"] = [{**w, "vibration_Hz": spectra.vibration_from_cut_wavelength(
            to_si(w["wavelength_um"], "um"), machining.speed_rpm, machining.radius_m)} for w in cut]
    return found


def analyze(surface: Heightmap, lc_mm: float | None = None, ls_um: float | None = None, form: str = "plane",
            source: dict | None = None, machining: Machining | None = None) -> Analysis:
    """ISO 4287/4288 and ISO 25178-2/-3 metrology of a surface or profile.

    Parameters
    ----------
    surface : Heightmap
        Heights and coordinates in m (read with read_measurement, or cut).
    lc_mm : float, optional
        The λc cut-off, mm; None: the standard's choice from the surface; 0: off.
    ls_um : float, optional
        The λs cut-off, µm; None: by ISO 3274 from λc; 0: off.
    form : str
        The form removed: "plane", "sphere", "cylinder" or "polyN".
    machining : Machining, optional
        How it was cut: the patterns are then also read as the vibrations behind them.

    Returns
    -------
    Analysis
        Filters, R-/P-/S-parameters (nm; lengths µm), unfiltered values, the
        feed-direction PSD (nm²·mm over mm⁻¹) and the dominant wavelengths (µm).
    """
    profile, spacing = feed_direction_profile(surface)
    if np.isfinite(profile).sum() < 10:
        raise SurfaceError(f"surface: its profile has {int(np.isfinite(profile).sum())} measured points; "
                           "at least 10 are needed for ISO 4287's parameters")
    run = longest_measured_run(profile)
    x = np.arange(len(profile)) * spacing
    chosen = iso.profile_defaults(iso.remove_form(profile, x, form="line"), spacing)
    instrument = surface.meta.get("instrument", {})
    if lc_mm is None and ls_um is None and instrument.get("lc_mm"):
        # compare like with like: the instrument's own λc, and λs from it as ISO 3274 does
        lc_file = instrument["lc_mm"]
        chosen = iso.FilterChoice(lc_file, iso.LAMBDA_S_UM.get(lc_file, chosen.ls_um), chosen.form,
                                  "the instrument's λc (in the file); λs by ISO 3274")
    lc = chosen.lc_mm if lc_mm is None else (lc_mm or None)
    ls = chosen.ls_um if ls_um is None else (ls_um or None)
    warnings = []
    waves = dominant_wavelengths(run, spacing)
    if ls and waves:
        feed = to_si(waves[0]["wavelength_um"], "um")
        kept = iso.transmission(feed, to_si(ls, "um"))
        if kept < 0.9:
            warnings.append(f"λs = {ls:g} µm passes {kept:.0%} of the {in_unit(feed, 'um'):.3g} µm feed marks: their "
                            "Rz/Rt are lowered; --ls-um 0 turns λs off")
    coarsest = surface.meta.get("resampled", {}).get("median_spacing_m") or (
        max(surface.spacing) if len(surface.y_m) > 2 else spacing)
    if ls and coarsest > to_si(ls, "um") / iso.LAMBDA_S_PER_SPACING * (1 + 1e-9):
        warnings.append(f"sampled at {in_unit(coarsest, 'um'):.3g} µm, coarser than the λs/{iso.LAMBDA_S_PER_SPACING} = "
                        f"{ls / iso.LAMBDA_S_PER_SPACING:.3g} µm ISO 3274 asks for with λs = {ls:g} µm: the "
                        "sampling, not λs, sets the short-wave limit, and peak heights (Rp, Rt, Sp, Sz) read low")
    missing = float(np.mean(~np.isfinite(surface.z_m)))
    length = len(profile) * spacing
    if lc and length < 2 * to_si(lc, "mm"):
        warnings.append(f"the profile ({in_unit(length, 'mm'):.3g} mm) is shorter than the 2 λc = {2 * lc:g} mm "
                        "the filter needs: R-parameters are not given (the P-parameters are)")
        lc = None
    standard = chosen.standard if (lc_mm is None and ls_um is None) else "as asked (--lc-mm/--ls-um)"
    r = iso.profile_parameters(profile, spacing, None if lc is None else to_si(lc, "mm"),
                               None if ls is None else to_si(ls, "um"), form="line")
    if lc and r.get("evaluation_length", 0) < 5 * to_si(lc, "mm") * (1 - 1e-9):
        warnings.append(f"{r['sampling_lengths']} sampling lengths instead of ISO 4288's 5")
    roughness = _nm(r)
    areal = len(surface.y_m) > 2
    if areal:
        dx, dy = surface.spacing
        z = iso.remove_form(surface.z_m, surface.x_m, surface.y_m, form=form)
        if ls:
            z = iso.areal_mean(z, to_si(ls, "um"), dx, dy)
        if lc and min(np.ptp(surface.x_m), np.ptp(surface.y_m)) > 2 * to_si(lc, "mm"):
            z = z - iso.areal_mean(z, to_si(lc, "mm"), dx, dy)
        roughness.update(_nm(iso.areal_parameters(z, dx, dy)))
    spikes = spike_points(surface.z_m if areal else profile)
    kurtosis = roughness.get("Sku") if areal else roughness.get("Rku", roughness.get("Pku"))
    if spikes or (kurtosis is not None and kurtosis > OUTLIER_KURTOSIS):
        shown = "not computed" if kurtosis is None else f"{kurtosis:.3g}"
        warnings.append(f"{spikes} spike point(s) stand out of their neighbours (more than {SPIKE_SIGMAS} robust σ); "
                        f"kurtosis {shown}: instrument outliers dominate Sp/Sv/Sz/Rt and the kurtosis; "
                        "remove them before trusting those")
    unfiltered = {f"{k}_nm": (None if v is None else in_unit(v, "nm"))
                  for k, v in profile_roughness(profile, x).items()
                  if not k.endswith("bound")}
    if areal:
        unfiltered.update({f"{k}_nm": (None if v is None else in_unit(v, "nm"))
                           for k, v in areal_roughness(surface).items() if not k.endswith("bound")})
    f, p = psd(run, spacing)
    spectra_2d = {}
    if areal:
        kx, ky, power = spectra.psd_2d(surface)
        iy, ix = np.unravel_index(np.argmax(np.where((np.abs(kx)[None, :] + np.abs(ky)[:, None]) > 0, power, 0)),
                                  power.shape)
        spectra_2d = {"psd_2d_peak": {"kx_per_mm": float(kx[ix]), "ky_per_mm": float(ky[iy]),
                                      "wavelength_um": float(SCALES["um"] / SCALES["mm"] / np.hypot(kx[ix], ky[iy]))}}
    measured_points = {"measured_fraction": 1.0 - missing, "spike_points": spikes}
    stored = {k: surface.meta[k] for k in ("stored_as", "resampled") if k in surface.meta}
    return Analysis(
        surface=surface, name=str(surface.meta.get("source", "surface")),
        source={"nb_grid_pts": [len(surface.x_m), len(surface.y_m)],
                "physical_sizes_m": [len(surface.x_m) * surface.spacing[0], len(surface.y_m) * surface.spacing[1]],
                "kind": "surface" if areal else "profile", **measured_points, **stored,
                **({"instrument": instrument_comparison(instrument, roughness)}
                   if {"parameters_m", "lc_mm"} & set(instrument) else {}),
                **(source or {})},
        filter={"lc_mm": lc, "ls_um": ls, "form": form, "standard": standard, "warnings": warnings},
        roughness=roughness, unfiltered=unfiltered,
        psd={"method": "Hamming-smoothed periodogram of the feed-direction profile (thesis)",
             "spatial_frequency_per_mm": in_unit(f[1:], "per_mm").tolist(), "psd_nm2_mm": in_unit(p[1:], "nm2_mm").tolist(),
             "surfacetopography": _st_psd(run, spacing), **spectra_2d},
        patterns={"dominant_wavelengths": waves, "lay_direction_deg": roughness.get("Std_deg"),
                  **({"vibrations": vibration_patterns(surface, machining, waves)} if machining else {})})


HEADLINE = (("Ra_nm", "Rz_nm", "Sa_nm", "Sq_nm"), ("Pa_nm", "Pq_nm", "Pt_nm"))


def headline(roughness: dict) -> str:
    """The parameters a one-line summary names: Ra, Rz, Sa, Sq where there are any, else
    (a profile too short for λc) the primary profile's Pa, Pq, Pt."""
    for names in HEADLINE:
        shown = ", ".join(f"{k} {roughness[k]:.4g}" for k in names if roughness.get(k) is not None)
        if shown:
            return shown
    return "no parameter"


def instrument_comparison(instrument: dict, roughness: dict) -> dict:
    """The instrument's own parameters beside ours (same name, nm): the difference and
    whether they agree within INSTRUMENT_AGREEMENT."""
    rows = []
    for name, value in instrument.get("parameters_m", {}).items():
        ours = roughness.get(f"{name}_nm")
        theirs = in_unit(value, "nm")
        row = {"parameter": name, "instrument_nm": theirs, "ours_nm": ours}
        if ours is not None and theirs:
            row["relative_difference"] = (ours - theirs) / theirs
            row["agree"] = bool(abs(row["relative_difference"]) <= INSTRUMENT_AGREEMENT)
        rows.append(row)
    return {**{k: v for k, v in instrument.items() if k != "parameters_m"}, "agreement_tolerance": INSTRUMENT_AGREEMENT,
            "parameters": rows}


def psd_figure(analysis: Analysis, title: str, marks: dict[str, float] | None = None, ax=None):
    from twin.core.rendering import psd_axes

    fig, ax = psd_axes(title, ax)
    ax.plot(analysis.psd["spatial_frequency_per_mm"], analysis.psd["psd_nm2_mm"], lw=0.9)
    mark_axis(ax, marks or {f"{w['wavelength_um']:.3g} µm": w["spatial_frequency_per_mm"]
                            for w in analysis.patterns["dominant_wavelengths"][:3]})
    return fig


def analysis_files(surface: Heightmap, analysis: Analysis, name: str,
                   marks: dict[str, float] | None = None) -> dict[str, bytes]:
    """analysis.json, surface.png, psd.png and report.{md,html}."""
    from surface.metrology.export import surface_figure
    from twin.core.io import json_bytes
    from twin.core.markup import Heading, Paragraph, Table, figure_block, report_files

    f = analysis.filter
    lc = f"{f['lc_mm']:g} mm" if f["lc_mm"] else "off"
    ls = f"{f['ls_um']:g} µm" if f["ls_um"] else "off"
    headline = f"λc = {lc}, λs = {ls}, form removed: {f['form']} ({f['standard']})."
    rows = [[key, value] for key, value in analysis.roughness.items()]
    unfiltered = [[key, value] for key, value in analysis.unfiltered.items()]
    blocks = [Paragraph(headline), *[Paragraph(f"Warning: {w}") for w in f["warnings"]],
              Heading("ISO parameters (filtered)"), Table(["parameter", "value"], rows),
              Heading("Unfiltered (the thesis's values: P- and S-parameters without λs or λc)"),
              Table(["parameter", "value"], unfiltered),
              Heading("Dominant wavelengths"),
              Table(["wavelength (µm)", "spatial frequency (mm⁻¹)", "PSD (nm²·mm)"],
                    [[w["wavelength_um"], w["spatial_frequency_per_mm"], w["psd_nm2_mm"]]
                     for w in analysis.patterns["dominant_wavelengths"]])]
    instrument = analysis.source.get("instrument")
    if instrument and instrument.get("parameters"):
        blocks += [Heading("The instrument's own parameters beside ours"),
                   Table(["parameter", "instrument (nm)", "ours (nm)", "relative difference",
                          f"agree (within {instrument['agreement_tolerance']:.0%})"],
                         [[r["parameter"], r["instrument_nm"], r["ours_nm"], r.get("relative_difference"),
                           {True: "yes", False: "no"}.get(r.get("agree"), "not computed")]
                          for r in instrument["parameters"]])]
    vibrations = analysis.patterns.get("vibrations", {})
    if "radial_patterns" in vibrations:
        r = vibrations["radial_patterns"]
        blocks.append(Paragraph(f"Radial patterns (Eq. 5-6): α = {r['per_revolution']} per revolution, phase shift "
                                f"ε = {r['phase_shift']:.3f}: a vibration at {r['vibration_Hz']:.1f} Hz."))
    for w in vibrations.get("along_the_cut", []):
        blocks.append(Paragraph(f"Along the cut: {w['wavelength_um']:.4g} µm, a vibration at {w['vibration_Hz']:.1f} Hz."))
    for w in vibrations.get("feed_wavelengths", [])[:3]:
        shown = ", ".join(f"{v:.1f}" for v in w["candidate_vibrations_Hz"][:10])
        blocks.append(Paragraph(f"Along the feed: a {w['wavelength_um']:.4g} µm pattern, left by a vibration at one of "
                                f"{shown}, … Hz (aliased once per revolution)."))
    if len(surface.y_m) > 1:
        blocks.append(figure_block("surface", f"{name} (levelled, nm)", surface_figure(surface, name)))
    blocks.append(figure_block("psd", "Feed-direction profile PSD" + (" with the feed and the spindle's modes" if marks
                                                                      else ""),
                               psd_figure(analysis, name, marks)))
    files = report_files(f"spindle-twin analysis: {name}", blocks)
    files["analysis.json"] = json_bytes(analysis.to_dict())
    return files


def compare(simulated: Heightmap, measured: Heightmap, sim_name: str = "simulated", meas_name: str = "measured",
            lc_mm: float | None = None, ls_um: float | None = None, form: str = "plane",
            machining: Machining | None = None) -> Comparison:
    """A simulated patch beside a measured surface through the same filters (the measured
    surface's ISO choice unless given).

    Parameters
    ----------
    simulated, measured : Heightmap
        The two surfaces (m).
    sim_name, meas_name : str
        Their names in the tables.
    lc_mm, ls_um, form, machining
        As for analyze.

    Returns
    -------
    Comparison
        Each parameter of both (nm) with its difference and relative difference, the
        filters and the patterns found in each.
    """
    # Both through the same path: the simulated patch's peaks are not refined by its
    # generator here, since the measured surface's cannot be.
    simulated = Heightmap(simulated.x_m, simulated.y_m, simulated.z_m, simulated.meta)
    if "feed_axis" not in measured.meta and "feed_axis" in simulated.meta:
        # the same direction on both: the simulated patch knows its feed
        measured = Heightmap(measured.x_m, measured.y_m, measured.z_m,
                             {**measured.meta, "feed_axis": simulated.meta["feed_axis"]})
    meas = analyze(measured, lc_mm, ls_um, form, machining=machining)
    lc = meas.filter["lc_mm"] if lc_mm is None else lc_mm
    ls = meas.filter["ls_um"] if ls_um is None else ls_um
    sim = analyze(simulated, lc or 0.0, ls or 0.0, form, machining=machining)

    def table(a: dict, b: dict) -> list[dict]:
        rows = []
        for key in a:
            if key in b and isinstance(a[key], (int, float)) and isinstance(b[key], (int, float)):
                rows.append({"parameter": key, meas_name: a[key], sim_name: b[key], "difference": b[key] - a[key],
                             "relative_difference": (b[key] - a[key]) / a[key] if a[key] else None})
        return rows

    return Comparison(filter={**meas.filter, "lc_mm": lc, "ls_um": ls, "applied_to": "both"},
                      roughness=table(meas.roughness, sim.roughness), unfiltered=table(meas.unfiltered, sim.unfiltered),
                      patterns={meas_name: meas.patterns, sim_name: sim.patterns},
                      analyses={meas_name: replace(meas, surface=measured, name=meas_name),
                                sim_name: replace(sim, surface=simulated, name=sim_name)})


def feed_marks(machining: Machining | None, modes_Hz: dict[str, float]) -> dict[str, float]:
    """Where the feed-direction PSD shows the cut and the spindle (spatial frequency, mm⁻¹):
    the feed and its harmonic, and each mode (natural, whirl, the thesis's CTFs) where its
    once-a-revolution samples alias it along the feed (δ/feed; a whole multiple of the SRF,
    δ = 0, leaves no pattern along the feed)."""
    if machining is None:
        return {}
    feed = to_si(machining.feed_um_per_rev, "um")
    marks = {"1/feed": SCALES["per_mm"] / feed, "2/feed": 2 * SCALES["per_mm"] / feed}
    for mode, f in modes_Hz.items():
        wavelength = spectra.raster_feed_wavelength(f, machining.speed_rpm, feed)
        if np.isfinite(wavelength):
            marks[mode] = SCALES["per_mm"] / wavelength
    return marks


def mark_axis(ax, marks: dict[str, float]) -> None:
    """The marks on a log spatial-frequency axis (mm⁻¹)."""
    from twin.core.rendering import mark_frequencies

    mark_frequencies(ax, marks, ax.get_xlim(), log=True)


def comparison_files(simulated: Heightmap, measured: Heightmap, result: Comparison, names: tuple[str, str],
                     marks: dict[str, float] | None = None) -> dict[str, bytes]:
    """compare.json, compare.png (both surfaces on one colour scale at equal aspect, or
    stretched in y where a patch is too thin to read and the title says by how much; PSDs
    overlaid with the feed and the modes marked) and report."""
    from surface.metrology.export import stretch_note, y_stretch
    from twin.core.io import json_bytes
    from twin.core.markup import Heading, Paragraph, Table, figure_block, report_files
    from twin.core.rendering import figure

    meas_name, sim_name = names
    pair = ((measured, meas_name), (simulated, sim_name))
    stretches = [y_stretch(s) for s, _ in pair]
    # Side by side over the PSD: each image as tall as its (stretched) aspect asks, at most square.
    shown = max(min(max(np.ptp(s.y_m), s.spacing[1]) / max(np.ptp(s.x_m), s.spacing[0]) * k, 1.0)
                for (s, _), k in zip(pair, stretches))
    fig = figure(figsize=(12, 2.2 + 5.2 * shown + 3.6), layout="constrained")
    axes = fig.subplot_mosaic([["measured", "simulated"], ["psd", "psd"]], height_ratios=[5.2 * shown + 0.8, 3.4])
    levelled = [in_unit(s.levelled().z_m, "nm") for s, _ in pair]
    lo, hi = np.nanpercentile(np.concatenate([z.ravel() for z in levelled]), [1, 99])
    for ax, (surface, name), z, stretch in zip((axes["measured"], axes["simulated"]), pair, levelled, stretches):
        image = ax.imshow(z, origin="lower", cmap="viridis", vmin=lo, vmax=hi, aspect=stretch,
                          interpolation="antialiased",
                          extent=(0, in_unit(np.ptp(surface.x_m), "um"), 0, in_unit(max(np.ptp(surface.y_m), surface.spacing[1]), "um")))
        ax.set(title=name + stretch_note(stretch), xlabel="x (µm)", ylabel="y (µm)")
    fig.colorbar(image, ax=[axes["measured"], axes["simulated"]], shrink=0.9, label="height (nm); one scale, 1–99 % of both")
    psd_ax = axes["psd"]
    for name, analysis in result.analyses.items():
        psd_ax.loglog(analysis.psd["spatial_frequency_per_mm"], analysis.psd["psd_nm2_mm"], lw=0.9, label=name)
    mark_axis(psd_ax, marks or {})
    psd_ax.set(xlabel="spatial frequency (mm⁻¹)", ylabel="PSD (nm²·mm)", title="feed-direction PSDs")
    psd_ax.grid(alpha=0.3, which="both")
    psd_ax.legend()
    compare_figure = figure_block("compare", "Surfaces at one colour scale and their PSDs", fig)

    def rows(entries):
        return [[r["parameter"], r[meas_name], r[sim_name], r["difference"], r["relative_difference"]] for r in entries]

    header = ["parameter", meas_name, sim_name, "difference", "relative difference"]
    f = result.filter
    lc = f"{f['lc_mm']:g} mm" if f["lc_mm"] else "off"
    ls = f"{f['ls_um']:g} µm" if f["ls_um"] else "off"
    waves = [[name, w["wavelength_um"], w["spatial_frequency_per_mm"], w["psd_nm2_mm"]]
             for name, found in result.patterns.items() for w in found["dominant_wavelengths"][:3]]
    blocks = [Paragraph(f"Both surfaces through λc = {lc}, λs = {ls}, form {f['form']} ({f['standard']})."),
              *[Paragraph(f"Warning: {w}") for w in f["warnings"]],
              compare_figure,
              Heading("ISO parameters"), Table(header, rows(result.roughness)),
              Heading("Unfiltered (thesis) values"), Table(header, rows(result.unfiltered)),
              Heading("Patterns found in each"),
              Table(["surface", "wavelength (µm)", "spatial frequency (mm⁻¹)", "PSD (nm²·mm)"], waves)]
    files = report_files(f"spindle-twin comparison: {sim_name} vs {meas_name}", blocks)
    files["compare.json"] = json_bytes(result.to_dict())
    return files
