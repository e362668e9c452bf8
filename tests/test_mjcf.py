"""The MJCF twin: committed presets are current, load in plain MuJoCo, and carry the
bearing stiffness and damping the case asks for (measured on the compiled model)."""

import math
from pathlib import Path

import mujoco
import numpy as np
import pytest

from twin.model.case import PRESETS, load_case
from twin.model.mjcf import build_model, to_xml

MJCF_DIR = Path(__file__).resolve().parents[1] / "mjcf"


@pytest.mark.parametrize("preset", PRESETS)
def test_committed_mjcf_is_current(preset):
    committed = (MJCF_DIR / f"{preset}.xml").read_text()
    assert committed == to_xml(load_case(preset)), (
        f"mjcf/{preset}.xml is stale: run `spindle-twin mjcf {preset} -o mjcf/{preset}.xml`")


@pytest.mark.parametrize("preset", PRESETS)
def test_plain_mujoco_loads_the_preset_with_the_twin_layout(preset):
    model = mujoco.MjModel.from_xml_path(str(MJCF_DIR / f"{preset}.xml"))
    free = [j for j in range(model.njnt) if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE]
    assert len(free) == 1 and model.body(model.jnt_bodyid[free[0]]).name == "rotor"
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4
    assert model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CONTACT
    assert not np.any(model.geom_contype) and not np.any(model.geom_conaffinity)
    np.testing.assert_array_equal(model.opt.gravity, 0.0)
    motor = model.actuator("spindle_motor")
    # Torque about the free joint's last DOF: the rotation about the body's z, the spin axis.
    assert motor.trntype == mujoco.mjtTrn.mjTRN_JOINT and motor.trnid[0] == free[0]
    np.testing.assert_array_equal(motor.gear, [0, 0, 0, 0, 0, 1])
    # Every tendon ends on a rotor site on the spin axis, so spinning cannot wind it up.
    rotor = model.body("rotor").id
    axis = model.site("spin_axis").pos[:2]
    for s in range(model.nsite):
        if model.site_bodyid[s] == rotor and model.site(s).name != "tool_tip":
            np.testing.assert_array_equal(model.site_pos[s][:2], axis)
    # The body frame on the CoM (MuJoCo's fast path for a free body), the spin axis e beside it.
    np.testing.assert_array_equal(model.body_ipos[rotor], 0.0)
    np.testing.assert_allclose(-axis, [load_case(preset).spindle.e, 0.0], atol=1e-15)


def _passive_jacobian(model, perturb):
    """−d(qfrc_passive)/d(q or v) by central differences at the centred, resting rotor."""
    data = mujoco.MjData(model)
    columns = []
    for i in range(6):
        forces = []
        for sign in (1, -1):
            data.qpos[:] = [0, 0, 0, 1, 0, 0, 0]
            data.qvel[:] = 0
            delta = np.zeros(6)
            delta[i] = sign * 1e-9
            if perturb == "position":
                mujoco.mj_integratePos(model, data.qpos, delta, 1.0)
            else:
                data.qvel[:] = delta
            mujoco.mj_forward(model, data)
            forces.append(data.qfrc_passive.copy())
        columns.append((forces[1] - forces[0]) / 2e-9)
    return np.array(columns).T  # K or C = −d(qfrc_passive)/d(q or v), in (x, y, z, ωx, ωy, ωz)


@pytest.mark.parametrize("preset", PRESETS)
def test_tendons_reproduce_bearing_stiffness_and_damping(preset):
    case = load_case(preset, {"spindle": {"unbalance_um": 0.0}})
    s = case.spindle
    model = build_model(case)
    k_tilt = 2 * s.k_radial * (s.l1**2 + s.l2**2) + s.k_axial * s.radius**2  # thesis kθ
    stiffness = _passive_jacobian(model, "position")
    damping = _passive_jacobian(model, "velocity")
    np.testing.assert_allclose(np.diag(stiffness), [s.k_radial, s.k_radial, s.k_axial, k_tilt, k_tilt, 0],
                               rtol=1e-6, atol=1e-3)
    mu, xi = s.linear_damping_ratio, s.angular_damping_ratio
    c = 2 * mu * np.sqrt(s.k_radial * s.m)
    c1 = 2 * mu * np.sqrt(s.k_axial * s.m)
    d = 2 * xi * np.sqrt(k_tilt * s.J_t)
    np.testing.assert_allclose(np.diag(damping), [c, c, c1, d, d, 0], rtol=1e-6, atol=1e-9)
    # No translation–tilt coupling when the CoM sits midway between the bearings.
    off = stiffness - np.diag(np.diag(stiffness))
    assert np.abs(off).max() < 1e-6 * s.k_radial


def test_tool_tip_sites_follow_the_process_geometry():
    turning = build_model(load_case("updt"))
    tip = turning.site("tool_tip")
    assert turning.site_bodyid[tip.id] == 0  # fixed in space
    np.testing.assert_allclose(tip.pos, [0, 3e-3, 60e-3])
    milling = build_model(load_case("uprm"))
    tip = milling.site("tool_tip")
    assert milling.body(milling.site_bodyid[tip.id]).name == "rotor"  # rides on the rotor
    np.testing.assert_allclose(tip.pos, [23e-3, 0, 180e-3])


ASPECT = 4 / 3  # a 640×480 viewer window


def _rotor_in_frame(model, data, camera) -> tuple[float, np.ndarray]:
    """(share of the frame, centre in normalised image coordinates) of the box that holds
    the rotor's visual geoms, as the viewer's camera projects them: from MuJoCo's own scene
    camera (mjv_updateScene, no OpenGL needed) and each geom's bounding sphere."""
    scene, option = mujoco.MjvScene(model, maxgeom=1000), mujoco.MjvOption()
    view = mujoco.MjvCamera()
    if camera is None:
        mujoco.mjv_defaultFreeCamera(model, view)
    else:
        view.type, view.fixedcamid = mujoco.mjtCamera.mjCAMERA_FIXED, model.camera(camera).id
    mujoco.mjv_updateScene(model, data, option, None, view, mujoco.mjtCatBit.mjCAT_ALL, scene)
    eye = scene.camera[0]
    forward, up = np.array(eye.forward), np.array(eye.up)
    right = np.cross(forward, up)
    half_h = eye.frustum_top / eye.frustum_near
    half_w = half_h * ASPECT
    rotor = model.body("rotor").id
    corners = []
    for g in np.flatnonzero(model.geom_bodyid == rotor):
        offset = data.geom_xpos[g] - np.array(eye.pos)
        depth = offset @ forward
        u, v = offset @ right / depth / half_w, offset @ up / depth / half_h
        reach = model.geom_rbound[g] / depth
        corners += [(u - reach / half_w, v - reach / half_h), (u + reach / half_w, v + reach / half_h)]
    (lo_u, lo_v), (hi_u, hi_v) = np.min(corners, axis=0), np.max(corners, axis=0)
    shown = max(0.0, min(hi_u, 1) - max(lo_u, -1)) * max(0.0, min(hi_v, 1) - max(lo_v, -1)) / 4
    return shown, np.array([(lo_u + hi_u) / 2, (lo_v + hi_v) / 2])


@pytest.mark.parametrize("preset", PRESETS)
def test_plain_mujoco_shows_the_rotor_spinning_and_framed(preset, tmp_path):
    """The file alone: its keyframe spins the rotor at the case speed under its own servo,
    and the default and the named camera frame the rotor (a sensible share of the frame,
    near its centre, not a dot in a corner beside the 1 m tendon anchors)."""
    case = load_case(preset)
    path = tmp_path / "spindle.xml"
    path.write_text(to_xml(case))
    model = mujoco.MjModel.from_xml_path(str(path))
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("at_speed").id)
    for _ in range(500):
        mujoco.mj_step(model, data)
    assert data.qvel[5] == pytest.approx(case.omega, rel=1e-6)  # the writer keeps 6 digits
    for camera in (None, "spindle"):
        share, centre = _rotor_in_frame(model, data, camera)
        assert 0.03 < share < 0.8 and np.abs(centre).max() < 0.5, (camera, share, centre)


def _geoms_at_rest(case) -> dict[str, tuple[str, np.ndarray, np.ndarray]]:
    """name -> (shape, half extents, centre) of every visual geom of the compiled file,
    in the rotor frame at rest (the rotor body's frame sits on the CoM offset)."""
    model = mujoco.MjModel.from_xml_string(to_xml(case))
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)  # qpos0: the rotor at rest, its frame on the world's
    found = {}
    for g in range(model.ngeom):
        kind, size = model.geom_type[g], model.geom_size[g]
        half = (np.full(3, size[0]) if kind == mujoco.mjtGeom.mjGEOM_SPHERE else
                np.array([size[0], size[0], size[1]]) if kind == mujoco.mjtGeom.mjGEOM_CYLINDER else size.copy())
        found[model.geom(g).name] = (int(kind), half, data.geom_xpos[g].copy())
    return found


def _span(geom, axis: int) -> tuple[float, float]:
    _, half, centre = geom
    return centre[axis] - half[axis], centre[axis] + half[axis]


GAP_M = 1e-4  # the bound on a gap or overlap between parts that touch


def test_the_turning_machine_is_drawn_to_the_cases_dimensions():
    """UPDT: the shaft ends at the nose, the chuck sits on it, the workpiece on the chuck
    with its face on the tool tip, d2 from the CoM; the tool tip d1 from the axis."""
    case = load_case("updt")
    geoms = _geoms_at_rest(case)
    model = build_model(case)
    d1, d2, z_c = case.process.tool_radius, case.process.d2, case.spindle.com_axial_offset
    tip = model.site("tool_tip").pos
    assert math.hypot(tip[0], tip[1]) == pytest.approx(d1, abs=1e-9) and tip[2] - z_c == pytest.approx(d2, abs=1e-9)
    shaft, chuck, workpiece = (_span(geoms[n], 2) for n in ("shaft", "chuck", "workpiece"))
    assert abs(chuck[0] - shaft[1]) <= GAP_M and abs(workpiece[0] - chuck[1]) <= GAP_M
    assert abs(workpiece[1] - tip[2]) <= GAP_M  # the face under the tool
    tool_lo = _span(geoms["tool_tip"], 2)[0]
    assert abs(tool_lo - tip[2]) <= GAP_M  # the diamond touches the face, no deeper
    assert _span(geoms["tool_shank"], 2)[1] == pytest.approx(_span(geoms["tool_post"], 2)[0], abs=GAP_M)
    assert _span(geoms["tool_post"], 2)[1] == pytest.approx(_span(geoms["cross_slide"], 2)[0], abs=GAP_M)
    # the workpiece reaches the tool radially; the housing stops short of the chuck
    assert geoms["workpiece"][1][0] > d1 and _span(geoms["housing"], 2)[1] < chuck[0]
    for name, plane in (("rear_journal", -(case.spindle.l1 + case.spindle.l2) / 2),
                        ("front_journal", (case.spindle.l1 + case.spindle.l2) / 2)):
        assert geoms[name][2][2] == pytest.approx(plane, abs=1e-12)  # the bearing planes


def test_the_fly_cutter_rides_on_the_nose_and_meets_the_workpiece_at_the_swing_radius():
    """UPRM: hub on the shaft's end, arm on the hub, tool on the arm, its tip at d1 in the
    plane d2 from the CoM; the workpiece's surface d1 − d0 from the axis, on its slide."""
    case = load_case("uprm")
    geoms = _geoms_at_rest(case)
    model = build_model(case)
    p, z_c = case.process, case.spindle.com_axial_offset
    tip = model.site("tool_tip").pos
    assert math.hypot(tip[0], tip[1]) == pytest.approx(p.swing_radius, abs=1e-9)
    assert tip[2] - z_c == pytest.approx(p.d2, abs=1e-9)
    shaft, hub, arm = _span(geoms["shaft"], 2), _span(geoms["flycutter_hub"], 2), _span(geoms["flycutter_arm"], 2)
    assert abs(hub[0] - shaft[1]) <= GAP_M and abs(arm[0] - hub[1]) <= GAP_M  # attached, no gap
    tool_x = _span(geoms["flycutter_tool"], 0)
    assert abs(tool_x[0] - _span(geoms["flycutter_arm"], 0)[1]) <= GAP_M
    assert abs(_span(geoms["flycutter_tip"], 0)[1] - p.swing_radius) <= GAP_M
    surface = _span(geoms["workpiece"], 0)[1]
    assert surface == pytest.approx(-(p.swing_radius - p.depth), abs=1e-9)
    assert abs(_span(geoms["slide"], 0)[1] - _span(geoms["workpiece"], 0)[0]) <= GAP_M
    # the shaft ends before the workpiece's axial span, so its radius (25 mm > d1) clears it
    assert shaft[1] < _span(geoms["workpiece"], 2)[0]
