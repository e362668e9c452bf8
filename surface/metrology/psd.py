"""Power spectral density as in the thesis (Appendix VIII): the DFT periodogram smoothed
by the Hamming spectral window 0.25·P(f−) + 0.5·P(f) + 0.25·P(f+).

One function serves profiles (spacing in mm -> mm⁻¹) and time signals (s -> Hz)."""

from __future__ import annotations

import numpy as np


def psd(signal: np.ndarray, spacing: float, detrend: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """One-sided PSD of a uniformly sampled signal: (frequencies, density).

    Density in signal²·spacing, normalised so that Σ P·Δf equals the signal variance."""
    y = np.asarray(signal, dtype=float)
    if detrend:
        y = y - np.polyval(np.polyfit(np.arange(len(y)), y, 1), np.arange(len(y)))
    n = len(y)
    spectrum = np.abs(np.fft.rfft(y)) ** 2 * spacing / n
    spectrum[1: (n + 1) // 2] *= 2  # fold the negative frequencies in
    padded = np.pad(spectrum, 1, mode="reflect")
    smoothed = 0.25 * padded[:-2] + 0.5 * padded[1:-1] + 0.25 * padded[2:]
    return np.fft.rfftfreq(n, spacing), smoothed
