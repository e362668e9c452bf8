"""Campbell diagram: natural / whirl frequencies against spindle speed, three ways."""

from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass

from twin import plots
from twin.analytic import thesis
from twin.analytic.exact import MODES, classify_modes, exact_rotor
from twin.case import MAX_SPEED_RPM, Case
from twin.errors import CaseError
from twin.figures import figure_png
from twin.identify import twin_modes_Hz
from twin.results import Result, rows_dataframe
from twin.analytic.references import ctf_table


MAX_SPEEDS = 10_000


def parse_speeds(text: str, lowest_rpm: float = 0.0, option: str = "--speeds") -> list[float]:
    """'start:stop:step' (stop included) or 'a,b,c', in rpm; each finite and within
    [lowest_rpm, MAX_SPEED_RPM], at most MAX_SPEEDS of them."""
    allowed = f"each speed in {lowest_rpm:g}..{MAX_SPEED_RPM:g} rpm, at most {MAX_SPEEDS} speeds"
    try:
        if ":" in text:
            start, stop, step = (float(v) for v in text.split(":"))
            if not all(math.isfinite(v) for v in (start, stop, step)) or step <= 0 or stop < start:
                raise ValueError
            count = math.floor((stop - start) / step + 1e-9) + 1
            if count > MAX_SPEEDS:
                raise CaseError(f"{option} {text!r}: {count} speeds; {allowed}")
            speeds = [start + i * step for i in range(count)]
        else:
            speeds = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise CaseError(f"{option} {text!r}: expected start:stop:step with step > 0 and stop >= start, "
                        "or a comma list, in rpm") from None
    if not speeds or len(speeds) > MAX_SPEEDS or not all(
            math.isfinite(v) and lowest_rpm <= v <= MAX_SPEED_RPM for v in speeds):
        raise CaseError(f"{option} {text!r}: {allowed}")
    return speeds


def campbell_rows(case: Case, speeds: list[float]) -> list[dict]:
    """Rows {speed_rpm, mode, twin_Hz, exact_Hz, thesis_Hz}, inertial frame; the thesis's
    CTFs are listed as forward = higher, backward = lower."""
    rows = []
    for speed in speeds:
        exact = classify_modes(exact_rotor(case, speed))
        twin = twin_modes_Hz(case, speed)
        thesis_Hz = thesis.mode_frequencies_Hz(case.spindle, speed)
        rows += [{"speed_rpm": speed, "mode": mode, "twin_Hz": twin[mode], "exact_Hz": exact[mode][0],
                  "thesis_Hz": thesis_Hz[mode]} for mode in MODES]
    return rows


def table_points(case: Case) -> list[tuple[float, float]]:
    """Thesis Table 5.4 CTF pairs as (rpm, Hz) points, where the case's spindle is the
    table's."""
    return [(rpm, f) for rpm, pair in ctf_table(case.spindle).items() for f in pair]


@dataclass(frozen=True, eq=False)
class CampbellResult(Result):
    """Natural and whirl frequencies against speed (rows of speed_rpm, mode, twin_Hz,
    exact_Hz, thesis_Hz), inertial frame, and the thesis's Table 5.4 where it applies."""

    FILE = "campbell.json"
    case_name: str
    rows: list[dict]
    table_points: list[tuple[float, float]]

    def to_dict(self) -> dict:
        return {"case": self.case_name, "rows": self.rows, "thesis_table_5_4": [list(p) for p in self.table_points]}

    @classmethod
    def from_dict(cls, data: dict) -> "CampbellResult":
        return cls(data["case"], data["rows"], [tuple(p) for p in data["thesis_table_5_4"]])

    def to_dataframe(self):
        return rows_dataframe(self.rows)

    def plot(self):
        return plots.campbell(self.rows, self.table_points, f"Campbell diagram, {self.case_name} (inertial frame)")

    def files(self) -> dict[str, bytes]:
        table = io.StringIO()
        writer = csv.DictWriter(table, fieldnames=list(self.rows[0]), lineterminator="\n")
        writer.writeheader()
        writer.writerows(self.rows)
        return {**super().files(), "campbell.csv": table.getvalue().encode(), "campbell.png": figure_png(self.plot())}

    def headline(self):
        speeds = sorted({r["speed_rpm"] for r in self.rows})
        return [("case", self.case_name), ("speeds (rpm)", f"{speeds[0]:g} … {speeds[-1]:g} ({len(speeds)})")]


def campbell(case: Case, speeds: list[float]) -> CampbellResult:
    return CampbellResult(case.name, campbell_rows(case, speeds), table_points(case))
