"""Render passes. Each owns its pipelines and bind group layouts, built once and reused every frame."""
