"""Campbell diagram: natural / whirl frequencies against spindle speed, three ways (twin
identified, exact eigenvalues, thesis formulas), with each mode's whirl sense, damping
ratio and logarithmic decrement; the critical speeds where an excitation order crosses a
mode; and the stability margin of the closed loop with the speed servo."""

from __future__ import annotations

import csv
import io
from dataclasses import dataclass, field

from scipy.optimize import brentq

from twin.core.rendering import figure_bytes, figure_name
from twin.core.results import Result, rows_dataframe
from twin.core.units import rpm_to_Hz
from twin.engines import thesis
from twin.engines.exact import MODES, exact_rotor, rotor_modes
from twin.engines.pencil import twin_modes_Hz
from twin.engines.references import ctf_table
from twin.model.case import Case
from twin.model.mjcf import motor_gain
from twin.model.process import owner
from twin.outputs import plots


def campbell_rows(case: Case, speeds: list[float], on_speed=None) -> list[dict]:
    """Rows {speed_rpm, mode, whirl, twin_Hz, exact_Hz, thesis_Hz, damping_ratio,
    log_decrement}, inertial frame; damping and whirl sense from the exact model; the
    thesis's CTFs are listed as forward = higher, backward = lower."""
    rows = []
    for speed in speeds:
        exact = rotor_modes(exact_rotor(case, speed))
        twin = twin_modes_Hz(case, speed)
        thesis_Hz = thesis.mode_frequencies_Hz(case.spindle, speed)
        rows += [{"speed_rpm": speed, "mode": name, "whirl": mode.whirl, "twin_Hz": twin[name],
                  "exact_Hz": mode.frequency_Hz, "thesis_Hz": thesis_Hz[name],
                  "damping_ratio": mode.damping_ratio, "log_decrement": mode.log_decrement}
                 for name, mode in exact.items()]
        if on_speed is not None:
            on_speed()
    return rows


MAX_PULSE_ORDER = 30


def excitation_orders(case: Case) -> dict[int, str]:
    """The harmonics of the SRF that drive the rotor: 1× (unbalance, the thesis's rotating
    torques); for an intermittent cut also every order of the pulse train, up to
    MAX_PULSE_ORDER (a short contact's spectrum is flat far beyond it)."""
    if owner(case).intermittent:
        return {k: "pulse train" + (" and unbalance" if k == 1 else "") for k in range(1, MAX_PULSE_ORDER + 1)}
    return {1: "unbalance"}


def critical_speeds(case: Case, speeds: list[float]) -> list[dict]:
    """Speeds in the range where a mode's damped frequency equals an excitation order k·n/60.

    Found by root bracketing of f_mode(n) − k·n/60 between grid speeds, refined by Brent's
    method on the exact model. A 1× unbalance turns forward, so it excites the forward
    whirls (and the radial / axial modes of a symmetric rotor); a pulse fixed in space
    excites both senses."""
    grid = sorted(set(speeds))
    orders = excitation_orders(case)
    names = list(MODES)

    def frequency(speed: float, mode: str) -> float:
        return rotor_modes(exact_rotor(case, speed))[mode].frequency_Hz

    table = {mode: [frequency(n, mode) for n in grid] for mode in names}
    found = []
    for mode in names:
        for k, source in orders.items():
            gap = [f - rpm_to_Hz(k * n) for f, n in zip(table[mode], grid)]
            for i in range(len(grid) - 1):
                if gap[i] * gap[i + 1] > 0 or gap[i] == gap[i + 1]:
                    continue
                speed = brentq(lambda n: frequency(n, mode) - rpm_to_Hz(k * n), grid[i], grid[i + 1], xtol=1e-6)
                if any(c["order"] == k and abs(c["speed_rpm"] - speed) <= 1e-6 * speed for c in found):
                    continue  # the other member of a degenerate pair
                whirl = rotor_modes(exact_rotor(case, speed))[mode].whirl
                excited = source != "unbalance" or whirl != "backward"
                found.append({"mode": mode, "whirl": whirl, "order": k, "speed_rpm": speed,
                              "frequency_Hz": rpm_to_Hz(k * speed), "excitation": source, "excited": excited})
    return sorted(found, key=lambda c: c["speed_rpm"])


def stability(case: Case, speeds: list[float]) -> list[dict]:
    """The closed loop of rotor and speed servo per speed (thesis §7.2 (2)).

    The servo adds the spin-rate perturbation's pole −k_v/J_p = −2π·f_bw; to first order it
    does not couple to the five small-motion DOFs of an axisymmetric rotor (the gyroscopic
    moment J_p·Ω·θ̇ changes only at second order with the spin rate). The margin is the
    slowest decay rate −max Re λ of the eleven closed-loop poles, with the mode it belongs to."""
    servo = -motor_gain(case) / case.spindle.J_p
    rows = []
    for speed in speeds:
        modes = rotor_modes(exact_rotor(case, speed))
        poles = {name: mode.pole.real for name, mode in modes.items()} | {"speed_servo": servo}
        weakest = max(poles, key=poles.get)
        rows.append({"speed_rpm": speed, "stability_margin_per_s": -poles[weakest], "least_stable": weakest,
                     "stable": poles[weakest] < 0, "servo_pole_per_s": servo,
                     "max_real_part_per_s": poles})
    return rows


def table_points(case: Case) -> list[tuple[float, float]]:
    """Thesis Table 5.4 CTF pairs as (rpm, Hz) points, where the case's spindle is the
    table's."""
    return [(rpm, f) for rpm, pair in ctf_table(case.spindle).items() for f in pair]


@dataclass(frozen=True, eq=False)
class CampbellResult(Result):
    """Natural and whirl frequencies against speed (rows of speed_rpm, mode, whirl, twin_Hz,
    exact_Hz, thesis_Hz, damping_ratio, log_decrement), inertial frame; the critical speeds
    in the range; the closed-loop stability margin per speed; and the thesis's Table 5.4
    where it applies."""

    FILE = "campbell.json"
    case_name: str
    rows: list[dict]
    table_points: list[tuple[float, float]]
    critical: list[dict] = field(default_factory=list)
    margins: list[dict] = field(default_factory=list)

    def to_dict(self) -> dict:
        return {"case": self.case_name, "rows": self.rows, "critical_speeds": self.critical,
                "stability": self.margins, "thesis_table_5_4": [list(p) for p in self.table_points]}

    @classmethod
    def from_dict(cls, data: dict) -> "CampbellResult":
        return cls(data["case"], data["rows"], [tuple(p) for p in data["thesis_table_5_4"]],
                   data["critical_speeds"], data["stability"])

    def to_dataframe(self):
        return rows_dataframe(self.rows)

    def plot(self):
        return plots.campbell(self.rows, self.table_points, self.critical,
                              f"Campbell diagram, {self.case_name} (inertial frame)")

    def files(self) -> dict[str, bytes]:
        table = io.StringIO()
        writer = csv.DictWriter(table, fieldnames=list(self.rows[0]), lineterminator="\n")
        writer.writeheader()
        writer.writerows(self.rows)
        return {**super().files(), "campbell.csv": table.getvalue().encode(), figure_name("campbell"): figure_bytes(self.plot())}

    def headline(self):
        speeds = sorted({r["speed_rpm"] for r in self.rows})
        excited = [c for c in self.critical if c["excited"]]
        weakest = min(self.margins, key=lambda m: m["stability_margin_per_s"])
        return [("case", self.case_name), ("speeds (rpm)", f"{speeds[0]:g} … {speeds[-1]:g} ({len(speeds)})"),
                ("critical speeds in range", ", ".join(f"{c['speed_rpm']:.0f} rpm ({c['mode']} {c['order']}×)"
                                                       for c in excited[:6]) or "none"),
                ("least stability margin", f"{weakest['stability_margin_per_s']:.4g} 1/s "
                                           f"({weakest['least_stable']}, {weakest['speed_rpm']:g} rpm)")]


def campbell(case: Case, speeds: list[float], on_speed=None) -> CampbellResult:
    """The Campbell diagram: whirl frequencies against spindle speed.

    Parameters
    ----------
    case : Case
        The spindle (its bearing layout, inertias and damping).
    speeds : list of float
        Spindle speeds, rpm.
    on_speed : callable, optional
        Called once per speed done (for progress).

    Returns
    -------
    CampbellResult
        Per speed and mode: twin (identified), exact and thesis frequencies (Hz), whirl
        sense, damping ratio, logarithmic decrement; the critical speeds (rpm) and the
        closed-loop stability margin (1/s).
    """
    return CampbellResult(case.name, campbell_rows(case, speeds, on_speed), table_points(case),
                          critical_speeds(case, speeds), stability(case, speeds))
