"""Compiled kernels, for the loops numpy cannot vectorize (recursions) or runs in many
passes over long records: numba compiles them on first use (or reads its on-disk cache),
so importing the package and `spindle-twin --help` never load it."""

from __future__ import annotations

import functools


@functools.cache
def compiled(define):
    """The kernel that define(njit) builds, compiled: numba loads (or reads its cache) on
    the first use only."""
    import numba

    return define(numba.njit(cache=True, nogil=True))
