"""Prescribed vibration (thesis Eq. 5-2): Z(t) = Σ a_i sin(2π f_i t + α_i) between tool and
workpiece, on the ideal tool path, so surfaces can be made without a simulation."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from twin.model.case import Case
from twin.model.process import owner
from twin.model.trajectory import Trajectory, dof_trajectory, trajectory_meta


@dataclass(frozen=True)
class Vibration:
    amplitude_m: float
    frequency_Hz: float
    phase_rad: float = 0.0


def relative_distance(t: np.ndarray, components: list[Vibration]) -> np.ndarray:
    return sum((v.amplitude_m * np.sin(2 * np.pi * v.frequency_Hz * t + v.phase_rad) for v in components),
               np.zeros_like(t))


def prescribed_trajectory(case: Case, components: list[Vibration]) -> Trajectory:
    """The case's ideal tool path with Z(t) added along the surface normal (tool higher
    = shallower cut): z in turning, x in raster milling."""
    t = case.dt * np.arange(case.n_steps + 1)
    zeros3 = np.zeros((len(t), 3))
    meta = trajectory_meta(case, "prescribed", "closed_form", vibration=[vars(v) for v in components])
    ideal = dof_trajectory(case, t, zeros3, np.zeros((len(t), 2)), zeros3, zeros3, meta)
    normal = owner(case).normal_axis
    tip = ideal.tool_tip_wp_m.copy()
    tip[:, normal] += relative_distance(t, components)
    return Trajectory(t_s=ideal.t_s, position_m=ideal.position_m, tilt_rad=ideal.tilt_rad,
                      spin_angle_rad=ideal.spin_angle_rad, spin_rate_rad_per_s=ideal.spin_rate_rad_per_s,
                      force_N=zeros3, moment_N_m=zeros3, tool_tip_wp_m=tip, meta=meta)
