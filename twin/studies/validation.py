"""The validation study: every check of twin.studies.checks on one case, as a Validation result
with its report (validate.json, report.{md,html} and the figures)."""

from __future__ import annotations

from dataclasses import dataclass

from twin.core.io import json_bytes
from twin.core.markup import Heading, Paragraph, Table, figure_block, report_files
from twin.core.results import Result, rows_dataframe
from twin.core.units import DOF_TABLE, rpm_to_Hz
from twin.engines.references import is_optoform_30
from twin.model.case import Case, parse_case
from twin.model.trajectory import Trajectory
from twin.outputs import plots
from twin.studies.checks import (HISTORY_S, STEADY_S, Check, frequency_checks, frequency_table, history_checks,
                                 steady_checks, thesis_speed_table, thesis_table_checks)


@dataclass(frozen=True, eq=False)
class Validation(Result):
    """Twin vs exact checks (gating), thesis formulas vs its tables, frequency tables, and
    the runs behind them (absent on a loaded result)."""

    FILE = "validate.json"
    case: Case
    checks: list[Check]
    thesis_checks: list[Check]
    frequencies: list[dict]
    thesis_speeds: list[dict]
    runs: dict[str, Trajectory]
    steady: dict[str, Trajectory]

    @property
    def passed(self) -> bool:
        return all(c.passed for c in self.checks)

    def to_dict(self) -> dict:
        return {"case": self.case.name, "case_data": self.case.model_dump(mode="json"), "passed": self.passed,
                "checks": [c.as_dict() for c in self.checks],
                "thesis_checks": [c.as_dict() for c in self.thesis_checks],
                "frequencies": self.frequencies, "thesis_speeds": self.thesis_speeds}

    @classmethod
    def from_dict(cls, data: dict) -> "Validation":
        fields = ("name", "quantity", "twin", "reference", "reference_kind", "tolerance", "rule")

        def checks(key):
            return [Check(**{k: c[k] for k in fields}) for c in data[key]]

        return cls(case=parse_case(data["case_data"]), checks=checks("checks"),
                   thesis_checks=checks("thesis_checks"), frequencies=data["frequencies"],
                   thesis_speeds=data["thesis_speeds"], runs={}, steady={})

    def files(self) -> dict[str, bytes]:
        files = report_files(f"spindle-twin validation: {self.case.name}", report_blocks(self))
        files[self.FILE] = json_bytes(self.to_dict())
        return files

    def to_dataframe(self):
        """One row per gating check."""
        return rows_dataframe([c.as_dict() for c in self.checks])

    def _runs(self) -> dict[str, Trajectory]:
        if not self.runs:
            raise ValueError("this Validation was loaded from its folder: the runs are not saved; "
                             "rerun twin.validate(case) to plot them")
        return self.runs

    def plot_time_histories(self):
        return plots.time_histories(self._runs(), f"{self.case.name}: {HISTORY_S} s from rest")

    def plot_spectra(self):
        return plots.spectra(self._runs(), _marks(self), f"{self.case.name}: {HISTORY_S} s from rest")

    def plot_orbits(self):
        self._runs()
        return plots.orbits(self.steady, f"{self.case.name}: steady start, {STEADY_S} s")

    def headline(self):
        return [("case", self.case.name), ("passed", self.passed),
                ("checks passed", f"{sum(c.passed for c in self.checks)} of {len(self.checks)}"),
                *[(f"{r['mode']} (Hz, exact)", r["exact_inertial_Hz"]) for r in self.frequencies]]


def _marks(result: Validation) -> dict[str, float]:
    return {"SRF": rpm_to_Hz(result.case.process.speed_rpm),
            **{r["mode"]: r["exact_inertial_Hz"] for r in result.frequencies}}


VALIDATION_PHASES = ("modal frequencies", "0.5 s histories at dt and dt/2", "steady start", "thesis tables")


def validate(case: Case, on_phase=None) -> Validation:
    """Check the twin against the exact linear model (and the thesis's tables beside them).

    Parameters
    ----------
    case : Case
        The spindle and cut to validate.
    on_phase : callable, optional
        Called with each of VALIDATION_PHASES' names as it completes (for progress).

    Returns
    -------
    Validation
        Natural frequencies (Hz), time histories and steady states of twin and exact with
        their differences (m, rad) and tolerances, and the thesis's table values.
    """
    done = on_phase or (lambda name: None)
    frequency, twin_f, exact_f = frequency_checks(case)
    done(VALIDATION_PHASES[0])
    history, runs = history_checks(case)
    done(VALIDATION_PHASES[1])
    steady, steady_runs = steady_checks(case)
    done(VALIDATION_PHASES[2])
    thesis_checks = thesis_table_checks(case) if is_optoform_30(case.spindle) else []
    done(VALIDATION_PHASES[3])
    return Validation(case=case, checks=frequency + history + steady, thesis_checks=thesis_checks,
                      frequencies=frequency_table(case, twin_f, exact_f), thesis_speeds=thesis_speed_table(case),
                      runs=runs, steady=steady_runs)


# --- report ------------------------------------------------------------------------------

def _explanation(case: Case, rows: list[dict]) -> str:
    s = case.spindle
    speed = case.process.speed_rpm
    by_mode = {r["mode"]: r for r in rows}
    fwd, bwd = by_mode["tilt_forward"], by_mode["tilt_backward"]
    return (
        f"The thesis couples its two tilt equations through (J_t − J_p)·Ω, where a spinning rigid body "
        f"has J_p·Ω (gyroscopic moment). With J_t = {s.J_t:.4g} kg·m² and J_p = {s.J_p:.4g} kg·m² its "
        f"coupling is {(s.J_t - s.J_p) / s.J_p:.1f}× too strong, so its coupled tilting frequencies at "
        f"{speed:g} rpm, {fwd['thesis_formula_Hz']:.1f} / {bwd['thesis_formula_Hz']:.1f} Hz, straddle the tilt "
        f"frequency by about ±SRF/2 instead of the physical ±J_pΩ/(4πJ_t). The rigid body whirls at "
        f"{fwd['exact_inertial_Hz']:.2f} Hz forward and {bwd['exact_inertial_Hz']:.2f} Hz backward in the "
        f"inertial frame; seen from the rotating workpiece these are {fwd['exact_rotating_Hz']:.2f} and "
        f"{bwd['exact_rotating_Hz']:.2f} Hz, split by twice the SRF. The thesis's CTFs are neither. Its "
        "UPDT cutting torques are harmonic at the SRF (rotating-frame torques), so the thesis model "
        "vibrates at the SRF in proportion to the cutting force; in the twin a cutting force fixed in "
        "space only deflects the rotor statically once the cut-start transient has died out. The "
        "thesis writes its UPDT forces as +(Fm, Fr, Ft) along +x, +y, +z, so its static feed and thrust "
        "offsets have the opposite sign of the twin's, whose forces act on the rotor as (+Fm, −Fr, −Ft).")


def _shown(check) -> tuple[str, float, float]:
    """(quantity, twin, reference) as the report shows them: amplitudes in the display units
    the run report uses (nm, µrad), everything else as stored (SI or ratios)."""
    dof = next((d for d in DOF_TABLE if check.name.endswith(d.name)), None)
    if dof and check.rule == "relative" and "amplitude" in check.name:
        quantity = check.quantity.replace(" (m)", "")
        return f"{quantity} ({dof.label})", check.twin * dof.scale, check.reference * dof.scale
    return check.quantity, check.twin, check.reference


def report_blocks(result: Validation) -> list:
    case = result.case
    speed = case.process.speed_rpm
    rows = result.frequencies
    marks = _marks(result)
    verdict = "PASSED" if result.passed else "FAILED"
    blocks = [
        Paragraph(f"Case {case.name!r}, {case.process.kind} at {speed:g} rpm, dt = {case.dt:g} s. "
                  f"Twin vs exact: {verdict} ({sum(c.passed for c in result.checks)} of {len(result.checks)} checks)."),
        Heading("Frequencies"),
        Table(["mode", "twin inertial (Hz)", "exact inertial (Hz)", "twin rotating (Hz)", "exact rotating (Hz)",
               "thesis formula (Hz)", "thesis table (Hz)"],
              [[r["mode"], r["twin_inertial_Hz"], r["exact_inertial_Hz"], r["twin_rotating_Hz"],
                r["exact_rotating_Hz"], r["thesis_formula_Hz"], r["thesis_table_Hz"]] for r in rows]),
        Paragraph("Twin frequencies are identified (matrix pencil) from the MuJoCo rotor's free response; "
                  "exact ones are eigenvalues of the linearized rigid-body model; the thesis columns are "
                  "its CTFs (Eq. 4-12/4-13; listed as forward = higher, backward = lower) and damped natural frequencies (Eq. 4-4)."),
        Heading("At the thesis's speeds (Table 5.4)"),
        Table(["rpm", "thesis CTFs (Hz)", "Table 5.4 (Hz)", "twin fwd / bwd, inertial (Hz)",
               "exact fwd / bwd, inertial (Hz)", "twin fwd / bwd, rotating (Hz)"],
              [[r["speed_rpm"], f"{r['thesis_ctf_low_Hz']:.1f} / {r['thesis_ctf_high_Hz']:.1f}",
                " / ".join(str(v) for v in r["thesis_table_Hz"]) if r["thesis_table_Hz"] else "— (another spindle)",
                f"{r['twin_forward_inertial_Hz']:.2f} / {r['twin_backward_inertial_Hz']:.2f}",
                f"{r['exact_forward_inertial_Hz']:.2f} / {r['exact_backward_inertial_Hz']:.2f}",
                f"{r['twin_forward_rotating_Hz']:.2f} / {r['twin_backward_rotating_Hz']:.2f}"]
               for r in result.thesis_speeds]),
        Heading("Where the thesis model and the physics differ"),
        Paragraph(_explanation(case, rows)),
        Heading("Checks"),
        Table(["check", "quantity", "twin", "reference", "kind", "tolerance", "passed"],
              [[c.name, *_shown(c), c.reference_kind, c.tolerance, c.passed] for c in result.checks], digits=5),
    ]
    if result.thesis_checks:
        blocks += [Heading("Thesis formulas vs thesis tables"),
                   Table(["check", "quantity", "formula", "table", "tolerance", "passed"],
                         [[c.name, c.quantity, c.twin, c.reference, c.tolerance, c.passed]
                          for c in result.thesis_checks])]
    title = f"{case.name}: {HISTORY_S} s from rest"
    blocks += [
        Heading("Time histories"),
        figure_block("time_histories", f"{title}: twin, exact and thesis per DOF",
                     plots.time_histories(result.runs, title)),
        figure_block("differences", f"{title}: difference from the exact solution, each engine at its own scale",
                     plots.differences(result.runs["exact"],
                                       {k: v for k, v in result.runs.items() if k != "exact"}, title)),
        Heading("Spectra"),
        figure_block("spectra", "PSD (Hamming-smoothed periodogram) with SRF and exact mode frequencies",
                     plots.spectra(result.runs, marks, title)),
        Heading("Orbits"),
        figure_block("orbits", "Rotor-centre and spin-axis orbits, steady start",
                     plots.orbits(result.steady, f"{case.name}: steady start, {STEADY_S} s")),
    ]
    return blocks
