"""PCSS's coarse max-depth bounds (passes/coarse_max.py): they bound the shadow map the GPU rasterised, and the
blocker-search test they feed changes no pixel."""

from __future__ import annotations

import math

import numpy as np
import pytest

import wgpu_csm as wc
from wgpu_csm.passes.coarse_max import COARSE_BLOCK, coarse_max_levels

W, H = 160, 120


def _scene():
    s = wc.Scene()
    s.add(wc.plane(30.0), wc.Material(base_color=(0.6, 0.6, 0.6, 1.0), roughness=0.9))
    rng = np.random.default_rng(4)
    for k in range(14):
        t = np.eye(4)
        a = rng.uniform(0, 2 * math.pi)
        t[:3, :3] = [[math.cos(a), 0, math.sin(a)], [0, 1, 0], [-math.sin(a), 0, math.cos(a)]]
        t[:3, 3] = (rng.uniform(-8, 8), rng.uniform(0.4, 2.0), rng.uniform(-8, 8))
        mesh = wc.box(rng.uniform(0.3, 1.5)) if k % 2 else wc.sphere(rng.uniform(0.2, 0.8))
        s.add(mesh, wc.Material(base_color=(0.8, 0.4, 0.2, 1.0)), t)
    return s


def _camera():
    cam = wc.Camera(position=(2.0, 5.0, 13.0), fov=math.radians(55), aspect=W / H)
    cam.look_at((0.0, 0.5, 0.0))
    return cam


@pytest.mark.parametrize("sun", [(-0.4, -1.0, -0.3), (0.9, -0.35, 0.2)])
def test_bounds_hold_every_texel_the_gpu_drew(renderers, sun):
    # Judge: the shadow map itself, read back. Every texel of every block is at most the block's bound, at every
    # level; and the bound is not vacuous (most blocks of open ground are below 1e-3: nothing drawn there).
    r = renderers(W, H)
    scene = _scene()
    shadows = wc.ShadowConfig(shadow_mode="pcss", resolution=512, max_distance=30.0)
    cam = _camera()
    r.render(scene, cam, [wc.DirectionalLight(direction=sun)], shadows=shadows)
    sg = r._scene_gpu(scene)
    plan = r._plan(scene, sg, cam, [wc.DirectionalLight(direction=sun)], shadows, ("color",), None, 0, None, True)
    ids, empty = plan.draws.ids, 0
    for layer, draws in enumerate(plan.draws.layers):
        if layer in plan.idle_layers:
            continue
        depth = r.shadow_map_layer(layer)
        inst = np.concatenate([ids[d.first:d.first + d.count] for d in draws] or [np.zeros(0, np.int64)])
        levels = coarse_max_levels(plan.shadow.layer_view_proj[layer], sg.instance_lo[inst], sg.instance_hi[inst],
                                   512)
        for k, bound in enumerate(levels):
            b = COARSE_BLOCK << k
            n = 512 // b
            blocks = depth.reshape(n, b, n, b).max(axis=(1, 3))
            assert np.all(blocks <= bound), f"layer {layer} level {k}: a texel above its bound"
        empty += int(np.sum(levels[0] < 1e-3))
    assert empty > 0.3 * 32 * 32 * (len(plan.draws.layers) - len(plan.idle_layers))


@pytest.mark.parametrize("diameter", [0.0093, 0.05])
@pytest.mark.parametrize("sun", [(-0.4, -1.0, -0.3), (0.9, -0.35, 0.2), (0.0, -1.0, 0.05)])
def test_the_blocker_search_test_changes_no_pixel(renderers, sun, diameter):
    # PCSS with the test against PCSS without it (the forward pass then binds the map that never passes): the same
    # visibility and colour, bit for bit (the same frame index: the Poisson rotation follows it), with the bounds
    # built.
    r = renderers(W, H)
    scene, cam = _scene(), _camera()
    light = [wc.DirectionalLight(direction=sun)]
    shadows = wc.ShadowConfig(shadow_mode="pcss", resolution=1024, max_distance=30.0,
                              light_angular_diameter=diameter)
    coarse = r.shadow_pass.coarse
    default = coarse.enabled
    try:
        coarse.enabled = True
        on = r.render(scene, cam, light, shadows=shadows, outputs=("color", "visibility"), frame_index=0)
        assert coarse.valid
        coarse.enabled = False
        off = r.render(scene, cam, light, shadows=shadows, outputs=("color", "visibility"), frame_index=0)
        assert not coarse.valid
    finally:
        coarse.enabled = default
    np.testing.assert_array_equal(on.visibility, off.visibility)
    np.testing.assert_array_equal(on.color, off.color)
    assert 0.02 < float((on.visibility[0] < 0.5).mean()) < 0.9  # shadows in view, and lit ground too


def test_the_bounds_follow_the_adapter(renderers):
    # Built on a GPU, where the test skips blocker searches; off on a CPU adapter (lavapipe runs every branch at
    # every pixel, so there the test only costs: coarse_max.py), where the forward pass binds the map that never
    # passes and compiles the test out.
    r = renderers(W, H)
    fresh = wc.Renderer(W, H)
    try:
        assert fresh.shadow_pass.coarse.enabled is (not fresh.context.is_cpu)
        shadows = wc.ShadowConfig(shadow_mode="pcss", resolution=512, max_distance=30.0)
        fresh.render(_scene(), _camera(), [wc.DirectionalLight(direction=(-0.4, -1.0, -0.3))], shadows=shadows)
        assert fresh.shadow_pass.coarse.valid is fresh.shadow_pass.coarse.enabled
    finally:
        fresh.release()
    assert r.shadow_pass.coarse.enabled is (not r.context.is_cpu), "a test left the shared renderer's bounds on"
