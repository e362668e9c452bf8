"""Cutting-force laws -> the wrench applied to the rotor over every time step.

Every law here is a function of time only (the commanded spindle angle, not the
simulated one), so the whole force history is known before the run: the step loop
and `mujoco.rollout` consume the same array, and the analytic models can take it as
a zero-order-hold input. Each row is the *step average* over [t_k, t_k + dt], so a
pulse that starts or ends inside a step still delivers exactly F·τ.

Where and along which axes the force acts, and when the tool is in the cut, is the
process's (twin.model.process); this module says how large the force is.
"""

from __future__ import annotations

import csv
import math
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from twin.core.errors import CaseError
from twin.core.units import to_si
from twin.model.case import Case
from twin.model.kinematics import nominal_com, nominal_spin_angle
from twin.model.line_cycle import line_plan
from twin.model.process import owner
from twin.model.sections import RasterMilling

# The chip-area model's default specific forces are the thesis's forces over the chip of
# the conditions at which it quotes them (the process's reference_chip).
THESIS_FORCES_N = np.array([0.05, 0.05, 0.003])


@dataclass(frozen=True)
class StepForces:
    """Step-averaged wrench on the rotor, world frame, moment about the CoM."""

    t_edges: np.ndarray  # (n+1,) step boundaries, s
    force: np.ndarray  # (n, 3) N
    moment: np.ndarray  # (n, 3) N·m

    @property
    def wrench(self) -> np.ndarray:
        """(n, 6) rows as MuJoCo's xfrc_applied expects: force then torque."""
        return self.wrench_rows(0, len(self.force))

    def wrench_rows(self, begin: int, end: int) -> np.ndarray:
        """Rows begin … end − 1 of `wrench`, without building all of it."""
        return np.hstack([self.force[begin:end], self.moment[begin:end]])

    def impulse(self) -> np.ndarray:
        return (self.force * np.diff(self.t_edges)[:, None]).sum(axis=0)


# --- magnitudes --------------------------------------------------------------------

def chip_area(depth: float, pitch: float, nose_radius: float) -> float:
    """Uncut chip cross-section of a round-nose tool in steady cutting.

    Each pass removes a strip of width `pitch` down to `depth`, less the scallop the
    pass leaves behind: A = pitch·depth − ∫_{−p/2}^{p/2} (R − √(R²−u²)) du."""
    r, half = nose_radius, pitch / 2
    scallop = 2 * (r * half - 0.5 * (half * math.sqrt(r * r - half * half) + r * r * math.asin(half / r)))
    return pitch * depth - scallop


def specific_forces_N_per_m2(case: Case) -> np.ndarray:
    """K_i of F_i = K_i·A_chip; default: the thesis forces over the thesis chip."""
    given = (case.forces.specific_main_N_per_mm2, case.forces.specific_thrust_N_per_mm2,
             case.forces.specific_feed_N_per_mm2)
    ref = owner(case).reference_chip
    default = THESIS_FORCES_N / chip_area(ref["depth"], ref["pitch"], ref["nose_radius"])
    return np.array([d if g is None else to_si(g, "N_per_um") for g, d in zip(given, default)])


def mean_magnitudes_N(case: Case) -> np.ndarray:
    """(Fm, Ft, Fr) while cutting."""
    forces = case.forces
    if forces.model == "recorded":
        raise CaseError("forces.model = 'recorded': a recorded force has no constant magnitudes")
    if forces.model == "none":
        return np.zeros(3)
    if forces.model == "chip_area":
        p = case.process
        return specific_forces_N_per_m2(case) * chip_area(p.depth, p.chip_feed, p.nose_radius)
    return np.array([forces.main_N, forces.thrust_N, forces.feed_N])


def engagement(case: Case, t_edges: np.ndarray) -> np.ndarray:
    """Fraction of each step during which the tool is in the cut."""
    if not owner(case).intermittent:
        return np.ones(len(t_edges) - 1)
    return np.diff(engaged_time(contact_windows(case, t_edges[-1]), t_edges)) / np.diff(t_edges)


def contact_windows(case: Case, t_end: float) -> np.ndarray:
    """(k, 2) start/end times of the fly-cutter's contacts up to t_end.

    Contact while the tip angle is within the half angle w of π (the tip nearest the
    workpiece plane x = −(d1 − d0)); with a line cycle (twin.model.line_cycle) only in the
    revolutions that cut a line, and only while the tip is over the workpiece."""
    process: RasterMilling = case.process
    w = process.contact_half_angle
    phi_end = float(nominal_spin_angle(case, np.array([t_end]))[0])
    revolutions = np.arange(0, math.floor((phi_end - math.pi + w) / (2 * math.pi)) + 1)
    plan = line_plan(case)
    if plan is None:
        angles = np.column_stack([math.pi - w + 2 * math.pi * revolutions,
                                  math.pi + w + 2 * math.pi * revolutions])
    else:  # the line cycle's contacts only, partial chips at the line ends
        mask, windows = plan.in_cut(revolutions)
        angles = math.pi + 2 * math.pi * revolutions[mask][:, None] + case.omega * windows
        angles = angles[angles[:, 1] > angles[:, 0]]
    return _invert_spin_angle(case, angles, t_end)


def _invert_spin_angle(case: Case, angles: np.ndarray, t_end: float) -> np.ndarray:
    if case.simulation.start != "standstill":
        return angles / case.omega
    # The spin-up angle is monotone in t: bisection to the last bit, all windows at once.
    lo = np.zeros_like(angles)
    hi = np.full_like(angles, t_end + 1.0)
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        below = nominal_spin_angle(case, mid) < angles
        lo = np.where(below, mid, lo)
        hi = np.where(below, hi, mid)
    return 0.5 * (lo + hi)


def engaged_time(windows: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Total contact time in [0, t] for each t, from sorted disjoint windows."""
    if len(windows) == 0:
        return np.zeros_like(t)
    lengths = windows[:, 1] - windows[:, 0]
    completed = np.concatenate([[0.0], np.cumsum(lengths)])
    j = np.searchsorted(windows[:, 0], t, side="right")  # windows started by t
    current = np.clip(t - windows[np.maximum(j - 1, 0), 0], 0.0, lengths[np.maximum(j - 1, 0)])
    return completed[np.maximum(j - 1, 0)] + np.where(j > 0, current, 0.0)


def fluctuation_factor(case: Case, n_steps: int, dt: float) -> np.ndarray:
    """1 + r(t): seeded band-limited Gaussian r with the case's RMS, one per step.

    One factor scales all three components, since chip-thickness and material
    variations change them together."""
    rms = case.forces.fluctuation_rms_percent / 100
    if rms == 0 or n_steps < 2:
        return np.ones(n_steps)
    rng = np.random.default_rng(case.forces.fluctuation_seed)
    spectrum = np.fft.rfft(rng.standard_normal(n_steps))
    freqs = np.fft.rfftfreq(n_steps, dt)
    spectrum[(freqs > case.forces.fluctuation_bandwidth_Hz) | (freqs == 0)] = 0.0
    r = np.fft.irfft(spectrum, n_steps)
    power = np.mean(r**2)
    if power == 0:
        raise CaseError(f"forces.fluctuation_bandwidth_Hz = {case.forces.fluctuation_bandwidth_Hz}: below "
                        f"1/{n_steps * dt:.4g} s, the lowest frequency this run can hold")
    return 1.0 + r * (rms / np.sqrt(power))


# --- recorded forces ----------------------------------------------------------------

def read_force_record(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """t_s and (Fx_N, Fy_N, Fz_N) on the rotor, spindle frame, from CSV or NPZ."""
    columns = ("t_s", "Fx_N", "Fy_N", "Fz_N")
    if not path.is_file():
        raise CaseError(f"forces.record_file = {str(path)!r}: no such file")
    try:
        if path.suffix == ".npz":
            with np.load(path, allow_pickle=False) as data:
                table = np.column_stack([np.asarray(data[c], dtype=float) for c in columns])
        else:
            with path.open(newline="") as handle:
                rows = list(csv.DictReader(handle))
            table = np.array([[float(row[c]) for c in columns] for row in rows])
    except (KeyError, ValueError, TypeError, csv.Error) as exc:
        raise CaseError(
            f"forces.record_file = {str(path)!r}: needs numeric columns {', '.join(columns)} ({exc})"
        ) from None
    except (OSError, EOFError, zipfile.BadZipFile, UnicodeDecodeError) as exc:
        raise CaseError(f"forces.record_file = {str(path)!r}: cannot be read ({exc})") from None
    if table.ndim != 2 or table.shape[0] < 2 or table.shape[1] != len(columns):
        raise CaseError(f"forces.record_file = {str(path)!r}: needs >= 2 rows of {', '.join(columns)}, "
                        f"found {table.shape[0] if table.ndim == 2 else 0}")
    t, f = table[:, 0], table[:, 1:]
    if not np.all(np.diff(t) > 0) or not np.all(np.isfinite(table)):
        raise CaseError(
            f"forces.record_file = {str(path)!r}: t_s must be strictly increasing with >= 2 "
            "finite rows"
        )
    return t, f


def _record_integral(t: np.ndarray, f: np.ndarray, at: np.ndarray) -> np.ndarray:
    """∫_{t0}^{at} F dt of the piecewise-linear record, exactly."""
    dt = np.diff(t)[:, None]
    cumulative = np.vstack([np.zeros((1, 3)), np.cumsum(0.5 * (f[1:] + f[:-1]) * dt, axis=0)])
    i = np.clip(np.searchsorted(t, at, side="right") - 1, 0, len(t) - 2)
    s = (at - t[i])[:, None]
    slope = (f[i + 1] - f[i]) / dt[i]
    return cumulative[i] + f[i] * s + 0.5 * slope * s**2


def recorded_force(case: Case, t_edges: np.ndarray) -> np.ndarray:
    t, f = read_force_record(Path(case.forces.record_file))
    if t[0] > t_edges[0] or t[-1] < t_edges[-1]:
        raise CaseError(
            f"forces.record_file = {case.forces.record_file!r}: covers {t[0]:.6g}..{t[-1]:.6g} s "
            f"but the simulation needs 0..{t_edges[-1]:.6g} s (simulation.duration_s)"
        )
    return np.diff(_record_integral(t, f, t_edges), axis=0) / np.diff(t_edges)[:, None]


# --- the wrench --------------------------------------------------------------------

BLOCK_STEPS = 65536


def step_forces(case: Case, t_edges: np.ndarray) -> StepForces:
    """The step-averaged wrench for every step between consecutive t_edges."""
    n = len(t_edges) - 1
    if case.forces.model == "none":  # a free or unbalance-only run: nothing to fluctuate
        return StepForces(t_edges=t_edges, force=np.zeros((n, 3)), moment=np.zeros((n, 3)))
    t_mid = 0.5 * (t_edges[1:] + t_edges[:-1])
    if case.forces.model == "recorded":
        force = recorded_force(case, t_edges)
    else:
        mean = mean_magnitudes_N(case) @ owner(case).force_axes
        force = engagement(case, t_edges)[:, None] * mean[None, :]
    force = force * fluctuation_factor(case, n, case.dt)[:, None]
    material = case.material
    if material is not None and material.crystal_force_variation_percent:
        # the crystal turns with the spindle: the workpiece angle under the tool is −φ_spin
        force = force * material.force_factor(-nominal_spin_angle(case, t_mid))[:, None]
    moment = np.zeros_like(force)
    process = owner(case)
    # No force, no moment: free and unbalance-only runs skip the levers. Blocks keep the
    # levers' temporaries small in long runs.
    for start in range(0, n, BLOCK_STEPS) if force.any() else ():
        block = slice(start, start + BLOCK_STEPS)
        lever = process.contact_point(t_mid[block]) - nominal_com(case, t_mid[block])
        moment[block] = np.cross(lever, force[block])
    return StepForces(t_edges=t_edges, force=force, moment=moment)
