"""Rendering many short-lived scenes in a row: each frame shows its own scene (no stale GPU bindings)."""

import gc

import numpy as np
from conftest import translate

import wgpu_csm as wc


def test_each_new_scene_is_drawn_with_its_own_buffers(renderers):
    r = renderers(32, 32)
    cam = wc.Camera(position=(0, 0, 0), aspect=1.0)
    for i in range(40):
        s = wc.Scene()
        x = -1.0 if i % 2 else 1.0  # alternate sides, so a stale instance buffer would show the wrong one
        s.add(wc.box(0.8), wc.Material(), translate(x, 0, -5))
        depth = r.render(s, cam, [wc.DirectionalLight()], outputs=("depth",)).depth
        cols = np.flatnonzero(np.isfinite(depth).any(axis=0))
        assert len(cols), f"frame {i}: nothing drawn"
        assert (cols.mean() < 16) == (x < 0), f"frame {i}: the box is on the wrong side"
        del s
        gc.collect()  # free the previous SceneGpu so its id() can be reused by the next
