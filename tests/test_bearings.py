"""Explicit bearing layouts and couple unbalance: the twin against closed forms.

An asymmetric spindle's elastic centre is off the CoM, so its radial and tilt motions
couple: each whirl is a mix whose tilt-to-radial ratio Θ/U is a mode shape. The references
here are written from the layout's parameters directly: the undamped plane-pair quartic
(K_uu − mω²)(K_θθ + J_pΩω − J_tω²) = K_uθ², and the conical 1× response of a couple
unbalance, Θ = Ω²(J_t − J_p)τ / (kθ − (J_t − J_p)Ω² + i·d·Ω)."""

import math
from pathlib import Path

import numpy as np
import pytest

from twin.engines.exact import exact_rotor, rotor_modes, simulate_exact
from twin.engines.mujoco_twin import simulate
from twin.engines.pencil import twin_modes
from twin.model.case import load_case

ASYMMETRIC = Path(__file__).parent.parent / "docs" / "examples" / "asymmetric.toml"
M, JT, JP, K1, R = 0.5, 1.4e-3, 0.05e-3, 25e6, 0.025
KF, KR, ZF, ZR = 12e6, 8e6, 0.070, -0.030  # front / rear bearing, positions from the CoM


def _undamped(**spindle):
    return load_case(ASYMMETRIC, {"spindle": {"linear_damping_ratio": 0.0, "unbalance_um": 0.0,
                                              "couple_unbalance_urad": 0.0, **spindle,
                                              "bearings": {"front_radial_damping_N_s_per_m": 0.0,
                                                           "rear_radial_damping_N_s_per_m": 0.0}},
                                  "forces": {"model": "none"}})


def _quartic_whirls(speed_rpm):
    """(ω Hz signed, Θ/U) of the plane pair, from the layout written out by hand."""
    k_uu, k_ut, k_tt = KF + KR, KF * ZF + KR * ZR, KF * ZF**2 + KR * ZR**2 + K1 * R**2
    jw = JP * 2 * math.pi * speed_rpm / 60
    roots = np.roots([M * JT, -M * jw, -(M * k_tt + JT * k_uu), k_uu * jw, k_uu * k_tt - k_ut**2]).real
    return sorted((w / (2 * math.pi), (M * w * w - k_uu) / k_ut) for w in roots)


@pytest.mark.parametrize("speed_rpm", [0.0, 5000.0])
def test_asymmetric_bearings_couple_radial_and_tilt_as_the_closed_form_says(speed_rpm):
    case = _undamped()
    closed = _quartic_whirls(speed_rpm)
    # The coupling is strong: the radial-like whirls tilt by >10 µrad per µm, and the
    # elastic centre (K_uθ/K_uu = 30 mm) is far off the CoM.
    assert all(abs(shape) > 10 for _, shape in closed)
    twin = twin_modes(case, speed_rpm)
    exact = rotor_modes(exact_rotor(case, speed_rpm))
    backward_radial, forward_radial = closed[1], closed[2]
    by_name = {"radial_x": backward_radial, "radial_y": forward_radial,
               "tilt_forward": closed[3], "tilt_backward": closed[0]}
    for name, (f_closed, shape_closed) in by_name.items():
        mode, shape = twin[name]
        assert abs(mode.frequency_Hz) == pytest.approx(abs(f_closed), abs=0.05), name
        assert exact[name].frequency_Hz == pytest.approx(abs(f_closed), abs=1e-6), name
        # The shape: tilt per radial displacement of the CoM-plane axis point.
        assert shape.real == pytest.approx(shape_closed, rel=1e-3), name
        assert abs(shape.imag) < 1e-3 * abs(shape_closed), name
        # An eigenvector's e^{+iωt} part whirls backward as u ∝ X − iY, θ ∝ B + iA.
        x, y, _, alpha, beta = exact[name].shape
        sense = -1 if f_closed < 0 else 1
        assert (beta - sense * 1j * alpha) / (x + sense * 1j * y) == pytest.approx(shape_closed, rel=1e-6)
    if speed_rpm:
        # Gyroscopic split: the forward whirls stiffen, the backward ones soften.
        assert exact["radial_y"].whirl == exact["tilt_forward"].whirl == "forward"
        assert exact["radial_x"].whirl == exact["tilt_backward"].whirl == "backward"
        assert forward_radial[0] - abs(backward_radial[0]) > 0.5


def test_lumped_presets_keep_the_uncoupled_frequencies():
    updt = load_case("updt")
    modes = rotor_modes(exact_rotor(updt, 5000.0))
    assert modes["radial_x"].frequency_Hz == pytest.approx(math.sqrt(20e6 / 0.5 * (1 - 0.025**2)) / (2 * math.pi),
                                                          rel=1e-12)
    assert np.abs(modes["radial_x"].shape[3:]).max() <= 1e-12 * np.abs(modes["radial_x"].shape[:2]).max()


def test_asymmetric_twin_follows_the_exact_engine_under_unbalance_and_cutting():
    case = load_case(ASYMMETRIC)
    twin, exact = simulate(case), simulate_exact(case)
    swing = np.ptp(exact.dofs, axis=0)
    drift = np.abs(twin.dofs - exact.dofs).max(axis=0)
    # measured: 1.0e-7 to 3.7e-7 of the swing (RK4 at the case step); 10x that
    assert (drift[[0, 1, 3, 4]] < 4e-6 * swing[[0, 1, 3, 4]]).all(), drift / swing


def test_couple_unbalance_gives_the_closed_form_conical_1x_response():
    tau, xi, speed = 10e-6, 0.02, 5000.0
    case = load_case("updt", {"spindle": {"unbalance_um": 0.0, "couple_unbalance_urad": tau * 1e6,
                                          "angular_damping_ratio": xi},
                              "forces": {"model": "none"}, "process": {"speed_rpm": speed},
                              "simulation": {"duration_s": 0.06, "start": "at_speed"}})
    run = simulate(case)
    omega = 2 * math.pi * speed / 60
    k_tilt = 2 * 20e6 * (0.05**2 + 0.05**2) + K1 * R**2
    d = 2 * xi * math.sqrt(k_tilt * JT)
    expected = omega**2 * (JT - JP) * tau / (k_tilt - (JT - JP) * omega**2 + 1j * d * omega)
    # The transient (ζ = 0.02: 4 ms) is gone after 40 ms; the steady whirl is forward 1×.
    late = run.t_s > 0.04
    t = run.t_s[late]
    theta = run.tilt_rad[late, 1] - 1j * run.tilt_rad[late, 0]
    basis = np.column_stack([np.exp(1j * omega * t), np.exp(-1j * omega * t), np.ones_like(t)])
    forward, backward, _ = np.linalg.lstsq(basis, theta, rcond=None)[0]
    assert abs(forward) == pytest.approx(abs(expected), rel=1e-3)
    assert abs(np.angle(forward / expected)) < 1e-3
    assert abs(backward) < 1e-3 * abs(forward)
    # The exact engine carries the same excitation.
    exact = simulate_exact(case)
    assert np.abs(exact.tilt_rad[late] - run.tilt_rad[late]).max() < 1e-6 * abs(expected)  # 6e-8 measured


def test_log_decrement_of_the_radial_mode_is_the_textbook_value():
    from twin.studies.campbell_diagram import campbell_rows

    rows = campbell_rows(load_case("updt"), [0.0, 4000.0])
    mu = 0.025
    for row in rows:
        if row["mode"].startswith("radial"):
            assert row["damping_ratio"] == pytest.approx(mu, rel=1e-9)
            assert row["log_decrement"] == pytest.approx(2 * math.pi * mu / math.sqrt(1 - mu**2), rel=1e-9)


def _driven_response(case, speed_rpm, order, mode):
    """|q| of the mode's own DOF under a unit force (or moment) at order·n/60, by solving
    the forced equations at that speed: a resonance the eigen-analysis did not compute."""
    rotor = exact_rotor(case, speed_rpm)
    w = order * 2 * math.pi * speed_rpm / 60
    dof = {"radial_x": 0, "radial_y": 0, "axial": 2, "tilt_forward": 3, "tilt_backward": 3}[mode]
    dynamic = rotor.stiffness - w**2 * rotor.mass + 1j * w * rotor.damping
    return abs(np.linalg.solve(dynamic, np.eye(5)[dof])[dof])


def test_each_critical_speed_is_a_resonance_of_its_excitation_order():
    from twin.studies.campbell_diagram import critical_speeds

    case = load_case("uprm")
    speeds = [4000.0 + 20 * i for i in range(46)]  # Table 6.3's sweep
    found = critical_speeds(case, speeds)
    assert {c["mode"] for c in found} >= {"radial_x", "axial", "tilt_forward", "tilt_backward"}
    modes = rotor_modes(exact_rotor(case, 4400.0))
    for c in found:
        n, k = c["speed_rpm"], c["order"]
        assert c["frequency_Hz"] == pytest.approx(k * n / 60, rel=1e-12)
        detune = 2 * modes[c["mode"]].damping_ratio
        peak = _driven_response(case, n, k, c["mode"])
        off = max(_driven_response(case, n * (1 - detune), k, c["mode"]),
                  _driven_response(case, n * (1 + detune), k, c["mode"]))
        assert peak > 2 * off, c


def test_speed_servo_pole_in_the_twin_is_the_reported_stability_pole():
    from conftest import kicked

    from twin.engines.mujoco_twin import run_states
    from twin.model.mjcf import build_twin
    from twin.studies.campbell_diagram import stability

    case = load_case("updt", {"forces": {"model": "none"}, "spindle": {"unbalance_um": 0.0},
                              "simulation": {"duration_s": 0.001}})
    margin = stability(case, [case.process.speed_rpm])[0]
    start = kicked([0, 0, 0, 0, 0, 0], spin=case.omega * 1.01)
    start = type(start)(qpos=start.qpos, qvel=start.qvel, spin_command=case.omega)
    _, qvel = run_states(case, build_twin(case), np.zeros((case.n_steps, 6)), start)
    error = qvel[:, 5] - case.omega
    rate = np.polyfit(case.dt * np.arange(len(error))[:60], np.log(error[:60]), 1)[0]
    assert rate == pytest.approx(margin["servo_pole_per_s"], rel=5e-3)
    assert margin["stable"] and margin["least_stable"].startswith("tilt")
    assert margin["stability_margin_per_s"] == pytest.approx(
        min(-m.pole.real for m in rotor_modes(exact_rotor(case)).values()), rel=1e-12)


@pytest.mark.parametrize("front_c, rear_c", [(150.0, 100.0), (300.0, 20.0)])
def test_tendons_reproduce_the_bearing_layout_matrices(front_c, rear_c):
    """Proportional damping shares the spring tendons; other damping gets a pair of its own:
    either way the small-motion matrices are the layout's, written out here by hand."""
    case = load_case(ASYMMETRIC, {"spindle": {"bearings": {"front_radial_damping_N_s_per_m": front_c,
                                                           "rear_radial_damping_N_s_per_m": rear_c}}})
    c1 = 2 * 0.025 * math.sqrt(K1 * M)
    rotor = exact_rotor(case, 0.0)

    def plane(front, rear, thrust):
        return np.array([[front + rear, front * ZF + rear * ZR], [front * ZF + rear * ZR,
                                                                  front * ZF**2 + rear * ZR**2 + thrust * R**2]])

    for matrix, (front, rear, thrust, axial) in ((rotor.stiffness, (KF, KR, K1, K1)),
                                                 (rotor.damping, (front_c, rear_c, c1, c1))):
        expected = plane(front, rear, thrust)
        assert matrix[np.ix_([0, 4], [0, 4])] == pytest.approx(expected, rel=1e-12)
        # y–α: an axis point at h moves y − α·h, so the coupling changes sign
        assert matrix[np.ix_([1, 3], [1, 3])] == pytest.approx(expected * [[1, -1], [-1, 1]], rel=1e-12)
        assert matrix[2, 2] == pytest.approx(axial, rel=1e-12)
    twin = twin_modes(case, 5000.0)
    for name, mode in rotor_modes(exact_rotor(case, 5000.0)).items():
        # measured: within 7.2e-4 Hz and 1.3e-6 of the damping ratio (RK4 at the case step)
        assert abs(twin[name][0].frequency_Hz) == pytest.approx(mode.frequency_Hz, abs=0.007), name
        assert twin[name][0].damping_ratio == pytest.approx(mode.damping_ratio, rel=1.5e-5), name


def test_explicit_layout_totals_are_the_sums_of_its_bearings():
    s = load_case(ASYMMETRIC).spindle
    assert s.k_radial == pytest.approx(KF + KR, rel=1e-12)
    assert s.k_tilt == pytest.approx(KF * ZF**2 + KR * ZR**2 + K1 * R**2, rel=1e-12)
    assert s.c_radial == pytest.approx(150.0 + 100.0, rel=1e-12)
    assert s.d_tilt == pytest.approx(150.0 * ZF**2 + 100.0 * ZR**2 + 2 * 0.025 * math.sqrt(K1 * M) * R**2, rel=1e-12)


def test_validate_passes_on_an_asymmetric_spindle_and_leaves_the_thesis_out(tmp_path):
    from twin.studies.validation import validate

    result = validate(load_case(ASYMMETRIC))
    assert result.passed, [c.name for c in result.checks if not c.passed]
    assert set(result.runs) == {"twin", "exact"}  # the thesis engine refuses an explicit layout
    assert {c.name for c in result.checks} >= {"history_radial_x", "history_tilt_beta", "steady_drift_tilt_alpha"}


def test_an_overdamped_explicit_layout_is_refused_naming_the_bearings():
    from twin.model.case import CaseError

    with pytest.raises(CaseError, match=r"spindle.bearings: .* radial damping ratio of .* below 1"):
        load_case(ASYMMETRIC, {"spindle": {"bearings": {"front_radial_damping_N_s_per_m": 1e6}}})


def test_set_reaches_into_the_bearings_table_and_names_a_bad_value(tmp_path):
    from click.testing import CliRunner

    from twin.cli import main

    good = CliRunner().invoke(main, ["check", str(ASYMMETRIC), "--set", "spindle.bearings.front_radial_stiffness_N_per_um=15"])
    assert good.exit_code == 0
    import json

    # k_f·l2² + k_r·l1² + k1·R² with the front bearing at 15 N/µm
    assert json.loads(good.stdout)["tilt_stiffness_N_m_per_rad"] == pytest.approx(
        15e6 * ZF**2 + KR * ZR**2 + K1 * R**2, rel=1e-12)
    bad = CliRunner().invoke(main, ["check", str(ASYMMETRIC), "--set", "spindle.bearings.rear_radial_stiffness_N_per_um=-3"])
    assert bad.exit_code == 2 and "spindle.bearings.rear_radial_stiffness_N_per_um = -3" in bad.output
