"""Force laws: pulse impulses, chip area, recorded and random forces, moments."""

import math

import numpy as np
import pytest
from scipy.integrate import quad

from twin.model.case import CaseError, load_case
from twin.model.forces import chip_area, mean_magnitudes_N, step_forces


def _edges(case):
    return case.dt * np.arange(case.n_steps + 1)


def test_each_pulse_delivers_F_tau_at_the_engagement_angle():
    case = load_case("uprm", {"simulation": {"duration_s": 0.1}})
    forces = step_forces(case, _edges(case))
    omega = 2 * math.pi * 4000 / 60
    tau = 60 * math.acos((23e-3 - 3e-6) / 23e-3) / (math.pi * 4000)
    mid = 0.5 * (forces.t_edges[1:] + forces.t_edges[:-1])
    revolution = np.floor(mid * omega / (2 * math.pi)).astype(int)
    # Force on the fly-cutter at contact: (+Ft, +Fm, −Fr)
    f_contact = np.array([0.05, 0.05, -0.003])
    for k in range(int(0.1 * omega / (2 * math.pi))):
        rows = revolution == k
        impulse = (forces.force[rows] * case.dt).sum(axis=0)
        np.testing.assert_allclose(impulse, f_contact * tau, rtol=1e-9)
        # Centred on the tip passing θ = π (closest to the workpiece plane).
        weight = forces.force[rows, 0]
        centre = (weight * mid[rows]).sum() / weight.sum()
        assert centre == pytest.approx((math.pi + 2 * math.pi * k) / omega, abs=case.dt / 50)


def test_pulses_while_spinning_up_from_standstill_keep_their_angle_span():
    case = load_case("uprm", {"simulation": {"duration_s": 0.03, "start": "standstill"}})
    forces = step_forces(case, _edges(case))
    contact_time = forces.force[:, 0] * case.dt / 0.05
    tau = 60 * math.acos((23e-3 - 3e-6) / 23e-3) / (math.pi * 4000)
    # Servo τ_m = 0.16 ms: two revolutions in, the contacts last τ again.
    assert contact_time[case.n_steps // 2:].sum() == pytest.approx(tau, rel=1e-9)
    assert contact_time.sum() > 2 * tau


def _chip_area_by_quadrature(depth, pitch, radius):
    """Area between the previous pass's scallop surface (capped at depth) and this arc."""
    arc = lambda x: radius - math.sqrt(radius**2 - x**2)
    chord = 2 * math.sqrt(2 * radius * depth - depth**2)
    top = lambda x: min(depth, arc(x + pitch)) if abs(x + pitch) < radius else depth
    area, _ = quad(lambda x: max(0.0, top(x) - arc(x)), -chord / 2, chord / 2,
                   points=[-pitch / 2, -pitch + chord / 2], epsabs=1e-22, limit=200)
    return area


@pytest.mark.parametrize("depth,pitch,radius", [(5e-6, 5e-6, 0.762e-3), (3e-6, 10e-6, 0.78e-3),
                                                (25e-6, 5e-6, 0.128e-3), (1e-6, 20e-6, 0.619e-3)])
def test_chip_area_closed_form_matches_quadrature(depth, pitch, radius):
    assert chip_area(depth, pitch, radius) == pytest.approx(
        _chip_area_by_quadrature(depth, pitch, radius), rel=1e-7)


def test_chip_area_model_reproduces_thesis_forces_and_scales_with_area():
    base = load_case("updt", {"forces": {"model": "chip_area"}})
    np.testing.assert_allclose(mean_magnitudes_N(base), [0.05, 0.05, 0.003], rtol=1e-12)
    deep = load_case("updt", {"forces": {"model": "chip_area"}, "process": {"depth_um": 25.0}})
    ratio = chip_area(25e-6, 5e-6, 0.762e-3) / chip_area(5e-6, 5e-6, 0.762e-3)
    np.testing.assert_allclose(mean_magnitudes_N(deep), np.array([0.05, 0.05, 0.003]) * ratio, rtol=1e-12)
    assert ratio == pytest.approx(5.0, rel=1e-3)  # A ≈ f·d when the scallop is tiny
    milling = load_case("uprm", {"forces": {"model": "chip_area"}})
    np.testing.assert_allclose(mean_magnitudes_N(milling), [0.05, 0.05, 0.003], rtol=1e-12)


def _recorded_case(tmp_path, rows, duration=0.01):
    path = tmp_path / "dyno.csv"
    path.write_text("t_s,Fx_N,Fy_N,Fz_N\n" + "\n".join(",".join(map(repr, r)) for r in rows))
    return load_case("updt", {"forces": {"model": "recorded", "record_file": str(path)},
                              "simulation": {"duration_s": duration}})


def test_recorded_force_is_step_averaged_exactly(tmp_path):
    # A ramp sampled coarsely (1.7 steps apart): its step average is its midpoint value.
    t = np.arange(0, 0.0102, 1.7e-5)
    rows = [(float(ti), 0.1 + 3.0 * float(ti), -0.02, 0.5 * float(ti)) for ti in t]
    case = _recorded_case(tmp_path, rows)
    forces = step_forces(case, _edges(case))
    mid = 0.5 * (forces.t_edges[1:] + forces.t_edges[:-1])
    np.testing.assert_allclose(forces.force[:, 0], 0.1 + 3.0 * mid, rtol=1e-10)
    np.testing.assert_allclose(forces.force[:, 2], 0.5 * mid, rtol=1e-9)


def test_recorded_spike_keeps_its_impulse(tmp_path):
    # A triangle 3 µs wide inside one step: area 0.5·3e-6·2 N.
    rows = [(0.0, 0, 0, 0), (0.004001, 0, 0, 0), (0.0040025, 2.0, 0, 0), (0.004004, 0, 0, 0), (0.011, 0, 0, 0)]
    case = _recorded_case(tmp_path, rows)
    forces = step_forces(case, _edges(case))
    assert forces.impulse()[0] == pytest.approx(3e-6, rel=1e-9)


def test_recorded_force_must_cover_the_run(tmp_path):
    case = _recorded_case(tmp_path, [(0.0, 0, 0, 0), (0.005, 0, 0, 0)])
    with pytest.raises(CaseError, match="forces.record_file.*covers"):
        step_forces(case, _edges(case))


def test_random_fluctuation_is_seeded_band_limited_with_the_given_rms():
    def factor(seed):
        case = load_case("updt", {"forces": {"fluctuation_rms_percent": 10.0, "fluctuation_seed": seed,
                                             "fluctuation_bandwidth_Hz": 500.0},
                                  "simulation": {"duration_s": 0.2}})
        return step_forces(case, _edges(case)).force[:, 0] / 0.05, case.dt

    f, dt = factor(7)
    r = f - 1
    assert np.sqrt(np.mean(r**2)) == pytest.approx(0.10, rel=1e-9)
    power = np.abs(np.fft.rfft(r)) ** 2
    freqs = np.fft.rfftfreq(len(r), dt)
    assert power[freqs > 500].sum() < 1e-20 * power.sum()
    np.testing.assert_array_equal(f, factor(7)[0])
    assert not np.allclose(f, factor(8)[0])


def test_turning_moment_is_lever_arm_cross_force():
    case = load_case("updt", {"spindle": {"unbalance_um": 0.0}, "simulation": {"duration_s": 0.001}})
    forces = step_forces(case, _edges(case))
    fm, ft, fr, d2 = 0.05, 0.05, 0.003, 0.06
    rho = 3e-3 - 5e-6 * 50 * 0.5 * (forces.t_edges[0] + forces.t_edges[1])
    # r = (0, ρ, d2), F = (Fm, −Fr, −Ft): M = (−ρFt + d2·Fr, d2·Fm, −ρFm)
    np.testing.assert_allclose(forces.moment[0], [-rho * ft + d2 * fr, d2 * fm, -rho * fm], rtol=1e-12)
    np.testing.assert_allclose(forces.force[0], [fm, -fr, -ft], rtol=1e-15)
