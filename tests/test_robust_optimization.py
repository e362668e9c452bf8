"""Optimisation under uncertainty (issue 13): Monte Carlo spindles around the nominal one,
the robust pick, its probability of being near the best, the sensitivity table and the
steady-or-transient statement per recommendation."""

import json

import pytest
from click.testing import CliRunner

from twin.cli import main
from twin.model.case import load_case
from twin.studies.optimization import TILT_MODES, optimize, resonance_speeds

# Thesis Table 6.3 cut on the Freeform 705G, in the periodic steady state, where St is a
# smooth function of the spindle (from rest it hangs on the phase of a ~12 s tilt transient).
TABLE_6_3 = {"process": {"feed_mm_per_min": None, "feed_um_per_rev": 20.0, "depth_um": 5.0,
                         "swing_radius_mm": 28.48, "step_um": 10.0, "nose_radius_mm": 0.619},
             "simulation": {"start": "steady"}}
RANGE = (4250.0, 4450.0, 25.0)  # around the 17th-order tilt resonance (4343 rpm)


def _optimize(rel_std: float, samples: int):
    case = load_case("uprm", {**TABLE_6_3, "uncertainty": {"tilt_stiffness_N_m_per_rad_rel_std": rel_std,
                                                           "samples": samples, "seed": 3}})
    return case, optimize(case, *RANGE, confirm_with_twin=False)


def test_a_tilt_stiffness_uncertainty_straddling_a_resonance_keeps_the_robust_pick_off_it():
    """kθ ± 1.5 % moves the 17th-order resonance (4343 rpm) by ±33 rpm (1σ): the share of
    sampled spindles resonant within a step peaks beside it (over 0.5) and falls below 1 in
    20 only 100 rpm away; the robust pick is the least expected St among the speeds below
    1 in 20, and never one above. (Back to back in steady state St is the cusp at every
    speed to 1e-4 nm, so the nominal pick is no more than a tie-break: the robust one must
    not follow it into a band.)"""
    case, found = _optimize(0.015, 8)
    spread = found.result["uncertainty"]
    robust = spread["robust_recommended_rpm"][0]
    at = {p["speed_rpm"]: p for p in spread["per_speed"]}
    resonance = resonance_speeds(case, 4250, 4450, TILT_MODES)[0]["speed_rpm"]
    near = min(at, key=lambda rpm: abs(rpm - resonance))
    assert at[near]["P_resonance"] > 0.5
    safe = [p for p in spread["per_speed"] if p["P_resonance"] < 0.05]
    assert safe and all(abs(p["speed_rpm"] - resonance) > 90 for p in safe)
    assert robust["P_resonance"] < 0.05
    assert robust["St_expected_nm"] == min(p["St_expected_nm"] for p in safe)
    assert all(0.0 <= p["P_within_5pct_of_best"] <= 1.0 and p["St_worst_nm"] >= p["St_expected_nm"]
               for p in spread["per_speed"])
    row = spread["sensitivity"][0]
    assert row["parameter"] == "tilt_stiffness_N_m_per_rad"
    assert row["plus_1sigma"]["value"] == pytest.approx(case.spindle.k_tilt * 1.0151131, rel=1e-6)  # e^0.015


def test_a_small_uncertainty_leaves_the_nominal_recommendation():
    """kθ known to 1e-5 (what the surface route measures: the tilt frequency to 0.004 Hz):
    no sample resonates off the nominal bands, every sample's St is the nominal one to
    3e-5 (in steady state St varies at most like the compliance, and 3σ is 3e-5), and
    the robust pick is the nominal one."""
    _, found = _optimize(1e-5, 3)
    spread = found.result["uncertainty"]
    nominal_st = {r["speed_rpm"]: r["St_nm"] for r in found.rows}
    for p in spread["per_speed"]:
        assert p["St_expected_nm"] == pytest.approx(nominal_st[p["speed_rpm"]], rel=3e-5)
    assert spread["robust_recommended_rpm"][0]["speed_rpm"] == found.result["recommended_rpm"][0]["speed_rpm"]


def test_each_recommendation_says_whether_it_comes_from_the_transient_and_how_long_that_lasts(tmp_path):
    """From steady state the source is the steady state; the tilt mode's decay to 1 % takes
    ln 100 / (ξ·ω): with ξ = 5e-5 at ≈1231 Hz, ≈11.9 s. `optimize --calibration` takes a
    calibration.json's uncertainties and refuses a file that is not one."""
    import math

    from twin.studies.optimization import exact_mode_frequencies_Hz

    case = load_case("uprm", TABLE_6_3)
    found = optimize(case, 4400.0, 4440.0, 20.0, confirm_with_twin=False)
    f = exact_mode_frequencies_Hz(case)["tilt_backward"]
    for pick in found.result["recommended_rpm"]:
        assert pick["source"] == "steady state"
        assert pick["transient_s"] == pytest.approx(math.log(100) / (5e-5 * 2 * math.pi * f), rel=2e-3)
    calibration = {"parameters": {"angular_damping_ratio": {"fitted": 5e-5, "standard_uncertainty": 1e-5,
                                                            "prior": 5e-5, "unit": "1"}},
                   "correlations": {"angular_damping_ratio": {"angular_damping_ratio": 1.0}}}
    (tmp_path / "calibration.json").write_text(json.dumps(calibration))
    (tmp_path / "bad.json").write_text("[1, 2]")
    common = ["optimize", "uprm", "--speed-range", "4400:4420", "--step", "20", "--no-twin",
              "--set", "uncertainty.samples=2", "--quiet"]
    bad = CliRunner().invoke(main, [*common, "--calibration", str(tmp_path / "bad.json"), "--out", str(tmp_path / "b")])
    assert bad.exit_code == 2 and "calibration.json" in bad.output and not (tmp_path / "b").exists()
    good = CliRunner().invoke(main, [*common, "--calibration", str(tmp_path / "calibration.json"),
                                     "--out", str(tmp_path / "o")])
    assert good.exit_code == 0, good.output
    spread = json.loads((tmp_path / "o" / "optimize.json").read_text())["uncertainty"]
    assert spread["parameters"] == {"angular_damping_ratio": {"centre": 5e-5, "sigma_log": pytest.approx(0.2)}}
    assert spread["samples"] == 2 and spread["robust_recommended_rpm"]
    assert "recommended" not in good.output  # --quiet: no closing message
