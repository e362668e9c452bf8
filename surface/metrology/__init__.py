"""Heightmap-level metrology (ISO filters and parameters, PSD and patterns, readers, exports): needs only twin.core, never the model or an engine."""
