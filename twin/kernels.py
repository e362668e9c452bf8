"""The compiled loops: recursions numpy cannot vectorize and per-sample passes over long
records, in numba. This module is imported on first use only (numba takes a third of a
second to load, and `spindle-twin --help` and the main job never need it); its functions
sit at module level, where numba's on-disk cache finds them again in every process (a
kernel that captured another compiled function in a closure would be compiled anew each
time). The physics behind each array is in its caller's docstring."""

from __future__ import annotations

import functools
import math

import numba
import numpy as np

jit = functools.partial(numba.njit, cache=True, nogil=True)


@jit(inline="always")
def modal_step(er, ei, zr, zi, gr, gi, inputs, row, driven):
    """The modal recursion's one step, η ← z·η + gain·u in place, each complex array split
    into its real and imaginary parts; u, the inputs held over the step, is row `row` of
    `inputs` (an index, not a view: a view a sample makes a pass a third slower), none when
    `driven` is false. Inlined into the passes: a call a sample would double their time."""
    for j in range(len(er)):
        ur, ui = 0.0, 0.0
        if driven:
            for i in range(inputs.shape[1]):
                ur += gr[j, i] * inputs[row, i]
                ui += gi[j, i] * inputs[row, i]
        real = zr[j] * er[j] - zi[j] * ei[j] + ur
        ei[j] = zr[j] * ei[j] + zi[j] * er[j] + ui
        er[j] = real


@jit
def modal_recursion(z, drive_gain, eta, force, basis):
    """basis[k, :m], basis[k, m:2m] = Re η_k, Im η_k, with η_k+1 = z·η_k + drive_gain·force_k
    (no drive past the last force row): the one sequential part, in a compiled pass."""
    modes = len(z)
    er, ei = eta.real.copy(), eta.imag.copy()
    zr, zi = z.real.copy(), z.imag.copy()
    gr, gi = drive_gain.real.copy(), drive_gain.imag.copy()
    for k in range(basis.shape[0]):
        for j in range(modes):
            basis[k, j], basis[k, modes + j] = er[j], ei[j]
        modal_step(er, ei, zr, zi, gr, gi, force, k, k < force.shape[0])


@jit
def coupled_positions(z, drive_gain, eta, drive, shape_q, phasor_q, rows, rows_harmonic, rows_drive,
                      coupling_gain, angle_step, mass_e, e, driven, out, coupling):
    """out[k] = Re(shape_q·(η_k + η2_k) + phasor_q·e^{iφ_k}), φ_k = k·angle_step, with
    η_k+1 = z·η_k + drive_gain·drive_k and η2_k = z·η2_k−1 + coupling_gain·½(c_k−1 + c_k),
    c_k = (−m·e·(sin φ·L1 + cos φ·L2), −e·sin φ·F_a, e·cos φ·F_a) from
    (L1, L2, F_a) = Re(rows·η_k + rows_harmonic·e^{iφ_k}) + rows_drive·drive_k; driven:
    whether any drive is non-zero (free and unbalance-only runs skip its products);
    coupling, unless empty, receives the held ½(c_k−1 + c_k) in its columns 2…4."""
    modes, steps = len(z), drive.shape[0]
    er, ei = eta.real.copy(), eta.imag.copy()  # η, the zeroth order
    fr, fi = np.zeros(modes), np.zeros(modes)  # η2, the first order in e
    zr, zi = z.real.copy(), z.imag.copy()
    gr, gi = drive_gain.real.copy(), drive_gain.imag.copy()
    cr, ci = coupling_gain.real.copy(), coupling_gain.imag.copy()
    sr, si = shape_q.real.copy(), shape_q.imag.copy()
    rr, ri = rows.real.copy(), rows.imag.copy()
    previous, now, values = np.zeros(3), np.zeros(3), np.zeros(3)
    held = np.zeros((1, 3))
    cos_step, sin_step = math.cos(angle_step), math.sin(angle_step)
    cos, sin = 1.0, 0.0
    for k in range(out.shape[0]):
        # The spin phase by rotation, re-anchored every 256 samples (drift < 1e-13).
        if k % 256 == 0:
            cos, sin = math.cos(k * angle_step), math.sin(k * angle_step)
        if e != 0.0:
            last = min(k, steps - 1)
            for r in range(3):
                value = rows_harmonic[r].real * cos - rows_harmonic[r].imag * sin
                for j in range(modes):
                    value += rr[r, j] * er[j] - ri[r, j] * ei[j]
                if driven:
                    for i in range(drive.shape[1]):
                        value += rows_drive[r, i] * drive[last, i]
                values[r] = value
            now[0] = -mass_e * (sin * values[0] + cos * values[1])
            now[1] = -e * sin * values[2]
            now[2] = e * cos * values[2]
            for r in range(3):
                held[0, r], previous[r] = 0.5 * (previous[r] + now[r]), now[r]
            if k > 0:
                modal_step(fr, fi, zr, zi, cr, ci, held, 0, True)
                if coupling.shape[0]:
                    coupling[k - 1, 2:] = held[0]
        for d in range(5):
            value = phasor_q[d].real * cos - phasor_q[d].imag * sin
            for j in range(modes):
                value += sr[d, j] * (er[j] + fr[j]) - si[d, j] * (ei[j] + fi[j])
            out[k, d] = value
        modal_step(er, ei, zr, zi, gr, gi, drive, k, driven and k < steps)
        next_cos = cos * cos_step - sin * sin_step
        sin = sin * cos_step + cos * sin_step
        cos = next_cos


@jit(inline="always")
def cos_sin(x):
    """(cos x, sin x); below 2e-3 rad (the µrad tilts) by the series, exact to round-off
    (the first term left out is x⁸/8! < 7e-27) at a tenth of the library's cost."""
    if abs(x) < 2e-3:
        x2 = x * x
        return (1.0 - x2 * (0.5 - x2 * (1.0 / 24.0 - x2 / 720.0)),
                x * (1.0 - x2 * (1.0 / 6.0 - x2 * (1.0 / 120.0 - x2 / 5040.0))))
    return math.cos(x), math.sin(x)


@jit
def rotations(alpha, beta, phi, rot):
    """rot[n] = R_x(α_n)·R_y(β_n)·R_z(φ_n), multiplied out."""
    for n in range(len(alpha)):
        ca, sa = cos_sin(alpha[n])
        cb, sb = cos_sin(beta[n])
        cp, sp = cos_sin(phi[n])
        sa_sb, ca_sb = sa * sb, ca * sb
        rot[n, 0, 0], rot[n, 0, 1], rot[n, 0, 2] = cb * cp, -cb * sp, sb
        rot[n, 1, 0], rot[n, 1, 1], rot[n, 1, 2] = sa_sb * cp + ca * sp, ca * cp - sa_sb * sp, -sa * cb
        rot[n, 2, 0], rot[n, 2, 1], rot[n, 2, 2] = sa * sp - ca_sb * cp, ca_sb * sp + sa * cp, ca * cb
