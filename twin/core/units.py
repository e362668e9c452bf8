"""Units at the edges: the DOF table (names, symbols, SI and display units), the SI view of
a field whose name carries its unit, and the spindle-speed conversions. SI inside."""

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


# A field's unit, as its name ends, -> SI per unit (case files name their units in the keys).
SI_PER_UNIT = {"_N_per_um": 1e6, "_g_m2": 1e-3, "_urad": 1e-6, "_mm": 1e-3, "_um": 1e-6}


def si_view(field: str) -> property:
    """A read-only property holding the field in SI: the unit from the field's name
    (depth_um -> m, polar_inertia_g_m2 -> kg·m²)."""
    factor = next(f for suffix, f in SI_PER_UNIT.items() if field.endswith(suffix))
    return property(lambda self: getattr(self, field) * factor, doc=f"{field} in SI units")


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
