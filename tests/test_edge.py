"""The tool's edge and the material in a turned surface, against closed forms: Brammertz's
minimum-chip-thickness scallop, an edge waviness's transfer at feeds far below and far
above its wavelength, and the options off leaving the kinematic heights bit for bit."""

import hashlib
import math

import numpy as np
import pytest

from surface.generate import heightmap, patch_case
from surface.metrology.metrics import feed_profile
from surface.prescribed import prescribed_trajectory
from twin.core.errors import CaseError
from twin.model.case import load_case
from twin.model.sections import Patch

PATCH = Patch(name="p", radius_mm=3.0, feed_mm=0.05, cross_mm=0.004)
QUIET = {"forces": {"model": "none"}, "spindle": {"unbalance_um": 0.0}}


def _profile(overrides: dict, spacing_um: float = 0.05):
    """The feed-direction profile through the patch of a vibration-free cut."""
    case = load_case("updt", {**QUIET, "surface": {"spacing_um": spacing_um}, **overrides})
    cut = patch_case(case, PATCH)
    surface = heightmap(cut, prescribed_trajectory(cut, []), PATCH)
    x, z, _ = feed_profile(surface)
    return x, z, surface


def test_no_edge_and_no_material_leave_the_kinematic_heights_bit_for_bit():
    """tool_edge with no waviness and no material: the same heights as without the sections
    (SHA-1 of the bytes), and the scallop is the kinematic f²/8R to 0.5 %."""
    _, z0, plain = _profile({})
    _, _, edged = _profile({"tool_edge": {"edge_radius_nm": 40.0}})
    assert hashlib.sha1(plain.z_m.tobytes()).hexdigest() == hashlib.sha1(edged.z_m.tobytes()).hexdigest()
    R, f = 0.762e-3, 5e-6
    assert np.ptp(z0) == pytest.approx(R - math.sqrt(R * R - f * f / 4), rel=5e-3)


def test_a_minimum_chip_thickness_raises_the_scallop_to_brammertz():
    """h_min = 0.25·r_n with r_n = 20 nm (5 nm): the profile's peak-to-valley is
    Brammertz's f²/8R + (h_min/2)(1 + R·h_min/f²) within 1 % (f = 5 µm, R = 0.762 mm), and
    with friction coefficient μ = 0.1 the ratio is Son et al.'s 1 − cos(π/4 − atan(μ)/2)."""
    R, f, h_min = 0.762e-3, 5e-6, 5e-9
    _, z, _ = _profile({"tool_edge": {"edge_radius_nm": 20.0}, "material": {"min_chip_ratio": 0.25}})
    brammertz = f * f / (8 * R) + h_min / 2 * (1 + R * h_min / f ** 2)
    assert np.ptp(z) == pytest.approx(brammertz, rel=0.01)
    assert np.ptp(z) > 1.5 * f * f / (8 * R)  # the ridge is there, not the kinematic scallop
    son = load_case("updt", {"tool_edge": {"edge_radius_nm": 20.0}, "material": {"friction_coefficient": 0.1}})
    assert son.material.chip_ratio == pytest.approx(1 - math.cos(math.pi / 4 - math.atan(0.1) / 2), rel=1e-12)


def test_an_edge_waviness_shorter_than_the_feed_is_copied_whole():
    """λ = 1 µm of edge arc, f = 5 µm (five waves a pass, in phase from pass to pass): the
    profile less the kinematic one carries the waviness at λ with its amplitude a = 10 nm
    (within 2 %: the edge's slope stretches the waves by 1/cos ψ ≤ 1.00001 here)."""
    a, wavelength = 10e-9, 1e-6
    x, z0, _ = _profile({})
    _, z, _ = _profile({"tool_edge": {"waviness_nm": 10.0, "waviness_wavelength_um": 1.0}})
    difference = z - z0
    spectrum = np.abs(np.fft.rfft(difference - difference.mean())) * 2 / len(x)
    frequencies = np.fft.rfftfreq(len(x), x[1] - x[0])
    peak = int(np.argmax(spectrum))
    assert frequencies[peak] == pytest.approx(1 / wavelength, rel=0.02)
    assert spectrum[peak] == pytest.approx(a, rel=0.02)


def test_an_edge_waviness_far_longer_than_the_feed_leaves_only_its_slope_across_each_pass():
    """λ = 500 µm, f = 5 µm, phase 0: each pass imprints the edge over d ≈ ±f/2 only,
    where w ≈ s·d, s = 2πa/λ: a saw per feed, not the waviness. The outgoing pass's edge,
    deeper by s·f/2 at its side, takes the ridge over for u = s·R beyond it, so the saw's
    peak-to-valley is s·f − s²·R (1.208 nm for a = 20 nm, R = 0.762 mm): within 1 %, read
    with the generator's own height function along the profile (the grid would miss the
    kinks by 2 %)."""
    a, wavelength, f, R = 20e-9, 500e-6, 5e-6, 0.762e-3
    slope = 2 * math.pi * a / wavelength
    _, _, plain = _profile({}, spacing_um=0.1)
    _, _, wavy = _profile({"tool_edge": {"waviness_nm": 20.0, "waviness_wavelength_um": 500.0}}, spacing_um=0.1)
    x0 = float(plain.x_m[np.argmin(np.abs(plain.x_m - np.median(plain.x_m)))])
    y = np.linspace(plain.y_m[0], plain.y_m[-1], 40001)
    difference = wavy.sampler(np.full_like(y, x0), y) - plain.sampler(np.full_like(y, x0), y)
    assert np.ptp(difference) == pytest.approx(slope * f - slope ** 2 * R, rel=0.01)
    assert np.ptp(difference) < 0.1 * a


def test_edge_and_material_inputs_outside_their_ranges_are_refused():
    with pytest.raises(CaseError, match=r"tool_edge.edge_radius_nm = 100: must be <= the depth of cut"):
        load_case("updt", {"tool_edge": {"edge_radius_nm": 100.0}, "process": {"depth_um": 0.05}})
    with pytest.raises(CaseError, match="edge_radius_nm"):
        load_case("updt", {"tool_edge": {"edge_radius_nm": 1e5}})
    with pytest.raises(CaseError, match="min_chip_ratio or friction_coefficient"):
        load_case("updt", {"tool_edge": {"edge_radius_nm": 20.0}, "material": {"min_chip_ratio": 0.2,
                                                                              "friction_coefficient": 0.1}})
    with pytest.raises(CaseError, match="scales with tool_edge.edge_radius_nm"):
        load_case("updt", {"material": {"min_chip_ratio": 0.2}})
    with pytest.raises(CaseError, match="tool_edge: modelled for turning"):
        load_case("uprm", {"tool_edge": {"waviness_nm": 5.0}})
