"""Rigid-body kinematics of the spinning rotor, shared by every engine and the surfaces.

Tilts α about x and β about y are defined by R = R_x(α)·R_y(β)·R_z(φ), so for small tilts
the spin axis points along (β, −α, 1); q = (x, y, z, α, β) are the spin-axis point in the
CoM plane and the inertial tilts (SPEC §2, §5). The rotor frame origin lies on the axis
midway between the bearing planes, z_c below the CoM plane.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from twin.model.case import Case


def nominal_spin_angle(case: Case, t: np.ndarray) -> np.ndarray:
    """Commanded spindle angle. From standstill the velocity servo spins up with τ_m = 1/(2π f_bw)."""
    omega = case.omega
    if case.simulation.start == "standstill":
        tau = 1 / (2 * math.pi * case.spindle.motor_bandwidth_Hz)
        return omega * (t + tau * np.expm1(-t / tau))
    return omega * t


def nominal_com(case: Case, t: np.ndarray) -> np.ndarray:
    """World position of the CoM (e off the axis) on the undisturbed rotor."""
    phi = nominal_spin_angle(case, t)
    e = case.spindle.e
    return np.column_stack([e * np.cos(phi), e * np.sin(phi),
                            np.full_like(phi, case.spindle.com_axial_offset)])


def rotation_matrices(quat: np.ndarray) -> np.ndarray:
    """(N, 4) unit quaternions (w, x, y, z) -> (N, 3, 3) body-to-world rotations."""
    w, x, y, z = quat.T
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
    ], axis=1)


def tilts_and_spin(rot: np.ndarray, spin_reference: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """α, β and the unwrapped spin angle φ of R = R_x(α)·R_y(β)·R_z(φ).

    spin_reference (the commanded angle) picks the right turn, so the unwrapping holds
    for any output decimation."""
    axis = rot[:, :, 2]
    beta = np.arcsin(np.clip(axis[:, 0], -1, 1))
    alpha = np.arctan2(-axis[:, 1], axis[:, 2])
    # First row of R_y(β)ᵀ·R_x(α)ᵀ·R is (cos φ, −sin φ, 0).
    ca, sa, cb, sb = np.cos(alpha), np.sin(alpha), np.cos(beta), np.sin(beta)
    row0 = cb[:, None] * rot[:, 0, :] + (sb * sa)[:, None] * rot[:, 1, :] - (sb * ca)[:, None] * rot[:, 2, :]
    phi = np.arctan2(-row0[:, 1], row0[:, 0])
    turns = np.round((spin_reference - phi) / (2 * math.pi))
    return np.column_stack([alpha, beta]), phi + 2 * math.pi * turns


def free_joint_state(case: Case, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """MuJoCo free-joint (qpos, qvel) of the spinning rotor at state x = (q, q̇), φ = 0."""
    q, qd = x[:5], x[5:]
    alpha, beta = q[3], q[4]
    rot = rotations(np.array([alpha]), np.array([beta]), np.zeros(1))[0]
    quat = np.empty(4)
    mujoco.mju_mat2Quat(quat, rot.ravel())
    rx = rotations(np.array([alpha]), np.zeros(1), np.zeros(1))[0]
    omega_world = qd[3] * np.array([1.0, 0, 0]) + qd[4] * rx[:, 1] + case.omega * rot[:, 2]
    position = origin_position(case, q[None, :])[0]
    velocity = origin_position(case, qd[None, :])[0]
    return np.concatenate([position, quat]), np.concatenate([velocity, rot.T @ omega_world])


def rotations(alpha: np.ndarray, beta: np.ndarray, phi: np.ndarray) -> np.ndarray:
    """R = R_x(α)·R_y(β)·R_z(φ), (N, 3, 3): the closed form the tool-tip pass multiplies
    out (kernels.rotation), stored."""
    from twin.core.kernels import rotations as kernel  # numba loads on first use

    rot = np.empty((len(alpha), 3, 3))
    kernel(np.asarray(alpha, dtype=float), np.asarray(beta, dtype=float), np.asarray(phi, dtype=float), rot)
    return rot


def axis_point(case: Case, position: np.ndarray, tilt: np.ndarray, height: float) -> tuple[np.ndarray, np.ndarray]:
    """x, y of the spin-axis point `height` above the CoM plane, from the frame origin's
    position (N, 3) and the tilts (N, 2): the axis runs along (β, −α, 1) and the origin sits
    z_c below the CoM plane."""
    lever = height + case.spindle.com_axial_offset
    return position[:, 0] + lever * tilt[:, 1], position[:, 1] - lever * tilt[:, 0]


def origin_position(case: Case, q: np.ndarray) -> np.ndarray:
    """Rotor frame origin (−z_c from the CoM plane along the axis) from q."""
    z_c = case.spindle.com_axial_offset
    return np.column_stack([q[:, 0] - z_c * q[:, 4], q[:, 1] + z_c * q[:, 3], q[:, 2]])


def tool_tip(position: np.ndarray, tilt: np.ndarray, spin: np.ndarray, rotor_point: np.ndarray,
             world: np.ndarray, tool_on_rotor: bool, rot: np.ndarray | None = None) -> np.ndarray:
    """(N, 3) tool tip seen from the workpiece, one of the two riding on the rotor (at
    rotor_point in its frame) and the other moving in the world (at world, (N, 3)): with
    the tool on the rotor, p + R·rotor_point − world in world axes; with the workpiece on
    it, Rᵀ·(world − p) − rotor_point in the rotor's. R from the tilts (N, 2) and spin
    angles (N,) in one compiled pass, never stored; or rot (N, 3, 3), where an engine
    has the matrices already (the twin, from its quaternions, which spares the main job
    loading the compiler)."""
    if rot is not None:
        if tool_on_rotor:
            return position + rot @ np.asarray(rotor_point, dtype=float) - world
        return np.einsum("nji,nj->ni", rot, world - position) - rotor_point
    from twin.core.kernels import tool_tip as kernel  # numba loads on first use

    out = np.empty((len(spin), 3))
    kernel(np.asarray(position, dtype=float), np.asarray(tilt, dtype=float), np.asarray(spin, dtype=float),
           np.asarray(rotor_point, dtype=float), np.asarray(world, dtype=float), tool_on_rotor, out)
    return out
