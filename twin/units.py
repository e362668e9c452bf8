"""Units at the edges: the DOF table (names, symbols, SI and display units) and the
spindle-speed conversions. SI inside; these are the only places that scale."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Dof:
    name: str
    symbol: str
    si_unit: str
    unit: str  # the display unit, as in key names ("nm", "urad")
    label: str  # the display unit as printed ("nm", "µrad")
    scale: float  # display value per SI value


DOF_TABLE = (
    Dof("radial_x", "x", "m", "nm", "nm", 1e9),
    Dof("radial_y", "y", "m", "nm", "nm", 1e9),
    Dof("axial", "z", "m", "nm", "nm", 1e9),
    Dof("tilt_alpha", "α", "rad", "urad", "µrad", 1e6),
    Dof("tilt_beta", "β", "rad", "urad", "µrad", 1e6),
)
DOFS = tuple(d.name for d in DOF_TABLE)
DOF = {d.name: d for d in DOF_TABLE}
# SI -> display unit, for any quantity a user asks for by its unit name.
SCALES = {"m": 1.0, "mm": 1e3, "um": 1e6, "nm": 1e9, "rad": 1.0, "mrad": 1e3, "urad": 1e6, "nrad": 1e9}


def dof_scales(length_unit: str = "nm", angle_unit: str = "urad") -> np.ndarray:
    """Per-DOF factors taking SI (m, rad) to the chosen units."""
    return np.array([SCALES[angle_unit if d.si_unit == "rad" else length_unit] for d in DOF_TABLE])


def rpm_to_rad_per_s(speed_rpm):
    return 2 * math.pi * speed_rpm / 60


def rpm_to_Hz(speed_rpm):
    """The spindle rotation frequency (SRF)."""
    return speed_rpm / 60


def Hz_to_rpm(frequency_Hz):
    return 60 * frequency_Hz
