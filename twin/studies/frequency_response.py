"""Frequency response: the dynamic compliance between the tool and the rotor at a site.

H(ω) = X/F, the displacement of the rotor's material point p along n per unit harmonic
force at p along n (direct, "tool-point" FRF when p is the cutting point and n the
surface normal). In the small-motion coordinates q = (x, y, z, α, β) of the CoM-plane axis
point that point moves by r·q with r = (n, (p × n)_x, (p × n)_y), and the force enters as
rᵀ·F, so H = rᵀ(K − ω²M + iω(C + ΩG))⁻¹r (the exact engine, analytic).

The twin's FRF comes from its own free response: one step's impulse I along n at p, the
rotor spinning at the speed, then the matrix pencil's poles s_j and amplitudes c_j of the
response after the step. For an impulse spread over the step dt, y(t) = Σ r_j·I·e^{s_j t}
(1 − e^{−s_j dt})/(s_j dt), so the residues are r_j = c_j·s_j dt / (I(e^{s_j dt} − 1)) and
H(ω) = Σ r_j / (iω − s_j). The run uses its own step, 1/STEPS_PER_PERIOD of the shortest
period: RK4's relative frequency error (ω·dt)⁴/120 ≈ 1e-8 there, which moves a peak of
damping ratio ζ by ~1e-8/ζ (2e-4 for the ξ = 5e-5 tilt) — far inside the 1 % the twin and
exact curves are held to.
"""

from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass

import numpy as np

from twin.core.errors import CaseError
from twin.core.rendering import figure_bytes, figure_name
from twin.core.results import Result
from twin.core.units import in_unit, to_si
from twin.engines.exact import RotorMode, exact_rotor, rotor_modes
from twin.engines.pencil import free_response, pencil_poles
from twin.model.case import Case, nice_floor
from twin.model.process import owner
from twin.outputs import plots
from twin.studies.identification import model_order

STEPS_PER_PERIOD = 200
RECORD_S = 0.05
IMPULSE_N_S = 1e-5  # m/s-scale kick of a 0.5 kg rotor: nm vibration, linear to 1e-9
AXES = {"x": (1.0, 0.0, 0.0), "y": (0.0, 1.0, 0.0), "z": (0.0, 0.0, 1.0)}
POINTS = 1500


def axis_height_mm(where: str) -> float | None:
    """H of a site "axis:H" (mm from the CoM), None for "tool"; CaseError for anything else."""
    if where == "tool":
        return None
    try:
        height = float(where.removeprefix("axis:")) if where.startswith("axis:") else math.nan
    except ValueError:
        height = math.nan
    if not (math.isfinite(height) and abs(height) <= 1000):
        raise CaseError(f"site {where!r}: 'tool' or 'axis:H' with H in -1000..1000 mm from the CoM")
    return height


def site(case: Case, where: str = "tool", direction: str | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(point from the CoM, unit direction) of an FRF site: "tool" (the tool tip, spindle at
    angle 0, default along the surface normal) or "axis:H" (the spin axis H mm from the CoM)."""
    s = case.spindle
    axis = direction or "xyz"[owner(case).normal_axis]
    height = axis_height_mm(where)
    if height is None:
        _, position = owner(case).tool_site()
        point = np.array(position) - np.array([0.0, 0.0, s.com_axial_offset])
    else:
        point = np.array([0.0, 0.0, to_si(height, "mm")])
    return point, np.array(AXES[axis])


def site_row(point: np.ndarray, direction: np.ndarray) -> np.ndarray:
    """r with n·(displacement of the point) = r·q, and generalized force rᵀ·F."""
    arm = np.cross(point, direction)
    return np.array([*direction, arm[0], arm[1]])


def frequency_grid(modes: dict[str, RotorMode]) -> np.ndarray:
    """0.2× the lowest to 2× the highest natural frequency (Hz), log-spaced, densely
    around each damped frequency (±10 half-power widths) so that every peak is drawn."""
    f = [m.frequency_Hz for m in modes.values()]
    # tan spacing: fine at the peak, where the Nyquist circle turns fastest
    dense = [m.frequency_Hz * (1 + max(m.damping_ratio, 1e-6) * np.tan(np.linspace(-1.47, 1.47, 161)))
             for m in modes.values()]
    # and uniformly over the tilt-whirl band, where speed splits the pair
    tilt = [m.frequency_Hz for name, m in modes.items() if name.startswith("tilt")]
    band = np.arange(min(tilt) - 4, max(tilt) + 4, 0.02)
    grid = np.concatenate([np.geomspace(0.2 * min(f), 2 * max(f), POINTS), *dense, band])
    return np.unique(grid[grid > 0])


def exact_frf(case: Case, speed_rpm: float, row: np.ndarray, frequencies_Hz: np.ndarray) -> np.ndarray:
    return exact_rotor(case, speed_rpm).receptance(2 * math.pi * frequencies_Hz, row, row)


def twin_poles_and_residues(case: Case, speed_rpm: float, point: np.ndarray,
                            direction: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The twin's impulse response at the site, identified: poles s_j and residues r_j."""
    f_max = case.spindle.highest_natural_frequency_Hz(max(speed_rpm, case.process.speed_rpm))
    dt = nice_floor(1 / (STEPS_PER_PERIOD * f_max))
    impulse = np.concatenate([direction, np.cross(point, direction)]) * IMPULSE_N_S / dt
    _, q = free_response(case, speed_rpm, RECORD_S, impulse=impulse, dt_s=dt)
    response = (q @ site_row(point, direction))[1:]  # from the end of the impulse step
    stride = max(1, int(1 / (8 * f_max * dt)))
    sampled = response[::stride]
    poles, amplitudes = pencil_poles(sampled, dt * stride, model_order(sampled))
    gain = np.where(np.abs(poles * dt) > 1e-12, np.expm1(poles * dt) / (poles * dt), 1.0)
    return poles, amplitudes[:, 0] / (IMPULSE_N_S * gain)


def twin_frf(case: Case, speed_rpm: float, point: np.ndarray, direction: np.ndarray,
             frequencies_Hz: np.ndarray) -> np.ndarray:
    poles, residues = twin_poles_and_residues(case, speed_rpm, point, direction)
    s = 2j * math.pi * np.asarray(frequencies_Hz)[:, None]
    return (residues[None, :] / (s - poles[None, :])).sum(axis=1)


@dataclass(frozen=True, eq=False)
class FRFResult(Result):
    """Dynamic compliance at one site per speed: frequency_Hz, and per speed the exact and
    twin H in m/N (complex, stored as real and imaginary parts), with the modes."""

    FILE = "frf.json"
    case_name: str
    site: str
    point_m: list[float]
    direction: list[float]
    curves: list[dict]  # {speed_rpm, frequency_Hz, exact, twin, modes}

    def to_dict(self) -> dict:
        def parts(h):
            return {"real_m_per_N": np.real(h).tolist(), "imag_m_per_N": np.imag(h).tolist()}

        return {"case": self.case_name, "site": self.site, "point_m": self.point_m, "direction": self.direction,
                "curves": [{"speed_rpm": c["speed_rpm"], "frequency_Hz": np.asarray(c["frequency_Hz"]).tolist(),
                            "exact": parts(c["exact"]), "twin": parts(c["twin"]), "modes": c["modes"],
                            "static_compliance_m_per_N": c["static_compliance_m_per_N"]}
                           for c in self.curves]}

    @classmethod
    def from_dict(cls, data: dict) -> "FRFResult":
        def complex_of(d):
            return np.asarray(d["real_m_per_N"]) + 1j * np.asarray(d["imag_m_per_N"])

        curves = [{**c, "frequency_Hz": np.asarray(c["frequency_Hz"]), "exact": complex_of(c["exact"]),
                   "twin": complex_of(c["twin"])} for c in data["curves"]]
        return cls(data["case"], data["site"], data["point_m"], data["direction"], curves)

    def plot(self):
        return plots.frf(self.curves, f"Dynamic compliance, {self.case_name}: {self.site}\n"
                                      "(response vs excitation frequency, cf. thesis Fig. 4.8)")

    def files(self) -> dict[str, bytes]:
        table = io.StringIO()
        writer = csv.writer(table, lineterminator="\n")
        writer.writerow(["speed_rpm", "frequency_Hz", "exact_magnitude_m_per_N", "exact_phase_deg",
                         "twin_magnitude_m_per_N", "twin_phase_deg"])
        for c in self.curves:
            for f, e, t in zip(c["frequency_Hz"], c["exact"], c["twin"]):
                writer.writerow([c["speed_rpm"], f"{f:.9g}", f"{abs(e):.9g}", f"{np.degrees(np.angle(e)):.6f}",
                                 f"{abs(t):.9g}", f"{np.degrees(np.angle(t)):.6f}"])
        return {**super().files(), "frf.csv": table.getvalue().encode(), figure_name("frf"): figure_bytes(self.plot())}

    def headline(self):
        rows = [("case", self.case_name), ("site", self.site)]
        for c in self.curves:
            peak = int(np.argmax(np.abs(c["exact"])))
            rows.append((f"{c['speed_rpm']:g} rpm", f"static {in_unit(c['static_compliance_m_per_N'], 'nm_per_N'):.4g} nm/N, "
                         f"peak {in_unit(abs(c['exact'][peak]), 'nm_per_N'):.4g} nm/N at {c['frequency_Hz'][peak]:.2f} Hz"))
        return rows


def frf(case: Case, speeds: list[float], where: str = "tool", direction: str | None = None,
        on_speed=None) -> FRFResult:
    """The dynamic compliance at a site, exact (analytic) and twin (impulse + pencil).

    Parameters
    ----------
    case : Case
        The spindle and its tool.
    speeds : list of float
        Spindle speeds, rpm (one curve each).
    where : str
        "tool" (the tool tip) or "axis:H" (the spin axis H mm from the centre of mass).
    direction : str, optional
        "x", "y" or "z"; default the surface normal at the tool, x on the axis.
    on_speed : callable, optional
        Called once per speed done (for progress).

    Returns
    -------
    FRFResult
        Per speed the compliance H(f) in m/N over frequency (Hz), magnitude and phase,
        its modes and the static compliance (m/N).
    """
    point, n = site(case, where, direction)
    row = site_row(point, n)
    curves = []
    for speed in speeds:
        rotor = exact_rotor(case, speed)
        found = rotor_modes(rotor)
        grid = frequency_grid(found)
        modes = [{"mode": name, "frequency_Hz": m.frequency_Hz, "damping_ratio": m.damping_ratio, "whirl": m.whirl}
                 for name, m in found.items()]
        curves.append({"speed_rpm": speed, "frequency_Hz": grid,
                       "exact": rotor.receptance(2 * math.pi * grid, row, row),
                       "twin": twin_frf(case, speed, point, n, grid), "modes": modes,
                       "static_compliance_m_per_N": float(rotor.receptance(np.zeros(1), row, row)[0].real)})
        if on_speed is not None:
            on_speed()
    label = "tool tip" if where == "tool" else f"spin axis {where.removeprefix('axis:')} mm from the CoM"
    return FRFResult(case.name, f"{label}, along {'xyz'[int(np.argmax(np.abs(n)))]}", point.tolist(), n.tolist(), curves)
