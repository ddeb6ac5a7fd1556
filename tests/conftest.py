"""Shared fixtures: one GPU device for the whole run (lavapipe on CI), renderers cached by size."""

from __future__ import annotations

import math
import pathlib

import numpy as np
import pytest

import wgpu_csm as wc

# The project's root is <work>/<checkout>/; the shared models are in <work>/shared/assets.
ASSETS = pathlib.Path(__file__).resolve().parents[2] / "shared" / "assets"


def asset(name: str) -> pathlib.Path:
    """Path of a model in ../shared/assets, or a skip with the reason when that folder is absent."""
    path = ASSETS / name
    if not path.is_file():
        pytest.skip(f"{name} not found: ../shared/assets is absent (a plain clone); procedural scenes cover this")
    return path


DEFAULTS = {
    k: v.default for k, v in __import__("inspect").signature(wc.Renderer.__init__).parameters.items()
    if k in ("ambient_sky", "ambient_ground")
}


@pytest.fixture(scope="session")
def renderers():
    """Renderers shared across tests, one per (width, height), all on the one device.

    Each comes back with controlled lighting: the hemisphere ambient of the defaults below (not the sky
    environment), the flat background and no dither, so tests can reason about exact radiance and colours;
    MSAA stays at the library default. tests/test_image_quality.py covers the environment and the dither."""
    cache: dict[tuple[int, int], wc.Renderer] = {}

    def get(width: int, height: int) -> wc.Renderer:
        r = cache.get((width, height))
        if r is None:
            r = cache[(width, height)] = wc.Renderer(width, height)
        r.exposure = 1.0
        r.shadows = wc.ShadowConfig()
        r.ambient_sky = np.array(DEFAULTS["ambient_sky"], float)
        r.ambient_ground = np.array(DEFAULTS["ambient_ground"], float)
        r.environment = None
        r.background = (0.32, 0.42, 0.58, 1.0)
        r.dither = False
        return r

    return get


def translate(x: float, y: float, z: float) -> np.ndarray:
    t = np.eye(4)
    t[:3, 3] = (x, y, z)
    return t


def box_on_plane(box_size=1.0, plane_size=40.0) -> wc.Scene:
    """A unit box resting on a ground plane at y = 0."""
    s = wc.Scene()
    s.add(wc.plane(plane_size), wc.Material(base_color=(0.5, 0.5, 0.5, 1.0), roughness=0.9))
    s.add(wc.box(box_size), wc.Material(base_color=(0.7, 0.2, 0.2, 1.0)), translate(0, box_size / 2, 0))
    return s


def top_down_camera(height: float = 10.0, aspect: float = 1.0, fov_deg: float = 40.0) -> wc.Camera:
    return wc.Camera(position=(0, height, 0), pitch=-math.pi / 2 + 1e-6, fov=math.radians(fov_deg), aspect=aspect)

