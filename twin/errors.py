"""One exception hierarchy: library code raises these in domain words; the CLI maps each
to its exit code (SPEC: 0 done, 2 bad input, 3 physics left the model, 4 I/O)."""

from __future__ import annotations


class TwinError(Exception):
    """Base of every error spindle-twin raises on purpose."""


class CaseError(TwinError, ValueError):
    """A case or option that cannot be run; the message names each field, value and range."""


class SurfaceError(TwinError, ValueError):
    """A surface that cannot be generated or read; the message names the input and its range."""


class SimulationError(TwinError, RuntimeError):
    """The run left the physics the twin models; the message says when and which DOF."""


class OutputError(TwinError, OSError):
    """An output folder that cannot be written, is locked by another writer, or ran out of
    space; the message names the path."""
