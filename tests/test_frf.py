"""Tool-point frequency response: the twin's identified FRF against the analytic one, and
both against closed forms (static compliance, resonance at the damped frequencies)."""

import math
from pathlib import Path

import numpy as np
import pytest

from twin.engines.exact import exact_rotor, rotor_modes
from twin.model.case import load_case
from twin.studies.frequency_response import exact_frf, frf, site, site_row

ASYMMETRIC = Path(__file__).parent.parent / "docs" / "examples" / "asymmetric.toml"


@pytest.mark.parametrize("name, speed_rpm", [("updt", 0.0), ("updt", 5000.0), (str(ASYMMETRIC), 5000.0)])
def test_twin_frf_matches_the_analytic_frf_within_3e_4_and_0_04_degree(name, speed_rpm):
    case = load_case(name)
    result = frf(case, [speed_rpm], "axis:60", "x")
    curve = result.curves[0]
    f = curve["frequency_Hz"]
    modes = rotor_modes(exact_rotor(case, speed_rpm)).values()
    inside = np.zeros(len(f), bool)
    for mode in modes:
        inside |= (f >= 0.2 * mode.frequency_Hz) & (f <= 2 * mode.frequency_Hz)
    ratio = curve["twin"][inside] / curve["exact"][inside]
    assert inside.sum() > 1000
    # measured: 3.4e-5 in magnitude and 3.7e-3° in phase at worst (updt at rest); 10x that
    assert np.abs(np.abs(ratio) - 1).max() < 3e-4
    assert np.degrees(np.abs(np.angle(ratio))).max() < 0.04


def test_static_compliance_is_the_bearing_flexibility():
    case = load_case("updt")
    k, k1 = 20e6, 25e6
    k_tilt = 2 * k * (0.05**2 + 0.05**2) + k1 * 0.025**2
    axis = site_row(*site(case, "axis:0", "x"))
    assert exact_frf(case, 3000.0, axis, np.zeros(1))[0] == pytest.approx(1 / k, rel=1e-12)
    # The tool tip on the face: axial 1/k1 plus the tilt through the tool radius d1 = 3 mm.
    tool = site_row(*site(case))
    assert exact_frf(case, 3000.0, tool, np.zeros(1))[0] == pytest.approx(1 / k1 + 0.003**2 / k_tilt, rel=1e-12)
    twin = frf(case, [3000.0], "axis:0", "x").curves[0]
    low = twin["frequency_Hz"] < 0.25 * 1006
    # Below 1/4 of resonance the compliance is the static one within (f/f_n)² ≈ 6 %.
    assert np.abs(twin["twin"][low] * k - 1).max() < 0.07


def test_resonance_peaks_sit_at_the_damped_frequencies_and_split_with_speed():
    case = load_case("updt")
    # Each mode where the others add least: radial at the CoM along x, axial along z, the
    # lightly damped tilt whirls 60 mm out (their peaks stand far above any background).
    rows = {"radial_x": site_row(*site(case, "axis:0", "x")), "radial_y": site_row(*site(case, "axis:0", "y")),
            "axial": site_row(*site(case, "axis:0", "z"))}
    peaks = {}
    for speed in (0.0, 5000.0):
        for name, mode in rotor_modes(exact_rotor(case, speed)).items():
            row = rows.get(name, site_row(*site(case, "axis:60", "x")))
            fd, zeta = mode.frequency_Hz, mode.damping_ratio
            # A lone mode's |H| peaks at f_n·√(1 − 2ζ²), within ζ²·f of f_d = f_n·√(1 − ζ²);
            # the other whirl's tail (3 Hz off a 0.1 Hz-wide tilt peak) may move it by a few
            # % of the half-power half-width ζ·f, more would mean a wrong frequency.
            f = fd * (1 + zeta * np.linspace(-3, 3, 6001))
            peak = f[np.argmax(np.abs(exact_frf(case, speed, row, f)))]
            assert abs(peak - fd) <= zeta**2 * fd + 0.05 * zeta * fd, (speed, name)
            peaks[speed, name] = peak
    split = peaks[5000.0, "tilt_forward"] - peaks[5000.0, "tilt_backward"]
    omega = 2 * math.pi * 5000 / 60
    # ω_f − ω_b = J_pΩ/J_t (undamped), up to each peak's shift by the other's tail.
    assert split == pytest.approx(0.05e-3 * omega / 1.4e-3 / (2 * math.pi), abs=2 * 0.05 * 5e-5 * 1976)
    assert peaks[0.0, "tilt_forward"] == pytest.approx(peaks[0.0, "tilt_backward"], abs=1e-6)
