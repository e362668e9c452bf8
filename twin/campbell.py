"""Campbell diagram: natural / whirl frequencies against spindle speed, three ways."""

from __future__ import annotations

from twin.analytic import thesis
from twin.analytic.exact import MODES, classify_modes, exact_rotor
from twin.case import Case, CaseError
from twin.identify import twin_modes_Hz
from twin.validate import TABLE_5_4


def parse_speeds(text: str) -> list[float]:
    """'start:stop:step' (stop included) or 'a,b,c', in rpm."""
    try:
        if ":" in text:
            start, stop, step = (float(v) for v in text.split(":"))
            if step <= 0 or stop < start:
                raise ValueError
            count = int(round((stop - start) / step)) + 1
            return [start + i * step for i in range(count)]
        return [float(v) for v in text.split(",")]
    except ValueError:
        raise CaseError(f"--speeds {text!r}: expected start:stop:step with step > 0 and stop >= start, "
                        "or a comma list, in rpm") from None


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


def table_points() -> list[tuple[float, float]]:
    """Thesis Table 5.4 CTF pairs as (rpm, Hz) points."""
    return [(rpm, f) for rpm, pair in TABLE_5_4.items() for f in pair]
