"""Resonances found, not sampled (issue 26, part 4): sweep and optimize --refine place points
at the tilt whirls' crossings with the pulse train's orders, resolved to each band's width,
and every recommendation says how far it sits from the nearest crossing."""

import json

import numpy as np
import pytest
from click.testing import CliRunner

from twin.cli import main
from twin.model.case import load_case
from twin.studies.optimization import crossing_points, exact_mode_frequencies_Hz, nearest_crossing, whirl_crossings
from twin.studies.prediction import predict


def test_the_crossings_are_where_a_whirl_meets_an_order_of_the_srf():
    """uprm-t63, 4080–4120 rpm: the backward and forward tilt whirls meet 18·SRF at 4101.94
    and 4105.73 rpm, where each whirl's own frequency (at that speed) is 18·n/60 within
    1e-6 Hz; the refined points hold each crossing and ±8 half-widths ξ·n_c (0.2 rpm)."""
    case = load_case("uprm-t63")
    found = whirl_crossings(case, 4080.0, 4120.0)
    assert [(c["mode"], c["order"]) for c in found] == [("tilt_backward", 18), ("tilt_forward", 18)]
    points = crossing_points(case, 4080.0, 4120.0)
    for c in found:
        at = exact_mode_frequencies_Hz(case.with_(process__speed_rpm=c["speed_rpm"]))[c["mode"]]
        assert at == pytest.approx(18 * c["speed_rpm"] / 60, abs=1e-6)
        half = c["damping_ratio"] * c["speed_rpm"]
        assert half == pytest.approx(0.205, abs=0.001)
        assert min(abs(p - c["speed_rpm"]) for p in points) <= 0.005
        assert min(points) <= c["speed_rpm"] - 7.9 * half and max(points) >= c["speed_rpm"] + 7.9 * half


def test_the_refined_points_find_the_resonance_a_20_rpm_grid_misses():
    """uprm (back to back) from its steady state: on the 20 rpm grid 4080–4120 the normal
    offset at the patch stays below 20 nm (15.0 at 4100, 2 rpm from a crossing); at the
    refined points the forced tilt response at the crossings reaches over 100 nm (133)."""
    case = load_case("uprm", {"simulation": {"start": "steady"}, "process": {"depth_um": 5.0}})

    def offset(rpm):
        return abs(predict(case, "exact", speed_rpm=rpm).normal_at_patch_nm["mean"])

    grid = max(offset(rpm) for rpm in (4080.0, 4100.0, 4120.0))
    refined = max(offset(rpm) for rpm in crossing_points(case, 4080.0, 4120.0))
    assert grid < 20.0
    assert refined > 100.0


def test_a_recommendation_says_how_far_k_tilt_must_move_to_put_a_crossing_on_it():
    """nearest_crossing(4110 rpm) on uprm-t63: the forward whirl's 18× crossing, 4.27 rpm
    below; a spindle whose kθ differs by the stated relative change has that crossing at
    4110 rpm within 0.05 rpm (n_c ∝ √kθ). With an [uncertainty] σ of kθ it is also said in σ."""
    case = load_case("uprm-t63", {"uncertainty": {"tilt_stiffness_N_m_per_rad_rel_std": 0.01}})
    from twin.studies.optimization import Spread

    near = nearest_crossing(case, 4110.0, Spread.of(case))
    assert (near["mode"], near["order"]) == ("tilt_forward", 18)
    assert near["distance_rpm"] == pytest.approx(4.27, abs=0.01)
    moved = case.with_(spindle__tilt_stiffness_N_m_per_rad=case.spindle.k_tilt * (1 + near["k_tilt_change_to_reach_rel"]))
    (crossing,) = [c for c in whirl_crossings(moved, 4100.0, 4120.0) if c["mode"] == "tilt_forward"]
    assert crossing["speed_rpm"] == pytest.approx(4110.0, abs=0.05)
    assert near["k_tilt_change_to_reach_sigma"] == pytest.approx(near["k_tilt_change_to_reach_rel"] / 0.01)


def test_optimize_refine_sweeps_the_bands_and_states_the_nearest_crossing(tmp_path):
    out = tmp_path / "opt"
    result = CliRunner().invoke(main, ["optimize", "uprm", "--speed-range", "4100:4104", "--step", "2",
                                       "--refine", "--no-twin", "--quiet", "--out", str(out)])
    assert result.exit_code == 0, result.output
    found = json.loads((out / "optimize.json").read_text())
    speeds = [json.loads(line)["speed_rpm"] for line in (out / "sweep.jsonl").read_text().splitlines()]
    assert found["refined_at_crossings"] and len(speeds) == 3 + len(crossing_points(load_case("uprm"), 4100, 4104))
    best = found["recommended_rpm"][0]
    assert best["nearest_crossing"]["distance_rpm"] == pytest.approx(
        best["speed_rpm"] - best["nearest_crossing"]["speed_rpm"])
    assert np.isfinite(best["nearest_crossing"]["k_tilt_change_to_reach_rel"])
