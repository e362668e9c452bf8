"""Simulation paths, determinism, run guards and the workpiece-frame tool path."""

import math

import numpy as np
import pytest
from conftest import free_case

from twin.engines.mujoco_twin import SimulationError, simulate
from twin.model.case import load_case
from twin.model.forces import step_forces
from twin.model.trajectory import Trajectory

FIELDS = ("position_m", "tilt_rad", "spin_angle_rad", "spin_rate_rad_per_s", "tool_tip_wp_m")


@pytest.mark.parametrize("preset", ["updt", "uprm"])
def test_rollout_and_the_step_loop_give_the_same_bits(preset):
    """Both set the step's wrench and set-point and call MuJoCo's step: the same
    arithmetic, so the same bits (the README and the bench say bit-identical)."""
    case = load_case(preset, {"simulation": {"duration_s": 0.03}})
    loop = simulate(case, method="loop")
    batch = simulate(case, method="rollout")
    for name in FIELDS:
        assert np.array_equal(getattr(loop, name), getattr(batch, name)), name


@pytest.mark.parametrize("preset", ["updt", "uprm"])
def test_the_engines_model_steps_the_mjcf_files_bits(preset):
    """The engines compile the spec without its presentation (visual geoms, camera,
    lights, keyframe): the MJCF file's spec, with them, steps the same bits under the
    same wrenches and set-points."""
    import mujoco

    from twin.engines.mujoco_twin import initial_state, motor_command, run_states, set_rotor_state
    from twin.model.kinematics import rotation_matrices
    from twin.model.mjcf import build_spec, build_twin, com_offset

    case = load_case(preset, {"simulation": {"duration_s": 0.01}})
    forces = step_forces(case, case.dt * np.arange(case.n_steps + 2))
    start = initial_state(case, forces)
    engine, _ = run_states(case, build_twin(case), forces.wrench[:-1], start)
    model = build_spec(case).compile()
    assert model.ngeom > 0 and model.ncam == 1 and model.nlight == 2  # the file's presentation
    data = mujoco.MjData(model)
    set_rotor_state(case, data, start.qpos, start.qvel)
    rotor = model.body("rotor").id
    states = [data.qpos.copy()]
    for wrench, command in zip(forces.wrench[:-1], motor_command(case, start, forces.wrench[:-1])):
        data.xfrc_applied[rotor], data.ctrl[0] = wrench, command
        mujoco.mj_step(model, data)
        states.append(data.qpos.copy())
    # The engine reports the rotor frame origin; the file's qpos is the body frame on the CoM.
    file_qpos = np.array(states)
    file_qpos[:, :3] -= rotation_matrices(file_qpos[:, 3:7]) @ com_offset(case)
    assert np.array_equal(file_qpos, engine)


def test_same_inputs_give_bit_identical_trajectories():
    case = load_case("uprm", {"simulation": {"duration_s": 0.01},
                              "forces": {"fluctuation_rms_percent": 5.0}})
    assert bytes(simulate(case).npz_payload()) == bytes(simulate(case).npz_payload())


def test_chunk_by_chunk_samples_equal_the_whole_run_converted_at_once():
    """The twin turns each chunk of states into samples as it arrives; over chunk edges
    and with decimation, those are the bits of converting all states at the end."""
    from twin.engines.mujoco_twin import CHUNK_STEPS, initial_state, run_states
    from twin.model.mjcf import build_twin
    from twin.model.trajectory import state_fields

    case = load_case("uprm", {"simulation": {"duration_s": 2.3 * CHUNK_STEPS * 1e-5, "output_every": 7}})
    forces = step_forces(case, case.dt * np.arange(case.n_steps + 2))
    chunked = simulate(case, forces=forces)
    qpos, qvel = run_states(case, build_twin(case), forces.wrench[:-1], initial_state(case, forces))
    t = case.dt * np.arange(case.n_steps + 1)
    whole = {"t_s": t[::7], **state_fields(case, t[::7], qpos[::7], qvel[::7])}
    for name in ("t_s", *FIELDS):
        assert np.array_equal(getattr(chunked, name), whole[name]), name


def test_stage_timers_leave_the_states_alone_and_a_users_timer_in_place():
    import time

    import mujoco

    case = load_case("updt", {"simulation": {"duration_s": 0.003}})
    quiet = simulate(case)
    assert mujoco.get_mjcb_time() is None  # put back after the run
    calls = []

    def clock():  # a timer that really times: MuJoCo then fills data.timer
        calls.append(1)
        return time.perf_counter()

    mujoco.set_mjcb_time(clock)
    try:
        timed = simulate(case)
        assert mujoco.get_mjcb_time() is clock and calls  # the user's timer ran, and stays
    finally:
        mujoco.set_mjcb_time(None)
    for name in FIELDS:
        assert np.array_equal(getattr(quiet, name), getattr(timed, name)), name


def test_trajectory_round_trips_through_npz(tmp_path):
    traj = simulate(load_case("updt", {"simulation": {"duration_s": 0.005, "output_every": 10}}))
    traj.save(tmp_path / "t.npz")
    back = Trajectory.load(tmp_path / "t.npz")
    assert back.meta == traj.meta and len(back.t_s) == 51
    for name in FIELDS + ("t_s", "force_N", "moment_N_m"):
        np.testing.assert_array_equal(getattr(back, name), getattr(traj, name))


def test_excursion_beyond_clearance_stops_with_time_and_dof():
    # 200 N on 20 N/µm pushes the axis 10 µm, twice the 5 µm film.
    case = load_case("updt", {"forces": {"main_N": 200.0}, "simulation": {"duration_s": 0.05}})
    with pytest.raises(SimulationError, match=r"radial_x: .* exceeds the bearing clearance 5 um at t = 0\.000"):
        simulate(case)


def test_non_finite_state_stops_with_its_time():
    case = free_case(simulation={"duration_s": 0.05})
    t_edges = case.dt * np.arange(case.n_steps + 2)
    forces = step_forces(case, t_edges)
    forces.force[3000, 1] = np.nan
    with pytest.raises(SimulationError, match=r"non-finite rotor state .* t = 0\.03"):
        simulate(case, forces=forces)


@pytest.mark.parametrize("scale", [1e-6, 1.9e-3, 2.1e-3, 1.0])
def test_rotations_are_scipys_intrinsic_xyz_matrices_to_round_off(scale):
    """R = R_x(α)·R_y(β)·R_z(φ) against SciPy's reading of the same Euler angles, for µrad
    tilts, both sides of the small-angle series' 2e-3 rad limit and whole radians, the
    spin over many turns."""
    from scipy.spatial.transform import Rotation

    from twin.model.kinematics import rotations

    alpha, beta = np.random.default_rng(3).normal(0, scale, (2, 500))
    phi = np.linspace(-40.0, 900.0, 500)
    reference = Rotation.from_euler("XYZ", np.column_stack([alpha, beta, phi])).as_matrix()
    assert np.abs(rotations(alpha, beta, phi) - reference).max() <= 4 * np.finfo(float).eps


@pytest.mark.parametrize("preset", ["updt", "uprm"])
def test_tool_tip_is_the_tool_seen_from_the_workpiece_through_scipys_rotations(preset):
    """The tool tip, by the compiled pass (rotations never stored) and from given matrices,
    against the frame definitions worked with SciPy's matrices: turning sees the fixed tool from the rotor,
    Rᵀ·(tool − p) − face centre; fly-cutting sees the arm's tip, p + R·(d1, 0, z_face),
    from the workpiece origin on its slides. µm motions and mrad tilts so that every term
    counts; to round-off of the 3 mm – 0.1 m lengths."""
    from scipy.spatial.transform import Rotation

    from twin.model.process import owner

    case = load_case(preset, {"simulation": {"duration_s": 0.01}})
    rng = np.random.default_rng(5)
    t = np.sort(rng.uniform(0, 0.01, 300))
    position, tilt = rng.normal(0, 1e-6, (300, 3)), rng.normal(0, 1e-3, (300, 2))
    spin = case.omega * t
    rot = Rotation.from_euler("XYZ", np.column_stack([tilt, spin])).as_matrix()
    process, p, face = owner(case), case.process, case.face_z
    if preset == "updt":
        rho = p.tool_radius - p.feed_per_rev * p.speed_rpm / 60 * t
        tool = np.column_stack([np.zeros_like(t), rho, np.full_like(t, face)])
        expected = np.einsum("nji,nj->ni", rot, tool - position) - [0.0, 0.0, face]
    else:
        arm = position + rot @ np.array([p.swing_radius, 0.0, face])
        slide = np.column_stack([np.zeros_like(t), p.feed_per_rev * p.speed_rpm / 60 * t, np.zeros_like(t)])
        expected = arm - slide - [p.depth - p.swing_radius, 0.0, face]
    for tip in (process.tool_tip_wp(t, position, tilt, spin), process.tool_tip_wp(t, position, tilt, spin, rot)):
        assert np.abs(tip - expected).max() <= 1e-17 + 8 * np.finfo(float).eps * 0.1


def test_turning_tool_tip_spirals_inward_on_the_face():
    case = load_case("updt", {"simulation": {"duration_s": 0.04}})
    traj = simulate(case)
    tip = traj.tool_tip_wp_m
    rho = 3e-3 - 5e-6 * 50 * traj.t_s  # d1 − f·n·t/60
    # Radius on the face follows the feed to the nm-scale vibration.
    np.testing.assert_allclose(np.hypot(tip[:, 0], tip[:, 1]), rho, atol=5e-9)
    # The face turns under the fixed tool: seen from the workpiece the tool goes round at −Ω
    # (less the velocity servo's 5e-4 rad/s lag under the braking torque ρ·Fm).
    angle = np.unwrap(np.arctan2(tip[:, 1], tip[:, 0]))
    assert np.polyfit(traj.t_s, angle, 1)[0] == pytest.approx(-2 * math.pi * 50, rel=1e-5)
    # Height: the axial shift −Ft/k1 moves the face away from the tool (tip 2 nm above it);
    # the mean over 0.04 s carries the ring-down of the start (measured 5.1e-4 below it).
    assert np.mean(tip[:, 2]) == pytest.approx(0.05 / 25e6, rel=5e-3)


def test_fly_cutter_reaches_depth_once_per_revolution_and_feeds():
    case = load_case("uprm", {"simulation": {"duration_s": 0.03}})
    traj = simulate(case)
    tip = traj.tool_tip_wp_m
    period = round(60 / 4000 / case.dt)
    lows = [k * period + period // 2 for k in range(int(0.03 * 4000 / 60))]
    np.testing.assert_allclose(tip[lows, 0], -3e-6, atol=2e-9)  # cut down to d0 = 3 µm
    # Up-cutting horizontal: the tool advances f = 15 µm per revolution along −y on the part
    # (to the nm that vibration and the servo's angle lag move the tip).
    np.testing.assert_allclose(np.diff(tip[lows, 1]), -15e-6, atol=3e-9)


def test_motor_holds_speed_against_the_cutting_torque():
    traj = simulate(load_case("updt", {"simulation": {"duration_s": 0.02}}))
    omega = 2 * math.pi * 3000 / 60
    # Braking ρ·Fm = 1.5e-4 N·m on kv = J_p·2π·1 kHz: a lag of 5e-4 rad/s.
    assert np.abs(traj.window(0.5).spin_rate_rad_per_s / omega - 1).max() < 1e-5


def test_spin_up_from_standstill_reaches_the_case_speed():
    case = load_case("updt", {"simulation": {"duration_s": 0.01, "start": "standstill"}})
    traj = simulate(case)
    omega = 2 * math.pi * 3000 / 60
    assert traj.spin_rate_rad_per_s[0] == 0.0
    assert traj.spin_rate_rad_per_s[-1] == pytest.approx(omega, rel=1e-5)
