"""ISO 230-7 spindle error motions, from a run's trajectory or a measured probe record.

A displacement sensor aimed at a target on the axis records d(φ) against the spindle
angle φ over many revolutions. Sensitive direction fixed: d is the target's motion along
a fixed axis (x); rotating: along a direction turning with the spindle (u = x cos φ +
y sin φ, the tool's surface normal in fly-cutting). Per ISO 230-7 / ANSI B89.3.4:
  - the fundamental (1×) is removed from radial, tilt and face motion: it is the target's
    centring (or squareness) error, not the axis's. Axial motion keeps it: an on-axis
    target has no centring error, so a 1× axial motion is the axis's own;
  - synchronous = the average over revolutions at each angle (the integer harmonics);
    asynchronous = the deviations from it;
  - each value is the difference in radii of two circles, concentric on the least-squares
    circle of the polar plot, that just enclose it. With the plot's base radius far above
    the nm motion and the 1× removed, the LSC centre is the plot's centre, so a value is
    the peak-to-valley of the motion (total, synchronous) or the widest band over angle
    (asynchronous).
Tilt error motion is the difference of two radial motions over their axial separation;
face motion is the axial motion of a point at a radius ρ on the face, z − ρ·β.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from twin.core.errors import CaseError
from twin.core.io import npz_bytes
from twin.core.rendering import figure_bytes, figure_name
from twin.core.results import Result
from twin.core.units import in_unit, rad_per_s_to_rpm, rpm_to_Hz, rpm_to_rad_per_s, to_si
from twin.model.kinematics import axis_point
from twin.model.process import owner
from twin.outputs import plots

MIN_SAMPLES_PER_REV = 64


def per_revolution(angle: np.ndarray, signal: np.ndarray, samples: int | None = None) -> np.ndarray:
    """The signal on a uniform angle grid, (revolutions, samples), whole revolutions only;
    by default as many samples per revolution as the record has (no peak lost between
    grid points), at least MIN_SAMPLES_PER_REV."""
    angle = np.asarray(angle, float) - angle[0]
    step = float(np.median(np.diff(angle)))
    samples = samples or max(MIN_SAMPLES_PER_REV, round(2 * math.pi / step))
    # n samples a step apart cover n steps of angle: the last sample starts the last step
    span = angle[-1] + step
    revolutions = int(math.floor(span / (2 * math.pi) + 1e-9))
    if revolutions < 2:
        raise CaseError(f"the record covers {angle[-1] / (2 * math.pi):.3g} revolutions; error motions need >= 2")
    grid = 2 * math.pi * np.arange(revolutions * samples) / samples
    return np.interp(grid, angle, signal).reshape(revolutions, samples)


def remove_fundamental(table: np.ndarray) -> np.ndarray:
    """The table less its least-squares 1× component a·cos φ + b·sin φ (the mean stays)."""
    phi = 2 * math.pi * np.arange(table.shape[1]) / table.shape[1]
    mean = table.mean(axis=0)
    a, b = 2 * np.mean(mean * np.cos(phi)), 2 * np.mean(mean * np.sin(phi))
    return table - (a * np.cos(phi) + b * np.sin(phi))[None, :]


def error_values(table: np.ndarray) -> dict[str, float]:
    """Total, synchronous and asynchronous error motion values of a (revolutions, samples)
    table, in its unit."""
    synchronous = table.mean(axis=0)
    return {"total": float(np.ptp(table)), "synchronous": float(np.ptp(synchronous)),
            "asynchronous": float(np.ptp(table, axis=0).max())}


@dataclass(frozen=True)
class Motion:
    """One error motion: its table on the angle grid (1× removed where the standard says)."""

    name: str
    unit: str  # "m" or "rad"
    table: np.ndarray  # (revolutions, samples)
    fundamental_removed: bool

    @property
    def values(self) -> dict[str, float]:
        return error_values(self.table)


def motion(name: str, unit: str, angle: np.ndarray, signal: np.ndarray, remove_1x: bool = True) -> Motion:
    table = per_revolution(angle, signal)
    return Motion(name, unit, remove_fundamental(table) if remove_1x else table, remove_1x)


def axis_motions(angle: np.ndarray, radial: dict[float, tuple[np.ndarray, np.ndarray]],
                 axial: np.ndarray | None = None, face: tuple[float, np.ndarray] | None = None) -> list[Motion]:
    """The error motions a set of probes allows. radial: axial position (m) -> (x, y) of the
    target there; axial: z on the axis; face: (radius, z at that radius on the face)."""
    found = []
    for h, (x, y) in sorted(radial.items(), reverse=True):
        found.append(motion(f"radial_fixed_x_at_{in_unit(h, 'mm'):g}mm", "m", angle, x))
        found.append(motion(f"radial_rotating_at_{in_unit(h, 'mm'):g}mm", "m", angle, x * np.cos(angle) + y * np.sin(angle)))
    if len(radial) >= 2:
        (h1, (x1, _)), (h2, (x2, _)) = sorted(radial.items(), reverse=True)[:2]
        found.append(motion("tilt_fixed_x", "rad", angle, (x1 - x2) / (h1 - h2)))
    if axial is not None:
        found.append(motion("axial", "m", angle, axial, remove_1x=False))
    if face is not None:
        found.append(motion(f"face_at_{in_unit(face[0], 'mm'):g}mm", "m", angle, face[1]))
    return found


def harmonic_spectrum(motion: Motion) -> tuple[np.ndarray, np.ndarray]:
    """One-sided amplitude spectrum of the whole record, in orders of the rotation (cycles
    per revolution): integer orders are synchronous, the rest asynchronous."""
    flat = motion.table.ravel()
    samples = motion.table.shape[1]
    amplitude = 2 * np.abs(np.fft.rfft(flat - flat.mean())) / flat.size
    orders = np.fft.rfftfreq(flat.size, d=1 / samples)
    return orders, amplitude


@dataclass(frozen=True, eq=False)
class ErrorMotionResult(Result):
    """The error motions of one record: error_motion.json holds the values (nm, µrad),
    error_motion.npz each motion's table on the angle grid (SI), from which load() rebuilds it."""

    FILE = "error_motion.json"
    TABLES = "error_motion.npz"
    source: str
    speed_rpm: float
    motions: list[Motion]
    # where the spindle angle came from (encoder, trigger, the record's fundamental, a run),
    # as error_motion.json reports it
    spindle_angle: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        return {"source": self.source, "speed_rpm": self.speed_rpm, "standard": "ISO 230-7",
                "spindle_angle": self.spindle_angle,
                "revolutions": int(self.motions[0].table.shape[0]),
                "motions": {m.name: {"fundamental_removed": m.fundamental_removed,
                                     **{f"{k}_{REPORT_UNITS[m.unit]}": in_unit(v, REPORT_UNITS[m.unit])
                                        for k, v in m.values.items()}}
                            for m in self.motions}}

    def plot_polar(self):
        return plots.error_motion_polar([(m.name, m.table, m.values) for m in self.motions if m.unit == "m"
                                         and not m.name.startswith("axial")],
                                        f"{self.source} at {self.speed_rpm:g} rpm")

    def plot_spectrum(self):
        return plots.error_motion_spectrum([(m.name, *harmonic_spectrum(m)) for m in self.motions if m.unit == "m"][:3],
                                           rpm_to_Hz(self.speed_rpm))

    @classmethod
    def load(cls, directory) -> "ErrorMotionResult":
        directory = Path(directory)
        data = json.loads((directory / cls.FILE).read_text())
        with np.load(directory / cls.TABLES, allow_pickle=False) as tables:
            motions = [Motion(name, "rad" if any(k.endswith("_urad") for k in entry) else "m", tables[name],
                              entry["fundamental_removed"]) for name, entry in data["motions"].items()]
        return cls(data["source"], data["speed_rpm"], motions, data.get("spindle_angle", {}))

    def files(self) -> dict[str, bytes]:
        return {**super().files(), self.TABLES: npz_bytes({m.name: m.table for m in self.motions}),
                figure_name("error_motion_polar"): figure_bytes(self.plot_polar()),
                figure_name("error_motion_spectrum"): figure_bytes(self.plot_spectrum())}

    def headline(self):
        return [(m.name, ", ".join(f"{k} {v:.4g}" for k, v in self.to_dict()["motions"][m.name].items()
                                   if k != "fundamental_removed")) for m in self.motions]


def from_trajectory(case, trajectory, second_mm: float | None = None) -> ErrorMotionResult:
    """Error motions of a run: targets on the axis at the tool's axial position and at a
    second one (default 100 mm nearer the rear), the axial motion, the face at the rotor
    radius, and the tool tip's motion along the surface normal at the cutting point."""
    s = case.spindle
    z_c = s.com_axial_offset
    _, tool = owner(case).tool_site()
    h_tool = tool[2] - z_c
    h_second = h_tool - 0.1 if second_mm is None else to_si(second_mm, "mm")
    z, beta = trajectory.position_m[:, 2], trajectory.tilt_rad[:, 1]
    angle = trajectory.spin_angle_rad

    def at(h):
        return axis_point(case, trajectory.position_m, trajectory.tilt_rad, h)

    motions = axis_motions(angle, {h_tool: at(h_tool), h_second: at(h_second)}, z, (s.radius, z - s.radius * beta))
    normal = owner(case).normal_axis
    motions.append(motion("tool_tip_along_surface_normal", "m", angle, trajectory.tool_tip_wp_m[:, normal]))
    return ErrorMotionResult(case.name, case.process.speed_rpm, motions,
                             {"source": "the run's spin angle", "speed_rpm": case.process.speed_rpm})


def from_signals(signals, source: str) -> ErrorMotionResult:
    """Error motions of a probe record at constant speed: x/y probe pairs at their axial
    positions, an on-axis z probe (axial), and a z probe at a radial position (face). The
    spindle angle comes from the record's encoder or once-per-revolution channel, else
    from the speed the record's fundamental shows (see spindle_angle)."""
    record = signals.record
    if record.speed_rpm <= 0:
        raise CaseError(f"speed_rpm = {record.speed_rpm}: error motions need the spindle turning")
    probes = {(c.direction, to_si(c.axial_position_mm, "mm"), to_si(c.radial_position_mm, "mm")): signals.data[name]
              for name, c in record.channels.items() if c.quantity == "displacement"}
    radial = {h: (v, probes[("y", h, 0.0)]) for (d, h, r), v in probes.items() if d == "x" and ("y", h, 0.0) in probes}
    axial = next((v for (d, _, r), v in probes.items() if d == "z" and r == 0), None)
    face = next(((r, v) for (d, _, r), v in probes.items() if d == "z" and r != 0), None)
    if not radial and axial is None and face is None:
        raise CaseError(f"{source}: no x/y probe pair at one axial position and no z probe")
    angle, found = spindle_angle(signals)
    motions = axis_motions(angle, radial, axial, face)
    if found["source"] == ESTIMATED:
        declared = rpm_to_rad_per_s(record.speed_rpm) * (signals.t - signals.t[0])
        found["asynchronous_with_declared_speed"] = {
            f"{m.name}_{REPORT_UNITS[m.unit]}": in_unit(m.values["asynchronous"], REPORT_UNITS[m.unit])
            for m in axis_motions(declared, radial, axial, face)}
    return ErrorMotionResult(source, found["speed_rpm"], motions, found)


REPORT_UNITS = {"m": "nm", "rad": "urad"}  # error_motion.json's units
ESTIMATED = "estimated from the record's fundamental"
# The fundamental is sought within this share of the declared speed: a spindle's speed
# servo holds it far closer (the Optoform's to 1e-5), a record's 1× resolution is 1/T.
SPEED_SEARCH = 0.02
GRID_PER_RESOLUTION = 4
# A declared speed the estimate differs from by more than this many of its standard
# uncertainties is wrong, and the estimate replaces it.
CONSISTENT_SIGMAS = 3.0
HARMONICS = 15  # the synchronous content a speed estimate fits, as the error-motion spectrum shows it


def spindle_angle(signals) -> tuple[np.ndarray, dict]:
    """The spindle angle at each sample and where it came from. An encoder channel: its
    unwrapped angle. A once-per-revolution channel: the line through its edges
    (_from_trigger). Neither: the declared speed, replaced by the one the record's
    synchronous content shows (fundamental_speed) where the two differ by more than
    CONSISTENT_SIGMAS of the estimate's standard uncertainty. A 0.01 % speed error turns a
    400 nm centring offset into ~16 nm of false asynchronous motion."""
    record, t = signals.record, signals.t - signals.t[0]
    declared = record.speed_rpm
    by_kind = {c.quantity: name for name, c in record.channels.items()}
    if "angle" in by_kind:
        angle = np.unwrap(signals.data[by_kind["angle"]])
        angle = angle - angle[0]
        speed = rad_per_s_to_rpm(float(np.polyfit(t, angle, 1)[0]))
        return np.abs(angle), {"source": f"encoder channel {by_kind['angle']!r}", "speed_rpm": abs(speed),
                               "declared_speed_rpm": declared}
    if "once_per_revolution" in by_kind:
        return _from_trigger(t, signals.data[by_kind["once_per_revolution"]], by_kind["once_per_revolution"], declared)
    displacement = [signals.data[n] for n, c in record.channels.items() if c.quantity == "displacement"]
    speed, std = fundamental_speed(t, displacement, declared)
    found = {"speed_rpm": speed, "speed_std_rpm": std, "declared_speed_rpm": declared,
             "relative_speed_error": (declared - speed) / speed}
    if abs(speed - declared) <= CONSISTENT_SIGMAS * std:
        # the record agrees with its declared speed: nothing to correct
        return rpm_to_rad_per_s(declared) * t, {**found, "source": "declared (the record's fundamental agrees)",
                                                  "speed_rpm": declared, "estimated_speed_rpm": speed}
    return rpm_to_rad_per_s(speed) * t, {**found, "source": ESTIMATED}


def _from_trigger(t: np.ndarray, pulse: np.ndarray, name: str, declared: float) -> tuple[np.ndarray, dict]:
    """The angle from a once-per-revolution trigger: its rising edges (threshold half-way
    between its extremes, the crossing interpolated) against their revolution count, a
    least-squares line (the speed and the zero angle). A sampled edge is known to a sample,
    so the line through all of them holds the angle far closer than any one interval; the
    edges' scatter about it (speed variation and that sampling) is reported."""
    level = 0.5 * (pulse.min() + pulse.max())
    rising = np.flatnonzero((pulse[:-1] < level) & (pulse[1:] >= level))
    if len(rising) < 3:
        raise CaseError(f"channels.{name}: {len(rising)} once-per-revolution pulses; the angle needs >= 3")
    edges = t[rising] + (level - pulse[rising]) / (pulse[rising + 1] - pulse[rising]) * (t[rising + 1] - t[rising])
    turns = np.arange(len(edges), dtype=float)
    period, first = np.polyfit(turns, edges, 1)
    scatter = float(np.std(edges - (first + period * turns)))
    angle = 2 * math.pi * (t - t[0]) / period
    return angle, {"source": f"once-per-revolution channel {name!r}", "speed_rpm": float(60 / period),
                   "declared_speed_rpm": declared, "pulses": int(len(edges)),
                   "edge_scatter_rad": 2 * math.pi * scatter / period}


def fundamental_speed(t: np.ndarray, signals: list[np.ndarray], declared_rpm: float) -> tuple[float, float]:
    """The spindle speed (rpm) a record's synchronous content shows, and its standard
    uncertainty. The probe with the strongest 1× (a centring offset's) is fitted by least
    squares with a sum of the first HARMONICS harmonics of one rotation frequency ω (the
    synchronous motion is made of them, and each informs ω): separable least squares, the
    harmonics' amplitudes solved for each ω, ω found on a grid at a quarter of the record's
    resolution 1/T within SPEED_SEARCH of the declared speed (the misfit's valley is 1/T
    wide) and refined between its neighbours; σ from the full Jacobian and the residual
    (the asynchronous motion and the noise)."""
    from scipy.optimize import minimize_scalar

    omega0 = rpm_to_rad_per_s(declared_rpm)
    steps = int(2 * SPEED_SEARCH * omega0 * t[-1] / (2 * math.pi) * GRID_PER_RESOLUTION) + 3
    grid = omega0 * (1 + np.linspace(-SPEED_SEARCH, SPEED_SEARCH, steps))
    harmonics = np.arange(1, HARMONICS + 1)

    def design(w):
        turns = np.exp(1j * w * t)[:, None] ** harmonics
        return np.column_stack([turns.real, turns.imag, np.ones_like(t)])

    def solved(y, w):
        coef, *_ = np.linalg.lstsq(design(w), y, rcond=None)
        return coef

    def one_x(y, w):
        coef = solved(y, w)
        return math.hypot(coef[0], coef[HARMONICS])

    y = max(signals, key=lambda v: one_x(v - v.mean(), omega0))
    y = (y - y.mean()) / np.std(y)

    def misfit(w):
        return float(np.sum((design(w) @ solved(y, w) - y) ** 2))

    k = int(np.argmin([misfit(w) for w in grid]))
    lo, hi = grid[max(k - 1, 0)], grid[min(k + 1, len(grid) - 1)]
    w = minimize_scalar(misfit, bounds=(lo, hi), method="bounded",
                        options={"xatol": 1e-12 * omega0, "maxiter": 200}).x
    columns = design(w)
    coef, *_ = np.linalg.lstsq(columns, y, rcond=None)
    cos, sin = columns[:, :HARMONICS], columns[:, HARMONICS:2 * HARMONICS]
    a, b = coef[:HARMONICS], coef[HARMONICS:2 * HARMONICS]
    d_omega = (t[:, None] * harmonics) * (b * cos - a * sin)
    jac = np.column_stack([d_omega.sum(axis=1), columns])
    scale = np.linalg.norm(jac, axis=0)  # columns of one size: pinv's cut-off then drops no parameter
    residual = columns @ coef - y
    cov = (residual @ residual / max(len(t) - jac.shape[1], 1)
           * np.linalg.pinv((jac / scale).T @ (jac / scale)) / np.outer(scale, scale))
    to_rpm = rad_per_s_to_rpm(1.0)
    return float(w * to_rpm), float(math.sqrt(max(cov[0, 0], 0.0)) * to_rpm)
