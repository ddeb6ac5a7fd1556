"""The forward pass without the depth prepass: planar meshes (a ground) draw after the objects on them, the prepass
runs only where the objects' boxes cover more than a screen (``ViewPlan.early_z``), and a frame without it is the
same image as one with it."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import translate

import wgpu_csm as wc
from wgpu_csm import plan as plan_module
from wgpu_csm.drawlist import screen_cover


def test_screen_cover_of_boxes_in_closed_form():
    cam = wc.Camera(position=(0, 0, 0), fov=math.radians(90.0), aspect=1.0, near=0.1, far=100.0)
    vp = cam.view_projection
    box = lambda lo, hi: (np.array([lo], float), np.array([hi], float))  # noqa: E731
    # 10 m away, 10 m wide: x / (z tan 45) spans [-0.5, 0.5] of NDC's [-1, 1] on both axes, a quarter of the screen.
    assert screen_cover(vp, *box((-5, -5, -10), (5, 5, -10))) == pytest.approx(0.25)
    assert screen_cover(vp, *box((-50, -50, -20), (50, 50, -10))) == pytest.approx(1.0)  # clipped to the screen
    assert screen_cover(vp, *box((-1, -1, -1), (1, 1, 1))) == 1.0  # around the eye: the whole screen
    two = (np.array([[-5, -5, -10], [0, 0, -10]], float), np.array([[5, 5, -10], [5, 5, -10]], float))
    assert screen_cover(vp, *two) == pytest.approx(0.25 + 0.0625)  # summed, overlap and all
    assert screen_cover(vp, np.zeros((0, 3)), np.zeros((0, 3))) == 0.0


def _scene(n: int) -> wc.Scene:
    """A ground, a decal on it (coplanar: the one drawn last wins, with or without the prepass) and n objects."""
    s = wc.Scene()
    s.add(wc.plane(40.0), wc.Material(base_color=(0.6, 0.6, 0.6, 1.0)))
    s.add(wc.plane(6.0), wc.Material(base_color=(0.9, 0.1, 0.1, 1.0)))
    rng = np.random.default_rng(3)
    for k in range(n):
        x, z = rng.uniform(-8, 8, 2)
        mesh = wc.box(0.8) if k % 2 else wc.sphere(0.5, 16, 8)
        s.add(mesh, wc.Material(base_color=(0.8, 0.3 + 0.05 * (k % 8), 0.2, 1.0)), translate(x, 0.5, z))
    return s


def _plan(r: wc.Renderer, scene, cam, sun, config, outputs=("color",)):
    return r._plan(scene, r._scene_gpu(scene), cam, [sun], config, outputs, None, 0, None, True)


@pytest.mark.parametrize(("mode", "msaa"), [("pcf", 1), ("pcss", 1), ("pcf", 4)])
def test_a_frame_without_the_prepass_is_the_frame_with_it(monkeypatch, mode, msaa):
    """msaa=1: the whole frame is the single-sample pass; msaa=4: the data outputs' pass is."""
    w, h = 160, 120
    r = wc.Renderer(w, h, msaa=msaa, environment=None, dither=False)
    s = _scene(12)
    cam = wc.Camera(position=(0, 6, 14), aspect=w / h)
    cam.look_at((0, 0, 0))
    sun = wc.DirectionalLight(direction=(-0.4, -1.0, -0.3))
    cfg = wc.ShadowConfig(shadow_mode=mode)
    outputs = ("color", "depth", "normal", "visibility", "instance_id")
    p = _plan(r, s, cam, sun, cfg, outputs)
    assert p.occluder_cover < plan_module.EARLY_Z_MIN_COVER and not p.prepass
    groups = r._scene_gpu(s).groups
    assert {int(groups.mesh[d.group]) for d in p.draws.camera[-2:]} == {0, 1}, "the ground and the decal last"
    without = r.render(s, cam, [sun], shadows=cfg, outputs=outputs, frame_index=0)
    # The decal shows whole (it lost 195 of its 360 pixels to the ground before the forward pass's test without the
    # prepass took equal depths: found by a second read).
    assert np.count_nonzero(without.instance_id == 2) > 300
    monkeypatch.setattr(plan_module, "EARLY_Z_MIN_COVER", -1.0)  # every frame takes the prepass
    assert _plan(r, s, cam, sun, cfg, outputs).prepass
    with_prepass = r.render(s, cam, [sun], shadows=cfg, outputs=outputs, frame_index=0)
    for name in outputs:
        np.testing.assert_array_equal(getattr(without, name), getattr(with_prepass, name), err_msg=name)


def test_many_objects_in_view_take_the_prepass():
    r = wc.Renderer(160, 120, msaa=1)
    s = _scene(400)  # 400 objects on 16 x 16 m: their boxes cover several screens
    cam = wc.Camera(position=(0, 6, 14), aspect=160 / 120)
    cam.look_at((0, 0, 0))
    p = _plan(r, s, cam, wc.DirectionalLight(direction=(-0.4, -1.0, -0.3)), wc.ShadowConfig())
    assert p.occluder_cover > plan_module.EARLY_Z_MIN_COVER and p.early_z and p.prepass


@pytest.mark.parametrize("cfg", [wc.ShadowConfig(contact_shadows=True), wc.ShadowConfig(fit="depth")],
                         ids=["contact", "depth-fit"])
def test_a_prepass_drawn_for_its_readers_serves_early_z_too(cfg):
    """Contact shadows and the depth fit read the prepass whatever the cover: the forward pass then tests against it
    rather than drawing the depth a second time."""
    r = wc.Renderer(160, 120, msaa=1)
    s = _scene(12)
    cam = wc.Camera(position=(0, 6, 14), aspect=160 / 120)
    cam.look_at((0, 0, 0))
    p = _plan(r, s, cam, wc.DirectionalLight(direction=(-0.4, -1.0, -0.3)), cfg)
    assert p.occluder_cover < plan_module.EARLY_Z_MIN_COVER and p.prepass and p.early_z
