"""Pick the spindle speed: a fine sweep's lowest predicted Rt, the resonances to avoid,
the half-period rule (Eq. 5-24), the twin's confirmation and the generic strategies."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from twin.case import Case, load_case_like
from twin.errors import CaseError
from twin.process import owner
from twin.units import rpm_to_Hz
from twin.predict import predict
from twin.sweep import (half_period_speeds, local_minima, mode_frequencies_Hz, resonance_speeds,
                        run_sweep)

RECOMMENDED = 3
TILT_MODES = ("tilt_forward", "tilt_backward")


def strategy_cases(case: Case) -> dict[str, Case]:
    """The thesis's generic strategies (Ch. 5.2.2.5 / 5.3.2.4), each one change."""
    s, f = case.spindle, case.forces
    stiffer = {"radial_stiffness_N_per_um": s.radial_stiffness_N_per_um * 1.2,
               "axial_stiffness_N_per_um": s.axial_stiffness_N_per_um * 1.2}
    if s.tilt_stiffness_N_m_per_rad is not None:
        stiffer["tilt_stiffness_N_m_per_rad"] = s.tilt_stiffness_N_m_per_rad * 1.2
    weaker = {"main_N": f.main_N * 0.8, "thrust_N": f.thrust_N * 0.8, "feed_N": f.feed_N * 0.8}
    if f.model == "chip_area":
        weaker = {k: getattr(f, k) * 0.8 for k in ("specific_main_N_per_mm2", "specific_thrust_N_per_mm2",
                                                    "specific_feed_N_per_mm2") if getattr(f, k) is not None} or weaker
    variants = {"stiffness_plus_20pct": {"spindle": stiffer}, "balanced": {"spindle": {"unbalance_um": 0.0}}}
    if f.model != "recorded":  # a recorded force has no magnitude to scale
        variants["forces_minus_20pct"] = {"forces": weaker}
    variants.update(owner(case).extra_strategies())
    return {name: load_case_like(case, change, plan_patches=False) for name, change in variants.items()}


OBJECTIVE = "St_nm"  # the thesis's Rt of a surface: its highest peak over its deepest valley


def optimize(case: Case, lo: float, hi: float, step: float, engine: str, out_dir: Path,
             workers: int = 1, client=None, confirm_with_twin: bool = True,
             on_row=None, fresh: bool = False) -> tuple[dict, list[dict]]:
    speeds = [float(v) for v in np.arange(lo, hi + step / 2, step)]
    swept, _ = run_sweep(case, speeds, [case.process.depth_um], engine, out_dir, workers, client, on_row,
                         fresh=fresh)
    failed = [r for r in swept if r.get("error")]
    rows = [r for r in swept if not r.get("error")]
    if not rows:
        raise CaseError(f"optimize: no speed in {lo:g}..{hi:g} rpm could be predicted; first reason: "
                        f"{failed[0]['error']}")
    rt = np.array([r[OBJECTIVE] for r in rows])
    modes = mode_frequencies_Hz(case)
    avoid = [{"mode": r["mode"], "order": r["order"], "low_rpm": r["speed_rpm"] - step,
              "high_rpm": r["speed_rpm"] + step}
             for r in resonance_speeds(case, lo, hi, TILT_MODES)]

    def avoided(i: int) -> bool:
        return any(band["low_rpm"] <= rows[i]["speed_rpm"] <= band["high_rpm"] for band in avoid)

    # A recommendation never sits in a band the same result says to avoid.
    order = sorted((i for i in local_minima(rt) if not avoided(i)), key=lambda i: rt[i])[:RECOMMENDED]
    if not order:
        order = sorted((i for i in range(len(rows)) if not avoided(i)), key=lambda i: rt[i])[:1]
    if not order:
        raise CaseError(f"optimize: every speed in {lo:g}..{hi:g} rpm lies in a resonance band; "
                        "widen --speed-range")

    def described(i):
        srf = rpm_to_Hz(rows[i]["speed_rpm"])
        return {"speed_rpm": rows[i]["speed_rpm"], "St_nm": rows[i]["St_nm"], "Rt_nm": rows[i]["Rt_nm"],
                "Rz_nm": rows[i]["Rz_nm"], "mode_ratios": {m: f / srf for m, f in modes.items()}}

    best, worst = order[0], int(np.argmax(rt))
    result = {
        "engine": engine, "start": case.simulation.start, "depth_um": case.process.depth_um,
        "objective": OBJECTIVE,
        "speed_range_rpm": [lo, hi], "step_rpm": step,
        "recommended_rpm": [described(i) for i in order],
        "avoid_rpm": avoid,
        "half_period_rule_rpm": half_period_speeds(case, lo, hi),
        "mode_frequencies_Hz": modes,
        "worst": described(worst),
        "failed_rpm": [{"speed_rpm": r["speed_rpm"], "error": r["error"]} for r in failed],
    }
    if confirm_with_twin:
        result["twin_confirmation"] = [
            {"speed_rpm": rows[i]["speed_rpm"], f"engine_{OBJECTIVE}": rows[i][OBJECTIVE],
             f"twin_{OBJECTIVE}": predict(case, "twin", rows[i]["speed_rpm"]).roughness[OBJECTIVE]}
            for i in (best, worst)]
    best_speed, worst_speed = rows[best]["speed_rpm"], rows[worst]["speed_rpm"]
    result["strategies"] = {
        name: {"St_at_best_nm": predict(variant, engine, best_speed).roughness[OBJECTIVE],
               "St_at_worst_nm": predict(variant, engine, worst_speed).roughness[OBJECTIVE]}
        for name, variant in strategy_cases(case).items()}
    result["strategies"]["as_is"] = {"St_at_best_nm": rows[best][OBJECTIVE], "St_at_worst_nm": rows[worst][OBJECTIVE]}
    return result, rows
