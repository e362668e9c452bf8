"""The raster line cycle (SPEC §13): which revolutions carry a contact, and how much of each.

Horizontal raster: the slide feeds the workpiece f per revolution along the line while the
fly-cutter's arc, of half chord c = d1·sin w on the workpiece plane (w the contact half
angle), sweeps the feed direction once per revolution. Along the line's feed coordinate s
(the workpiece spans 0 ≤ s ≤ L) contact k bottoms out at s_k = s_0 + k·f, with the first
bottom s_0 = f/2 − c: that contact engages by half a feed pitch. During contact k the tip
runs over s_k ± c (up-cutting: from s_k − c to s_k + c, at s_k + d1·sin(θ − π) at spindle
angle θ; down-cutting the other way), so a contact whose chord overhangs an edge is a
partial chip: in the cut only while its tip is over the workpiece, with the full chip's
force (the chip-area model's chip is the steady one). Contacts k = 0 … K−1 reach the
workpiece; then the tool is out of the cut for the return stroke and step-over, G whole
revolutions (the next line enters on the first revolution after), and line j's contact k
is revolution j·(K + G) + k. Zig-zag lines alternate direction: an odd line enters from the
far edge (its own s measured from there) and, its feed reversed, cuts the other way (an
up-cut line's return is down-cut), with only the step-over between lines.

Without a line cycle (the back-to-back idealisation) every revolution carries a full
contact, and revolution = contact index.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from twin.core.units import rpm_to_Hz
from twin.model.case import Case


@dataclass(frozen=True)
class LinePlan:
    """K contacts per line, then G revolutions out of the cut; each contact's time in the
    cut relative to its arc bottom, (lines in the pattern, K, 2) [start, end] (a full chip
    ±τ/2): one line's for unidirectional lines, two (there and back) for zig-zag."""

    contacts: int
    gap: int
    first_bottom: float  # s_0, m along the line's own feed from the edge it enters
    windows_s: np.ndarray

    @property
    def cycle(self) -> int:
        """Revolutions from one line's first contact to the next line's."""
        return self.contacts + self.gap

    @property
    def period(self) -> int:
        """Revolutions after which the pulse train repeats."""
        return self.cycle * len(self.windows_s)

    @property
    def zigzag(self) -> bool:
        return len(self.windows_s) == 2

    def revolution(self, line, k):
        """The revolution in which line `line` makes its contact k."""
        return np.asarray(line) * self.cycle + np.asarray(k)

    def in_cut(self, revolutions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(mask, windows): which revolutions carry a contact, and the windows of those."""
        line, k = np.divmod(revolutions, self.cycle)
        mask = k < self.contacts
        return mask, self.windows_s[line[mask] % len(self.windows_s), k[mask]]

    def window(self, revolution: int) -> tuple[float, float] | None:
        """One revolution's contact window (None out of the cut)."""
        line, k = divmod(int(revolution), self.cycle)
        return tuple(self.windows_s[line % len(self.windows_s), k]) if k < self.contacts else None


def _windows(s: np.ndarray, half: float, d1: float, length: float, up: bool) -> np.ndarray:
    """(K, 2) bottom-relative angles over which the tip is over the workpiece: up-cutting
    the tip runs from s_k − c to s_k + c along the line's feed, down-cutting back."""
    low = np.arcsin(np.clip((np.maximum(s - half, 0.0) - s) / d1, -1, 1))
    high = np.arcsin(np.clip((np.minimum(s + half, length) - s) / d1, -1, 1))
    return np.column_stack([low, high]) if up else np.column_stack([-high, -low])


def line_plan(case: Case) -> LinePlan | None:
    """The case's line cycle (None: back to back). Zig-zag: odd lines run the other way,
    from the far edge, and so cut the other way too (up-cut lines alternate with down-cut
    ones); between lines only the step-over."""
    p = case.process
    cycle = getattr(p, "line_cycle", None)
    if cycle is None:
        return None
    d1, f, length = p.swing_radius, p.feed_per_rev, cycle.line_length
    half = d1 * math.sin(p.contact_half_angle)
    s0 = f / 2 - half
    contacts = math.floor((length + half - s0) / f) + 1
    s = s0 + f * np.arange(contacts)
    up = p.direction == "up"
    windows = [_windows(s, half, d1, length, up)]
    if cycle.strategy == "zigzag":
        windows.append(_windows(s, half, d1, length, not up))
    gap = math.ceil(rpm_to_Hz(cycle.out_of_cut_s * p.speed_rpm))
    return LinePlan(contacts=contacts, gap=gap, first_bottom=s0, windows_s=np.array(windows) / case.omega)
