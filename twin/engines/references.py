"""The thesis's printed tables, each with the spindle it was computed for.

A table belongs to its spindle: it is shown and checked only for a case whose spindle
parameters are that spindle's (the thesis's Optoform 30, Table 4.1/4.3). Any change to
mass, stiffness, bearing layout or inertia makes it another spindle, with no table.
"""

from __future__ import annotations

import math

from twin.model.sections import Spindle

# Thesis Tables 4.1/4.3: the Optoform 30 spindle of its UPDT chapters.
OPTOFORM_30 = {"mass_kg": 0.5, "radial_stiffness_N_per_um": 20.0, "axial_stiffness_N_per_um": 25.0,
               "bearing_l1_mm": 50.0, "bearing_l2_mm": 50.0, "rotor_radius_mm": 25.0,
               "polar_inertia_g_m2": 0.05, "transverse_inertia_g_m2": 1.4, "tilt_stiffness_N_m_per_rad": None}

TABLE_4_2 = {"axial": 1125.0, "radial": 1006.0, "ctf_centre": 1975.0, "ctf_half_split": 41.0}
# CTF pairs (lower, higher) in Hz per speed in rpm.
TABLE_5_4 = {2000: (1961, 1993), 3000: (1953, 2001), 4000: (1945, 2009), 5000: (1937, 2017),
             6000: (1929, 2025), 7000: (1921, 2033), 8000: (1913, 2041)}


def is_optoform_30(spindle: Spindle) -> bool:
    for key, value in OPTOFORM_30.items():
        given = getattr(spindle, key)
        if (given is None) != (value is None) or (value is not None and not math.isclose(given, value, rel_tol=1e-12)):
            return False
    return True


def ctf_table(spindle: Spindle) -> dict[int, tuple[int, int]]:
    """Table 5.4 where the spindle is the one it was computed for, else empty."""
    return TABLE_5_4 if is_optoform_30(spindle) else {}
