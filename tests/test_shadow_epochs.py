"""Depth epochs of the shadow maps (shadow_epochs.py): redraws over the last maps without a clear.

Judges: the closed form of the epochs' depth ranges, and on the GPU a fresh renderer, whose maps were cleared just
before they were drawn: a renderer that drew other views first (other cameras and suns, so its layers hold other
casters in earlier epochs) must render the same bytes and read back the same maps, in every epoch and across the
clear that ends a cycle of epochs."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import translate

import wgpu_csm as wc
from wgpu_csm.passes.coarse_max import COARSE_BLOCK, COARSE_LEVELS, coarse_max_levels
from wgpu_csm.shadow_epochs import (
    EPOCHS,
    depth_of_stored,
    depth_scale,
    first_epoch,
    needs_clear,
    next_epoch,
    stored_clamp_exponent,
    viewport_depth_range,
)

W, H = 96, 64


def test_epoch_ranges_are_disjoint_and_each_takes_depth_back_exactly():
    ranges = [viewport_depth_range(e) for e in range(EPOCHS)]
    for (lo, hi), (lo_next, _) in zip(ranges, ranges[1:], strict=False):
        assert 0.0 < lo < hi <= lo_next <= 1.0  # a later epoch stores only values above every earlier one
    assert ranges[-1][1] == 1.0
    rng = np.random.default_rng(0)
    # Depths on the grid (1 + d) keeps in float32: 2**-23 steps. The caster pass stores lo * (1 + d).
    d = np.round(rng.uniform(0.0, 1.0, 1000) * 2**23) / 2**23
    for e, (lo, _) in enumerate(ranges):
        stored = (np.float32(lo) * (np.float32(1.0) + d.astype(np.float32))).astype(np.float32)
        assert np.array_equal(depth_of_stored(stored, e), d.astype(np.float32)), e
        assert depth_scale(e) * lo == 1.0
        # What earlier epochs stored (up to this epoch's lowest value) and a cleared texel read as nothing drawn.
        below = np.array([0.0, lo * 0.75, np.nextafter(np.float32(lo), np.float32(0.0))], np.float32)
        assert np.all(depth_of_stored(below, e) == 0.0)
    assert next_epoch(first_epoch()) == 0 and next_epoch(EPOCHS - 1) == 0 and next_epoch(3) == 4
    assert needs_clear(None, 0) and needs_clear(5, 5) and needs_clear(7, 2) and not needs_clear(4, 5)
    assert stored_clamp_exponent(-9, 0) == -9 - EPOCHS and stored_clamp_exponent(-9, EPOCHS - 1) == -10
    with pytest.raises(ValueError, match="epoch must be in"):
        viewport_depth_range(EPOCHS)


def _views(n: int):
    """n different (camera, sun) pairs: the cameras orbit and the sun turns, so every layer's casters move."""
    out = []
    for i in range(n):
        a = 0.7 * i
        cam = wc.Camera(position=(9.0 * math.cos(a), 4.0 + 0.3 * i, 9.0 * math.sin(a)), aspect=W / H)
        cam.look_at((0.0, 0.5, 0.0))
        sun = wc.DirectionalLight(direction=wc.sun_direction(0.9 * i, math.radians(25 + 2 * i)))
        out.append((cam, sun))
    return out


OUTPUTS = ("color", "visibility", "depth", "cascade")


def _caster_scene() -> wc.Scene:
    scene = wc.Scene()
    grey = wc.Material(base_color=(0.6, 0.6, 0.6, 1.0), roughness=0.8)
    scene.add(wc.plane(30.0), grey)
    scene.add(wc.box(1.0), grey, translate(0.0, 0.5, 0.0))
    scene.add(wc.box((0.2, 2.5, 0.2)), grey, translate(2.0, 1.25, -1.0))
    return scene


@pytest.mark.parametrize("mode", ["hard", "pcf", "pcss"])
def test_maps_drawn_over_earlier_epochs_render_what_cleared_maps_render(mode):
    scene = _caster_scene()
    scene.add(wc.sphere(0.6), wc.Material(base_color=(0.6, 0.6, 0.6, 1.0), roughness=0.8), translate(-2.0, 0.6, 1.5))
    cfg = wc.ShadowConfig(shadow_mode=mode, resolution=512)
    views = _views(EPOCHS + 3)
    used = wc.Renderer(W, H)
    drawn, cleared = [], []
    draws_per_layer = None
    for i, (cam, sun) in enumerate(views):
        before = list(used.shadow_pass.layer_epochs)
        f = used.render(scene, cam, [sun], shadows=cfg, outputs=OUTPUTS, frame_index=0)
        after = used.shadow_pass.layer_epochs
        draws_per_layer = [0] * len(after) if draws_per_layer is None else draws_per_layer
        for layer, (a, b) in enumerate(zip(before or [None] * len(after), after, strict=True)):
            draws_per_layer[layer] += a != b  # every draw moves a layer to its next epoch
        drawn.append(f.timings["shadow_maps_drawn"])
        cleared.append(f.timings["shadow_maps_cleared"])
        if i % 4 == 3 or i >= EPOCHS - 1:  # spot checks, and every frame around the end of the cycle
            fresh = wc.Renderer(W, H)
            want = fresh.render(scene, cam, [sun], shadows=cfg, outputs=OUTPUTS, frame_index=0)
            for name in OUTPUTS:
                a, b = getattr(f, name), getattr(want, name)
                assert np.array_equal(a.view(np.uint8), b.view(np.uint8)), (i, used.shadow_pass.layer_epochs, name)
            for layer, epoch in enumerate(fresh.shadow_pass.layer_epochs):
                if epoch is not None:  # read in this view (the others are idle in it): drawn now or kept
                    assert np.array_equal(used.shadow_map_layer(layer), fresh.shadow_map_layer(layer)), (i, layer)
            fresh.release()
    # Clears: each layer's first draw (in epoch 0), then each draw that wraps it back to epoch 0: one per EPOCHS
    # draws of that layer.
    assert cleared[0] == drawn[0] > 0, cleared
    assert sum(cleared) == sum(-(-k // EPOCHS) for k in draws_per_layer), (cleared, draws_per_layer)
    assert max(draws_per_layer) > EPOCHS  # some layer went past the wrap
    assert sum(cleared) < sum(drawn) / 4, (cleared, drawn)


def test_a_still_view_keeps_its_maps_in_their_epoch():
    scene = wc.Scene()
    scene.add(wc.plane(20.0), wc.Material())
    scene.add(wc.box(1.0), wc.Material(), translate(0.0, 0.5, 0.0))
    cam, sun = _views(1)[0]
    r = wc.Renderer(W, H)
    first = r.render(scene, cam, [sun], outputs=("visibility",))
    epochs = list(r.shadow_pass.layer_epochs)
    again = r.render(scene, cam, [sun], outputs=("visibility",))
    assert again.timings["shadow_maps_drawn"] == 0 and r.shadow_pass.layer_epochs == epochs
    assert np.array_equal(first.visibility, again.visibility)


def test_layers_left_idle_and_drawn_again_render_what_cleared_maps_render():
    # A camera at the box (every cascade serves pixels) and one high above (the nearest cascades lie in the air
    # and are left idle), alternating irregularly for more than a cycle of epochs: a layer drawn again after idle
    # frames holds an older epoch, or after the wrap a later one, and must be cleared exactly when needed.
    scene = _caster_scene()
    cfg = wc.ShadowConfig(resolution=512)
    sun = wc.DirectionalLight(direction=wc.sun_direction(0.6, math.radians(35)))
    low = wc.Camera(position=(2.5, 1.2, 3.5), aspect=W / H)
    low.look_at((0.0, 0.5, 0.0))
    high = wc.Camera(position=(0.0, 14.0, 6.0), aspect=W / H)
    high.look_at((0.0, 0.0, 0.0))
    used = wc.Renderer(W, H)
    idle_seen = False
    for i, use_low in enumerate([1, 0, 0, 1, 0, 1, 1, 0, 0, 0, 1, 0, 1, 0, 0, 1, 1, 0, 1, 0, 0, 1, 0]):
        cam = (low if use_low else high).copy()
        cam.position = cam.position + (0.001 * i, 0.0, 0.0)  # a new view every frame: the maps are redrawn
        f = used.render(scene, cam, [sun], shadows=cfg, outputs=OUTPUTS, frame_index=0)
        idle_seen |= f.timings["shadow_maps_drawn"] < used.shadow_pass.layers
        fresh = wc.Renderer(W, H)
        want = fresh.render(scene, cam, [sun], shadows=cfg, outputs=OUTPUTS, frame_index=0)
        for name in OUTPUTS:
            a, b = getattr(f, name), getattr(want, name)
            assert np.array_equal(a.view(np.uint8), b.view(np.uint8)), (i, name)
        fresh.release()
    assert idle_seen  # the high views did leave layers idle


def test_a_frame_that_fails_midway_leaves_maps_that_the_next_frame_redraws(monkeypatch):
    # A pass failing after the shadow pass decided to redraw (here the depth prepass, which records before it):
    # nothing of that frame reaches the GPU, so the next frame must not trust the maps' epochs it planned.
    scene = _caster_scene()
    cam, sun = _views(1)[0]
    contact = wc.ShadowConfig(contact_shadows=True)  # contact shadows run the depth prepass
    r = wc.Renderer(W, H)
    before = r.render(scene, cam, [sun], shadows=contact, outputs=("visibility",))
    moved = cam.copy()
    moved.yaw += 0.05
    prepass = r.passes[0]
    assert type(prepass).__name__ == "DepthPrepass"
    calls = {"n": 0}

    def failing(*args, **kwargs):
        calls["n"] += 1
        raise RuntimeError("injected failure")

    with monkeypatch.context() as m:
        m.setattr(prepass, "record", failing)
        with pytest.raises(RuntimeError, match="injected failure"):
            r.render(scene, moved, [sun], shadows=contact, outputs=("visibility",))
    assert calls["n"] == 1
    again = r.render(scene, cam, [sun], shadows=contact, outputs=("visibility",))
    assert again.timings["shadow_maps_drawn"] > 0  # redrawn: the failed frame may have left them half-recorded
    assert np.array_equal(again.visibility, before.visibility)


def _coarse_level(r, layer: int, level: int) -> np.ndarray:
    """Level ``level`` of shadow layer ``layer`` in renderer ``r``'s coarse bounds (passes/coarse_max.py), read back."""
    coarse = r.shadow_pass.coarse
    size = coarse.resolution // COARSE_BLOCK
    data = r.device.queue.read_texture({"texture": coarse.texture, "origin": (0, 0, layer * COARSE_LEVELS + level)},
                                       {"bytes_per_row": size * 4, "rows_per_image": size}, (size, size, 1))
    n = size >> level
    return np.frombuffer(data, np.float32).reshape(size, size)[:n, :n]


def _mixed_scene() -> wc.Scene:
    """Opaque and alpha-masked casters (the masked pipeline has a fragment stage and discards)."""
    scene = _caster_scene()
    tex = np.full((8, 8, 4), 255, np.uint8)
    tex[:, :4, 3] = 40  # half the quad below the cutoff: holes in its shadow
    leaf = wc.Material(base_color_texture=tex, alpha_mode="MASK", alpha_cutoff=0.5, double_sided=True)
    scene.add(wc.plane(2.0), leaf, translate(-1.5, 1.2, 1.0))
    return scene


@pytest.mark.parametrize("fit", ["tight", "depth"])
def test_two_lights_masked_casters_and_the_depth_fit_across_a_cycle_of_epochs(fit):
    # Two shadow-casting lights (8 layers), an alpha-masked caster, and with fit="depth" the matrices the GPU fits:
    # every view after others equals a fresh renderer's, past the wrap.
    scene = _mixed_scene()
    cfg = wc.ShadowConfig(resolution=512, fit=fit)
    used = wc.Renderer(W, H)
    for i, (cam, sun) in enumerate(_views(EPOCHS + 2)):
        second = wc.DirectionalLight(direction=wc.sun_direction(2.5 - 0.3 * i, math.radians(50)), intensity=1.5)
        f = used.render(scene, cam, [sun, second], shadows=cfg, outputs=OUTPUTS, frame_index=0)
        if i % 5 == 4 or i >= EPOCHS - 1:
            fresh = wc.Renderer(W, H)
            want = fresh.render(scene, cam, [sun, second], shadows=cfg, outputs=OUTPUTS, frame_index=0)
            for name in OUTPUTS:
                a, b = getattr(f, name), getattr(want, name)
                assert np.array_equal(a.view(np.uint8), b.view(np.uint8)), (fit, i, name)
            fresh.release()


def test_an_accumulation_with_a_jittered_light_wraps_the_epochs_within_one_render():
    # A jittered light redraws the maps every sub-frame: 20 sub-frames pass the end of a cycle inside one render,
    # after a render that left its own maps in the layers.
    scene = _mixed_scene()
    cam, sun = _views(3)[2]
    other_cam, other_sun = _views(2)[1]
    kw = dict(shadows=wc.ShadowConfig(resolution=512, light_angular_diameter=math.radians(3.0)),
              outputs=("color", "visibility"), accumulate=EPOCHS + 4, jitter_light=True, seed=3)
    used = wc.Renderer(W, H)
    used.render(scene, other_cam, [other_sun], shadows=kw["shadows"])
    f = used.render(scene, cam, [sun], **kw)
    assert f.timings["shadow_maps_drawn"] > EPOCHS and f.timings["shadow_maps_cleared"] > 0
    want = wc.Renderer(W, H).render(scene, cam, [sun], **kw)
    assert np.array_equal(f.color, want.color)
    assert np.array_equal(f.visibility.view(np.uint8), want.visibility.view(np.uint8))


@pytest.mark.parametrize(("mode", "lights"), [("pcf", 1), ("pcss", 1), ("hard", 2)])
def test_a_walking_camera_redraws_only_the_layers_whose_box_moved(mode, lights):
    # A camera walking 2 cm a frame: a layer whose box stayed on its grid (compute_shadow_cascades) keeps its map
    # and epoch while the others are drawn again; every frame renders the bytes of a fresh renderer, whose maps were
    # all drawn for that very view, and every layer it reads holds the same map. PCSS also reads the layers'
    # coarse bounds (kept with their maps); two lights make eight layers in two slots.
    scene = _caster_scene()
    cfg = wc.ShadowConfig(resolution=512, shadow_mode=mode)
    suns = [wc.DirectionalLight(direction=wc.sun_direction(0.6, math.radians(35))),
            wc.DirectionalLight(direction=wc.sun_direction(2.2, math.radians(55)), intensity=1.5)][:lights]
    base = wc.Camera(position=(2.5, 1.6, 5.5), aspect=W / H)
    base.look_at((0.0, 0.5, 0.0))
    used = wc.Renderer(W, H)
    used.shadow_pass.coarse.enabled = True  # the bounds on, as on a GPU (the fresh renderer's follow the adapter)
    drawn = []
    for i in range(10):
        cam = base.copy()
        cam.position = base.position + (0.02 * i, 0.0, -0.01 * i)
        f = used.render(scene, cam, suns, shadows=cfg, outputs=OUTPUTS, frame_index=0)
        drawn.append(f.timings["shadow_maps_drawn"])
        fresh = wc.Renderer(W, H)
        want = fresh.render(scene, cam, suns, shadows=cfg, outputs=OUTPUTS, frame_index=0)
        for name in OUTPUTS:
            a, b = getattr(f, name), getattr(want, name)
            assert np.array_equal(a.view(np.uint8), b.view(np.uint8)), (i, name, drawn)
        for layer, epoch in enumerate(fresh.shadow_pass.layer_epochs):
            if epoch is not None:
                assert np.array_equal(used.shadow_map_layer(layer), fresh.shadow_map_layer(layer)), (i, layer)
        if mode == "pcss":
            # The image is the same with or without the coarse bounds (their test only skips work), so they are
            # judged directly: for every layer in use, what the texture holds is the bounds of this frame's casters
            # under this frame's matrix, whether the layer was drawn now or kept.
            assert used.shadow_pass.coarse.valid
            sg = used._scene_gpu(scene)
            plan = used._plan(scene, sg, cam, suns, cfg, ("color",), None, 0, None, True)
            for layer, draws in enumerate(plan.draws.layers):
                if layer in plan.idle_layers:
                    continue
                inst = np.concatenate([plan.draws.ids[d.first:d.first + d.count] for d in draws]
                                      or [np.zeros(0, np.int64)])
                want_levels = coarse_max_levels(plan.shadow.layer_view_proj[layer], sg.instance_lo[inst],
                                                sg.instance_hi[inst], cfg.resolution)
                for k, want_level in enumerate(want_levels):
                    assert np.array_equal(_coarse_level(used, layer, k), want_level), (i, layer, k, drawn)
        fresh.release()
    layers = used.shadow_pass.layers
    assert drawn[0] == layers, drawn
    assert any(0 < d < layers for d in drawn[1:]), drawn  # some layers kept while others were drawn again
    assert sum(drawn[1:]) <= (len(drawn) - 1) * layers // 2, drawn
