"""Modal identification from simulated time histories (matrix pencil method).

A noise-free free response is a sum of damped exponentials; the matrix pencil
(Hua & Sarkar 1990) recovers their frequencies and damping ratios from a short record
far more precisely than an FFT peak, whose resolution is 1/T.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from twin.case import Case, load_case_like
from twin.mjcf import build_twin
from twin.simulation import InitialState, run_states
from twin.units import rpm_to_rad_per_s
from twin.kinematics import rotation_matrices, tilts_and_spin


@dataclass(frozen=True)
class Mode:
    frequency_Hz: float  # signed: for a complex whirl signal, negative = backward
    damping_ratio: float
    amplitude: complex

    @property
    def pole(self) -> complex:
        """s = −σ + iω of the exponential e^{st}: ζ = σ/|s| and |s| = |ω|/√(1 − ζ²)."""
        omega = 2 * np.pi * self.frequency_Hz
        return complex(-self.damping_ratio * abs(omega) / np.sqrt(max(1 - self.damping_ratio**2, 1e-12)), omega)


def matrix_pencil(signal: np.ndarray, dt: float, order: int, truncated: bool = False) -> list[Mode]:
    """Fit `order` damped exponentials to uniformly sampled `signal` (real or complex).

    A real oscillation needs two (its ± frequency pair); a constant offset one more.
    Keep the record to a few thousand samples: stride it so that the sampling rate is
    a few times the highest frequency present. truncated: compute only the `order`
    leading singular vectors (ARPACK), the same subspace at a fraction of the cost."""
    y = np.asarray(signal)
    n = len(y)
    pencil = n // 3
    if order < 1 or order > pencil:
        raise ValueError(f"order = {order}: must be in 1..{pencil} for {n} samples")
    hankel = np.lib.stride_tricks.sliding_window_view(y, pencil + 1)  # (n - pencil, pencil + 1)
    if truncated and order < pencil // 4:
        from scipy.sparse.linalg import svds

        _, values, vh = svds(np.ascontiguousarray(hankel), k=order, random_state=0)
        vh = vh[np.argsort(-values)]
    else:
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


IDENTIFY_DURATION_S = 0.05
IDENTIFY_KICK = (1e-5, 1e-5, 1e-5, 1e-4, 0.0)  # m/s and rad/s: nm-scale free vibration


def twin_modes_Hz(case: Case, speed_rpm: float) -> dict[str, float]:
    """Natural / whirl frequencies (inertial frame) identified from the twin's free response.

    The rotor, balanced and uncut, spinning at speed_rpm, is kicked in x, y, z and α; the
    matrix pencil fits each translation and the complex tilt β − iα, whose positive
    frequency is the forward whirl and negative the backward one."""
    # The case speed only sets the default step here; the rotor spins at speed_rpm (may be 0).
    step_speed = max(speed_rpm, case.process.speed_rpm)
    free = load_case_like(case, {"forces": {"model": "none"}, "spindle": {"unbalance_um": 0.0},
                                 "process": {"speed_rpm": step_speed},
                                 "simulation": {"duration_s": IDENTIFY_DURATION_S, "start": "at_speed"}},
                          plan_patches=False)
    omega = rpm_to_rad_per_s(speed_rpm)
    qvel = np.array([*IDENTIFY_KICK, omega])
    start = InitialState(qpos=np.array([0.0, 0, 0, 1, 0, 0, 0]), qvel=qvel, spin_command=omega)
    qpos, _ = run_states(free, build_twin(free), np.zeros((free.n_steps, 6)), start)
    tilt, _ = tilts_and_spin(rotation_matrices(qpos[:, 3:7]), np.zeros(len(qpos)))
    # Sample at ≥ 8x the highest mode, keeping a few thousand points.
    stride = max(1, int(1 / (8 * free.spindle.highest_natural_frequency_Hz(step_speed) * free.dt)))
    dt = free.dt * stride

    def dominant(signal):
        return max(matrix_pencil(signal[::stride], dt, 2), key=lambda m: abs(m.amplitude))

    whirl = matrix_pencil((tilt[:, 1] - 1j * tilt[:, 0])[::stride], dt, 2)
    return {
        "radial_x": abs(dominant(qpos[:, 0]).frequency_Hz),
        "radial_y": abs(dominant(qpos[:, 1]).frequency_Hz),
        "axial": abs(dominant(qpos[:, 2]).frequency_Hz),
        "tilt_forward": max(m.frequency_Hz for m in whirl),
        "tilt_backward": -min(m.frequency_Hz for m in whirl),
    }
