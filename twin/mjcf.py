"""Case -> MjSpec / MjModel: the rotor on air-bearing tendons, the motor, tool and sites.

Layout (SPEC §6). The rotor is the only free body; its local z is the spin axis and its
frame origin lies on the bearing axis midway between the bearing planes. Every tendon
ends on a rotor site *on the spin axis*, so spinning never winds a tendon up; the far
end is anchored ANCHOR_ARM_M away in the world, which keeps the length change linear in
the nm-scale displacement to ~1e-9.

  radial pairs  x and y, in the planes z_c ± a, k/2 each: radial k, tilt k·a² = kθ
                (a = √(kθ/k)); their dampers give the tilt damping d = 2·(c_a)·a².
  CoM dampers   x and y in the CoM plane: the rest of the radial damping c − d/a².
  axial         along z through the CoM plane: k1 and c1.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from twin.case import Case
from twin.process import Part, owner

ANCHOR_ARM_M = 1.0
ROTOR_BODY = "rotor"
TOOL_SITE = "tool_tip"
SPIN_SITE = "spin_axis"
MOTOR = "spindle_motor"

_TENDON = (0.9, 0.3, 0.2, 0.35)


@dataclass(frozen=True)
class BearingTendon:
    """One spring–damper of the air-film model, linearised: force = −k·δ − c·δ̇ with
    δ = direction · (displacement of rotor_point)."""

    name: str
    rotor_point: tuple[float, float, float]  # rotor frame, on the spin axis
    direction: tuple[float, float, float]  # world unit vector, anchor -> rotor site
    stiffness: float  # N/m
    damping: float  # N·s/m


def bearing_tendons(case: Case) -> list[BearingTendon]:
    s = case.spindle
    a = s.tilt_arm
    z_c = s.com_axial_offset
    tilt_damper = s.d_tilt / (2 * a * a)
    # Non-negative: the case refuses a tilt damping the radial dampers cannot carry.
    com_damper = max(s.c_radial - s.d_tilt / (a * a), 0.0)
    x, y, z = (1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)
    return [
        BearingTendon("radial_x_front", (0.0, 0.0, z_c + a), x, s.k_radial / 2, tilt_damper),
        BearingTendon("radial_x_rear", (0.0, 0.0, z_c - a), x, s.k_radial / 2, tilt_damper),
        BearingTendon("radial_y_front", (0.0, 0.0, z_c + a), y, s.k_radial / 2, tilt_damper),
        BearingTendon("radial_y_rear", (0.0, 0.0, z_c - a), y, s.k_radial / 2, tilt_damper),
        BearingTendon("damper_x", (0.0, 0.0, z_c), x, 0.0, com_damper),
        BearingTendon("damper_y", (0.0, 0.0, z_c), y, 0.0, com_damper),
        BearingTendon("axial", (0.0, 0.0, z_c), z, s.k_axial, s.c_axial),
    ]


def motor_gain(case: Case) -> float:
    """Velocity-servo gain kv = J_p·2π·f_bw: a first-order speed loop of bandwidth f_bw."""
    return case.spindle.J_p * 2 * math.pi * case.spindle.motor_bandwidth_Hz


def _visual(body, name, geom_type, size, pos, rgba, quat=(1.0, 0.0, 0.0, 0.0)):
    geom = body.add_geom()
    geom.name = name
    geom.type = geom_type
    geom.size = list(size)
    geom.pos = list(pos)
    geom.quat = list(quat)
    geom.rgba = list(rgba)
    geom.contype = 0
    geom.conaffinity = 0
    geom.group = 1
    return geom


def _site(body, name, pos, size=0.001):
    site = body.add_site()
    site.name = name
    site.pos = list(pos)
    site.size = [size, size, size]
    return site


_SHAPES = {"cylinder": mujoco.mjtGeom.mjGEOM_CYLINDER, "box": mujoco.mjtGeom.mjGEOM_BOX,
           "sphere": mujoco.mjtGeom.mjGEOM_SPHERE}


def _visuals(body, parts: list[Part]) -> None:
    for part in parts:
        _visual(body, part.name, _SHAPES[part.shape], (*part.size, 0.0, 0.0)[:3], part.pos, part.rgba)


def build_spec(case: Case) -> mujoco.MjSpec:
    s = case.spindle
    spec = mujoco.MjSpec()
    spec.modelname = f"spindle_twin_{case.name}"
    spec.option.timestep = case.dt
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_RK4
    spec.option.gravity = [0.0, 0.0, 0.0]  # thesis assumption 3: weight is in static equilibrium
    # Air bearings are springs, not contacts: the constraint pipeline would only cost time.
    # No auto-reset: a diverging run must surface as an error, not restart silently.
    spec.option.disableflags = int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT
                                   | mujoco.mjtDisableBit.mjDSBL_CONTACT
                                   | mujoco.mjtDisableBit.mjDSBL_AUTORESET)

    world = spec.worldbody
    rotor = world.add_body()
    rotor.name = ROTOR_BODY
    rotor.add_freejoint().name = "rotor_free"
    rotor.explicitinertial = True
    rotor.mass = s.m
    rotor.ipos = [s.e, 0.0, s.com_axial_offset]  # unbalance: CoM e off the axis
    rotor.inertia = [s.J_t, s.J_t, s.J_p]
    _site(rotor, SPIN_SITE, (0.0, 0.0, 0.0))
    process = owner(case)
    bodies = {"rotor": rotor, "world": world}
    for body, parts in process.parts().items():
        _visuals(bodies[body], parts)
    where, position = process.tool_site()
    _site(bodies[where], TOOL_SITE, position)

    for bearing in bearing_tendons(case):
        point = np.array(bearing.rotor_point)
        anchor = point - ANCHOR_ARM_M * np.array(bearing.direction)
        _site(rotor, f"{bearing.name}_rotor", point)
        _site(world, f"{bearing.name}_anchor", anchor)
        tendon = spec.add_tendon()
        tendon.name = bearing.name
        tendon.stiffness = [bearing.stiffness, 0.0, 0.0]
        tendon.damping = [bearing.damping, 0.0, 0.0]
        tendon.springlength = [ANCHOR_ARM_M, ANCHOR_ARM_M]
        tendon.width = 0.0005
        tendon.rgba = list(_TENDON)
        tendon.wrap_site(f"{bearing.name}_anchor")
        tendon.wrap_site(f"{bearing.name}_rotor")

    motor = spec.add_actuator()
    motor.name = MOTOR
    motor.trntype = mujoco.mjtTrn.mjTRN_SITE
    motor.target = SPIN_SITE
    motor.gear = [0.0, 0.0, 0.0, 0.0, 0.0, 1.0]  # torque about the spin axis
    motor.set_to_velocity(kv=motor_gain(case))
    return spec


def build_model(case: Case) -> mujoco.MjModel:
    return build_spec(case).compile()


def to_xml(case: Case) -> str:
    return build_spec(case).to_xml()
