"""The Trajectory: what every engine (twin, exact, thesis) produces and the surface consumes.

Conventions (SPEC §2): inertial (world) frame, spin axis z. `position_m` is the rotor
frame origin — the geometric bearing axis, midway between the bearing planes — which is
what the air film sees (the CoM sits e off it). Tilts α about x and β about y are
defined by R = R_x(α)·R_y(β)·R_z(φ), so for small tilts the spin axis points along
(β, −α, 1). Force/moment sample k is the step-averaged wrench applied over
[t_k, t_k + dt] (moment about the CoM).

Workpiece frame (where the surface generator works):
  turning  the rotor frame, origin on the face centre; z = height (the face normal).
  raster   world axes carried by the slides, origin on the nominal surface under the
           spindle; x = height (surface normal, toward the spindle axis).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from twin.case import Case, Turning
from twin.forces import contact_point, nominal_spin_angle
from twin.io import atomic_write_bytes, npz_bytes

DOFS = ("radial_x", "radial_y", "axial", "tilt_alpha", "tilt_beta")
_ARRAYS = ("t_s", "position_m", "tilt_rad", "spin_angle_rad", "spin_rate_rad_per_s",
           "force_N", "moment_N_m", "tool_tip_wp_m")


@dataclass(frozen=True, eq=False)
class Trajectory:
    t_s: np.ndarray  # (N,)
    position_m: np.ndarray  # (N, 3) rotor axis point x, y, z
    tilt_rad: np.ndarray  # (N, 2) α, β (inertial)
    spin_angle_rad: np.ndarray  # (N,) unwrapped
    spin_rate_rad_per_s: np.ndarray  # (N,)
    force_N: np.ndarray  # (N, 3) on the rotor, world frame
    moment_N_m: np.ndarray  # (N, 3) about the CoM, world frame
    tool_tip_wp_m: np.ndarray  # (N, 3) tool tip in the workpiece frame
    meta: dict = field(default_factory=dict)

    @property
    def dofs(self) -> np.ndarray:
        """(N, 5): x, y, z in m and α, β in rad, in the order of DOFS."""
        return np.column_stack([self.position_m, self.tilt_rad])

    def window(self, fraction: float) -> "Trajectory":
        """The last `fraction` of the run (the steady part, once transients have died)."""
        start = int(len(self.t_s) * (1 - fraction))
        return Trajectory(**{name: getattr(self, name)[start:] for name in _ARRAYS}, meta=self.meta)

    def vibration_summary(self, fraction: float = 0.5) -> dict:
        """Mean, amplitude (half peak-to-peak) and RMS about the mean per DOF, over the
        last `fraction` of the run, in nm and µrad."""
        tail = self.window(fraction).dofs
        summary = {}
        for i, name in enumerate(DOFS):
            unit, scale = ("urad", 1e6) if name.startswith("tilt") else ("nm", 1e9)
            signal = tail[:, i]
            mean = float(np.mean(signal))
            summary[name] = {
                f"mean_{unit}": mean * scale,
                f"amplitude_{unit}": 0.5 * float(np.ptp(signal)) * scale,
                f"rms_{unit}": float(np.sqrt(np.mean((signal - mean) ** 2))) * scale,
            }
        return summary

    def npz_payload(self) -> bytes:
        """The .npz file's bytes: equal trajectories give equal bytes."""
        arrays = {name: np.ascontiguousarray(getattr(self, name)) for name in _ARRAYS}
        arrays["meta_json"] = np.array(json.dumps(self.meta, sort_keys=True))
        return npz_bytes(arrays)

    def save(self, path: Path) -> None:
        atomic_write_bytes(Path(path), self.npz_payload())

    @classmethod
    def load(cls, path: Path) -> "Trajectory":
        with np.load(path, allow_pickle=False) as data:
            arrays = {name: data[name] for name in _ARRAYS}
            meta = json.loads(str(data["meta_json"]))
        return cls(**arrays, meta=meta)


def trajectory_meta(case: Case, engine: str, method: str, **extra) -> dict:
    """What every engine records about a run, whichever made it."""
    return {"engine": engine, "method": method, "case": case.name, "process": case.process.kind,
            "speed_rpm": case.process.speed_rpm, "dt_s": case.dt, "steps": case.n_steps,
            "output_every": case.simulation.output_every, **extra}


# --- kinematics from MuJoCo states -----------------------------------------------------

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


def workpiece_tool_tip(case: Case, t: np.ndarray, position: np.ndarray, rot: np.ndarray) -> np.ndarray:
    """The tool tip in the workpiece frame (see the module docstring)."""
    p = case.process
    if isinstance(p, Turning):
        tool = contact_point(case, t)  # fixed tool, feeding inward
        local = np.einsum("nji,nj->ni", rot, tool - position)
        return local - np.array([0.0, 0.0, case.face_z])
    tip = position + np.einsum("nij,j->ni", rot, np.array([p.d1, 0.0, case.face_z]))
    return tip - slide_position(case, t) - np.array([-(p.d1 - p.depth), 0.0, case.face_z])


def slide_position(case: Case, t: np.ndarray) -> np.ndarray:
    """Displacement of the workpiece slides (raster milling), world frame.

    Horizontal: feed along y; up-cutting moves the workpiece +y so that the tool, seen
    from the workpiece, advances along its own cutting motion (−y at contact).
    Vertical: feed along +z."""
    p = case.process
    travel = p.feed_per_rev * p.speed_rpm / 60 * t
    if p.strategy == "horizontal":
        sign = 1.0 if p.direction == "up" else -1.0
        return np.column_stack([np.zeros_like(t), sign * travel, np.zeros_like(t)])
    return np.column_stack([np.zeros_like(t), np.zeros_like(t), travel])


def trajectory_from_states(case: Case, t: np.ndarray, qpos: np.ndarray, qvel: np.ndarray,
                           force: np.ndarray, moment: np.ndarray, meta: dict) -> Trajectory:
    rot = rotation_matrices(qpos[:, 3:7])
    tilt, spin = tilts_and_spin(rot, nominal_spin_angle(case, t))
    position = qpos[:, 0:3]
    return Trajectory(
        t_s=t, position_m=position, tilt_rad=tilt, spin_angle_rad=spin,
        spin_rate_rad_per_s=qvel[:, 5].copy(), force_N=force, moment_N_m=moment,
        tool_tip_wp_m=workpiece_tool_tip(case, t, position, rot), meta=meta,
    )
