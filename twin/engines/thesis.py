"""The thesis's linearized model, as written (Eq. 3-21, 3-22 for UPDT, 3-26 for UPRM),
with its closed forms re-derived and checked against numerical solutions (tests).

Its tilt equations couple θ and φ through (J_t − J_p)Ω where the rigid body has J_pΩ,
and its UPDT cutting torques are harmonic at the SRF (rotating-frame torques). Both are
kept here on purpose: this engine is the thesis, compared with the physics, not fixed.

Coordinates: UPDT as the thesis (x main-cut, y feed, z thrust = spin; θ ≈ α about x,
φ ≈ β about y). UPRM maps the thesis's axes (X main, Y spin, Z thrust) onto the twin's
(y, z, x) and its tilts θ (about Z) and φ (about X) onto α and β. The thesis's force
signs (F = +(Fm, Fr, Ft) in UPDT, −(Fm, Fr, Ft) in UPRM) are kept, so static offsets may
differ in sign from the twin; amplitudes and frequencies compare directly.

Printed-form corrections found by checking against numerical solutions:
  4-6   the unbalance amplitude needs the square root of its denominator;
  4-12/13, 4-46/47  read as ω² = B/2 ± √(B²/4 − ω1²ω2²); 4-46/47 drop the factor 4;
  4-20/21  the sin-cos pair (θ2, φ2) carries a sign error (+C_y θ2 ω); it solves the same
        system as (θ1, φ1): θ2 = S2(a2 + C_xΩ)/D, φ2 = S2(a1 + C_yΩ)/D with D = a1 a2 − C_xC_yΩ²;
  4-42, 5-19  cos(ω_z …) in the x and y rows should be each axis's own ω;
  4-44  the tilt impulse is F·d·τ/J (τ is missing).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from twin.core.errors import CaseError
from twin.core.units import rpm_to_Hz, rpm_to_rad_per_s
from twin.engines.exact import period_steps, require_constant_speed
from twin.engines.linear import Harmonic, LinearRotor
from twin.model.case import Case
from twin.model.forces import engagement, mean_magnitudes_N
from twin.model.kinematics import origin_position
from twin.model.process import owner
from twin.model.sections import Spindle
from twin.model.trajectory import dof_trajectory, trajectory_meta

TWO_PI = 2 * math.pi


def thesis_rotor(spindle: Spindle, speed_rpm: float) -> LinearRotor:
    omega = rpm_to_rad_per_s(speed_rpm)
    s = spindle
    coupling = (s.J_t - s.J_p) * omega
    damping = np.diag([s.c_radial, s.c_radial, s.c_axial, s.d_tilt, s.d_tilt])
    damping[3, 4], damping[4, 3] = -coupling, coupling
    return LinearRotor(mass=np.diag([s.m, s.m, s.m, s.J_t, s.J_t]), damping=damping,
                       stiffness=np.diag([s.k_radial, s.k_radial, s.k_axial, s.k_tilt, s.k_tilt]))


# --- closed forms -----------------------------------------------------------------------

def natural_frequencies_Hz(spindle: Spindle) -> dict[str, float]:
    """Eq. 4-3 (undamped √(k/m)) and 4-4 (damped √(4km − c²)/(2m))."""
    s = spindle
    return {
        "radial": math.sqrt(s.k_radial / s.m) / TWO_PI,
        "axial": math.sqrt(s.k_axial / s.m) / TWO_PI,
        "radial_damped": math.sqrt(4 * s.k_radial * s.m - s.c_radial**2) / (2 * s.m) / TWO_PI,
        "axial_damped": math.sqrt(4 * s.k_axial * s.m - s.c_axial**2) / (2 * s.m) / TWO_PI,
        "tilt": math.sqrt(s.k_tilt / s.J_t) / TWO_PI,
    }


class CoupledTilting(NamedTuple):
    """The thesis's CTFs named as its Table 5.4 names them (its Eq. 4-12/4-13 print the
    signs the other way round): f_θ the lower, f_φ the higher."""

    theta_Hz: float
    phi_Hz: float


def coupled_tilting_frequencies_Hz(spindle: Spindle, speed_rpm: float) -> CoupledTilting:
    """CTFs (Eq. 4-12/4-13): ω² = B/2 ± √(B²/4 − ω1²ω2²), B = ω1² + ω2² + C_x C_y."""
    s = spindle
    omega = rpm_to_rad_per_s(speed_rpm)
    w1 = w2 = s.k_tilt / s.J_t
    cx = cy = (s.J_t - s.J_p) * omega / s.J_t
    b = w1 + w2 + cx * cy
    root = math.sqrt(b * b / 4 - w1 * w2)
    return CoupledTilting(theta_Hz=math.sqrt(b / 2 - root) / TWO_PI, phi_Hz=math.sqrt(b / 2 + root) / TWO_PI)


def double_coupled_tilting_frequencies_Hz(spindle: Spindle, speed_rpm: float) -> tuple[float, ...]:
    """DCTFs (Eq. 5-10), seen in the inertial frame, in Table 6.2's order: f_φ ∓ SRF, then
    f_θ ∓ SRF."""
    ctf = coupled_tilting_frequencies_Hz(spindle, speed_rpm)
    srf = rpm_to_Hz(speed_rpm)
    return ctf.phi_Hz - srf, ctf.phi_Hz + srf, ctf.theta_Hz - srf, ctf.theta_Hz + srf


def unbalance_amplitude(spindle: Spindle, speed_rpm: float) -> float:
    """Eq. 4-6 (corrected): e·Ω² / √((ω_n² − Ω²)² + 4μ²Ω²ω_n²)."""
    s = spindle
    omega = rpm_to_rad_per_s(speed_rpm)
    wn2 = s.k_radial / s.m
    return s.e * omega**2 / math.sqrt((wn2 - omega**2) ** 2 + 4 * s.linear_damping_ratio**2 * omega**2 * wn2)


def step_response(force: float, stiffness: float, mass: float, mu: float, t: np.ndarray) -> np.ndarray:
    """Appendix VI: from rest under a suddenly applied constant force,
    F/k·[1 − e^{−μω t}(cos ω_d t + μ/√(1−μ²) sin ω_d t)]."""
    w = math.sqrt(stiffness / mass)
    wd = w * math.sqrt(1 - mu * mu)
    decay = np.exp(-mu * w * t)
    return force / stiffness * (1 - decay * (np.cos(wd * t) + mu / math.sqrt(1 - mu * mu) * np.sin(wd * t)))


def tilt_particular(spindle: Spindle, speed_rpm: float, s0: float, s1: float, s2: float) -> dict[str, float]:
    """Undamped harmonic solution of Eq. 4-15, θ = θ1 cos Ωt − θ2 sin Ωt,
    φ = φ0 + φ1 sin Ωt + φ2 cos Ωt (Eq. 4-16, coefficients re-derived from 4-19)."""
    s = spindle
    omega = rpm_to_rad_per_s(speed_rpm)
    w1 = w2 = s.k_tilt / s.J_t
    cx = cy = (s.J_t - s.J_p) * omega / s.J_t
    a1, a2 = w1 - omega**2, w2 - omega**2
    det = a1 * a2 - cx * cy * omega**2
    return {"theta1": s1 * (a2 + cx * omega) / det, "theta2": s2 * (a2 + cx * omega) / det,
            "phi1": s1 * (a1 + cy * omega) / det, "phi2": s2 * (a1 + cy * omega) / det,
            "phi0": s0 / w2}


def impulse_map_translation(x: float, v: float, kick: float, omega_n: float, mu: float,
                            period: float) -> tuple[float, float]:
    """Eq. 4-42 / 5-19 (corrected): one revolution of a translational DOF whose contact
    adds `kick` = F·τ/m to the velocity, then free damped vibration for `period`."""
    wd = omega_n * math.sqrt(1 - mu * mu)
    v0 = v + kick
    decay = math.exp(-mu * omega_n * period)
    c, s = math.cos(wd * period), math.sin(wd * period)
    b = (v0 + mu * omega_n * x) / wd
    x1 = decay * (x * c + b * s)
    v1 = decay * ((-mu * omega_n) * (x * c + b * s) + (-x * wd * s + b * wd * c))
    return x1, v1


# --- the thesis engine --------------------------------------------------------------------

def unsupported(case: Case) -> str | None:
    """Why the thesis's equations cannot represent the case (None where they can): they
    carry constant cutting-force magnitudes, lumped uncoupled bearings, no couple unbalance
    and, for UPRM, no unbalance."""
    f, s = case.forces, case.spindle
    if f.model == "recorded":
        return ("forces.model = 'recorded': the thesis engine takes constant force "
                "magnitudes only; use --engine exact or twin for a recorded force")
    if f.fluctuation_rms_percent > 0:
        return (f"forces.fluctuation_rms_percent = {f.fluctuation_rms_percent}: the thesis engine "
                "has constant force magnitudes; use --engine exact or twin")
    if s.bearings is not None:
        return ("spindle.bearings: the thesis's Eq. 3-21/3-22 have no radial–tilt stiffness "
                "coupling; an explicit bearing layout needs --engine exact or twin")
    if s.couple_unbalance_urad > 0:
        return (f"spindle.couple_unbalance_urad = {s.couple_unbalance_urad}: the thesis's "
                "equations have no couple unbalance; use --engine exact or twin")
    if owner(case).intermittent and s.e > 0:
        return (f"spindle.unbalance_um = {s.unbalance_um}: the thesis's UPRM model "
                "(Eq. 3-26) has no unbalance; use --engine exact or twin")
    return None


def require_supported(case: Case) -> None:
    """Refuse what the thesis's equations cannot represent rather than quietly drop it."""
    reason = unsupported(case)
    if reason:
        raise CaseError(reason)


def thesis_loads(case: Case, t_edges: np.ndarray) -> tuple[np.ndarray, tuple[Harmonic, ...]]:
    """Step-held forces (n, 5) and harmonic forces of the thesis's equations for the case."""
    s, p = case.spindle, case.process
    fm, ft, fr = mean_magnitudes_N(case)
    omega = case.omega
    n = len(t_edges) - 1
    harmonics = []
    if not owner(case).intermittent:  # Eq. 3-21/3-22: continuous cutting
        held = np.tile([fm, fr, ft, 0.0, s.m * s.e * omega**2 * (s.l1 - s.l2)], (n, 1))
        unbalance = np.zeros(5, dtype=complex)
        unbalance[0], unbalance[1] = s.m * s.e * omega**2, -1j * s.m * s.e * omega**2
        # θ: S1 cos Ωt − S2 sin Ωt; φ: S1 sin Ωt + S2 cos Ωt, with S1 = Fr d2 + Ft d1, S2 = Fm d2
        s1, s2 = fr * p.d2 + ft * p.tool_radius, fm * p.d2
        torques = np.zeros(5, dtype=complex)
        torques[3], torques[4] = s1 + 1j * s2, s2 - 1j * s1
        harmonics = [Harmonic(omega, unbalance), Harmonic(omega, torques)]
    else:  # Eq. 3-26: one pulse per revolution
        held = engagement(case, t_edges)[:, None] * pulse_load(case)[None, :]
    return held, tuple(harmonics)


def pulse_load(case: Case) -> np.ndarray:
    """Eq. 3-26 during a contact, in the twin's axes: thrust −Ft on x, main −Fm on y,
    raster −Fr on z; torques Fm·d2 (θ) and Fr·d1 − Ft·d2 (φ)."""
    fm, ft, fr = mean_magnitudes_N(case)
    p = case.process
    return np.array([-ft, -fm, -fr, fm * p.d2, fr * p.swing_radius - ft * p.d2])


def mode_frequencies_Hz(spindle: Spindle, speed_rpm: float) -> dict[str, float]:
    """The thesis's frequency for each of the twin's modes: damped natural frequencies
    (Eq. 4-4) and its CTFs listed as forward = higher, backward = lower."""
    f = natural_frequencies_Hz(spindle)
    low, high = coupled_tilting_frequencies_Hz(spindle, speed_rpm)
    return {"radial_x": f["radial_damped"], "radial_y": f["radial_damped"], "axial": f["axial_damped"],
            "tilt_forward": high, "tilt_backward": low}


def simulate_thesis(case: Case):
    """The thesis's equations solved exactly on the twin's time grid -> Trajectory."""
    require_constant_speed(case)
    require_supported(case)
    n = case.n_steps
    t = case.dt * np.arange(n + 1)
    held, harmonics = thesis_loads(case, case.dt * np.arange(n + 2))
    rotor = thesis_rotor(case.spindle, case.process.speed_rpm)
    x0 = np.zeros(10)
    if case.simulation.start == "steady":
        steps = period_steps(case, n)
        period = held if steps <= n else thesis_loads(case, case.dt * np.arange(steps + 1))[0]
        x0 = rotor.periodic_state(case.dt, period[:steps], harmonics)
    state = rotor.response(t, x0, held[:n], harmonics)
    every = case.simulation.output_every
    force = held[: n + 1: every, :3]
    moment = np.column_stack([held[: n + 1: every, 3:5], np.zeros(len(force))])
    q = state[::every, :5]
    return dof_trajectory(case, t[::every], origin_position(case, q), q[:, 3:5].copy(), force, moment,
                          trajectory_meta(case, "thesis", "modal"))
