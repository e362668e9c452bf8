"""Lowest layer: errors, units, files, rendering, report markup, kernels; imports nothing of the package."""
