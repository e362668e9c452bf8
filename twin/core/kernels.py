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
# A tuple with one element replaced, compiled in place: numba's own, for state held in registers.
from numba.cpython.unsafe.tuple import tuple_setitem

jit = functools.partial(numba.njit, cache=True, nogil=True)


def modal_pair(values: np.ndarray) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """A complex modal vector as modal_step takes it: (real parts, imaginary parts)."""
    return tuple(values.real.tolist()), tuple(values.imag.tolist())


@jit(inline="always")
def modal_step(er, ei, zr, zi, drive, row):
    """The modal recursion's one step, η ← z·η + w: returns the new (Re η, Im η). Each
    complex vector is a pair of tuples, one element a mode: their length is then part
    of the type, the compiler unrolls the modes and holds the state in registers (in
    arrays it would reload the state after every store to an output, 1.7× the time).
    w, the step-held input already through the modal gains, is row `row` of `drive`
    (real parts in its first m columns, imaginary in the next m; an index, not a view:
    a view a sample makes a pass a third slower), none past its last row. Inlined into
    the passes: a call a sample would double their time."""
    modes, driven = len(er), row < drive.shape[0]
    for j in range(modes):
        real = zr[j] * er[j] - zi[j] * ei[j]
        imag = zr[j] * ei[j] + zi[j] * er[j]
        if driven:
            real, imag = real + drive[row, j], imag + drive[row, modes + j]
        er, ei = tuple_setitem(er, j, real), tuple_setitem(ei, j, imag)
    return er, ei


@jit
def modal_recursion(zr, zi, er, ei, drive, basis):
    """basis[k, :m], basis[k, m:2m] = Re η_k, Im η_k, with η_k+1 = z·η_k + w_k, w_k row k
    of drive (no drive past its last row), z and η_0 as modal_step takes them: the one
    sequential part, in a compiled pass."""
    modes = len(er)
    for k in range(basis.shape[0]):
        for j in range(modes):
            basis[k, j], basis[k, modes + j] = er[j], ei[j]
        er, ei = modal_step(er, ei, zr, zi, drive, k)


@jit
def coupled_motion(zr, zi, er, ei, drive, shape, phasor, rows, rows_harmonic, rows_drive, coupling_gain,
                   angle_step, mass_e, e, out, coupling):
    """out[k] = Re(shape·(η_k + η2_k) + phasor·e^{iφ_k}), φ_k = k·angle_step, with
    η_k+1 = z·η_k + w_k (z, η_0 and w_k, row k of drive, as modal_step takes them) and
    η2_k = z·η2_k−1 + coupling_gain·½(c_k−1 + c_k), c_k = (−m·e·(sin φ·L1 + cos φ·L2),
    −e·sin φ·F_a, e·cos φ·F_a) from (L1, L2, F_a) = Re(rows·η_k + rows_harmonic·e^{iφ_k})
    + rows_drive[k] (its last row past the end; none when it has none); coupling, unless
    empty, receives the held ½(c_k−1 + c_k) in its columns 2…4."""
    modes = len(er)
    fr, fi = er, ei  # η2, the first order in e, from zero
    for j in range(modes):
        fr, fi = tuple_setitem(fr, j, 0.0), tuple_setitem(fi, j, 0.0)
    cr, ci = coupling_gain.real.copy(), coupling_gain.imag.copy()
    sr, si = shape.real.copy(), shape.imag.copy()
    rr, ri = rows.real.copy(), rows.imag.copy()
    previous, now, values, force = np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3)
    held = np.zeros((1, 2 * modes))  # the held coupling force through the modal gains
    cos_step, sin_step = math.cos(angle_step), math.sin(angle_step)
    cos, sin = 1.0, 0.0
    for k in range(out.shape[0]):
        # The spin phase by rotation, re-anchored every 256 samples (drift < 1e-13).
        if k % 256 == 0:
            cos, sin = math.cos(k * angle_step), math.sin(k * angle_step)
        if e != 0.0:
            for r in range(3):
                value = rows_harmonic[r].real * cos - rows_harmonic[r].imag * sin
                for j in range(modes):
                    value += rr[r, j] * er[j] - ri[r, j] * ei[j]
                if rows_drive.shape[0]:
                    value += rows_drive[min(k, rows_drive.shape[0] - 1), r]
                values[r] = value
            now[0] = -mass_e * (sin * values[0] + cos * values[1])
            now[1] = -e * sin * values[2]
            now[2] = e * cos * values[2]
            for r in range(3):
                force[r], previous[r] = 0.5 * (previous[r] + now[r]), now[r]
            if k > 0:
                for j in range(modes):
                    wr, wi = 0.0, 0.0
                    for r in range(3):
                        wr += cr[j, r] * force[r]
                        wi += ci[j, r] * force[r]
                    held[0, j], held[0, modes + j] = wr, wi
                fr, fi = modal_step(fr, fi, zr, zi, held, 0)
                if coupling.shape[0]:
                    coupling[k - 1, 2:] = force
        for d in range(out.shape[1]):
            value = phasor[d].real * cos - phasor[d].imag * sin
            for j in range(modes):
                value += sr[d, j] * (er[j] + fr[j]) - si[d, j] * (ei[j] + fi[j])
            out[k, d] = value
        er, ei = modal_step(er, ei, zr, zi, drive, k)
        next_cos = cos * cos_step - sin * sin_step
        sin = sin * cos_step + cos * sin_step
        cos = next_cos


@jit
def wrench_products(force, moment, matrix, out):
    """out[n] = (force[n], moment[n, :2])·matrix for each row of out: the generalized
    force (x, y, z, α, β) of each held wrench through a (5, c) matrix of gains, a whole
    record at once (a fifth of the time BLAS takes on products this skinny)."""
    for n in range(out.shape[0]):
        f0, f1, f2, m0, m1 = force[n, 0], force[n, 1], force[n, 2], moment[n, 0], moment[n, 1]
        for c in range(matrix.shape[1]):
            out[n, c] = (f0 * matrix[0, c] + f1 * matrix[1, c] + f2 * matrix[2, c] + m0 * matrix[3, c]
                         + m1 * matrix[4, c])


@jit(inline="always")
def cos_sin(x):
    """(cos x, sin x); below 2e-3 rad (the µrad tilts) by the series, exact to round-off
    (the first term left out is x⁸/8! < 7e-27) at a tenth of the library's cost."""
    if abs(x) < 2e-3:
        x2 = x * x
        return (1.0 - x2 * (0.5 - x2 * (1.0 / 24.0 - x2 / 720.0)),
                x * (1.0 - x2 * (1.0 / 6.0 - x2 * (1.0 / 120.0 - x2 / 5040.0))))
    return math.cos(x), math.sin(x)


@jit(inline="always")
def rotation(alpha, beta, phi):
    """R_x(α)·R_y(β)·R_z(φ) multiplied out, row by row."""
    ca, sa = cos_sin(alpha)
    cb, sb = cos_sin(beta)
    cp, sp = cos_sin(phi)
    sa_sb, ca_sb = sa * sb, ca * sb
    return (cb * cp, -cb * sp, sb,
            sa_sb * cp + ca * sp, ca * cp - sa_sb * sp, -sa * cb,
            sa * sp - ca_sb * cp, ca_sb * sp + sa * cp, ca * cb)


@jit
def rotations(alpha, beta, phi, rot):
    """rot[n] = R_x(α_n)·R_y(β_n)·R_z(φ_n)."""
    for n in range(len(alpha)):
        r = rotation(alpha[n], beta[n], phi[n])
        for i in range(3):
            for j in range(3):
                rot[n, i, j] = r[3 * i + j]


@jit
def tool_tip(position, tilt, phi, rotor_point, world, tool_on_rotor, out):
    """out[n] = p_n + R_n·rotor_point − world_n when the tool rides on the rotor, else
    R_nᵀ·(world_n − p_n) − rotor_point, R_n = R_x(α_n)·R_y(β_n)·R_z(φ_n), never stored
    (the matrices would be the largest array of a run)."""
    bx, by, bz = rotor_point[0], rotor_point[1], rotor_point[2]
    for n in range(len(phi)):
        r = rotation(tilt[n, 0], tilt[n, 1], phi[n])
        if tool_on_rotor:
            out[n, 0] = position[n, 0] + r[0] * bx + r[1] * by + r[2] * bz - world[n, 0]
            out[n, 1] = position[n, 1] + r[3] * bx + r[4] * by + r[5] * bz - world[n, 1]
            out[n, 2] = position[n, 2] + r[6] * bx + r[7] * by + r[8] * bz - world[n, 2]
        else:
            dx, dy, dz = world[n, 0] - position[n, 0], world[n, 1] - position[n, 1], world[n, 2] - position[n, 2]
            out[n, 0] = r[0] * dx + r[3] * dy + r[6] * dz - bx
            out[n, 1] = r[1] * dx + r[4] * dy + r[7] * dz - by
            out[n, 2] = r[2] * dx + r[5] * dy + r[8] * dz - bz


@jit(parallel=True)
def zernike_values(u, v, degree, sine, count, coefficients, order, out):
    """out[i, k] = Z_k at the unit-disk point (u_i, v_i) = ρ·(cos θ, sin θ): the radial
    polynomial R_n^|m|(ρ)/ρ^|m| by Horner in ρ² over its `count[k]` coefficients
    (`coefficients[k]`: of ρ^|m|, ρ^(|m|+2), … ρ^n, normalisation included) times
    ρ^|m|·cos |m|θ or, where `sine[k]` (m < 0), ρ^|m|·sin |m|θ: the real or imaginary part
    of (u + iv)^|m| (`degree[k]` = |m|), so no trigonometry. The terms are visited in
    `order` (|m| not decreasing) and the power carried in registers from one to the next.
    Points outside (parallel), terms inside, every array point-major; the per-term integers
    come precomputed (an integer division a term cost more than its polynomial)."""
    for i in numba.prange(u.size):
        re, im, a = 1.0, 0.0, 0
        x, y = u[i], v[i]
        r2 = x * x + y * y
        for k in order:
            while a < degree[k]:
                re, im = re * x - im * y, re * y + im * x
                a += 1
            c = count[k]
            radial = coefficients[k, c - 1]
            for s in range(c - 2, -1, -1):
                radial = radial * r2 + coefficients[k, s]
            out[i, k] = radial * (im if sine[k] else re)
