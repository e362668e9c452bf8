"""Pick the spindle speed: a fine sweep's lowest predicted St, the resonances to avoid,
the half-period rule (Eq. 5-24), the twin's confirmation and the generic strategies.

Under uncertainty (a calibration's fitted parameters with their covariance, or the case's
[uncertainty] section) the spindle is a distribution: Monte Carlo samples of it (log-normal,
correlated as the calibration says) each give an St curve over the same speeds. Per speed:
expected, worst and spread of St, the probability that the speed is within 5 % of that
sample's best, and the probability that a sampled spindle has a tilt resonance within one
step of it (from 400 draws: it needs only the modes). The robust recommendation minimises the expected St outside the nominal bands
and outside every speed that one sample in 20 or more finds resonant. A sensitivity table
moves each uncertain parameter by ±1σ alone and says where the optimum goes and how much
St still depends on speed. Each recommendation also says whether its St comes from the
periodic steady state or from the start-of-cut transient (the prediction from rest
against the steady one at that speed), and how long that transient lasts: the least-
damped mode's decay to 1 %, ln 100/σ."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from twin.core.errors import CaseError
from twin.core.io import json_bytes
from twin.core.rendering import figure_bytes, figure_name, on_axes
from twin.core.results import Result, rows_dataframe
from twin.core.units import Hz_to_rpm, rpm_to_Hz
from twin.engines.exact import MODES, classify_modes, exact_rotor
from twin.model.case import Case, load_case_like
from twin.model.line_cycle import line_plan
from twin.model.process import owner
from twin.studies.prediction import evaluated_patch, predict
from twin.studies.sweeps import run_sweep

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


# A whirl crossing's band is resolved from its half-power half-width h = ξ·n_c (in rpm: with
# the whirl's phase slip δ = ω_w·T − 2πn per revolution, the contacts' response
# 1/|1 − e^{(−σ+iω_w)T}| falls to 1/√2 of its peak at δ = σT, which is Δn/n_c = σ/ω_w = ξ)
# out to 8 h each side, where the response is down to ~1/8.
BAND_STEPS = (-8.0, -4.0, -2.0, -1.0, -0.5, 0.0, 0.5, 1.0, 2.0, 4.0, 8.0)
FINEST_RPM = 0.01


def whirl_crossings(case: Case, lo: float, hi: float) -> list[dict]:
    """The tilt whirls' critical speeds in [lo, hi] (twin.studies.campbell_diagram: the whirl's own
    speed-dependent frequency equal to an order of the pulse train, refined by Brent's
    method), each with the whirl's damping ratio there."""
    from twin.studies.campbell_diagram import critical_speeds

    found = [c for c in critical_speeds(case, list(np.linspace(lo, hi, 11))) if c["mode"] in TILT_MODES]
    for c in found:
        c["damping_ratio"] = classify_modes(exact_rotor(case, c["speed_rpm"]))[c["mode"]][1]
    return found


def crossing_points(case: Case, lo: float, hi: float) -> list[float]:
    """Speeds in [lo, hi] that resolve every tilt whirl crossing to its width: the
    crossing and BAND_STEPS half-widths ξ·n_c about it, rounded to FINEST_RPM."""
    points = set()
    for crossing in whirl_crossings(case, lo, hi):
        half = max(crossing["damping_ratio"] * crossing["speed_rpm"], FINEST_RPM)
        points.update(round(crossing["speed_rpm"] + k * half, 2) for k in BAND_STEPS)
    return sorted(p for p in points if lo <= p <= hi)


def optimize_speeds(case: Case, lo: float, hi: float, step: float, refine: bool = False) -> list[float]:
    """The speeds optimize sweeps: [lo, hi] by step, and with refine the crossings' bands."""
    speeds = [float(v) for v in np.arange(lo, hi + step / 2, step)]
    return sorted(set(speeds) | set(crossing_points(case, lo, hi))) if refine else speeds


def nearest_crossing(case: Case, speed_rpm: float, spread: "Spread | None" = None) -> dict | None:
    """The tilt whirl crossing nearest a speed: its distance in rpm, and the relative change
    of kθ that would move it onto the speed (a crossing n_c ∝ f_tilt ∝ √kθ, so Δkθ/kθ =
    2·Δn/n_c), in kθ's standard uncertainties where the spread has one."""
    crossings = whirl_crossings(case, 0.9 * speed_rpm, 1.1 * speed_rpm)
    if not crossings:
        return None
    near = min(crossings, key=lambda c: abs(c["speed_rpm"] - speed_rpm))
    shift = 2 * (speed_rpm - near["speed_rpm"]) / near["speed_rpm"]
    found = {"mode": near["mode"], "order": near["order"], "speed_rpm": near["speed_rpm"],
             "distance_rpm": speed_rpm - near["speed_rpm"], "k_tilt_change_to_reach_rel": shift}
    sigma = (spread.sigma_log.get("tilt_stiffness_N_m_per_rad") if spread is not None else None)
    if sigma:
        found["k_tilt_change_to_reach_sigma"] = shift / sigma
    return found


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
    return {name: load_case_like(case, change) for name, change in variants.items()}


# Differences in St below this share of it are not a reason to pick a speed: below what a
# white-light interferometer repeats on a 17 nm St, and below the thesis's measured scatter.
FLAT_FRACTION = 0.01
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

    def plot(self, ax=None):
        """The objective St against speed, the recommended speeds and the bands to avoid;
        into `ax` where given (a figure of the user's)."""
        fig, ax = on_axes(ax, figsize=(10, 4.5))
        speeds = [r["speed_rpm"] for r in self.rows]
        ax.plot(speeds, [r[OBJECTIVE] for r in self.rows], "o-", ms=3, color="#1f5fa8", label="predicted St")
        for k, band in enumerate(self.result["avoid_rpm"]):
            ax.axvspan(band["low_rpm"], band["high_rpm"], color="#d35400", alpha=0.18,
                       label="avoid (tilt resonance)" if k == 0 else None)
        for k, pick in enumerate(self.result["recommended_rpm"]):
            ax.axvline(pick["speed_rpm"], color="#2e8b57", lw=1.6 if k == 0 else 0.9, ls="-" if k == 0 else "--",
                       label="recommended" if k == 0 else None)
        spread = self.result.get("uncertainty")
        if spread:
            per = spread["per_speed"]
            v = [p["speed_rpm"] for p in per]
            ax.fill_between(v, [p["St_p05_nm"] for p in per], [p["St_p95_nm"] for p in per], color="#7f7f7f",
                            alpha=0.25, label=f"5–95 % over {spread['samples']} samples")
            ax.plot(v, [p["St_expected_nm"] for p in per], "s-", ms=3, color="#222222", label="expected St")
            ax.plot(v, [p["St_worst_nm"] for p in per], ":", color="#222222", label="worst St")
            robust = spread["robust_recommended_rpm"][0]["speed_rpm"]
            ax.axvline(robust, color="#8e44ad", lw=1.6, label=f"robust ({robust:g} rpm)")
        ax.set(xlabel="spindle speed (rpm)", ylabel="St (nm)",
               title=f"{self.case_name}: speed optimization ({self.result['engine']}, {self.result['start']})")
        ax.grid(alpha=0.3)
        ax.legend(loc="best", fontsize=8)
        return fig

    def files(self) -> dict[str, bytes]:
        return {self.FILE: json_bytes(self.to_dict()), figure_name("optimize"): figure_bytes(self.plot())}

    def headline(self):
        best = self.result["recommended_rpm"][0]
        rows = [("case", self.case_name), ("recommended (rpm)", best["speed_rpm"]), ("St there (nm)", best["St_nm"]),
                ("St comes from", f"{best['source']} (transient to 1 %: {best['transient_s']:.3g} s)"),
                ("bands to avoid", len(self.result["avoid_rpm"]))]
        sources = self.result.get("line_cycle_sources")
        if sources:
            rows.append(("St spread over speed (nm)", ", ".join(f"{k.replace('_', ' ')} {v:.3g}"
                                                                  for k, v in sources["spread_nm"].items())))
            rows.append(("start-of-cut transient left at the patch (nm)", sources["start_of_cut_max_nm"]))
        spread = self.result.get("uncertainty")
        if spread:
            robust = spread["robust_recommended_rpm"][0]
            rows += [("robust recommendation (rpm)", robust["speed_rpm"]),
                     ("expected / worst St there (nm)", f"{robust['St_expected_nm']:.4g} / {robust['St_worst_nm']:.4g}"),
                     ("P(within 5 % of the best)", robust["P_within_5pct_of_best"])]
        return rows


WITHIN = 0.05  # "within 5 % of the best"
RESONANCE_DRAWS = 400
TRANSIENT_DIFFERS = 0.05  # St from rest this far from the steady St: the transient decides


@dataclass(frozen=True)
class Spread:
    """A log-normal distribution of spindle parameters: centre values, standard deviations
    of their logarithms and the correlation of those logarithms."""

    centre: dict[str, float]
    sigma_log: dict[str, float]
    correlation: np.ndarray
    samples: int
    seed: int

    @classmethod
    def of(cls, case: Case, calibration: dict | None = None) -> "Spread | None":
        """From a calibration result (its fitted values' uncertainties and correlations,
        centred on the case's values), else from the case's [uncertainty] section."""
        u = case.uncertainty
        samples, seed = (u.samples, u.seed) if u else (32, 0)
        if calibration is not None:
            names, sigma, corr = _calibration_spread(calibration)
        elif u is not None and u.relative_std:
            sigma = u.relative_std
            names, corr = list(sigma), np.eye(len(sigma))
        else:
            return None
        unknown = [n for n in names if n not in type(case.spindle).model_fields]
        if unknown:
            raise CaseError(f"uncertain parameter {unknown[0]!r}: not a spindle field of the case")
        centre = {n: float(case.spindle.value(n)) for n in names}
        return cls(centre, {n: float(sigma[n]) for n in names}, corr, samples, seed)

    def draw(self, case: Case) -> tuple[list[Case], int]:
        """`samples` valid cases (a draw the case rules refuse is redrawn) and the number refused."""
        rng = np.random.default_rng(self.seed)
        names = list(self.centre)
        scale = np.array([self.sigma_log[n] for n in names])
        cov = np.outer(scale, scale) * self.correlation
        cases, refused = [], 0
        while len(cases) < self.samples:
            z = rng.multivariate_normal(np.zeros(len(names)), cov)
            values = {n: self.centre[n] * math.exp(v) for n, v in zip(names, z)}
            try:
                cases.append(spindle_variant(case, values))
            except CaseError:
                refused += 1
                if refused > 10 * self.samples:
                    raise CaseError("uncertainty: most draws give invalid spindles; the uncertainties are too "
                                    "large for the case's rules") from None
        return cases, refused


def _calibration_spread(calibration: dict) -> tuple[list[str], dict[str, float], np.ndarray]:
    """The uncertain parameters of a calibration.json, their relative standard deviations
    and their correlation matrix; CaseError naming what is wrong in a damaged or edited
    file (a correlation matrix must be symmetric, unit-diagonal and positive semi-definite)."""
    where = "--calibration"
    params = calibration.get("parameters")
    if not isinstance(params, dict) or not params:
        raise CaseError(f"{where}: 'parameters' is empty or not a table of fitted values")
    names, sigma = [], {}
    for name, entry in params.items():
        try:
            fitted, u = float(entry["fitted"]), float(entry["standard_uncertainty"])
        except (KeyError, TypeError, ValueError):
            raise CaseError(f"{where}: parameters.{name} needs numbers 'fitted' and 'standard_uncertainty'") from None
        if not (math.isfinite(fitted) and fitted > 0 and math.isfinite(u) and u >= 0):
            raise CaseError(f"{where}: parameters.{name}: fitted = {fitted:g} must be > 0 and "
                            f"standard_uncertainty = {u:g} >= 0, both finite")
        if u > 0:
            names.append(name)
            sigma[name] = u / fitted
    if not names:
        raise CaseError(f"{where}: no parameter has a standard uncertainty above 0")
    table = calibration.get("correlations")
    try:
        corr = np.array([[float(table[a][b]) for b in names] for a in names])
    except (KeyError, TypeError, ValueError):
        raise CaseError(f"{where}: 'correlations' must hold a number for every pair of {', '.join(names)}") from None
    if (not np.all(np.isfinite(corr)) or np.abs(corr).max() > 1 + 1e-9 or not np.allclose(np.diag(corr), 1.0)
            or not np.allclose(corr, corr.T)):
        raise CaseError(f"{where}: 'correlations' is not a correlation matrix (finite, |r| <= 1, 1 on the diagonal, "
                        "symmetric)")
    if np.linalg.eigvalsh(corr).min() < -1e-9:
        raise CaseError(f"{where}: 'correlations' is not positive semi-definite (smallest eigenvalue "
                        f"{np.linalg.eigvalsh(corr).min():.3g}); no parameters can be drawn from it")
    return names, sigma, corr


def spindle_variant(case: Case, values: dict[str, float]) -> Case:
    return load_case_like(case, {"spindle": values})


def transient(case: Case, engine: str, speed_rpm: float, st_nm: float) -> dict:
    """Whether St at this speed comes from the steady state or the start-of-cut transient,
    and how long that transient lasts (the least-damped mode to 1 %)."""
    at = load_case_like(case, {"process": {"speed_rpm": speed_rpm}})
    rates = [zeta * 2 * math.pi * f / math.sqrt(max(1 - zeta * zeta, 1e-12))
             for f, zeta in classify_modes(exact_rotor(at)).values()]
    duration = math.log(100) / min(rates)
    if case.simulation.start == "steady":
        source, steady = "steady state", st_nm
    else:
        steady = predict(load_case_like(case, {"simulation": {"start": "steady"}}), engine,
                         speed_rpm).roughness[OBJECTIVE]
        source = "start-of-cut transient" if abs(st_nm - steady) > TRANSIENT_DIFFERS * steady else "steady state"
    return {"source": source, "St_steady_nm": steady, "transient_s": duration,
            "transient_revolutions": duration * rpm_to_Hz(speed_rpm)}


def line_sources(case: Case, engine: str, swept: list[dict]) -> dict:
    """With a line cycle, where St's spread over speed comes from: the evaluated patch as
    the case cuts it and in the periodic line-cycle state (their difference: what is left
    of the start-of-cut transient where the patch is cut), and the same patch in the
    periodic state at the start of a line (lead-in 0: each line's entry restarts the tilt
    transient) and in the middle of the line (where the entry transient has decayed for
    half a line); per speed, and the spread (max − min over the speeds) of each."""
    patch = evaluated_patch(case)
    middle = max(case.process.line_cycle.line_length_mm / 2 - patch.feed_mm / 2, 0.0)
    placed = {"start_of_line": 0.0, "mid_line": middle}
    variants = {name: load_case_like(case, {"simulation": {"start": "steady"}, "surface": {
        "patches": [{**patch.model_dump(), "name": name, "lead_in_mm": lead}], "evaluate_patch": name}}) for name, lead in placed.items()}
    rows = [{"speed_rpm": r["speed_rpm"], "as_cut_St_nm": r[OBJECTIVE], "steady_St_nm": r["steady_St_nm"],
             **{f"{name}_St_nm": predict(v, engine, r["speed_rpm"]).roughness[OBJECTIVE] for name, v in variants.items()}}
            for r in swept]
    return {"patch": patch.name, "mid_line_lead_in_mm": middle, "rows": rows,
            "spread_nm": {key.removesuffix("_St_nm"): float(np.ptp([r[key] for r in rows]))
                          for key in rows[0] if key.endswith("_St_nm")},
            "start_of_cut_max_nm": float(max(abs(r["as_cut_St_nm"] - r["steady_St_nm"]) for r in rows))}


def _best_outside(st: np.ndarray, speeds: list[float], avoid: list[dict], count: int) -> list[int]:
    """Up to `count` local minima of st, lowest first, outside the bands to avoid."""
    def avoided(i: int) -> bool:
        return any(band["low_rpm"] <= speeds[i] <= band["high_rpm"] for band in avoid)

    finite = np.where(np.isfinite(st), st, np.inf)
    order = sorted((i for i in local_minima(finite) if not avoided(i) and np.isfinite(finite[i])),
                   key=lambda i: finite[i])[:count]
    return order or sorted((i for i in range(len(st)) if not avoided(i) and np.isfinite(finite[i])),
                           key=lambda i: finite[i])[:1]


def sweep_points(case: Case, speeds: int, calibration: dict | None = None) -> int:
    """How many sweep points optimize computes for this many speeds: the nominal sweep, and
    under uncertainty one per sample and two per uncertain parameter (for progress bars)."""
    spread = Spread.of(case, calibration)
    return speeds * (1 + (spread.samples + 2 * len(spread.centre) if spread else 0))


def _curve(case: Case, speeds: list[float], engine: str, folder: Path, workers: int, client, fresh: bool,
           on_row=None) -> np.ndarray:
    rows, _ = run_sweep(case, speeds, [case.process.depth_um], engine, folder, workers, client, on_row, fresh=fresh)
    return np.array([np.nan if r.get("error") else r[OBJECTIVE] for r in rows])


def under_uncertainty(case: Case, spread: Spread, speeds: list[float], avoid: list[dict], engine: str, out_dir: Path,
                      workers: int, client, fresh: bool, on_row=None) -> dict:
    """Monte Carlo over the spread (each sample's sweep kept in out_dir/uncertainty/ for
    resuming), the per-speed statistics, the robust picks and the sensitivity table."""
    cases, refused = spread.draw(case)
    folder = Path(out_dir) / "uncertainty"
    st = np.array([_curve(c, speeds, engine, folder / f"sample_{k:04d}", workers, client, fresh, on_row)
                   for k, c in enumerate(cases)])
    best = np.nanmin(st, axis=1, keepdims=True)
    with np.errstate(invalid="ignore"):
        near_best = np.where(np.isfinite(st), st <= (1 + WITHIN) * best, False)
    expected, worst = np.nanmean(st, axis=0), np.nanmax(st, axis=0)
    step = speeds[1] - speeds[0] if len(speeds) > 1 else 1.0
    # Resonances need only the modes, so their probability comes from many more draws.
    many, _ = replace(spread, samples=RESONANCE_DRAWS, seed=spread.seed + 1).draw(case)
    resonant = np.array([[any(abs(r["speed_rpm"] - v) <= step for r in resonance_speeds(c, speeds[0] - step,
                                                                                          speeds[-1] + step, TILT_MODES))
                          for v in speeds] for c in many])
    p_resonant = resonant.mean(axis=0)
    # A speed where one sampled spindle in 20 has a tilt resonance is avoided as well.
    robust_avoid = [{"low_rpm": v, "high_rpm": v, "P_resonance": float(p)} for v, p in zip(speeds, p_resonant)
                    if p >= WITHIN]
    per_speed = [{"speed_rpm": v, "St_expected_nm": float(expected[i]), "St_worst_nm": float(worst[i]),
                  "P_resonance": float(p_resonant[i]),
                  "St_std_nm": float(np.nanstd(st[:, i], ddof=1)), "St_p05_nm": float(np.nanpercentile(st[:, i], 5)),
                  "St_p95_nm": float(np.nanpercentile(st[:, i], 95)),
                  "P_within_5pct_of_best": float(near_best[:, i].mean())} for i, v in enumerate(speeds)]
    robust = _best_outside(expected, speeds, avoid + robust_avoid, RECOMMENDED) or [
        min(range(len(speeds)), key=lambda i: (p_resonant[i], expected[i]))]  # every speed risks one: the least
    sensitivity = []
    for name, sigma in spread.sigma_log.items():
        moved = {}
        for sign, label in ((-1, "minus"), (1, "plus")):
            variant = spindle_variant(case, {name: spread.centre[name] * math.exp(sign * sigma)})
            curve = _curve(variant, speeds, engine, folder / f"sensitivity_{name}_{label}", workers, client, fresh,
                           on_row)
            pick = _best_outside(curve, speeds, avoid, 1)[0]
            moved[label] = {"value": variant.spindle.value(name), "optimum_rpm": speeds[pick],
                            "St_at_optimum_nm": float(curve[pick]),
                            "St_spread_over_speed_nm": float(np.nanmax(curve) - np.nanmin(curve))}
        sensitivity.append({"parameter": name, "sigma_log": sigma, "minus_1sigma": moved["minus"],
                            "plus_1sigma": moved["plus"],
                            "optimum_shift_rpm_per_sigma": (moved["plus"]["optimum_rpm"] - moved["minus"]["optimum_rpm"]) / 2})
    return {"samples": len(cases), "refused_draws": refused, "seed": spread.seed,
            "parameters": {n: {"centre": spread.centre[n], "sigma_log": spread.sigma_log[n]} for n in spread.centre},
            "per_speed": per_speed,
            "robust_avoid_rpm": robust_avoid,
            "robust_recommended_rpm": [per_speed[i] for i in robust],
            "worst_case_recommended_rpm": per_speed[int(np.nanargmin(worst))],
            "sensitivity": sensitivity}


def recommendation_warnings(speeds: list[float], st: np.ndarray, best: int, uncertainty: dict | None) -> list[str]:
    """What the recommendation cannot say: an optimum at the edge of the range swept (the
    best speed may lie beyond it), and a spread of St over speed smaller than what the
    prediction resolves (the larger of FLAT_FRACTION of St and, with an uncertainty study,
    the standard deviation of St over its Monte Carlo spindles at the recommended speed)."""
    found = []
    if best in (0, len(speeds) - 1) and len(speeds) > 2:
        found.append(f"the lowest St sits at the edge of the range swept ({speeds[best]:g} rpm): the best speed may lie "
                     "beyond it; widen --speed-range")
    resolved = FLAT_FRACTION * float(np.median(st))
    basis = f"{FLAT_FRACTION:.0%} of St"
    per_speed = (uncertainty or {}).get("per_speed") or []
    at_best = [p for p in per_speed if p.get("speed_rpm") == speeds[best] and p.get("St_std_nm") is not None]
    if at_best and at_best[0]["St_std_nm"] > resolved:
        resolved, basis = float(at_best[0]["St_std_nm"]), "the spread of St over the uncertain spindles"
    if np.ptp(st) < resolved:
        found.append(f"St varies by {np.ptp(st):.3g} nm over the range, less than the {resolved:.3g} nm the prediction "
                     f"resolves ({basis}): no speed in it is better than another")
    return found


def optimize(case: Case, lo: float, hi: float, step: float, engine: str = "exact", out_dir: Path | None = None,
             workers: int | None = None, client=None, confirm_with_twin: bool = True,
             on_row=None, fresh: bool = False, calibration: dict | None = None, refine: bool = False) -> OptimizeResult:
    """Recommend spindle speeds: the lowest predicted St outside the resonance bands.

    Parameters
    ----------
    case : Case
        The spindle and cut (its depth of cut is used).
    lo, hi, step : float
        The speed range and grid, rpm.
    engine : {"exact", "twin", "thesis"}
        The vibration model behind the sweep.
    out_dir : Path, optional
        Folder keeping the sweep's rows (a scratch folder if None).
    confirm_with_twin : bool
        Re-predict the picks with the MuJoCo twin.
    calibration : dict, optional
        A calibration.json's content: optimise across its parameter uncertainty.
    refine : bool
        Also place points at every tilt whirl crossing (Campbell critical speeds),
        resolved to its half-power width.

    Returns
    -------
    OptimizeResult
        The recommended speeds (rpm) with St (nm) and the nearest crossing, the bands to
        avoid (rpm), the half-period rule, strategies and, under uncertainty, the robust
        picks with their probability of being within 5 % of the best.
    """
    if out_dir is None:
        import tempfile

        with tempfile.TemporaryDirectory() as scratch:
            return optimize(case, lo, hi, step, engine, Path(scratch), workers, client, confirm_with_twin, on_row, fresh,
                            calibration, refine)
    speeds = optimize_speeds(case, lo, hi, step, refine)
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

    # A recommendation never sits in a band the same result says to avoid.
    order = _best_outside(st, [r["speed_rpm"] for r in rows], avoid, RECOMMENDED)
    if not order:
        raise CaseError(f"optimize: every speed in {lo:g}..{hi:g} rpm lies in a resonance band; "
                        "widen --speed-range")

    spread = Spread.of(case, calibration)

    def described(i):
        srf = rpm_to_Hz(rows[i]["speed_rpm"])
        return {"speed_rpm": rows[i]["speed_rpm"], "St_nm": rows[i]["St_nm"], "Rt_nm": rows[i]["Rt_nm"],
                "Rz_nm": rows[i]["Rz_nm"], "mode_ratios": {m: f / srf for m, f in modes.items()},
                "nearest_crossing": nearest_crossing(case, rows[i]["speed_rpm"], spread),
                **transient(case, engine, rows[i]["speed_rpm"], rows[i]["St_nm"])}

    best, worst = order[0], int(np.argmax(st))
    result = {
        "engine": engine, "start": case.simulation.start, "depth_um": case.process.depth_um,
        "objective": OBJECTIVE,
        "speed_range_rpm": [lo, hi], "step_rpm": step, "refined_at_crossings": refine,
        "recommended_rpm": [described(i) for i in order],
        "avoid_rpm": avoid,
        "half_period_rule_rpm": half_period_speeds(case, lo, hi),
        "mode_frequencies_Hz": modes,
        "worst": described(worst),
        "failed_rpm": [{"speed_rpm": r["speed_rpm"], "error": r["error"]} for r in failed],
    }
    if spread is not None:
        result["uncertainty"] = under_uncertainty(case, spread, [r["speed_rpm"] for r in rows], avoid, engine, out_dir,
                                                  workers, client, fresh, on_row)
    if line_plan(case) is not None:
        result["line_cycle_sources"] = line_sources(case, engine, rows)
    result["warnings"] = recommendation_warnings([r["speed_rpm"] for r in rows], st, best, result.get("uncertainty"))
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
