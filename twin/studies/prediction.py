"""Roughness prediction at one (speed, depth of cut): any engine, from rest or steady.

UPDT (thesis Eq. 5-9): the engine's trajectory over the patch, its tool-tip height
(axial motion + tilt at d1) swept into the turning heightmap.
UPRM (Eq. 5-19…5-23): the vibration state at every contact, then the scallops. The
exact and thesis engines step from contact to contact with the exact one-revolution map
of a rectangular pulse (matrix exponentials: contact half, contact half, free flight),
so a sweep point costs a few small matrix products per revolution; the twin integrates.

Material offsets (the thesis's "modified" prediction) add pile-up at the feed and raster
cusps and elastic swelling to the heights: Rt + pile-up_feed + pile-up_raster + swelling.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Literal

import numpy as np
from scipy.linalg import expm

from surface.generate import heightmap, patch_case
from surface.metrology.metrics import roughness_nm
from surface.raster import contact_times, contact_vibration, layout, patch_contacts, raster_surface
from twin.core.results import Result
from twin.core.units import DOF, DOF_TABLE, in_unit, to_si
from twin.engines import thesis
from twin.engines.exact import exact_rotor
from twin.engines.linear import LinearRotor
from twin.engines.registry import engine as run_engine
from twin.model.case import Case, load_case_like
from twin.model.forces import mean_magnitudes_N
from twin.model.line_cycle import line_plan
from twin.model.process import owner
from twin.model.sections import Patch

Engine = Literal["exact", "twin", "thesis"]
# Profile values along the feed (ISO 4287) and the areal ones (ISO 25178); the thesis's
# "Rt" of a milled surface (Eq. 5-17: arc cusp + nose cusp) is the areal St.
ROW_ROUGHNESS = ("Ra_nm", "Rq_nm", "Rz_nm", "Rt_nm", "Sa_nm", "Sq_nm", "Sz_nm", "St_nm")
# The patch every prediction cuts: small, so a sweep point is cheap, but with several
# cusps each way.
PREDICTION_PATCH = {"turning": Patch(name="predict", radius_mm=3.0, feed_mm=0.04, cross_mm=0.3),
                    "raster_milling": Patch(name="predict", feed_mm=0.1, cross_mm=0.03)}


@dataclass(frozen=True)
class MaterialOffsets:
    """Thesis Ch. 6 'modified' prediction: pile-up 1–2 nm (feed), 12–15 nm (raster),
    swelling ~20 nm."""

    pile_up_feed_nm: float = 0.0
    pile_up_raster_nm: float = 0.0
    swelling_nm: float = 0.0

    @property
    def total_nm(self) -> float:
        return self.pile_up_feed_nm + self.pile_up_raster_nm + self.swelling_nm


@dataclass(frozen=True)
class Prediction(Result):
    """Predicted roughness and contact vibration at one (speed, depth of cut)."""

    FILE = "prediction.json"
    speed_rpm: float
    depth_um: float
    engine: str
    start: str
    roughness: dict
    vibration_at_contact: dict  # per DOF, nm or µrad: peak |q| at the contacts
    normal_at_contact_nm: float  # peak |surface-normal tool-tip displacement| over the whole cut
    patch: str = PREDICTION_PATCH["raster_milling"].name
    patch_time_s: float | None = None  # when the patch centre is cut, from the cut's start
    # the normal displacement at the patch's own contacts: mean, min, max
    normal_at_patch_nm: dict | None = None
    # with a line cycle: St of the same patch in the periodic line-cycle state, beside the
    # cut's own (from rest it also carries the start-of-cut transient)
    steady_St_nm: float | None = None

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict) -> "Prediction":
        return cls(**data)

    def headline(self):
        r = self.roughness
        at_patch = self.normal_at_patch_nm or {}
        return [("engine", self.engine), ("speed (rpm)", self.speed_rpm), ("depth of cut (µm)", self.depth_um),
                ("patch", f"{self.patch}, cut {self.patch_time_s:.4g} s into the cut"),
                ("St (nm)", r["St_nm"]), ("Sa (nm)", r["Sa_nm"]),
                ("normal offset at the patch's contacts (nm)",
                 f"{at_patch.get('mean', math.nan):.4g} (range {at_patch.get('min', math.nan):.4g} to "
                 f"{at_patch.get('max', math.nan):.4g})"),
                ("peak normal vibration over the whole cut (nm)", self.normal_at_contact_nm),
                *([("St in the periodic line cycle (nm)", self.steady_St_nm)] if self.steady_St_nm is not None else [])]

    def row(self) -> dict:
        modified = {k: v for k, v in self.roughness.items() if k.endswith("_modified_nm")}
        return {"speed_rpm": self.speed_rpm, "depth_um": self.depth_um, "engine": self.engine,
                "start": self.start, **{k: self.roughness[k] for k in ROW_ROUGHNESS}, **modified,
                "normal_at_contact_nm": self.normal_at_contact_nm,
                **{f"peak_{dof}_{DOF[dof].unit}": v for dof, v in self.vibration_at_contact.items()},
                "patch": self.patch, "patch_time_s": self.patch_time_s,
                **{f"normal_at_patch_{k}_nm": v for k, v in (self.normal_at_patch_nm or {}).items()},
                **({"steady_St_nm": self.steady_St_nm} if self.steady_St_nm is not None else {})}


def tip_jacobian(case: Case) -> np.ndarray:
    """Tool-tip displacement (workpiece frame) per q at the arc bottom (tip at (−d1, 0, h)):
    (α, β, 0) × (−d1, 0, h) = (β h, −α h, β d1)."""
    h, d1 = case.face_z, case.process.swing_radius
    return np.array([[1, 0, 0, 0, h], [0, 1, 0, -h, 0], [0, 0, 1, 0, d1]], dtype=float)


def _pulse(case: Case, engine: Engine) -> tuple[LinearRotor, np.ndarray]:
    if engine == "thesis":
        return thesis.thesis_rotor(case.spindle, case.process.speed_rpm), thesis.pulse_load(case)
    force = mean_magnitudes_N(case) @ owner(case).force_axes
    moment = np.cross(np.array([-case.process.swing_radius, 0.0, case.face_z]), force)
    return exact_rotor(case), np.concatenate([force, moment[:2]])


def _stretch(rotor: LinearRotor, f: np.ndarray, duration: float, forced: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """x ↦ Φx + g over `duration`, the force f held (forced) or none: Φ = e^{A·d},
    g = A⁻¹(Φ − I)·B·f."""
    a, b = rotor.state_matrix, rotor.input_matrix
    phi = expm(a * duration)
    return phi, (np.linalg.solve(a, (phi - np.eye(len(a))) @ b @ f) if forced else np.zeros(len(a)))


def contact_states(case: Case, engine: Engine, count: int) -> np.ndarray:
    """(count, 10) states (q, q̇) at successive arc bottoms, exact pulse-to-pulse map."""
    rotor, f = _pulse(case, engine)
    tau, period = case.process.contact_time, 2 * math.pi / case.omega
    size = len(rotor.state_matrix)
    half, half_drive = _stretch(rotor, f, tau / 2)
    flight, _ = _stretch(rotor, f, period - tau)
    # bottom -> bottom: second half of the pulse, free flight, first half of the next pulse
    monodromy = half @ flight @ half
    drive = half @ flight @ half_drive + half_drive
    if case.simulation.start == "steady":
        first = np.linalg.solve(np.eye(size) - monodromy, drive)
    else:
        first = half_drive  # from rest: the first half pulse
    states = np.empty((count, size))
    states[0] = first
    for k in range(1, count):
        states[k] = monodromy @ states[k - 1] + drive
    return states


def line_cycle_states(case: Case, engine: Engine, revolutions: np.ndarray) -> np.ndarray:
    """(len(revolutions), 10) states at the arc bottoms of the given revolutions under the
    line cycle's pulse train (twin.model.line_cycle), exactly: each bottom-to-bottom revolution
    is free flight and held-force stretches where its contacts' windows lie, composed from
    matrix exponentials (one set per distinct window pattern). From rest, or from the
    periodic line-cycle steady state x* = (I − Φ)⁻¹g of the map over one period of the
    pulse train (one line cycle, two for zig-zag; SPEC §13)."""
    rotor, f = _pulse(case, engine)
    size, revolution = len(rotor.state_matrix), 2 * math.pi / case.omega
    plan = line_plan(case)
    period = plan.period

    def compose(pieces):
        """x ↦ Mx + d over consecutive (duration, forced) pieces."""
        m, d = np.eye(size), np.zeros(size)
        for duration, forced in pieces:
            if duration > 0:
                phi, g = _stretch(rotor, f, duration, forced)
                m, d = phi @ m, phi @ d + g
        return m, d

    maps: dict = {}

    def window_map(now, ahead):
        """Bottom to bottom between a contact window `now` and the next one `ahead` (None
        out of the cut): the rest of this contact's window, free flight, the next contact's
        window up to its bottom."""
        if (now, ahead) not in maps:
            pieces, done = [], 0.0
            if now is not None and now[1] > 0:
                lo = max(now[0], 0.0)
                pieces += [(lo, False), (now[1] - lo, True)]
                done = now[1]
            if ahead is not None and ahead[0] < 0:
                hi = min(ahead[1], 0.0)
                pieces += [(revolution + ahead[0] - done, False), (hi - ahead[0], True), (-hi, False)]
            else:
                pieces.append((revolution - done, False))
            maps[now, ahead] = compose(pieces)
        return maps[now, ahead]

    # One map per revolution of the period (0 … period − 1), its window pattern read once.
    windows = [plan.window(r) for r in range(period)]
    by_revolution = [window_map(windows[r], windows[(r + 1) % period]) for r in range(period)]

    first = plan.window(0)
    start = compose([(min(first[1], 0.0) - first[0], True)])[1] if first[0] < 0 else np.zeros(size)
    if case.simulation.start == "steady":
        m, d = np.eye(size), np.zeros(size)
        for mr, dr in by_revolution:
            m, d = mr @ m, mr @ d + dr
        start = np.linalg.solve(np.eye(size) - m, d)
    wanted = np.asarray(revolutions)
    states = np.empty((len(wanted), size))
    x = start
    order = np.argsort(wanted)
    r = 0
    for i in order:
        while r < wanted[i]:
            mr, dr = by_revolution[r % period]
            x = mr @ x + dr
            r += 1
        states[i] = x
    return states


def pulse_map_applies(case: Case) -> bool:
    """The contact-to-contact map holds for identical rectangular pulses on a rotor with no
    other input: constant or chip-area forces without fluctuation, and no static or couple unbalance."""
    f = case.forces
    return f.model in ("constant", "chip_area", "none") and f.fluctuation_rms_percent == 0 and case.spindle.balanced


def _raster_prediction(case: Case, engine: Engine, patch: Patch) -> tuple[dict, np.ndarray, np.ndarray]:
    plan = layout(case, patch)
    count = plan.contacts_per_line * plan.lines
    if engine == "thesis":
        thesis.require_supported(case)
    if engine == "twin" or not pulse_map_applies(case):
        # Recorded or fluctuating forces and unbalance: integrate the whole cut instead.
        cut = patch_case(case, patch)
        traj = run_engine(engine)(cut)
        at_bottom, rate = contact_vibration(cut, traj, plan)
        q = np.column_stack([np.interp(contact_times(case, plan), traj.t_s, traj.dofs[:, i])
                             for i in range(5)])
    else:
        states = (contact_states(case, engine, count) if line_plan(case) is None
                  else line_cycle_states(case, engine, plan.revolutions(case, count)))
        jac = tip_jacobian(case)
        q = states[:, :5]
        at_bottom, rate = q @ jac.T, states[:, 5:] @ jac.T
    surface = raster_surface(case, patch, at_bottom, rate)
    inside, when = patch_contacts(case, patch)
    return roughness_nm(surface), q, at_bottom, at_bottom[inside, 0], when


def _turning_prediction(case: Case, engine: Engine, patch: Patch):
    cut = patch_case(case, patch)
    traj = run_engine(engine)(cut)
    surface = heightmap(cut, traj, patch)
    normal = traj.tool_tip_wp_m[:, 2:3] - np.median(traj.tool_tip_wp_m[:, 2])
    radius = owner(cut).contact_point(traj.t_s)[:, 1]  # the tool's, feeding inward
    inside = np.abs(radius - to_si(patch.radius_mm, "mm")) <= to_si(patch.feed_mm, "mm") / 2
    when = float(np.interp(-to_si(patch.radius_mm, "mm"), -radius, traj.t_s))
    return roughness_nm(surface), traj.dofs - np.median(traj.dofs, axis=0), normal, normal[inside, 0], when


# UPDT sweeps the engine's trajectory into the turning heightmap; UPRM needs only the
# vibration at each contact.
RUNNERS = {"turning": _turning_prediction, "raster_milling": _raster_prediction}


def evaluated_patch(case: Case) -> Patch:
    """The patch predict evaluates: the case's surface.evaluate_patch; else, cut with a
    line cycle, the case's first patch (where it lies on the part); else the built-in
    window of its process (the back-to-back idealisation's numbers stay those it always had)."""
    chosen = case.surface.evaluate_patch
    if chosen:
        return next(p for p in case.surface.patches if p.name == chosen)
    if line_plan(case) is not None and case.surface.patches:
        return case.surface.patches[0]
    return PREDICTION_PATCH[owner(case).kind]


def predict(case: Case, engine: Engine = "exact", speed_rpm: float | None = None,
            depth_um: float | None = None, offsets: MaterialOffsets = MaterialOffsets()) -> Prediction:
    """Predicted roughness at one spindle speed and depth of cut.

    Parameters
    ----------
    case : Case
        The spindle and cut.
    engine : {"exact", "twin", "thesis"}
        The vibration model.
    speed_rpm : float, optional
        Spindle speed, rpm (default: the case's).
    depth_um : float, optional
        Depth of cut, µm (default: the case's).
    offsets : MaterialOffsets
        Pile-up and swelling (nm) added for the "modified" values.

    Returns
    -------
    Prediction
        R- and S-parameters (nm) of the evaluated patch, the peak vibration at the
        contacts (nm, µrad), the normal offset at the patch's contacts (nm), when the patch
        is cut (s) and, with a line cycle, St in the periodic line cycle (nm).
    """
    run_engine(engine)  # an unknown engine is refused before any work
    overrides = {k: v for k, v in (("speed_rpm", speed_rpm), ("depth_um", depth_um)) if v is not None}
    point = load_case_like(case, {"process": overrides}) if overrides else case
    patch = evaluated_patch(point)
    roughness, q, normal, at_patch, when = RUNNERS[owner(point).kind](point, engine, patch)
    if offsets.total_nm:
        roughness = {**roughness, **{f"{k}_modified_nm": roughness[f"{k}_nm"] + offsets.total_nm
                                     for k in ("Rt", "Rz", "St")}}
    peaks = {dof.name: float(np.abs(q[:, i]).max() * dof.scale) for i, dof in enumerate(DOF_TABLE)}
    steady = None
    if line_plan(point) is not None:
        steady = (roughness["St_nm"] if point.simulation.start == "steady" else
                  RUNNERS[owner(point).kind](load_case_like(point, {"simulation": {"start": "steady"}}),
                                             engine, patch)[0]["St_nm"])
    return Prediction(speed_rpm=point.process.speed_rpm, depth_um=point.process.depth_um, engine=engine,
                      start=point.simulation.start, roughness=roughness, vibration_at_contact=peaks,
                      normal_at_contact_nm=float(in_unit(np.abs(normal[:, 0]).max(), "nm")), patch=patch.name,
                      patch_time_s=when, normal_at_patch_nm={"mean": float(in_unit(at_patch.mean(), "nm")),
                                                             "min": float(in_unit(at_patch.min(), "nm")),
                                                             "max": float(in_unit(at_patch.max(), "nm"))},
                      steady_St_nm=steady)
