"""Campbell diagram: natural / whirl frequencies against spindle speed, three ways."""

from __future__ import annotations

import math

from twin.analytic import thesis
from twin.analytic.exact import MODES, classify_modes, exact_rotor
from twin.case import MAX_SPEED_RPM, Case
from twin.errors import CaseError
from twin.identify import twin_modes_Hz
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
    """Rows {speed_rpm, mode, twin_hz, exact_hz, thesis_hz}, inertial frame; the thesis's
    CTFs are listed as forward = higher, backward = lower."""
    rows = []
    for speed in speeds:
        exact = classify_modes(exact_rotor(case, speed))
        twin = twin_modes_Hz(case, speed)
        thesis_hz = thesis.mode_frequencies_Hz(case.spindle, speed)
        rows += [{"speed_rpm": speed, "mode": mode, "twin_hz": twin[mode], "exact_hz": exact[mode][0],
                  "thesis_hz": thesis_hz[mode]} for mode in MODES]
    return rows


def table_points(case: Case) -> list[tuple[float, float]]:
    """Thesis Table 5.4 CTF pairs as (rpm, Hz) points, where the case's spindle is the
    table's."""
    return [(rpm, f) for rpm, pair in ctf_table(case.spindle).items() for f in pair]
