"""Surface generation from tool-tip trajectories (heightmaps, roughness, spectra)."""
