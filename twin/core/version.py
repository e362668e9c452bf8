"""The installed distribution's version, for the files the package writes."""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("spindle-twin")
except PackageNotFoundError:  # a source tree that was never installed
    __version__ = "0+unknown"
