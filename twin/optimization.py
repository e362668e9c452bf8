"""Pick the spindle speed: a fine sweep's lowest predicted St, the resonances to avoid,
the half-period rule (Eq. 5-24), the twin's confirmation and the generic strategies."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from twin.analytic.exact import MODES, classify_modes, exact_rotor
from twin.case import Case, load_case_like
from twin.errors import CaseError
from twin.figures import figure_png, plt
from twin.io import json_bytes
from twin.prediction import predict
from twin.process import owner
from twin.results import Result, rows_dataframe
from twin.sweeps import run_sweep
from twin.units import Hz_to_rpm, rpm_to_Hz

RECOMMENDED = 3
TILT_MODES = ("tilt_forward", "tilt_backward")


def exact_mode_frequencies_Hz(case: Case) -> dict[str, float]:
    """The exact model's damped natural/whirl frequency per mode at the case speed."""
    return {mode: f for mode, (f, _) in classify_modes(exact_rotor(case)).items()}


def resonance_speeds(case: Case, lo: float, hi: float, modes: tuple[str, ...] = MODES) -> list[dict]:
    """Speeds in [lo, hi] where a mode frequency is a whole multiple of the SRF."""
    found = []
    for mode, f in exact_mode_frequencies_Hz(case).items():
        if mode not in modes:
            continue
        for n in range(max(1, math.ceil(Hz_to_rpm(f) / hi)), math.floor(Hz_to_rpm(f) / lo) + 1):
            found.append({"mode": mode, "order": n, "speed_rpm": Hz_to_rpm(f) / n})
    return sorted(found, key=lambda r: r["speed_rpm"])


def half_period_speeds(case: Case, lo: float, hi: float, mode: str = "tilt_forward") -> list[float]:
    """Eq. 5-24: T = (n + ½)·T_mode, the speeds where each pulse meets the mode in anti-phase."""
    f = exact_mode_frequencies_Hz(case)[mode]
    rpm = Hz_to_rpm(f)
    return [rpm / (n + 0.5) for n in range(max(0, math.ceil(rpm / hi - 0.5)), math.floor(rpm / lo - 0.5) + 1)]


def local_minima(values: np.ndarray) -> list[int]:
    inner = [i for i in range(1, len(values) - 1) if values[i] <= values[i - 1] and values[i] <= values[i + 1]]
    edges = [i for i in (0, len(values) - 1) if len(values) > 1 and
             values[i] <= values[1 if i == 0 else -2]]
    return sorted(set(inner + edges))


def local_maxima(values: np.ndarray) -> list[int]:
    return local_minima(-np.asarray(values))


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


@dataclass(frozen=True, eq=False)
class OptimizeResult(Result):
    """The recommendation (optimize.json) and the sweep rows it was read from."""

    FILE = "optimize.json"
    case_name: str
    result: dict
    rows: list[dict]

    def to_dict(self) -> dict:
        return {**self.result, "case": self.case_name, "rows": self.rows}

    @classmethod
    def from_dict(cls, data: dict) -> "OptimizeResult":
        data = dict(data)
        return cls(data.pop("case"), {k: v for k, v in data.items() if k != "rows"}, data["rows"])

    def to_dataframe(self):
        return rows_dataframe(self.rows)

    @property
    def recommended_rpm(self) -> list[float]:
        return [r["speed_rpm"] for r in self.result["recommended_rpm"]]

    def plot(self):
        """The objective St against speed, the recommended speeds and the bands to avoid."""
        fig, ax = plt.subplots(figsize=(10, 4.5))
        speeds = [r["speed_rpm"] for r in self.rows]
        ax.plot(speeds, [r[OBJECTIVE] for r in self.rows], "o-", ms=3, color="#1f5fa8", label="predicted St")
        for k, band in enumerate(self.result["avoid_rpm"]):
            ax.axvspan(band["low_rpm"], band["high_rpm"], color="#d35400", alpha=0.18,
                       label="avoid (tilt resonance)" if k == 0 else None)
        for k, pick in enumerate(self.result["recommended_rpm"]):
            ax.axvline(pick["speed_rpm"], color="#2e8b57", lw=1.6 if k == 0 else 0.9, ls="-" if k == 0 else "--",
                       label="recommended" if k == 0 else None)
        ax.set(xlabel="spindle speed (rpm)", ylabel="St (nm)",
               title=f"{self.case_name}: speed optimization ({self.result['engine']}, {self.result['start']})")
        ax.grid(alpha=0.3)
        ax.legend(loc="best", fontsize=8)
        return fig

    def files(self) -> dict[str, bytes]:
        return {self.FILE: json_bytes(self.to_dict()), "optimize.png": figure_png(self.plot())}

    def headline(self):
        best = self.result["recommended_rpm"][0]
        return [("case", self.case_name), ("recommended (rpm)", best["speed_rpm"]), ("St there (nm)", best["St_nm"]),
                ("bands to avoid", len(self.result["avoid_rpm"]))]


def optimize(case: Case, lo: float, hi: float, step: float, engine: str = "exact", out_dir: Path | None = None,
             workers: int = 1, client=None, confirm_with_twin: bool = True,
             on_row=None, fresh: bool = False) -> OptimizeResult:
    """The optimize study: a sweep of [lo, hi] by step at the case depth (rows kept in
    out_dir, a scratch folder if None), its best speeds outside the resonance bands."""
    if out_dir is None:
        import tempfile

        with tempfile.TemporaryDirectory() as scratch:
            return optimize(case, lo, hi, step, engine, Path(scratch), workers, client, confirm_with_twin, on_row, fresh)
    speeds = [float(v) for v in np.arange(lo, hi + step / 2, step)]
    swept, _ = run_sweep(case, speeds, [case.process.depth_um], engine, out_dir, workers, client, on_row,
                         fresh=fresh)
    failed = [r for r in swept if r.get("error")]
    rows = [r for r in swept if not r.get("error")]
    if not rows:
        raise CaseError(f"optimize: no speed in {lo:g}..{hi:g} rpm could be predicted; first reason: "
                        f"{failed[0]['error']}")
    st = np.array([r[OBJECTIVE] for r in rows])
    modes = exact_mode_frequencies_Hz(case)
    avoid = [{"mode": r["mode"], "order": r["order"], "low_rpm": r["speed_rpm"] - step,
              "high_rpm": r["speed_rpm"] + step}
             for r in resonance_speeds(case, lo, hi, TILT_MODES)]

    def avoided(i: int) -> bool:
        return any(band["low_rpm"] <= rows[i]["speed_rpm"] <= band["high_rpm"] for band in avoid)

    # A recommendation never sits in a band the same result says to avoid.
    order = sorted((i for i in local_minima(st) if not avoided(i)), key=lambda i: st[i])[:RECOMMENDED]
    if not order:
        order = sorted((i for i in range(len(rows)) if not avoided(i)), key=lambda i: st[i])[:1]
    if not order:
        raise CaseError(f"optimize: every speed in {lo:g}..{hi:g} rpm lies in a resonance band; "
                        "widen --speed-range")

    def described(i):
        srf = rpm_to_Hz(rows[i]["speed_rpm"])
        return {"speed_rpm": rows[i]["speed_rpm"], "St_nm": rows[i]["St_nm"], "Rt_nm": rows[i]["Rt_nm"],
                "Rz_nm": rows[i]["Rz_nm"], "mode_ratios": {m: f / srf for m, f in modes.items()}}

    best, worst = order[0], int(np.argmax(st))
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
    return OptimizeResult(case.name, result, rows)
