"""Analytic models: the thesis's closed forms against its tables and against numerical
solutions of its own ODEs; the exact model against closed forms and a second integrator."""

import math

import numpy as np
import pytest
from conftest import free_case
from scipy.integrate import solve_ivp
from scipy.linalg import expm

from twin.engines import thesis
from twin.engines.exact import classify_modes, exact_rotor, simulate_exact, unbalance, wrench_to_dof
from twin.engines.linear import Harmonic
from twin.model.case import load_case
from twin.model.forces import step_forces

TABLE_5_4 = {2000: (1961, 1993), 3000: (1953, 2001), 4000: (1945, 2009), 5000: (1937, 2017),
             6000: (1929, 2025), 7000: (1921, 2033), 8000: (1913, 2041)}


@pytest.fixture
def optoform():
    return load_case("updt").spindle


def test_thesis_formulas_reproduce_table_4_2(optoform):
    f = thesis.natural_frequencies_Hz(optoform)
    assert f["axial"] == pytest.approx(1125, abs=2) and f["radial"] == pytest.approx(1006, abs=2)
    low, high = thesis.coupled_tilting_frequencies_Hz(optoform, 5000)
    assert (high + low) / 2 == pytest.approx(1975, abs=2)
    assert (high - low) / 2 == pytest.approx(41, abs=2)


@pytest.mark.parametrize("rpm", sorted(TABLE_5_4))
def test_thesis_formulas_reproduce_table_5_4(optoform, rpm):
    low, high = thesis.coupled_tilting_frequencies_Hz(optoform, rpm)
    table_low, table_high = TABLE_5_4[rpm]
    assert low == pytest.approx(table_low, abs=3) and high == pytest.approx(table_high, abs=3)


def test_thesis_formulas_reproduce_table_6_2(optoform):
    # Table 6.2 (3000 rpm) rounds to the nearest 50 Hz.
    f = thesis.natural_frequencies_Hz(optoform)
    assert f["radial"] == pytest.approx(1000, abs=25) and f["axial"] == pytest.approx(1100, abs=25.5)
    assert f["tilt"] == pytest.approx(1975, abs=1)
    low, high = thesis.coupled_tilting_frequencies_Hz(optoform, 3000)
    assert low == pytest.approx(1950, abs=25) and high == pytest.approx(2000, abs=25)
    dctf = thesis.double_coupled_tilting_frequencies_Hz(optoform, 3000)
    for value, table in zip(dctf, (1950, 2050, 1900, 2000)):
        assert value == pytest.approx(table, abs=25)


def test_damped_frequency_eq_4_4_equals_the_eigenvalues(optoform):
    rotor = thesis.thesis_rotor(optoform, 3000)
    translational = sorted(v.imag / (2 * math.pi) for v in rotor.eigenvalues() if v.imag > 0)[:3]
    f = thesis.natural_frequencies_Hz(optoform)
    assert translational == pytest.approx([f["radial_damped"], f["radial_damped"], f["axial_damped"]], rel=1e-12)


def test_ctf_formula_equals_eigenvalues_of_the_thesis_equations():
    spindle = free_case(spindle={"angular_damping_ratio": 0.0}).spindle
    rotor = thesis.thesis_rotor(spindle, 5000)
    tilt = sorted(abs(v.imag) / (2 * math.pi) for v in rotor.eigenvalues() if v.imag > 0)[-2:]
    low, high = thesis.coupled_tilting_frequencies_Hz(spindle, 5000)
    assert tilt == pytest.approx([low, high], rel=1e-12)
    # Printed 4-46/47 drop the 4 under the root: that gives neither eigenvalue.
    w2, b = spindle.k_tilt / spindle.J_t, None
    cx = (spindle.J_t - spindle.J_p) * 2 * math.pi * 5000 / 60 / spindle.J_t
    b = 2 * w2 + cx * cx
    printed = math.sqrt(b / 2 + math.sqrt(b * b - w2 * w2) / 2) / (2 * math.pi)
    assert abs(printed - high) > 100


def test_unbalance_amplitude_eq_4_6_needs_its_square_root(optoform):
    rotor = exact_rotor(load_case("updt"), 5000)
    omega = 2 * math.pi * 5000 / 60
    force = np.zeros(5, dtype=complex)
    force[0] = optoform.m * optoform.e * omega**2
    t = np.linspace(0, 2 * math.pi / omega, 400)
    numeric = np.ptp(rotor.harmonic_state(Harmonic(omega, force), t)[:, 0]) / 2
    assert thesis.unbalance_amplitude(optoform, 5000) == pytest.approx(numeric, rel=1e-6)
    wn2 = optoform.k_radial / optoform.m
    printed = optoform.e * omega**2 / ((wn2 - omega**2) ** 2 + 4 * 0.025**2 * omega**2 * wn2)
    assert printed / numeric < 1e-6  # dimensionally wrong as printed


def test_step_response_appendix_vi_against_ode_solver(optoform):
    k, m, mu, force = optoform.k_axial, optoform.m, 0.025, 0.05
    t = np.linspace(0, 0.01, 2001)
    c = 2 * mu * math.sqrt(k * m)
    sol = solve_ivp(lambda _, y: [y[1], (force - c * y[1] - k * y[0]) / m], (0, 0.01), [0, 0],
                    t_eval=t, rtol=1e-11, atol=1e-20, method="DOP853")
    np.testing.assert_allclose(thesis.step_response(force, k, m, mu, t), sol.y[0], atol=1e-6 * force / k)


def test_tilt_particular_solution_rederived_against_harmonic_solver():
    spindle = free_case(spindle={"angular_damping_ratio": 0.0}).spindle
    rpm, s0, s1, s2 = 8000.0, 20.0, 30.0, 50.0  # Eq. 4-15's S: torques per unit inertia
    coef = thesis.tilt_particular(spindle, rpm, s0, s1, s2)
    rotor = thesis.thesis_rotor(spindle, rpm)
    omega = 2 * math.pi * rpm / 60
    torques = np.zeros(5, dtype=complex)
    torques[3], torques[4] = (s1 + 1j * s2) * spindle.J_t, (s2 - 1j * s1) * spindle.J_t
    t = np.linspace(0, 0.02, 257)
    state = rotor.harmonic_state(Harmonic(omega, torques), t)
    state[:, 4] += rotor.static(np.array([0, 0, 0, 0, s0 * spindle.J_t]))[4]
    theta = coef["theta1"] * np.cos(omega * t) - coef["theta2"] * np.sin(omega * t)
    phi = coef["phi0"] + coef["phi1"] * np.sin(omega * t) + coef["phi2"] * np.cos(omega * t)
    np.testing.assert_allclose(theta, state[:, 3], rtol=0, atol=1e-9 * np.abs(state[:, 3]).max())
    np.testing.assert_allclose(phi, state[:, 4], rtol=0, atol=1e-9 * np.abs(state[:, 4]).max())
    # The printed φ2 of Eq. 4-21, S2(a1 − C_yΩ)/(a1·a2 + C_xC_yΩ²), is not a solution.
    a1 = a2 = spindle.k_tilt / spindle.J_t - omega**2
    cx = (spindle.J_t - spindle.J_p) * omega / spindle.J_t
    printed_phi2 = s2 * (a1 - cx * omega) / (a1 * a2 + cx * cx * omega**2)
    assert abs(printed_phi2 / coef["phi2"] - 1) > 5e-3


def test_impulse_map_eq_4_42_against_state_space_map(optoform):
    k, m, mu = optoform.k_radial, optoform.m, 0.025
    wn = math.sqrt(k / m)
    c = 2 * mu * math.sqrt(k * m)
    a = np.array([[0, 1], [-k / m, -c / m]])
    period, kick = 0.015, 1e-6
    x, v = 3e-9, -2e-6
    expected = expm(a * period) @ np.array([x, v + kick])
    assert thesis.impulse_map_translation(x, v, kick, wn, mu, period) == pytest.approx(tuple(expected), rel=1e-10)


def test_impulse_approximation_error_is_of_order_omega_tau_squared():
    """A rectangular pulse of length τ against its impulse F·τ at the pulse centre."""
    case = load_case("uprm")
    s, tau = case.spindle, case.process.contact_time
    k, m, mu = s.k_radial, s.m, s.linear_damping_ratio
    wn = math.sqrt(k / m)
    c = 2 * mu * math.sqrt(k * m)
    a = np.array([[0, 1], [-k / m, -c / m]])
    b = np.array([0, 0.05 / m])
    after = np.linalg.solve(a, (expm(a * tau) - np.eye(2)) @ b)  # exact, from rest
    impulse = expm(a * tau / 2) @ np.array([0, 0.05 * tau / m])
    error = np.abs(after - impulse)[1] / abs(impulse[1])
    assert error < (wn * tau) ** 2 / 4
    assert error > (wn * tau) ** 2 / 100


def test_exact_modes_match_the_closed_form_whirl():
    case = load_case("updt")
    modes = classify_modes(exact_rotor(case, 5000))
    jw = case.spindle.J_p * 2 * math.pi * 5000 / 60
    root = math.sqrt(jw**2 + 4 * case.spindle.J_t * case.spindle.k_tilt)
    xi = case.spindle.angular_damping_ratio
    assert modes["tilt_forward"][0] == pytest.approx((root + jw) / (2 * case.spindle.J_t) / (2 * math.pi), rel=2 * xi**2)
    assert modes["tilt_backward"][0] == pytest.approx((root - jw) / (2 * case.spindle.J_t) / (2 * math.pi), rel=2 * xi**2)
    f_r = math.sqrt(case.spindle.k_radial / case.spindle.m) / (2 * math.pi)
    assert modes["radial_x"][0] == pytest.approx(f_r * math.sqrt(1 - 0.025**2), rel=1e-12)
    assert modes["axial"][1] == pytest.approx(0.025, rel=1e-12)


def test_modal_zoh_solution_against_a_second_integrator():
    """LinearRotor.response (modal ZOH + harmonic) against DOP853 on the same ODE."""
    case = load_case("uprm", {"simulation": {"duration_s": 0.02}, "spindle": {"unbalance_um": 0.5}})
    rotor = exact_rotor(case)
    a, b = rotor.state_matrix, rotor.input_matrix
    dt, s, w = case.dt, case.spindle, case.omega
    n = case.n_steps
    t = dt * np.arange(n + 1)
    drive = np.zeros((n, 5))
    drive[300:310] = [0.05, 0.05, -0.003, -0.009, 0.009]  # one contact-like pulse
    harmonic = Harmonic(w, np.array([s.m * s.e * w**2, -1j * s.m * s.e * w**2, 0, 0, 0]))
    x0 = np.r_[1e-9, 0, 0, 0, 2e-9, np.zeros(5)]
    modal = rotor.response(t, x0, drive, (harmonic,))

    def rhs(time, x, f):
        unb = s.m * s.e * w**2 * np.array([math.cos(w * time), math.sin(w * time), 0, 0, 0])
        return a @ x + b @ (f + unb)

    x, states = x0, [x0]
    for k in range(n):  # step by step, so the solver never straddles a force jump
        x = solve_ivp(rhs, (t[k], t[k + 1]), x, args=(drive[k],), rtol=1e-12, atol=1e-24,
                      method="DOP853").y[:, -1]
        states.append(x)
    reference = np.array(states)
    for i in range(5):
        assert np.abs(modal[:, i] - reference[:, i]).max() <= 1e-8 * np.ptp(reference[:, i]), i


def test_com_offset_coupling_is_newtons_axial_force_on_the_offset_com():
    """The exact engine's first-order CoM-offset part against the same physics written
    independently: Newton's axial force −m·e·d²/dt²(α sin φ − β cos φ) by finite
    differences of the zeroth-order tilts (not the engine's modal rows), the axial film
    force −(K₂·q + D₂·q̇) acting e off the CoM, held over each step as their mean, and
    the response to that through the generic modal solution."""
    case = load_case("updt", {"simulation": {"duration_s": 0.01, "dt_s": 2e-6},
                              "spindle": {"unbalance_um": 20.0, "couple_unbalance_urad": 30.0}})
    rotor = exact_rotor(case)
    n, dt, w, s = case.n_steps, case.dt, case.omega, case.spindle
    t = dt * np.arange(n + 1)
    forces = step_forces(case, dt * np.arange(n + 2))
    drive = wrench_to_dof(forces.force[:n], forces.moment[:n])
    zeroth = rotor.response(t, np.zeros(10), drive, unbalance(case))
    q, qd = zeroth[:, :5], zeroth[:, 5:]
    lean = q[:, 3] * np.sin(w * t) - q[:, 4] * np.cos(w * t)
    # Second differences, one-sided at the ends (the cut starts at t = 0: the right limit).
    lift = np.empty_like(lean)
    lift[1:-1] = lean[:-2] - 2 * lean[1:-1] + lean[2:]
    lift[0] = 2 * lean[0] - 5 * lean[1] + 4 * lean[2] - lean[3]
    lift[-1] = 2 * lean[-1] - 5 * lean[-2] + 4 * lean[-3] - lean[-4]
    lift /= dt**2
    film = -(q @ rotor.stiffness[2] + qd @ rotor.damping[2])
    coupling = np.zeros((n + 1, 5))
    coupling[:, 2] = -s.m * s.e * lift
    coupling[:, 3], coupling[:, 4] = -s.e * np.sin(w * t) * film, s.e * np.cos(w * t) * film
    first = rotor.response(t, np.zeros(10), 0.5 * (coupling[1:] + coupling[:-1]))[:, :5]
    engine = simulate_exact(case, forces)
    found = np.column_stack([engine.position_m, engine.tilt_rad]) - q  # z, α, β: the same at the frame origin
    for i in (2, 3, 4):
        assert np.ptp(first[:, i]) > 1e-7 * np.ptp(q[:, i]), i  # the coupling is resolved here
        # Differences are second order: (ω_tilt·dt)²/12 ≈ 5e-5 of the tilt's part.
        assert np.abs(found[:, i] - first[:, i]).max() <= 3e-4 * np.ptp(first[:, i]), i


def test_thesis_engine_updt_tilt_vibrates_at_the_srf_with_the_rederived_amplitude():
    case = load_case("updt", {"simulation": {"duration_s": 0.04, "start": "steady"},
                              "spindle": {"unbalance_um": 0.0, "angular_damping_ratio": 0.0}})
    traj = thesis.simulate_thesis(case)
    p, s = case.process, case.spindle
    s1 = (0.003 * p.d2 + 0.05 * p.tool_radius) / s.J_t
    s2 = 0.05 * p.d2 / s.J_t
    coef = thesis.tilt_particular(s, p.speed_rpm, 0.0, s1, s2)
    amplitude = math.hypot(coef["theta1"], coef["theta2"])
    assert np.ptp(traj.tilt_rad[:, 0]) / 2 == pytest.approx(amplitude, rel=1e-6)
