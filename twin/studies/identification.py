"""Identification from measured records (`spindle-twin identify`): what the spindle is,
read from its vibration, with uncertainties.

Free decay (impact / tap test): each displacement channel is fitted with damped
exponentials by the matrix pencil (Hua & Sarkar 1990; its SVD truncation is the
total-least-squares denoising that makes it robust at 20–40 dB). It beats an FFT peak, whose
resolution is 1/T, and, unlike a rational-fraction FRF fit, it needs no measured force.
The model order comes from the singular values: those standing clear of the noise floor.
An x and a y probe at one axial position form the complex whirl x + i·y, whose positive
frequencies are forward whirls and negative ones backward. Uncertainties: the pencil's
estimate refined by nonlinear least squares on the samples (maximum likelihood for white
noise), whose covariance σ²(JᵀJ)⁻¹ gives each frequency's and damping ratio's standard
uncertainty.

Raster-milled surfaces (the thesis's surface route): the scallop bottoms along the feed
are the tool's height once per revolution (surface.metrology.spectra.contact_bottoms), a record
sampled at the SRF. Its modes are aliases f_a of the vibrations f = n·SRF ± f_a; the decay
rate survives aliasing, the damping ratio does not (ζ = σ/|2πf| with the true f). Surfaces
cut at two or more speeds resolve n: the true f is the candidate the speeds agree on.

Operating (at a known speed): the 1× (unbalance) amplitude and phase of each channel by
least squares on cos Ωt, sin Ωt and an offset, with standard uncertainties from the
residual covariance.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from twin.core.errors import CaseError, RecordError
from twin.core.io import strict_json
from twin.core.results import Result, rows_dataframe
from twin.core.units import rpm_to_Hz, rpm_to_rad_per_s
from twin.engines.exact import classify_modes, exact_rotor
from twin.engines.pencil import matrix_pencil
from twin.model.case import Case
from twin.model.process import owner
from twin.model.signals import Signals

MAX_SAMPLES = 4000  # the pencil's SVD is O(n³/27): stride longer records to this many
MAX_ORDER = 12
ORDER_SAMPLES = 900
NOISE_GAP = 30.0
# A lightly damped mode in a short noisy record may fit as slightly growing: kept while
# its decay rate is within 3σ of zero, its damping ratio reported signed.
LIGHTEST = 0.01  # a singular value this far above the noise floor's median is signal
# Two modes closer than this many cycles over the record are one mode to a single real
# channel: the pencil's and the fit's resolution is about 1/T.
CLOSE_PAIR_CYCLES = 2.0
DEGENERATE = 1e-6  # the case's modes closer than this share of their frequency are one
WINDOW_DROP = 3  # the surface route's window spread: records shortened by up to 3 contacts at each end
PLAUSIBLE = 0.15  # the surface route looks for a prior's mode within ±15 % of its frequency
AGREE = 3.0  # a vibration's candidate agrees across speeds within 3σ
# On noise-free cuts the contact-bottom record's departures from damped exponentials (the
# forced response, the arc's minimum) fit as components at 1-5 % of the strongest alias,
# which agree across speeds at false frequencies as often as not.
WEAKEST = 0.1


def _stride(dt: float, highest_Hz: float) -> int:
    """The largest stride that keeps 8 samples per period of the highest mode."""
    return max(1, int(1 / (8 * highest_Hz * dt)))


def model_order(signal: np.ndarray) -> int:
    """The number of exponentials the singular values of the record's Hankel matrix show
    above its noise floor (at most MAX_ORDER)."""
    # The order shows in the first stretch of the record as well as in all of it.
    head = np.asarray(signal)[:ORDER_SAMPLES]
    pencil = len(head) // 3
    hankel = np.lib.stride_tricks.sliding_window_view(head, pencil + 1)
    values = np.linalg.svd(hankel, compute_uv=False)
    floor = np.median(values[2 * MAX_ORDER:]) if len(values) > 4 * MAX_ORDER else values[-1]
    return int(min(MAX_ORDER, max(1, np.sum(values > NOISE_GAP * floor))))


def _model(params: np.ndarray, t: np.ndarray, real: bool) -> np.ndarray:
    """Σ (a + ib)·e^{(−σ + iω)t} per mode (4 parameters each); for a real signal its real part."""
    sigma, omega, a, b = params.reshape(-1, 4).T
    # a trial step may make a term grow without bound: cap it where it already fits nothing
    growth = np.minimum(np.outer(t, -sigma), 50.0)
    total = ((a + 1j * b)[None, :] * np.exp(growth + 1j * np.outer(t, omega))).sum(axis=1)
    return total.real if real else total


def modes_with_uncertainty(signal: np.ndarray, dt: float, order: int | None = None) -> list[dict]:
    """Each identified mode (positive frequency for a real signal; signed for a whirl),
    with standard uncertainties of frequency and damping ratio.

    The matrix pencil gives the start; a nonlinear least-squares fit of the damped
    exponentials to the samples refines it. For white noise that fit is the maximum-
    likelihood estimate, and σ²(JᵀJ)⁻¹ at its optimum (σ² from the residual) is its
    covariance: the pencil's truncated SVD alone is biased at 20 dB by more than its
    spread, so intervals around it would not cover the truth."""
    y = np.asarray(signal)
    real = not np.iscomplexobj(y)
    # at most one mode per 8 samples: 4 parameters each, and twice as many samples as parameters
    order = order or min(model_order(y), max(1, len(y) // 8))
    modes = [m for m in matrix_pencil(y, dt, order, truncated=True)
             if (not real or m.frequency_Hz > 0) and -LIGHTEST < m.damping_ratio < 1]
    if not modes:
        return []
    t = np.arange(len(y)) * dt
    poles = np.array([m.pole for m in modes])
    # For a real signal a mode's ± pair becomes one cosine: twice the positive pole's amplitude.
    amplitudes = np.array([m.amplitude for m in modes]) * (2 if real else 1)
    start = np.column_stack([-poles.real, poles.imag, amplitudes.real, amplitudes.imag]).ravel()
    scale = np.abs(start) + 1e-30

    def residual(u):
        r = _model(u * scale, t, real) - y
        return r if real else np.concatenate([r.real, r.imag])

    fit = least_squares(residual, start / scale, method="lm", x_scale="jac")
    params = fit.x * scale
    dof = max(fit.fun.size - params.size, 1)
    noise = fit.fun @ fit.fun / dof
    cov = noise * np.linalg.pinv(fit.jac.T @ fit.jac) / np.outer(1 / scale, 1 / scale)
    found = []
    for k, (sigma, omega, a, b) in enumerate(params.reshape(-1, 4)):
        radius = math.hypot(sigma, omega)
        block = cov[4 * k:4 * k + 2, 4 * k:4 * k + 2]
        if radius == 0 or sigma < -3 * math.sqrt(max(block[0, 0], 0.0)):
            continue  # a static term, or one growing beyond its uncertainty, is not a mode
        # ζ = σ/|s|: its gradient in (σ, ω)
        grad_zeta = np.array([omega**2, -sigma * omega]) / radius**3
        found.append({"frequency_Hz": omega / (2 * math.pi),
                      "decay_rate_per_s": sigma, "decay_rate_std_per_s": float(math.sqrt(max(block[0, 0], 0.0))),
                      "frequency_std_Hz": float(math.sqrt(max(block[1, 1], 0.0)) / (2 * math.pi)),
                      "damping_ratio": sigma / radius,
                      "damping_ratio_std": float(math.sqrt(max(grad_zeta @ block @ grad_zeta, 0.0))),
                      "amplitude": math.hypot(a, b) / (2 if real else 1)})
    return sorted(found, key=lambda f: -f["amplitude"])


def one_per_revolution(signal: np.ndarray, t: np.ndarray, speed_rpm: float) -> dict:
    """The 1× component A·cos(Ωt − φ): amplitude, phase and their standard uncertainties."""
    omega = rpm_to_rad_per_s(speed_rpm)
    design = np.column_stack([np.cos(omega * t), np.sin(omega * t), np.ones_like(t)])
    coef, *_ = np.linalg.lstsq(design, signal, rcond=None)
    residual = signal - design @ coef
    variance = residual @ residual / max(len(t) - 3, 1)
    cov = variance * np.linalg.inv(design.T @ design)
    a, b = coef[:2]
    amplitude = math.hypot(a, b)
    grad_amp = np.array([a, b]) / amplitude if amplitude else np.zeros(2)
    grad_phase = np.array([-b, a]) / amplitude**2 if amplitude else np.zeros(2)
    return {"amplitude": amplitude, "amplitude_std": float(math.sqrt(grad_amp @ cov[:2, :2] @ grad_amp)),
            "phase_rad": math.atan2(b, a), "phase_std_rad": float(math.sqrt(grad_phase @ cov[:2, :2] @ grad_phase))}


@dataclass(frozen=True)
class Identification(Result):
    """What `spindle-twin identify` writes to identify.json (`.result`: per channel the
    modes with standard uncertainties, or the 1× component; the whirl pairs; the case's
    exact modes beside them), as plain Python: floats, None where nothing was identified."""

    FILE = "identify.json"
    result: dict

    def to_dict(self) -> dict:
        return self.result

    @classmethod
    def from_dict(cls, data: dict) -> "Identification":
        return cls(result=data)

    def to_dataframe(self):
        """One row per identified mode and channel: frequency (Hz), damping ratio, their σ."""
        return rows_dataframe([{"channel": name, **mode} for name, found in self.result["channels"].items()
                               for mode in found.get("modes", [])])

    def headline(self):
        channels = self.result["channels"]
        return [("record", self.result["kind"]), ("speed (rpm)", self.result["speed_rpm"]),
                ("modes identified", sum(len(c.get("modes", [])) for c in channels.values())),
                ("whirl pairs", len(self.result.get("whirl", {})))]


def identify(signals: Signals, case: Case) -> Identification:
    """Modes (free decay) or the 1× component (operating) of measured records, beside the
    case's exact modes.

    Parameters
    ----------
    signals : Signals
        A read record (twin.read_signals).
    case : Case
        The spindle's case (its modes are listed beside the identified ones).

    Returns
    -------
    Identification
        Per channel the modes: frequency (Hz) and damping ratio with standard
        uncertainties, or the 1× amplitude (m) and phase (rad); the whirl pairs. Its
        to_dict() is what `spindle-twin identify` writes to identify.json.
    """
    return Identification(strict_json(identify_record(signals, case)))


def identify_record(signals: Signals, case: Case, max_samples: int = MAX_SAMPLES) -> dict:
    """identify.json: per channel modes (free decay) or the 1× component (operating); whirl
    pairs for x/y probes at one axial position; the case's exact modes beside them."""
    record = signals.record
    reference = {mode: f for mode, (f, _) in classify_modes(exact_rotor(case, record.speed_rpm)).items()}
    highest = max(reference.values())
    stride = _stride(signals.dt, highest)
    dt = signals.dt * stride
    # The start of a decay holds its best signal-to-noise: keep MAX_SAMPLES from there.
    window = slice(0, max_samples * stride, stride)
    result: dict = {"kind": record.kind, "speed_rpm": record.speed_rpm, "case": case.name,
                    "samples_used": int(len(signals.t[window])), "sample_interval_s": dt,
                    "case_modes_Hz": reference, "channels": {}, "whirl": {}}
    displacement = {n: c for n, c in record.channels.items() if c.quantity == "displacement"}
    if record.kind == "operating":
        if record.speed_rpm <= 0:
            raise RecordError("speed_rpm: an operating record needs the speed it was taken at (> 0)")
        for name in displacement:
            result["channels"][name] = {"one_per_revolution_m": one_per_revolution(
                signals.data[name] - signals.data[name].mean(), signals.t, record.speed_rpm)}
        return result
    for name in displacement:
        y = signals.data[name][window]
        result["channels"][name] = {"modes": modes_with_uncertainty(y - y.mean(), dt) if np.ptp(y) > 0 else []}
    by_position: dict = {}
    for name, c in displacement.items():
        by_position.setdefault(c.axial_position_mm, {})[c.direction] = name
    for position, pair in by_position.items():
        if "x" in pair and "y" in pair:
            z = signals.data[pair["x"]][window] + 1j * signals.data[pair["y"]][window]
            modes = modes_with_uncertainty(z - z.mean(), dt)
            result["whirl"][f"{position:g}_mm"] = {
                "forward": [m for m in modes if m["frequency_Hz"] > 0],
                "backward": [{**m, "frequency_Hz": -m["frequency_Hz"]} for m in modes if m["frequency_Hz"] < 0]}
    duration = len(signals.t[window]) * dt
    for channel in result["channels"].values():
        channel["modes"] = [mark_close_pairs(m, result["whirl"], reference, duration) for m in channel["modes"]]
    return result


def mark_close_pairs(mode: dict, whirl: dict, reference: dict[str, float], duration_s: float) -> dict:
    """A single probe's mode, with `resolved` False where two distinct modes lie within it:
    one real channel cannot tell apart a forward and a backward whirl closer than about
    1/T (the record's length T) and fits them as one mode of inflated damping and deflated
    uncertainty. The pair is the whirl analysis's (x and y probes at one position; distinct
    where they differ by more than 3 standard uncertainties), else the case's modes; a
    degenerate pair (an isotropic radial whirl) is one mode to a channel and stays resolved."""
    band = CLOSE_PAIR_CYCLES / duration_s
    seen = sorted((m["frequency_Hz"], m["frequency_std_Hz"]) for pair in whirl.values() for side in pair.values()
                  for m in side)
    if not seen:
        seen = sorted((f, DEGENERATE * f) for f in reference.values())
    inside = [p for p in seen if abs(p[0] - mode["frequency_Hz"]) <= band]
    close = [(a[0], b[0]) for a, b in zip(inside, inside[1:])
             if 3 * math.hypot(a[1], b[1]) < b[0] - a[0] <= band]
    if not close:
        return {**mode, "resolved": True}
    return {**mode, "resolved": False, "close_pair_Hz": list(close[0]),
            "note": f"two modes within {band:.3g} Hz (2/T of this {duration_s:.3g} s record): one channel cannot "
                    "separate them; its frequency and damping are their blend: read the whirl pair"}


def _surface_aliases(heights: np.ndarray, srf: float, backwards: bool | None = None):
    """The record's modes below the Nyquist frequency, read in contact order or reversed.
    The feed may run against the contact order (up-cutting): unless told, the record is
    read the way its strongest mode decays. Returns (modes, backwards)."""
    def read(reverse):
        y = heights[::-1] if reverse else heights
        return modes_with_uncertainty(y - y.mean(), 1 / srf)
    if backwards is None:
        found, reverse = read(False), read(True)
        backwards = bool(reverse and (not found or reverse[0]["amplitude"] > found[0]["amplitude"]))
        modes = reverse if backwards else found
    else:
        modes = read(backwards)
    return [m for m in modes if 0 < m["frequency_Hz"] < srf / 2], backwards


def identify_surface(surface, feed_per_rev: float, speed_rpm: float) -> dict:
    """The aliased vibrations of a raster-milled surface: its contact-bottom record's modes
    at the SRF, and the candidate vibrations n·SRF ± f_a of each.

    A record of N contacts is short (40-50 on a 0.6 mm patch), and the bottoms are not
    exactly a sum of damped exponentials (the forced response, the arc's minimum), so the
    fit's white-noise covariance alone understates the error. Each alias's uncertainty adds
    in quadrature the spread of its estimates from the shorter records that drop up to
    WINDOW_DROP contacts at either end (the fit's sensitivity to the window), its decay rate's
    likewise: over 160 seeded cuts 92.8 % of the true tilt aliases' frequencies (90.0 % within
    the fit's σ alone) and 93.3 % of their decay rates lie within ±1.96σ.
    An alias within 2/T of 0 or of the Nyquist frequency SRF/2 cannot be told from its
    mirror image (the same band as a channel's close pairs), and one weaker than WEAKEST of
    the strongest is the record's model error: both are marked unresolved and not unaliased."""
    from surface.metrology.spectra import contact_bottoms

    heights = contact_bottoms(surface, feed_per_rev)
    srf = rpm_to_Hz(speed_rpm)
    if len(heights) < 12:
        raise CaseError(f"surface: {len(heights)} contacts along the feed; the surface route needs >= 12")
    found, backwards = _surface_aliases(heights, srf)
    windows = [_surface_aliases(heights[a:len(heights) - b], srf, backwards)[0]
               for a in range(WINDOW_DROP + 1) for b in range(WINDOW_DROP + 1) if a + b]
    band = CLOSE_PAIR_CYCLES * srf / len(heights)
    aliases = []
    for mode in found:
        f = mode["frequency_Hz"]
        nearest = [min(w, key=lambda m: abs(m["frequency_Hz"] - f)) for w in windows if w]
        spread_f = float(np.std([m["frequency_Hz"] for m in nearest])) if nearest else math.inf
        spread_d = float(np.std([m["decay_rate_per_s"] for m in nearest])) if nearest else math.inf
        alias = {**mode, "frequency_fit_std_Hz": mode["frequency_std_Hz"], "frequency_window_spread_Hz": spread_f,
                 "frequency_std_Hz": math.hypot(mode["frequency_std_Hz"], spread_f),
                 "decay_rate_std_per_s": math.hypot(mode["decay_rate_std_per_s"], spread_d), "resolved": True}
        if mode["amplitude"] < WEAKEST * max(m["amplitude"] for m in found):
            alias.update(resolved=False, note=f"below {WEAKEST:.0%} of the strongest alias: within the record's "
                                              "model error")
        elif min(f, srf / 2 - f) < band:
            alias.update(resolved=False, note=f"within {band:.3g} Hz (2/T of this {len(heights)}-contact record) "
                                              "of 0 or SRF/2: not told from its mirror image")
        aliases.append(alias)
    return {"kind": "surface", "speed_rpm": speed_rpm, "contacts": int(len(heights)),
            "read_backwards": backwards, "aliases": aliases}


def unalias(surfaces: list[dict], model_Hz, window: float = PLAUSIBLE) -> list[dict]:
    """The vibrations behind aliases seen at two or more speeds.

    Each resolved alias at each speed has candidates f = n·SRF ± f_a near each of the
    prior's modes (within `window`: the plausible range of a prior, ±15 % in frequency is
    about −28..+32 % in stiffness). A candidate's agreement is the χ over the other speeds of
    its nearest candidate's offset, after the model's own change of that mode between the
    speeds (the gyroscopic split moves a tilt mode by ~0.1 Hz per 400 rpm, several σ), in
    the aliases' standard uncertainties. The agreement decides, not the prior's distance:
    a vibration is resolved where exactly one candidate frequency agrees within AGREE σ;
    where two or more do, the speeds cannot fix its alias order, and it is reported as
    ambiguous with its candidates (a third speed decides). A speed whose aliases are all
    unresolved drops out. `model_Hz(speed)` gives the
    prior's mode frequencies {name: Hz} at a speed."""
    if len({s["speed_rpm"] for s in surfaces}) < 2:
        raise CaseError("calibrate --surface: aliases resolve only with surfaces cut at two or more speeds")
    model = {s["speed_rpm"]: model_Hz(s["speed_rpm"]) for s in surfaces}

    def candidates(alias: dict, speed: float):
        srf = rpm_to_Hz(speed)
        for name, mode in model[speed].items():
            for n in range(math.floor(mode * (1 - window) / srf), math.ceil(mode * (1 + window) / srf) + 1):
                for f in (n * srf + alias["frequency_Hz"], n * srf - alias["frequency_Hz"]):
                    if abs(f - mode) <= window * mode:
                        yield name, f

    resolved = {id(s): [a for a in s["aliases"] if a.get("resolved", True)] for s in surfaces}

    def usable(surface):
        return resolved[id(surface)]

    seen = [s for s in surfaces if usable(s)]
    if len(seen) < 2:
        return []
    vibrations, used = [], set()
    # every speed anchors in turn, so that a speed whose aliases all sit at 0 or SRF/2
    # (unresolved) drops out instead of stopping the others
    for k, anchor in enumerate(seen):
        for alias in usable(anchor):
            if id(alias) not in used:
                vibration = _agreement(alias, anchor, seen[:k] + seen[k + 1:], candidates, model, usable)
                if vibration:
                    vibrations.append(vibration)
                    used.update(id(a) for a in vibration.pop("aliases"))
    ambiguous = [v for v in vibrations if not v["resolved"]]
    if ambiguous:
        rpm = third_speed_rpm([v["candidates_Hz"] for v in ambiguous], [s["speed_rpm"] for s in surfaces],
                              min(s["contacts"] for s in surfaces))
        for v in ambiguous:
            v["third_speed_rpm"] = rpm
            v["note"] += f" (at {rpm:g} rpm its candidates' aliases stand furthest apart)"
    return sorted(vibrations, key=lambda v: v["at_speeds"][0]["frequency_Hz"])


def third_speed_rpm(candidates_Hz: list[list[float]], speeds_rpm: list[float], contacts: int) -> float:
    """The speed (whole rpm, within ±10 % of the speeds cut) at which every ambiguous
    vibration's candidate frequencies alias furthest apart: the least separation between
    two candidates' aliases, or twice an alias's distance from 0 and SRF/2 (its mirror
    image), beyond the 2/T a record of `contacts` resolves, is largest."""
    rpm = np.arange(math.floor(0.9 * min(speeds_rpm)), math.ceil(1.1 * max(speeds_rpm)) + 1, dtype=float)
    rpm = rpm[~np.isin(rpm, speeds_rpm)]
    srf = rpm_to_Hz(rpm[:, None])
    worst = np.full(len(rpm), np.inf)
    for candidates in candidates_Hz:
        c = np.asarray(candidates)[None, :]
        alias = np.abs(c - np.round(c / srf) * srf)
        edge = 2 * np.minimum(alias, srf / 2 - alias).min(axis=1)
        apart = np.abs(alias[:, :, None] - alias[:, None, :])
        apart[:, np.arange(c.size), np.arange(c.size)] = np.inf
        worst = np.minimum(worst, np.minimum(edge, apart.min(axis=(1, 2))) - CLOSE_PAIR_CYCLES * srf[:, 0] / contacts)
    return float(rpm[np.argmax(worst)])


def _agreement(alias: dict, anchor: dict, others: list[dict], candidates, model: dict, usable) -> dict | None:
    """The vibration behind one alias: its candidate frequencies' χ of agreement with the
    other speeds' (see unalias); None when no candidate agrees within AGREE σ."""
    agreeing = []
    for name, f in set(candidates(alias, anchor["speed_rpm"])):
        chi2, at = 0.0, [(anchor["speed_rpm"], f, alias)]
        for other in others:
            shift = model[other["speed_rpm"]][name] - model[anchor["speed_rpm"]][name]
            pool = [(((g - f - shift) / math.hypot(alias["frequency_std_Hz"], a["frequency_std_Hz"])) ** 2, g, a)
                    for a in usable(other) for n, g in candidates(a, other["speed_rpm"]) if n == name]
            if not pool:
                break
            z2, g, a = min(pool, key=lambda p: p[0])
            chi2 += z2
            at.append((other["speed_rpm"], g, a))
        else:
            agreeing.append((math.sqrt(chi2 / len(others)), f, at))
    agreeing = [c for c in agreeing if c[0] <= AGREE]
    if not agreeing:
        return None
    z, f, at = min(agreeing, key=lambda c: c[0])
    at.sort(key=lambda p: p[0])
    vibration = {"agreement_sigma": z, "agreement_Hz": max(abs(g - f) for _, g, _ in at), "aliases": [a for *_, a in at],
                 "at_speeds": [{"speed_rpm": speed, "frequency_Hz": g, "frequency_std_Hz": a["frequency_std_Hz"],
                                "damping_ratio": a["decay_rate_per_s"] / (2 * math.pi * g),
                                "damping_ratio_std": a["decay_rate_std_per_s"] / (2 * math.pi * g)}
                               for speed, g, a in at]}
    # one vibration near two prior modes (the tilt pair) is one candidate frequency
    rivals = sorted({round(g, 6) for _, g, _ in agreeing if abs(g - f) > AGREE * alias["frequency_std_Hz"]})
    if rivals:
        vibration.update(resolved=False, candidates_Hz=sorted([round(f, 6), *rivals]),
                         note=f"the alias {alias['frequency_Hz']:.4g} Hz at {anchor['speed_rpm']:g} rpm agrees across the "
                              f"speeds within {AGREE:g}σ at {len(rivals) + 1} frequencies: its alias order is ambiguous; "
                              "a surface cut at a third speed decides")
    else:
        vibration["resolved"] = True
    return vibration


def identify_surfaces(surfaces: list, speeds_rpm: list[float], case: Case) -> dict:
    """Raster-milled surfaces cut with the case's process at the given speeds: each one's
    aliases, and the vibrations they resolve to near the case's modes."""
    if not owner(case).intermittent:
        raise CaseError(f"--surface: the surface route reads surfaces cut one contact per revolution (raster "
                        f"milling); the case's process is {case.process.kind!r}")
    aliases = [identify_surface(s, case.with_(process__speed_rpm=rpm).process.feed_per_rev, rpm)
               for s, rpm in zip(surfaces, speeds_rpm)]

    def model_Hz(rpm):
        return {m: f for m, (f, _) in classify_modes(exact_rotor(case, rpm)).items()}
    return {"kind": "surfaces", "aliases": aliases, "vibrations": unalias(aliases, model_Hz)}
