"""One exception hierarchy: library code raises these in domain words, named by what is
wrong; each class carries its exit code, so the CLI maps them in one place (SPEC: 0 done,
2 bad input, 3 physics left the model, 4 I/O)."""

from __future__ import annotations


class TwinError(Exception):
    """Base of every error spindle-twin raises on purpose."""

    exit_code = 70


class InputError(TwinError, ValueError):
    """Something the user gave that cannot be used; the message names it, its value and
    the allowed range. Nothing is written."""

    exit_code = 2


class CaseError(InputError):
    """A case or option that cannot be run."""


class RecordError(InputError):
    """A measured time record (a signal-record TOML and its CSV/NPZ) that cannot be read
    or does not fit what it is used for."""


class SurfaceError(InputError):
    """A surface that cannot be generated or analysed as asked."""


class MeasurementError(SurfaceError):
    """A measured surface or profile file that cannot be read."""


class ResultFolderError(InputError):
    """A folder that is not a complete, readable result of the kind asked for."""


class SimulationError(TwinError, RuntimeError):
    """The run left the physics the twin models; the message says when and which DOF."""

    exit_code = 3


class OutputError(TwinError, OSError):
    """An output folder that cannot be written, is locked by another writer, or ran out of
    space; the message names the path."""

    exit_code = 4
