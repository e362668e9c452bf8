"""The surface route of calibration (issue 25, part 2): raster patches cut by the twin with
a hidden spindle, read back through their scallop bottoms. The speeds' agreement, not a
window around the prior, fixes each alias order; the aliases' uncertainties cover the truth;
where two speeds cannot decide, the answer says so and names a third speed that does."""

import numpy as np
import pytest

from surface.generate import heightmap, patch_case
from twin.core.errors import CaseError
from twin.engines.exact import classify_modes, exact_rotor
from twin.engines.registry import engine
from twin.model.case import load_case
from twin.model.sections import Patch
from twin.studies.calibration import calibrate
from twin.studies.identification import identify_surface, unalias
from twin.studies.optimization import exact_mode_frequencies_Hz

PRIOR = load_case("uprm")
SEEDS = 80
PATCH = Patch(name="feed", feed_mm=0.6, cross_mm=0.02)


def hidden_spindle(tilt_scale: float, speed_rpm: float = 4150.0):
    return load_case("uprm", {"spindle": {"tilt_stiffness_N_m_per_rad": tilt_scale * PRIOR.spindle.k_tilt},
                              "process": {"depth_um": 1.0, "step_um": 50.0, "speed_rpm": speed_rpm},
                              "simulation": {"dt_s": 2e-5}})


def cut(case, speed_rpm: float):
    at = patch_case(case.with_(process__speed_rpm=speed_rpm), PATCH)
    return heightmap(at, engine("exact")(at), PATCH)


def prior_modes(rpm):
    return {m: f for m, (f, _) in classify_modes(exact_rotor(PRIOR, rpm)).items()}


def tilt(result: dict, name: str) -> dict:
    return result["parameters"][name]


def test_alias_uncertainties_cover_the_true_tilt_aliases_over_seeded_cuts():
    """80 seeded cuts (kθ 0.85–1.15 of the preset's, 3900–4700 rpm): each true tilt alias
    that stands clear of 0 and SRF/2 by 2/T is found, and its frequency and its decay rate
    (ζω, which aliasing keeps) lie within ±1.96σ of the identified ones in 90–99 % of cases
    (frequency 92.8 %, decay 93.3 % of 209 over 160 seeds; the fit's white-noise σ alone
    covers 90.0 % of the frequencies)."""
    frequency, decay, missing = [], [], 0
    for seed in range(SEEDS):
        rng = np.random.default_rng(seed)
        scale, speed = rng.uniform(0.85, 1.15), rng.uniform(3900, 4700)
        case = hidden_spindle(scale, speed)
        found = identify_surface(cut(case, speed), case.process.feed_per_rev, speed)
        srf, band = speed / 60, 2 * (speed / 60) / found["contacts"]
        aliases = [a for a in found["aliases"] if a["resolved"]]
        modes = classify_modes(exact_rotor(case))
        for mode in ("tilt_forward", "tilt_backward"):
            f, zeta = modes[mode]
            true = abs(f - round(f / srf) * srf)
            if min(true, srf / 2 - true) < 2 * band:
                continue  # a design the user can see coming: the alias sits at its mirror image
            near = [a for a in aliases if abs(a["frequency_Hz"] - true) < band]
            if not near:
                missing += 1
                continue
            a = min(near, key=lambda a: abs(a["frequency_Hz"] - true))
            frequency.append(abs(a["frequency_Hz"] - true) <= 1.96 * a["frequency_std_Hz"])
            decay.append(abs(a["decay_rate_per_s"] - zeta * 2 * np.pi * f) <= 1.96 * a["decay_rate_std_per_s"])
    assert len(frequency) >= 100 and missing <= 0.05 * (len(frequency) + missing)
    assert 0.90 <= np.mean(frequency) <= 0.99, np.mean(frequency)
    assert 0.90 <= np.mean(decay) <= 0.99, np.mean(decay)


def test_a_prior_11_percent_stiff_in_tilt_is_calibrated_from_two_speeds():
    """The issue's case: the hidden kθ is 11 % below the preset's (its tilt 5.7 % below, one
    alias step at 4150 and 4550 rpm), which a 5 % window refused. Each whirl's alias order
    is the only one the speeds agree on: kθ comes back within 0.05 % and 3σ, J_p (from the
    whirl split) within 10 % and 3σ."""
    case = hidden_spindle(0.89)
    speeds = (4150.0, 4550.0)
    result = calibrate(PRIOR, [], [cut(case, s) for s in speeds], speeds).result
    assert not result["ambiguous_vibrations"]
    for name, rel in (("tilt_stiffness_N_m_per_rad", 5e-4), ("polar_inertia_g_m2", 0.1)):
        fitted, truth = tilt(result, name), case.spindle.value(name)
        assert fitted["fitted"] == pytest.approx(truth, rel=rel)
        assert abs(fitted["fitted"] - truth) < 3 * fitted["standard_uncertainty"]


def test_an_alias_order_two_speeds_agree_on_twice_is_reported_and_not_fitted():
    """kθ 7 % below the preset's at 4150 and 4550 rpm: the backward whirl's alias agrees
    across the speeds at the true 1186.7 Hz and at a false 633.3 Hz. It is reported
    ambiguous with both candidates and a third speed, and left out; the forward whirl alone
    (either of the pair to a surface, which shows no whirl direction) fixes kθ within 0.2 %
    and 3σ, but not J_p."""
    case = hidden_spindle(0.93)
    speeds = (4150.0, 4550.0)
    result = calibrate(PRIOR, [], [cut(case, s) for s in speeds], speeds).result
    (ambiguous,) = result["ambiguous_vibrations"]
    true_backward = exact_mode_frequencies_Hz(case)["tilt_backward"]
    assert min(abs(c - true_backward) for c in ambiguous["candidates_Hz"]) < 0.05
    assert len(ambiguous["candidates_Hz"]) == 2 and "third speed" in ambiguous["note"]
    fitted = tilt(result, "tilt_stiffness_N_m_per_rad")
    assert fitted["fitted"] == pytest.approx(case.spindle.k_tilt, rel=2e-3)
    assert abs(fitted["fitted"] - case.spindle.k_tilt) < 3 * fitted["standard_uncertainty"]
    assert "polar_inertia_g_m2" in result["not_determined"]


def test_where_two_speeds_cannot_fix_the_alias_order_the_third_speed_named_does():
    """kθ 15 % above the preset's at 4150 and 4550 rpm: each tilt alias agrees at three
    frequencies, so calibrate refuses (a CaseError) and names a third speed; a surface
    cut there resolves a whirl and gives kθ within 0.2 % and 3σ."""
    case = hidden_spindle(1.15)
    speeds = [4150.0, 4550.0]
    surfaces = [cut(case, s) for s in speeds]
    with pytest.raises(CaseError, match="ambiguous") as refused:
        calibrate(PRIOR, [], surfaces, speeds)
    third = float(refused.value.args[0].split("(at ")[1].split(" rpm")[0])
    assert third not in speeds and 0.9 * min(speeds) <= third <= 1.1 * max(speeds)
    result = calibrate(PRIOR, [], surfaces + [cut(case, third)], speeds + [third]).result
    fitted = tilt(result, "tilt_stiffness_N_m_per_rad")
    assert fitted["fitted"] == pytest.approx(case.spindle.k_tilt, rel=2e-3)
    assert abs(fitted["fitted"] - case.spindle.k_tilt) < 3 * fitted["standard_uncertainty"]


def test_the_prior_range_never_changes_a_resolved_frequency():
    """The candidates come from ±PLAUSIBLE around the prior's modes; from 10 % to 30 % that
    range may turn a two-speed answer ambiguous (more candidates agree by chance), but a
    vibration it resolves is the same vibration at every range."""
    case = hidden_spindle(1.06)
    speeds = (4300.0, 4700.0)
    aliases = [identify_surface(cut(case, s), case.with_(process__speed_rpm=s).process.feed_per_rev, s)
               for s in speeds]
    truth = sorted(exact_mode_frequencies_Hz(case.with_(process__speed_rpm=4300.0))[m]
                   for m in ("tilt_forward", "tilt_backward"))
    for window in (0.1, 0.15, 0.2, 0.25, 0.3):
        resolved = sorted(v["at_speeds"][0]["frequency_Hz"] for v in unalias(aliases, prior_modes, window)
                          if v["resolved"])
        assert all(min(abs(f - t) for t in truth) < 0.1 for f in resolved), (window, resolved)
        if window <= 0.2:
            assert len(resolved) == 2
