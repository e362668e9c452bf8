"""The machining processes, each the one owner of its behaviour (dm_control-entity style):
where the cutting force acts and along which axes, when the tool is in the cut, where the
tool tip is in the workpiece frame, which geometry the twin shows, and what a generic
speed strategy changes. Everything below reads a process through `owner(case)`; adding a
process (fly-cutting a freeform, grooving) means adding one class here (plus its
heightmap generator in surface/generate.py).

Force directions on the rotor (SPEC §6.1, spindle frame, spin +Ω about +z):
  turning  (Fm, Ft, Fr) -> (+Fm, -Fr, -Ft) at the fixed tool tip (0, ρ(t), z_face)
  raster   (Fm, Ft, Fr) -> (+Ft, +Fm, -Fr) at the rotating tip, during contact
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from twin.core.units import rpm_to_Hz
from twin.model.case import Case
from twin.model.kinematics import nominal_spin_angle, tool_tip
from twin.model.sections import RasterMilling, Turning

STEEL = (0.62, 0.64, 0.68, 1.0)
BRASS = (0.78, 0.62, 0.30, 1.0)
ALUMINIUM = (0.83, 0.85, 0.88, 1.0)
DIAMOND = (0.30, 0.75, 0.95, 1.0)


@dataclass(frozen=True)
class Part:
    """A visual solid: cylinder (radius, half height), box (half extents) or sphere
    (radius), centred at pos in its body's frame."""

    name: str
    shape: str  # "cylinder" | "box" | "sphere"
    size: tuple[float, ...]
    pos: tuple[float, float, float]
    rgba: tuple[float, float, float, float]


class Process:
    kind: str
    force_axes: np.ndarray  # (3, 3): unit force on the rotor per (main, thrust, feed) component
    normal_axis: int  # the workpiece-frame axis of the surface height
    intermittent: bool  # one contact per revolution (else cutting throughout)
    # The thesis's cutting conditions at which it quotes Fm / Ft / Fr = 0.05 / 0.05 / 0.003 N.
    reference_chip: dict

    def __init__(self, case: Case):
        self.case = case
        self.p = case.process

    def contact_point(self, t: np.ndarray) -> np.ndarray:
        """Where the cutting force acts, world frame."""
        raise NotImplementedError

    def tool_tip_wp(self, t: np.ndarray, position: np.ndarray, tilt: np.ndarray, spin: np.ndarray,
                    rot: np.ndarray | None = None) -> np.ndarray:
        """The tool tip in the workpiece frame (twin.model.trajectory), the rotor frame origin at
        position (N, 3), tilted by (α, β) (N, 2) and turned by the spin angle (N,), whose
        rotation matrices rot are, where given (kinematics.tool_tip)."""
        raise NotImplementedError

    def tool_site(self) -> tuple[str, tuple[float, float, float]]:
        """("world" | "rotor", position): where the tool tip sits."""
        raise NotImplementedError

    def parts(self) -> dict[str, list[Part]]:
        """The visual solids of the twin: "rotor" (rotor frame) and "world"."""
        s = self.case.spindle
        half_span = (s.l1 + s.l2) / 2
        rotor = [Part("shaft", "cylinder", (s.radius, half_span + 0.02), (0, 0, 0), STEEL),
                 Part("thrust_disk", "cylinder", (2 * s.radius, 0.005), (0, 0, -half_span - 0.02), STEEL)]
        return {"rotor": rotor + self.rotor_parts(), "world": self.world_parts()}

    def rotor_parts(self) -> list[Part]:
        raise NotImplementedError

    def world_parts(self) -> list[Part]:
        raise NotImplementedError

    def extra_strategies(self) -> dict[str, dict]:
        """Generic speed-independent strategies this process adds (thesis Ch. 5.2.2.5 / 5.3.2.4)."""
        return {}

    def summary_extras(self) -> dict:
        return {}


class TurningProcess(Process):
    """UPDT face turning: workpiece on the rotor, tool fixed in space, feeding inward."""

    kind = "turning"
    force_axes = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, -1.0, 0.0]])
    normal_axis = 2
    intermittent = False
    reference_chip = {"depth": 5e-6, "pitch": 5e-6, "nose_radius": 0.762e-3}  # Table 5.1

    def contact_point(self, t):
        p = self.p
        point = np.zeros((len(t), 3))
        np.maximum(p.tool_radius - rpm_to_Hz(p.feed_per_rev * p.speed_rpm) * t, 0.0, out=point[:, 1])
        point[:, 2] = self.case.face_z
        return point

    def tool_tip_wp(self, t, position, tilt, spin, rot=None):
        # Fixed tool, feeding inward, seen from the rotor; origin on the face centre.
        return tool_tip(position, tilt, spin, np.array([0.0, 0.0, self.case.face_z]), self.contact_point(t),
                        tool_on_rotor=False, rot=rot)

    def tool_site(self):
        return "world", (0.0, self.p.tool_radius, self.case.face_z)

    def rotor_parts(self):
        return [Part("workpiece", "cylinder", (max(1.5 * self.p.tool_radius, 0.01), 0.005), (0, 0, self.case.face_z - 0.005),
                     ALUMINIUM)]

    def world_parts(self):
        return [Part("tool", "box", (0.001, 0.004, 0.004), (0, self.p.tool_radius + 0.0035, self.case.face_z + 0.003), DIAMOND)]


class RasterProcess(Process):
    """UPRM raster fly-cutting: tool on the rotor at swing radius d1, workpiece on slides."""

    kind = "raster_milling"
    force_axes = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
    normal_axis = 0
    intermittent = True
    reference_chip = {"depth": 3e-6, "pitch": 10e-6, "nose_radius": 0.78e-3}  # Table 4.6

    def contact_point(self, t):
        phi = nominal_spin_angle(self.case, t)
        d1, z = self.p.swing_radius, self.case.face_z
        return np.column_stack([d1 * np.cos(phi), d1 * np.sin(phi), np.full_like(phi, z)])

    def slide_position(self, t: np.ndarray) -> np.ndarray:
        """Displacement of the workpiece slides, world frame. Horizontal: feed along y;
        up-cutting moves the workpiece +y so that the tool, seen from the workpiece,
        advances along its own cutting motion (−y at contact). Vertical: feed along +z."""
        p = self.p
        travel = rpm_to_Hz(p.feed_per_rev * p.speed_rpm) * t
        slide = np.zeros((len(t), 3))
        if p.strategy == "horizontal":
            slide[:, 1] = travel if p.direction == "up" else -travel
        else:
            slide[:, 2] = travel
        return slide

    def tool_tip_wp(self, t, position, tilt, spin, rot=None):
        # The tool on the arm, seen from the workpiece origin on the nominal surface.
        p = self.p
        origin = self.slide_position(t)
        origin += np.array([-(p.swing_radius - p.depth), 0.0, self.case.face_z])
        return tool_tip(position, tilt, spin, np.array([p.swing_radius, 0.0, self.case.face_z]), origin,
                        tool_on_rotor=True, rot=rot)

    def tool_site(self):
        return "rotor", (self.p.swing_radius, 0.0, self.case.face_z)

    def rotor_parts(self):
        d1, z = self.p.swing_radius, self.case.face_z
        return [Part("flycutter_arm", "box", (d1 / 2, 0.004, 0.004), (d1 / 2, 0, z), BRASS),
                Part("flycutter_tool", "sphere", (0.0015,), (d1, 0, z), DIAMOND)]

    def world_parts(self):
        surface_x = -(self.p.swing_radius - self.p.depth)
        return [Part("workpiece", "box", (0.01, 0.02, 0.02), (surface_x - 0.01, 0, self.case.face_z), ALUMINIUM)]

    def extra_strategies(self):
        # τ ∝ arccos(1 − d0/d1) ≈ √(2 d0/d1): 0.64 d0 shortens every contact by 20 %.
        return {"contact_minus_20pct": {"process": {"depth_um": self.p.depth_um * 0.64}}}

    def summary_extras(self):
        return {"contact_time_s": self.p.contact_time}


OWNERS: dict[type, type[Process]] = {Turning: TurningProcess, RasterMilling: RasterProcess}


def owner(case: Case) -> Process:
    """The behaviour of the case's process."""
    return OWNERS[type(case.process)](case)
