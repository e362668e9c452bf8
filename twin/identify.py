"""Modal identification from simulated time histories (matrix pencil method).

A noise-free free response is a sum of damped exponentials; the matrix pencil
(Hua & Sarkar 1990) recovers their frequencies and damping ratios from a short record
far more precisely than an FFT peak, whose resolution is 1/T.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Mode:
    frequency_Hz: float  # signed: for a complex whirl signal, negative = backward
    damping_ratio: float
    amplitude: complex


def matrix_pencil(signal: np.ndarray, dt: float, order: int) -> list[Mode]:
    """Fit `order` damped exponentials to uniformly sampled `signal` (real or complex).

    A real oscillation needs two (its ± frequency pair); a constant offset one more.
    Keep the record to a few thousand samples: stride it so that the sampling rate is
    a few times the highest frequency present."""
    y = np.asarray(signal)
    n = len(y)
    pencil = n // 3
    if order < 1 or order > pencil:
        raise ValueError(f"order = {order}: must be in 1..{pencil} for {n} samples")
    hankel = np.lib.stride_tricks.sliding_window_view(y, pencil + 1)  # (n - pencil, pencil + 1)
    _, _, vh = np.linalg.svd(hankel, full_matrices=False)
    # Rows of vh span the signal space: its shifted halves are related by T·Z0·T⁻¹.
    signal_space = vh[:order]
    poles = np.linalg.eigvals(signal_space[:, 1:] @ np.linalg.pinv(signal_space[:, :-1]))
    s = np.log(poles.astype(complex)) / dt
    vandermonde = poles[None, :] ** np.arange(n)[:, None]
    amplitudes = np.linalg.lstsq(vandermonde, y.astype(complex), rcond=None)[0]
    modes = [Mode(frequency_Hz=float(si.imag / (2 * np.pi)),
                  damping_ratio=float(-si.real / abs(si)) if abs(si) > 0 else 0.0,
                  amplitude=complex(ai))
             for si, ai in zip(s, amplitudes)]
    return sorted(modes, key=lambda m: -abs(m.amplitude))
