"""Identification from measured records (`spindle-twin identify`): what the spindle is,
read from its vibration, with uncertainties.

Free decay (impact / tap test): each displacement channel is fitted with damped
exponentials by the matrix pencil (Hua & Sarkar 1990; its SVD truncation is the
total-least-squares denoising that makes it robust at 20–40 dB). It beats an FFT peak, whose
resolution is 1/T, and, unlike a rational-fraction FRF fit, it needs no measured force.
The model order comes from the singular values: those standing clear of the noise floor.
An x and a y probe at one axial position form the complex whirl x + i·y, whose positive
frequencies are forward whirls and negative ones backward. Uncertainties: a residual
bootstrap (the fit's residual, permuted, added back to the fitted signal and refitted),
whose spread is the standard uncertainty of each frequency and damping ratio.

Operating (at a known speed): the 1× (unbalance) amplitude and phase of each channel by
least squares on cos Ωt, sin Ωt and an offset, with standard uncertainties from the
residual covariance.
"""

from __future__ import annotations

import math

import numpy as np

from twin.analytic.exact import classify_modes, exact_rotor
from twin.case import Case
from twin.errors import CaseError
from twin.identify import Mode, matrix_pencil
from twin.signals import Signals
from twin.units import rpm_to_rad_per_s

MAX_SAMPLES = 4000  # the pencil's SVD is O(n³/27): stride longer records to this many
BOOTSTRAP = 20
MAX_ORDER = 12
ORDER_SAMPLES = 900
NOISE_GAP = 30.0  # a singular value this far above the noise floor's median is signal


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


def _synthesis(modes: list[Mode], n: int, dt: float) -> np.ndarray:
    t = np.arange(n) * dt
    total = np.zeros(n, dtype=complex)
    for m in modes:
        s = complex(-m.damping_ratio * 2 * math.pi * abs(m.frequency_Hz) / math.sqrt(max(1 - m.damping_ratio**2, 1e-12)),
                    2 * math.pi * m.frequency_Hz)
        total += m.amplitude * np.exp(s * t)
    return total


def modes_with_uncertainty(signal: np.ndarray, dt: float, order: int | None = None, seed: int = 0,
                           resamples: int = BOOTSTRAP) -> list[dict]:
    """Each identified mode (positive frequency for a real signal; signed for a whirl),
    with bootstrap standard uncertainties of frequency and damping ratio."""
    y = np.asarray(signal)
    order = order or model_order(y)
    modes = matrix_pencil(y, dt, order, truncated=True)
    fitted = _synthesis(modes, len(y), dt)
    if not np.iscomplexobj(y):
        fitted = fitted.real
    residual = y - fitted
    rng = np.random.default_rng(seed)
    keep = [m for m in modes if (np.iscomplexobj(y) or m.frequency_Hz > 0) and 0 < m.damping_ratio < 1]
    draws = {i: [] for i in range(len(keep))}
    for _ in range(resamples):
        again = matrix_pencil(fitted + rng.permutation(residual), dt, order, truncated=True)
        for i, m in enumerate(keep):
            nearest = min(again, key=lambda a: abs(a.frequency_Hz - m.frequency_Hz))
            draws[i].append((nearest.frequency_Hz, nearest.damping_ratio))
    found = []
    for i, m in enumerate(keep):
        spread = np.array(draws[i])
        found.append({"frequency_Hz": m.frequency_Hz, "frequency_std_Hz": float(spread[:, 0].std(ddof=1)),
                      "damping_ratio": m.damping_ratio, "damping_ratio_std": float(spread[:, 1].std(ddof=1)),
                      "amplitude": abs(m.amplitude)})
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


def identify(signals: Signals, case: Case, max_samples: int = MAX_SAMPLES, resamples: int = BOOTSTRAP) -> dict:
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
            raise CaseError("speed_rpm: an operating record needs the speed it was taken at (> 0)")
        for name in displacement:
            result["channels"][name] = {"one_per_revolution_m": one_per_revolution(
                signals.data[name] - signals.data[name].mean(), signals.t, record.speed_rpm)}
        return result
    for name in displacement:
        y = signals.data[name][window]
        result["channels"][name] = {"modes": modes_with_uncertainty(y - y.mean(), dt, resamples=resamples)}
    by_position: dict = {}
    for name, c in displacement.items():
        by_position.setdefault(c.axial_position_mm, {})[c.direction] = name
    for position, pair in by_position.items():
        if "x" in pair and "y" in pair:
            z = signals.data[pair["x"]][window] + 1j * signals.data[pair["y"]][window]
            modes = modes_with_uncertainty(z - z.mean(), dt, resamples=resamples)
            result["whirl"][f"{position:g}_mm"] = {
                "forward": [m for m in modes if m["frequency_Hz"] > 0],
                "backward": [{**m, "frequency_Hz": -m["frequency_Hz"]} for m in modes if m["frequency_Hz"] < 0]}
    return result
