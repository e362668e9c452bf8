"""The exact small-motion linearization of the twin's rigid-body physics.

Coordinates q = (x, y, z, α, β) of the spin-axis point in the CoM plane, tilts in the
inertial frame (SPEC §5):
    M q̈ + (C + Ω G) q̇ + K q = f(t)
with M = diag(m, m, m, J_t, J_t), K and C assembled from the very tendon layout the MJCF
builder uses, gyroscopic G from J_p (J_t α̈ + J_pΩ β̇ = M_x, J_t β̈ − J_pΩ α̇ = M_y), the
cutting wrench about the CoM and the unbalance m·e·Ω² rotating with the spin.
The CoM offset e couples tilt and axial motion (the offset CoM rises and falls as the
rotor tilts; the axial film force acts e off the CoM). These terms are ~e/a ≈ 1e-5 of the
response; they are added as a first-order perturbation, leaving O((e/a)²).
"""

from __future__ import annotations

import math

import numpy as np

from twin.analytic.linear import Harmonic, LinearRotor
from twin.case import Case
from twin.errors import CaseError
from twin.forces import StepForces, step_forces
from twin.mjcf import bearing_tendons
from twin.units import rpm_to_rad_per_s
from twin.trajectory import Trajectory, dof_trajectory, trajectory_meta

MODES = ("radial_x", "radial_y", "axial", "tilt_forward", "tilt_backward")


def _tendon_row(direction, height: float) -> np.ndarray:
    """δ = n·(displacement of the axis point at `height` above the CoM plane)."""
    nx, ny, nz = direction
    # Tilt (α, β) moves an axis point at height h by (β·h, −α·h, 0).
    return np.array([nx, ny, nz, -ny * height, nx * height])


def exact_rotor(case: Case, speed_rpm: float | None = None) -> LinearRotor:
    s = case.spindle
    omega = rpm_to_rad_per_s(case.process.speed_rpm if speed_rpm is None else speed_rpm)
    z_c = s.com_axial_offset
    stiffness = np.zeros((5, 5))
    damping = np.zeros((5, 5))
    for tendon in bearing_tendons(case):
        row = _tendon_row(tendon.direction, tendon.rotor_point[2] - z_c)
        stiffness += tendon.stiffness * np.outer(row, row)
        damping += tendon.damping * np.outer(row, row)
    gyro = np.zeros((5, 5))
    gyro[3, 4], gyro[4, 3] = s.J_p * omega, -s.J_p * omega
    mass = np.diag([s.m, s.m, s.m, s.J_t, s.J_t])
    return LinearRotor(mass=mass, damping=damping + gyro, stiffness=stiffness)


def wrench_to_dof(force: np.ndarray, moment: np.ndarray) -> np.ndarray:
    """(N, 3) force and moment about the CoM -> (N, 5) generalized forces."""
    return np.column_stack([force, moment[:, 0:2]])


def unbalance(case: Case) -> tuple[Harmonic, ...]:
    """The CoM e off the axis, turning at Ω: m·e·Ω²·(cos Ωt, sin Ωt) on the axis point."""
    s = case.spindle
    if s.e == 0:
        return ()
    amplitude = np.zeros(5, dtype=complex)
    amplitude[0], amplitude[1] = s.m * s.e * case.omega**2, -1j * s.m * s.e * case.omega**2
    return (Harmonic(omega=case.omega, amplitude=amplitude),)


def classify_modes(rotor: LinearRotor) -> dict[str, tuple[float, float]]:
    """Mode name -> (frequency Hz, damping ratio), inertial frame."""
    lam, vec = np.linalg.eig(rotor.state_matrix)
    keep = lam.imag > 0
    lam, vec = lam[keep], vec[:5, keep]
    found: dict[str, tuple[float, float]] = {}
    radial = []
    for value, shape in zip(lam, vec.T):
        energy = np.abs(shape) ** 2
        entry = (value.imag / (2 * math.pi), -value.real / abs(value))
        if energy[3:].sum() > energy[:3].sum():
            alpha, beta = shape[3], shape[4]
            # The axis tip (β, −α) turns with the spin when β − iα dominates.
            forward = abs(beta - 1j * alpha) >= abs(beta + 1j * alpha)
            name = "tilt_forward" if forward and "tilt_forward" not in found else "tilt_backward"
            found[name] = entry
        elif energy[2] > energy[:2].sum():
            found["axial"] = entry
        else:
            radial.append(entry)
    for name, entry in zip(("radial_x", "radial_y"), sorted(radial)):
        found[name] = entry
    return {name: found[name] for name in MODES}


def revolution_steps(case: Case, available: int) -> int:
    """Time steps in one revolution: the period a steady start repeats."""
    steps = max(1, round(2 * math.pi / case.omega / case.dt))
    if available < steps:
        raise CaseError(
            f"simulation.duration_s = {case.simulation.duration_s}: the steady start needs at "
            f"least one revolution ({steps * case.dt:.4g} s)")
    return steps


def require_constant_speed(case: Case) -> None:
    """The linear models hold Ω constant: they cannot spin the rotor up."""
    if case.simulation.start == "standstill":
        raise CaseError("simulation.start = 'standstill': the linear models hold the speed "
                        "constant; use 'at_speed' or 'steady'")


def _one_revolution(case: Case, forces: StepForces) -> np.ndarray:
    steps = revolution_steps(case, len(forces.force))
    return wrench_to_dof(forces.force[:steps], forces.moment[:steps])


def steady_state(case: Case, forces: StepForces) -> np.ndarray:
    """(q, q̇) at t = 0 of the periodic response to the first revolution's forces,
    with the CoM-offset coupling to first order."""
    rotor = exact_rotor(case)
    drive = _one_revolution(case, forces)
    x0 = rotor.periodic_state(case.dt, drive, unbalance(case))
    if case.spindle.e == 0:
        return x0
    t = case.dt * np.arange(len(drive) + 1)
    orbit = rotor.response(t, x0, drive, unbalance(case))
    return x0 + rotor.periodic_state(case.dt, _offset_coupling(case, rotor, t, orbit, drive))


def _offset_coupling(case: Case, rotor: LinearRotor, t: np.ndarray, state: np.ndarray,
                     drive: np.ndarray) -> np.ndarray:
    """Step-held first-order CoM-offset forces evaluated on the zeroth-order response.

    With the CoM at p + e·u(φ) + e(α sin φ − β cos φ)·ẑ, Newton gives an axial force
    −m·e·d²/dt²(α sin φ − β cos φ); Euler about the CoM adds −e·u × F_axial."""
    s = case.spindle
    q, qd = state[:, :5], state[:, 5:]
    applied = np.vstack([drive, drive[-1:]]) + sum((h.at(t) for h in unbalance(case)), 0.0)
    qdd = np.linalg.solve(rotor.mass, (applied - qd @ rotor.damping.T - q @ rotor.stiffness.T).T).T
    w = case.omega
    sin, cos = np.sin(w * t), np.cos(w * t)
    alpha, beta = q[:, 3], q[:, 4]
    lift = (qdd[:, 3] * sin + 2 * qd[:, 3] * w * cos - alpha * w**2 * sin
            - qdd[:, 4] * cos + 2 * qd[:, 4] * w * sin + beta * w**2 * cos)
    axial_film = -(q @ rotor.stiffness[2] + qd @ rotor.damping[2])
    coupling = np.zeros_like(q)
    coupling[:, 2] = -s.m * s.e * lift
    coupling[:, 3] = -s.e * sin * axial_film
    coupling[:, 4] = s.e * cos * axial_film
    return 0.5 * (coupling[1:] + coupling[:-1])


def simulate_exact(case: Case, forces: StepForces | None = None) -> Trajectory:
    """The exact linear response on the twin's time grid, to the twin's step forces."""
    require_constant_speed(case)
    n = case.n_steps
    t = case.dt * np.arange(n + 1)
    forces = forces or step_forces(case, case.dt * np.arange(n + 2))
    rotor = exact_rotor(case)
    x0 = steady_state(case, forces) if case.simulation.start == "steady" else np.zeros(10)
    drive = wrench_to_dof(forces.force[:n], forces.moment[:n])
    state = rotor.response(t, x0, drive, unbalance(case))
    if case.spindle.e > 0:
        state = state + rotor.response(t, np.zeros(10), _offset_coupling(case, rotor, t, state, drive))
    every = case.simulation.output_every
    return dof_trajectory(case, t[::every], state[::every, :5], forces.force[: n + 1: every],
                          forces.moment[: n + 1: every], trajectory_meta(case, "exact", "modal"))
