"""The twin's rigid-body physics against closed forms (SPEC §4-§5).

Every reference value is computed here from the case parameters with the textbook
formula, independently of the twin's code."""

import math

import mujoco
import numpy as np
import pytest
from conftest import free_case, kicked

from twin.engines.mujoco_twin import run_states, simulate
from twin.engines.pencil import matrix_pencil
from twin.model.kinematics import rotation_matrices, tilts_and_spin
from twin.model.mjcf import build_twin

STRIDE = 5  # 20 kHz sampling of a 1e-5 s run: 10x the highest mode, few thousand samples


def _free_response(case, start):
    qpos, qvel = run_states(case, build_twin(case), np.zeros((case.n_steps, 6)), start)
    tilt, _ = tilts_and_spin(rotation_matrices(qpos[:, 3:7]), np.zeros(len(qpos)))
    return qpos, qvel, tilt


def _dominant(signal, dt, order=2):
    return max(matrix_pencil(signal[::STRIDE], dt * STRIDE, order), key=lambda m: abs(m.amplitude))


def test_natural_frequencies_at_rest_match_closed_forms():
    case = free_case(simulation={"duration_s": 0.05})
    mu = 0.025
    qpos, _, tilt = _free_response(case, kicked([1e-5, 0, 1e-5, 1e-4, 0, 0]))
    radial = _dominant(qpos[:, 0], case.dt)
    axial = _dominant(qpos[:, 2], case.dt)
    tilt_mode = _dominant(tilt[:, 0], case.dt)
    # √(k/m), √(k1/m), √(kθ/J_t) with the Table 4.3 values
    f_radial = math.sqrt(20e6 / 0.5) / (2 * math.pi)
    f_axial = math.sqrt(25e6 / 0.5) / (2 * math.pi)
    f_tilt = math.sqrt(215625 / 1.4e-3) / (2 * math.pi)
    assert f_radial == pytest.approx(1006.6, abs=0.05) and f_axial == pytest.approx(1125.4, abs=0.05)
    assert f_tilt == pytest.approx(1975.2, abs=0.05)
    assert abs(radial.frequency_Hz) == pytest.approx(f_radial * math.sqrt(1 - mu**2), rel=5e-4)
    assert abs(axial.frequency_Hz) == pytest.approx(f_axial * math.sqrt(1 - mu**2), rel=5e-4)
    assert abs(tilt_mode.frequency_Hz) == pytest.approx(f_tilt, rel=5e-4)
    # The tendons carry the damping ratios exactly (RK4 adds ~2e-7 to ξ at this step).
    assert radial.damping_ratio == pytest.approx(mu, rel=1e-3)
    assert tilt_mode.damping_ratio == pytest.approx(0.5e-4, rel=1e-2)


def test_gyroscopic_tilt_whirl_at_5000_rpm():
    case = free_case(process={"speed_rpm": 5000.0}, simulation={"duration_s": 0.05})
    omega = 2 * math.pi * 5000 / 60
    _, _, tilt = _free_response(case, kicked([0, 0, 0, 1e-4, 0, 0], spin=omega))
    # Spin axis tip (β, −α): a whirl in the sense of the spin turns β − iα forward.
    modes = matrix_pencil((tilt[:, 1] - 1j * tilt[:, 0])[::STRIDE], case.dt * STRIDE, 2)
    forward = max(m.frequency_Hz for m in modes)
    backward = -min(m.frequency_Hz for m in modes)
    jw, jt, k = 0.05e-3 * omega, 1.4e-3, 215625.0
    root = math.sqrt(jw**2 + 4 * jt * k)
    assert (root + jw) / (2 * jt) / (2 * math.pi) == pytest.approx(1976.66, abs=0.01)
    assert forward == pytest.approx((root + jw) / (2 * jt) / (2 * math.pi), abs=0.05)
    assert backward == pytest.approx((root - jw) / (2 * jt) / (2 * math.pi), abs=0.05)


def _lock_in(t, signal, omega):
    basis = np.column_stack([np.cos(omega * t), np.sin(omega * t), np.ones_like(t)])
    (a, b, c), *_ = np.linalg.lstsq(basis, signal, rcond=None)
    return math.hypot(a, b), c


def test_unbalance_response_amplitude_at_5000_rpm():
    case = free_case(spindle={"unbalance_um": 1.0}, process={"speed_rpm": 5000.0},
                     simulation={"duration_s": 0.12})
    traj = simulate(case)
    omega = 2 * math.pi * 5000 / 60
    steady = traj.t_s >= 0.06  # radial transient has decayed by exp(-μω_n·0.06) ~ 1e-4
    r = omega / math.sqrt(20e6 / 0.5)
    closed = 1e-6 * r**2 / math.sqrt((1 - r**2) ** 2 + (2 * 0.025 * r) ** 2)
    assert closed == pytest.approx(6.901e-9, rel=1e-4)
    for axis in (0, 1):
        amplitude, _ = _lock_in(traj.t_s[steady], traj.position_m[steady, axis], omega)
        assert amplitude == pytest.approx(closed, rel=1e-3)


def test_static_deflection_under_constant_cutting_forces():
    case = free_case(forces={"model": "constant"}, simulation={"duration_s": 0.1})
    traj = simulate(case)
    steady = traj.window(0.2).position_m.mean(axis=0)
    # Force on the rotor in turning: (+Fm, −Fr, −Ft) = (0.05, −0.003, −0.05) N
    expected = np.array([0.05 / 20e6, -0.003 / 20e6, -0.05 / 25e6])
    np.testing.assert_allclose(steady, expected, rtol=1e-3)


def _vibration_energy(case, model, qpos, qvel):
    """Tendon elastic + translational + tilt kinetic energy (the spin energy left out)."""
    data = mujoco.MjData(model)
    energy = np.empty(len(qpos))
    for i, (q, v) in enumerate(zip(qpos, qvel)):
        data.qpos[:] = q
        mujoco.mj_fwdPosition(model, data)
        stretch = data.ten_length - model.tendon_lengthspring[:, 0]
        elastic = 0.5 * np.sum(model.tendon_stiffness * stretch**2)
        kinetic = 0.5 * case.spindle.m * v[:3] @ v[:3] + 0.5 * case.spindle.J_t * (v[3] ** 2 + v[4] ** 2)
        energy[i] = elastic + kinetic
    return energy


def _energy_drift(dt):
    case = free_case(spindle={"linear_damping_ratio": 0.0, "angular_damping_ratio": 0.0},
                     process={"speed_rpm": 5000.0}, simulation={"duration_s": 0.5, "dt_s": dt})
    twin = build_twin(case)
    model = twin.model
    v0, d2 = 1e-5, 0.06  # equal velocity at the tool tip from translation and from tilt
    start = kicked([v0, v0, v0, v0 / d2, v0 / d2, 0], spin=2 * math.pi * 5000 / 60)
    qpos, qvel = run_states(case, twin, np.zeros((case.n_steps, 6)), start)
    ends = [0, case.n_steps]
    energy = _vibration_energy(case, model, qpos[ends], qvel[ends])
    # RK4 on an undamped mode of rate ω keeps |R(iωh)|² = 1 − (ωh)⁶/72 + (ωh)⁸/576 per step.
    m, jt = 0.5, 1.4e-3
    shares = {math.sqrt(20e6 / m): m * v0**2, math.sqrt(25e6 / m): 0.5 * m * v0**2,
              math.sqrt(215625 / jt): jt * (v0 / d2) ** 2}
    predicted = sum(e * (1 - (w * dt) ** 6 / 72 + (w * dt) ** 8 / 576) ** case.n_steps
                    for w, e in shares.items()) / sum(shares.values())
    return abs(energy[1] / energy[0] - 1), 1 - predicted


def test_undamped_vibration_energy_drift_is_rk4_dissipation():
    drift, predicted = _energy_drift(1e-5)
    drift_half, predicted_half = _energy_drift(5e-6)
    assert drift <= 1e-3
    assert drift_half * 30 <= drift
    assert drift == pytest.approx(predicted, rel=0.05)
    assert drift_half == pytest.approx(predicted_half, rel=0.05)
