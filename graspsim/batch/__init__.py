"""The batch library: what the experiments' commands share (so far: the regression's statistics)."""
