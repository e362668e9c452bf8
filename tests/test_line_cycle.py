"""The raster line cycle (issue 26, SPEC §13): lines entered and left with partial chips,
the rotor decaying freely through the return stroke, and the periodic line-cycle steady
state every long job settles into."""

import math

import numpy as np
import pytest

from surface.raster import raster_cusp_height
from twin.core.errors import CaseError
from twin.engines.exact import simulate_exact
from twin.engines.thesis import simulate_thesis
from twin.model.case import load_case, load_case_like
from twin.model.forces import contact_windows
from twin.model.line_cycle import line_plan
from twin.studies.prediction import line_cycle_states, predict

# A short line and ten times the preset's tilt damping keep the long runs short: the
# claims are about the cycle's map, which neither changes in kind.
SHORT = {"spindle": {"angular_damping_ratio": 5e-4},
         "process": {"speed_rpm": 4000.0, "depth_um": 5.0,
                     "line_cycle": {"line_length_mm": 1.0, "step_over_s": 0.05}},
         "simulation": {"dt_s": 2.5e-5}}


def test_the_fixed_point_of_one_line_cycle_is_the_long_run_state_of_every_engine():
    """x* = (I − Φ)⁻¹g of the map over one line cycle (cut, partial chips, return) against
    the state after many cycles from rest, within 1e-9 relative: the pulse map's x* against
    40 of its cycles (83 s), and the exact and thesis engines' periodic state over the
    cycle's time steps against 4 cycles of their own runs (ξω = 3.9 /s: e^(−32))."""
    case = load_case("uprm", SHORT)
    for strategy in ("unidirectional", "zigzag"):  # zig-zag repeats every two lines
        lines = case.with_(process__line_cycle={**SHORT["process"]["line_cycle"], "strategy": strategy})
        plan = line_plan(lines)
        period = np.arange(plan.period)
        steady = line_cycle_states(lines.with_(simulation__start="steady"), "exact", period)
        rest = line_cycle_states(lines, "exact", 40 * plan.period + period)
        assert np.abs(rest - steady).max() <= 1e-9 * np.abs(steady).max()
    plan = line_plan(case)
    cycle_s = plan.cycle * 60 / case.process.speed_rpm
    for simulate in (simulate_exact, simulate_thesis):
        long_run = simulate(case.with_(simulation__duration_s=5 * cycle_s))
        settled = simulate(case.with_(simulation__duration_s=cycle_s, simulation__start="steady"))
        last = long_run.dofs[round(4 * cycle_s / case.dt):][:len(settled.t_s)]
        assert np.abs(last - settled.dofs[:len(last)]).max() <= 1e-9 * np.abs(settled.dofs).max()


def test_a_return_stroke_much_longer_than_the_tilt_decay_starts_every_line_from_rest():
    """100 s out of the cut between lines, 39 tilt time constants 1/(ξω) = 2.6 s: the
    steady line cycle's first line equals a first line cut from rest, within 1e-12 of its
    peak; with the 0.85 s default return it does not (the tilt ring-down carries over)."""
    long_return = {"process": {"line_cycle": {"step_over_s": 100.0}}}
    case = load_case("uprm-t63", long_return)
    first_line = np.arange(line_plan(case).contacts)
    rest = line_cycle_states(case, "exact", first_line)
    steady = line_cycle_states(case.with_(simulation__start="steady"), "exact", first_line)
    assert np.abs(steady - rest).max() <= 1e-12 * np.abs(rest).max()
    default = load_case("uprm-t63")
    carried = line_cycle_states(default.with_(simulation__start="steady"), "exact", first_line)
    assert np.abs(carried - line_cycle_states(default, "exact", first_line)).max() > 1e-3 * np.abs(rest).max()


def test_partial_chips_are_the_time_the_tip_spends_over_the_workpiece():
    """Every contact window of a line against the tip's position sampled along its arc
    (s_k + d1·sin(θ − π), 20 001 angles per contact): the windows are the stretches over
    0 ≤ s ≤ L within a sample, full chips last τ, and the line has exactly the contacts
    whose chords reach the workpiece; no pulse during the return. A zig-zag's second line,
    entering from the far edge, has the windows of a down-cut line."""
    zigzag = load_case("uprm", {**SHORT, "process": {**SHORT["process"], "line_cycle": {
        **SHORT["process"]["line_cycle"], "strategy": "zigzag"}}})
    back = contact_windows(zigzag, 2 * line_plan(zigzag).cycle * 60 / zigzag.process.speed_rpm)
    for direction, line in (("up", 0), ("down", 0), ("down", 1)):
        case = load_case("uprm", {**SHORT, "process": {**SHORT["process"], "direction": direction}})
        p, plan = case.process, line_plan(case)
        if line:  # a zig-zag's return line: up-cut lines come back down-cut
            plan = line_plan(zigzag)
            windows = back[plan.contacts:] - plan.cycle * 2 * math.pi / case.omega
        else:
            windows = contact_windows(case, plan.cycle * 60 / p.speed_rpm)
        assert len(windows) == plan.contacts  # the return stroke carries none
        w, omega, half = p.contact_half_angle, case.omega, p.swing_radius * math.sin(p.contact_half_angle)
        theta = np.linspace(-w, w, 20001)
        sign = 1.0 if direction == "up" else -1.0
        reach = 0
        for k in range(plan.contacts + 3):
            s = plan.first_bottom + k * p.feed_per_rev
            tip = s + sign * p.swing_radius * np.sin(theta)
            over = theta[(tip >= 0) & (tip <= p.line_cycle.line_length)]
            if len(over) == 0:
                continue
            reach += 1
            start, end = windows[k] - (math.pi + 2 * math.pi * k) / omega
            step = 2 * w / 20000 / omega
            assert start == pytest.approx(over[0] / omega, abs=step)
            assert end == pytest.approx(over[-1] / omega, abs=step)
            if half <= s <= p.line_cycle.line_length - half:
                assert end - start == pytest.approx(p.contact_time, rel=1e-9)
        assert reach == plan.contacts


def test_the_table_6_3_preset_cuts_the_geometric_cusp_off_resonance_and_more_at_a_whirl_crossing():
    """uprm-t63 (d1 28.48 mm, 20 µm/rev, R 0.619 mm, 10 µm step): at 4000 rpm, away from
    every whirl crossing, St of its centre patch is Eq. 5-17's cusp (21.95 nm) within 0.1 nm;
    at 4101 rpm, beside the backward tilt whirl's crossing (18·SRF = 1230.6 Hz at 4101.8 rpm),
    each line's restarted transient, decayed for half a line (3.6 s, e^(−ξωt) = 0.25), still
    adds over 0.5 nm there. The patch is cut 4.6 min into the job: its St is the periodic
    line cycle's."""
    case = load_case("uprm-t63")
    p = case.process
    cusp = raster_cusp_height(p.swing_radius, p.feed_per_rev, p.nose_radius, p.step, False) * 1e9
    assert cusp == pytest.approx(21.95, abs=0.01)
    assert predict(case, "exact", speed_rpm=4000.0).roughness["St_nm"] == pytest.approx(cusp, abs=0.1)
    found = predict(case, "exact", speed_rpm=4101.0)
    assert found.patch == "centre" and found.patch_time_s > 270
    assert found.roughness["St_nm"] > cusp + 0.5
    assert found.roughness["St_nm"] == pytest.approx(found.steady_St_nm, abs=1e-9)


def test_a_line_cycle_is_refused_where_it_is_not_modelled():
    with pytest.raises(CaseError, match="line_cycle"):
        load_case("uprm-t63", {"process": {"strategy": "vertical"}})
    with pytest.raises(CaseError, match="line_length_mm"):
        predict(load_case("uprm-t63", {"process": {"line_cycle": {"line_length_mm": 0.05}}}), "exact")


def test_the_spread_of_st_over_speed_comes_from_each_lines_entry():
    """uprm-t63 at 4080, 4100 and 4120 rpm (4100 is 2 rpm from the 18× backward crossing).
    Its centre patch, 20 lines into the cut, is the periodic line cycle's (as cut = steady
    to 1e-9 nm) and lies mid-line (= the mid-line variant). At a line's start the patch
    carries the entry's restarted tilt transient, 1 nm above the cusp at 4100 rpm; half a
    line later (3.6 s, the envelope e^(−ξωt) down to 0.25) within 0.3 nm of it, and St
    spreads over the speeds less there. On a 0.3 mm part a patch at the first line's start
    is cut 12.6 s into the job and still carries the start-of-cut transient: as cut and
    steady differ (by 0.05 nm at 4100 rpm), and the sweep's rows hold both."""
    from twin.studies.optimization import line_sources

    case = load_case("uprm-t63")
    p = case.process
    cusp = raster_cusp_height(p.swing_radius, p.feed_per_rev, p.nose_radius, p.step, False) * 1e9
    swept = [predict(case, "exact", speed_rpm=rpm).row() for rpm in (4080.0, 4100.0, 4120.0)]
    found = line_sources(case, "exact", swept)
    at = found["rows"][1]
    assert at["start_of_line_St_nm"] - cusp > 1.0
    assert 0 < at["mid_line_St_nm"] - cusp < 0.3
    assert found["start_of_cut_max_nm"] < 1e-9
    assert at["as_cut_St_nm"] == pytest.approx(at["mid_line_St_nm"], abs=1e-9)
    assert found["spread_nm"]["mid_line"] < found["spread_nm"]["start_of_line"]
    short = load_case_like(case, {"process": {"line_cycle": {"line_length_mm": 0.3}},
                                  "surface": {"patches": [{"name": "edge", "feed_mm": 0.1, "cross_mm": 0.03}]}})
    row = predict(short, "exact", speed_rpm=4100.0).row()
    assert 0.02 < row["St_nm"] - row["steady_St_nm"] < 0.2


def test_a_patch_moved_along_the_cut_sees_the_start_of_cut_transient_decay_at_xi_omega():
    """uprm back to back from rest, the patch moved 0–1 mm along the lines (its centre cut
    12–24 s into the job): the range of the normal offset at its contacts, which is what St
    adds to the cusp, decays at the tilt whirls' ξω = 0.387 /s. Fitted over the eleven
    patches it is within 15 % (3.5 % at 4300 rpm, 2.4 % at 4620 rpm; each patch's range
    also carries the beat of the two tilt whirls, 1.15 Hz apart, at its own phase)."""
    from twin.engines.exact import classify_modes, exact_rotor
    from twin.model.case import load_case_like

    leads = [round(0.1 * i, 1) for i in range(11)]
    for rpm in (4300.0, 4620.0):
        case = load_case_like(load_case("uprm"), {"process": {"speed_rpm": rpm, "depth_um": 5.0}, "surface": {
            "patches": [{"name": f"p{i}", "feed_mm": 0.1, "cross_mm": 0.03, "lead_in_mm": lead}
                        for i, lead in enumerate(leads)]}})
        f, zeta = classify_modes(exact_rotor(case))["tilt_forward"]
        times, ranges = [], []
        for i in range(len(leads)):
            found = predict(load_case_like(case, {"surface": {"evaluate_patch": f"p{i}"}}), "exact")
            times.append(found.patch_time_s)
            ranges.append(found.normal_at_patch_nm["max"] - found.normal_at_patch_nm["min"])
        rate = -np.polyfit(times, np.log(ranges), 1)[0]
        assert rate == pytest.approx(zeta * 2 * math.pi * f, rel=0.15)


def test_a_patch_moved_whole_lines_later_sees_a_single_whirls_transient_scaled_by_its_decay():
    """One tilt whirl (J_p 1e-6 g·m²: the gyroscopic split 5e-6 Hz, no beat), uprm back to
    back from rest, the speed placed so the whirl aliases to SRF/P (P contacts per line):
    moving the patch one line later shifts every contact by one alias period, so the
    start-of-cut transient at its contacts is the same pattern scaled by e^(−ξω·Δt). The
    range of the normal offset at the patch's contacts, patches 0–5 lines later (11.6–16.6
    s into the cut), decays at ξω = 0.3868 /s within 1e-3 (measured 3e-5); St's excess over
    the steady St of the same patch is that range plus 0.008–0.012 nm (the crest sits
    between contacts whose arcs reach in from neighbouring lines)."""
    from surface.raster import layout
    from twin.engines.exact import classify_modes, exact_rotor

    case = load_case("uprm", {"spindle": {"polar_inertia_g_m2": 1e-6}, "process": {
        "depth_um": 5.0, "feed_mm_per_min": None, "feed_um_per_rev": 15.0}, "surface": {
        "patches": [{"name": f"p{i}", "feed_mm": 0.1, "cross_mm": 0.03, "cross_lead_in_mm": 0.01 * i}
                    for i in range(6)]}})
    per_line = layout(case, case.surface.patches[0]).contacts_per_line
    f, zeta = classify_modes(exact_rotor(case))["tilt_forward"]
    for _ in range(3):  # the whirl moves 1e-8 Hz with the speed
        case = case.with_(process__speed_rpm=f / (17 + 1 / per_line) * 60)
        f, zeta = classify_modes(exact_rotor(case))["tilt_forward"]
    times, ranges, excess = [], [], []
    for patch in case.surface.patches:
        chosen = load_case_like(case, {"surface": {"evaluate_patch": patch.name}})
        found = predict(chosen, "exact")
        steady = predict(load_case_like(chosen, {"simulation": {"start": "steady"}}), "exact")
        times.append(found.patch_time_s)
        ranges.append(found.normal_at_patch_nm["max"] - found.normal_at_patch_nm["min"])
        excess.append(found.roughness["St_nm"] - steady.roughness["St_nm"])
    assert np.ptp(np.diff(times)) < 1e-9  # whole lines apart
    rate = -np.polyfit(times, np.log(ranges), 1)[0]
    assert rate == pytest.approx(zeta * 2 * math.pi * f, rel=1e-3)
    assert np.all((np.array(excess) > ranges) & (np.array(excess) < np.array(ranges) + 0.015))


def test_a_zigzag_puts_its_return_lines_where_their_own_entry_puts_them():
    """No vibration (forces off), uprm-t63 geometry. A return line's contact k bottoms out
    s_0 + k·f from the far edge, so against the first line its contacts sit (L − 2s_0) mod f
    along the feed. With L chosen to make that f/2, the zig-zag surface is the one a
    unidirectional cut with a half-feed shift between lines makes (Sa, St equal to 1e-12
    nm), whose St is the half-shift crest within 1e-3 nm; with it 0, the unshifted one,
    Eq. 5-17's cusp."""
    base = load_case("uprm-t63", {"forces": {"model": "none"}})
    p = base.process
    s0 = line_plan(base).first_bottom
    for phase, shift_um in ((0.5, p.feed_per_rev * 5e5), (0.0, 0.0)):
        length_mm = (2 * s0 + (500 + phase) * p.feed_per_rev) * 1e3
        zigzag = base.with_(process__line_cycle={"line_length_mm": length_mm, "strategy": "zigzag"})
        unidirectional = base.with_(process__shift_um=shift_um, process__line_cycle={"line_length_mm": length_mm})
        found, expected = predict(zigzag, "exact").roughness, predict(unidirectional, "exact").roughness
        for key in ("Sa_nm", "St_nm"):
            assert found[key] == pytest.approx(expected[key], abs=1e-12)
        if phase:  # the half-shift crest (raster_cusp_height's derivation)
            assert found["St_nm"] == pytest.approx(raster_cusp_height(
                p.swing_radius, p.feed_per_rev, p.nose_radius, p.step, True) * 1e9, abs=1e-3)
    cusp = raster_cusp_height(p.swing_radius, p.feed_per_rev, p.nose_radius, p.step, False) * 1e9
    assert found["St_nm"] == pytest.approx(cusp, abs=0.01)
