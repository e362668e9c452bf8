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
is revolution j·(K + G) + k.

Without a line cycle (the back-to-back idealisation) every revolution carries a full
contact, and revolution = contact index.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from twin.case import Case


@dataclass(frozen=True)
class LinePlan:
    """K contacts per line, then G revolutions out of the cut; each contact's time in the
    cut relative to its arc bottom, (K, 2) [start, end] (a full chip ±τ/2)."""

    contacts: int
    gap: int
    first_bottom: float  # s_0, m along the line's feed
    windows_s: np.ndarray

    @property
    def cycle(self) -> int:
        """Revolutions from one line's first contact to the next line's."""
        return self.contacts + self.gap

    def revolution(self, line, k):
        """The revolution in which line `line` makes its contact k."""
        return np.asarray(line) * self.cycle + np.asarray(k)

    def in_cut(self, revolutions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(mask, windows): which revolutions carry a contact, and the windows of those."""
        k = np.mod(revolutions, self.cycle)
        mask = k < self.contacts
        return mask, self.windows_s[k[mask]]


def line_plan(case: Case) -> LinePlan | None:
    """The case's line cycle (None: back to back)."""
    p = case.process
    cycle = getattr(p, "line_cycle", None)
    if cycle is None:
        return None
    d1, f, length = p.swing_radius, p.feed_per_rev, cycle.line_length
    w = p.contact_half_angle
    half = d1 * math.sin(w)
    s0 = f / 2 - half
    contacts = math.floor((length + half - s0) / f) + 1
    s = s0 + f * np.arange(contacts)
    # the tip over the workpiece: s_k + d1·sin(θ − π) within [0, L]
    low = np.arcsin(np.clip((np.maximum(s - half, 0.0) - s) / d1, -1, 1))
    high = np.arcsin(np.clip((np.minimum(s + half, length) - s) / d1, -1, 1))
    if p.direction == "down":  # the tip runs against the feed coordinate
        low, high = -high, -low
    omega = case.omega
    gap = math.ceil(cycle.out_of_cut_s * p.speed_rpm / 60)
    return LinePlan(contacts=contacts, gap=gap, first_bottom=s0,
                    windows_s=np.column_stack([low, high]) / omega)
