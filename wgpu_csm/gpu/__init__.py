"""GPU plumbing shared by the passes: device choice, WGSL composition, formats."""
