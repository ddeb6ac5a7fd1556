"""SceneGpu: materials edited in place after the first render are uploaded (colour, texture, alpha cutoff and
so shadows), and textures larger than the device allows are downscaled with a warning instead of failing."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import top_down_camera, translate

import wgpu_csm as wc

W, H = 48, 36
SUN = wc.DirectionalLight(direction=(0.3, -1.0, 0.2), intensity=3.0)


def _centre(frame) -> np.ndarray:
    return frame.color[H // 2 - 2:H // 2 + 2, W // 2 - 2:W // 2 + 2, :3].reshape(-1, 3).mean(axis=0)


def _plane(material) -> wc.Scene:
    s = wc.Scene()
    s.add(wc.plane(40.0), material)
    return s


def test_base_color_edit_after_first_render_is_drawn(renderers):
    r = renderers(W, H)
    mat = wc.Material(base_color=(0.8, 0.05, 0.05, 1.0), roughness=0.9)
    scene, cam = _plane(mat), top_down_camera()
    red = _centre(r.render(scene, cam, [SUN], shadows=None))
    v = scene.version
    mat.base_color = (0.05, 0.05, 0.8)
    assert mat.base_color == (0.05, 0.05, 0.8, 1.0) and scene.version > v
    blue = _centre(r.render(scene, cam, [SUN], shadows=None))
    # Diffuse red vs diffuse blue under the same light: the dominant channel swaps, by far more than the 8-bit
    # rounding (>= 100 of 255 between the channels in each image).
    assert red[0] - red[2] > 100 and blue[2] - blue[0] > 100, (red, blue)
    mat.emissive = (0.0, 5.0, 0.0)  # every field goes up: a bright green glow now dominates
    glow = _centre(r.render(scene, cam, [SUN], shadows=None))
    assert glow[1] > 200 and glow[1] - glow[0] > 100, glow


def test_texture_replaced_after_first_render_is_drawn(renderers):
    r = renderers(W, H)
    mat = wc.Material(base_color=(1, 1, 1, 1), base_color_texture=np.full((4, 4, 3), (255, 0, 0), np.uint8))
    scene, cam = _plane(mat), top_down_camera()
    before = _centre(r.render(scene, cam, [SUN], shadows=None))
    with pytest.raises(ValueError, match="read-only"):
        mat.base_color_texture[...] = 0  # an edit in place would never be uploaded: refused, not ignored
    mat.base_color_texture = np.full((2, 2, 3), (0, 255, 0), np.uint8)
    after = _centre(r.render(scene, cam, [SUN], shadows=None))
    assert before[0] - before[1] > 100 and after[1] - after[0] > 100, (before, after)
    mat.base_color_texture = None
    white = _centre(r.render(scene, cam, [SUN], shadows=None))
    assert white.min() > 150 and white.max() - white.min() < 20, white


def test_alpha_cutoff_edit_redraws_the_shadow_maps(renderers):
    """A MASK quad with an alpha ramp hangs over the ground: raising its cutoff must shrink its shadow, which
    only happens if the renderer's kept shadow maps notice the material edit (Scene.version counts it)."""
    r = renderers(W, H)
    ramp = np.zeros((1, 64, 4), np.uint8)
    ramp[..., :3] = 255
    ramp[..., 3] = np.linspace(0, 255, 64).astype(np.uint8)
    mat = wc.Material(base_color_texture=ramp, alpha_mode="MASK", alpha_cutoff=0.25, double_sided=True)
    s = wc.Scene()
    s.add(wc.plane(40.0), wc.Material(base_color=(0.6, 0.6, 0.6, 1)))
    # The quad hangs 1 m up; the sun comes from +x at 45 degrees, so its shadow falls 1 m toward -x on the ground,
    # and a top-down camera sees the shadow beside the quad's own footprint.
    s.add(wc.plane(2.0), mat, translate(0, 1.0, 0))
    sun = wc.DirectionalLight(direction=(-1.0, -1.0, 0.0))
    cam = top_down_camera(height=8.0, aspect=W / H)
    cfg = wc.ShadowConfig(shadow_mode="hard")
    counts = []
    for cutoff in (0.25, 0.75):
        mat.alpha_cutoff = cutoff
        f = r.render(s, cam, [sun], shadows=cfg, outputs=("visibility", "depth"))
        on_ground = f.depth > 7.5  # the ground is 8 m away, the quad 7 m
        counts.append(np.count_nonzero((f.visibility[0] < 0.5) & on_ground))
    # Alpha grows with x, so cutoff 0.25 keeps x in [-0.5, 1] as the caster, 0.75 keeps x in [0.5, 1]; their
    # shadows are shifted 1 m toward -x. The visible ground (beside the quad or through its cut-out part) then
    # shows x in [-1.5, -0.5] in shadow, then x in [-0.5, 0]: a 2 m long strip 1 m, then 0.5 m wide, ~75 then
    # ~37 pixels at 6.2 px/m (measured 72 and 36). Shadow maps kept from the first frame would show x in
    # [-1.5, 0] through the larger holes instead (~110 pixels: more, not fewer). Ratio bound 0.75: halfway
    # between the expected 0.5 and 1, far from the edge-pixel noise of a 12-pixel-long strip edge.
    assert counts[0] > 40 and counts[1] < 0.75 * counts[0], counts


def test_texture_over_the_device_limit_is_downscaled_with_a_warning(renderers):
    r = renderers(W, H)
    limit = int(r.device.limits["max-texture-dimension-2d"])
    tex = np.zeros((1, limit + 1, 4), np.uint8)  # (limit + 1) x 1: over the limit, yet only ~64 KiB
    tex[..., 3] = 255
    tex[:, : (limit + 1) // 2, 0] = 255  # left half red
    tex[:, (limit + 1) // 2:, 1] = 255  # right half green
    mat = wc.Material(base_color_texture=tex, name="very_wide")
    scene = _plane(mat)
    cam = top_down_camera(height=10.0, aspect=W / H)
    with pytest.warns(UserWarning, match=rf"very_wide.*{limit + 1}x1.*max-texture-dimension-2d \({limit}\)"):
        f = r.render(scene, cam, [SUN], shadows=None)
    # The plane's u runs along +x, which is screen-right for this camera: red on the left, green on the right.
    left = f.color[H // 2, W // 4, :3].astype(int)
    right = f.color[H // 2, 3 * W // 4, :3].astype(int)
    assert left[0] - left[1] > 100 and right[1] - right[0] > 100, (left, right)


def test_rejected_material_edit_changes_nothing():
    mat = wc.Material()
    v = mat.version
    for field, bad in (("base_color", (2.0, 0, 0)), ("metallic", float("nan")), ("roughness", "rough"),
                       ("alpha_mode", None), ("double_sided", "no"), ("emissive", (-1, 0, 0)),
                       ("base_color_texture", "image.png")):
        with pytest.raises(ValueError, match=field):
            setattr(mat, field, bad)
    assert mat.version == v and mat == wc.Material()
    with pytest.raises(AttributeError, match="base_color"):
        mat.basecolor = (1, 0, 0)  # a typo is an error, not a silent new attribute


def test_scene_version_sees_material_edits_only_of_its_materials():
    a, b = wc.Material(), wc.Material()
    s = wc.Scene()
    s.add(wc.box(1.0), a)
    v = s.version
    b.roughness = 0.1
    assert s.version == v
    a.roughness = 0.1
    assert s.version > v


def test_material_shared_by_two_scenes_updates_both(renderers):
    r = renderers(W, H)
    mat = wc.Material(base_color=(0.8, 0.05, 0.05, 1.0), roughness=0.9)
    s1, s2 = _plane(mat), _plane(mat)
    cam = top_down_camera()
    for s in (s1, s2):
        r.render(s, cam, [SUN], shadows=None)
    mat.base_color = (0.05, 0.8, 0.05, 1.0)
    for s in (s1, s2):
        px = _centre(r.render(s, cam, [SUN], shadows=None))
        assert px[1] - px[0] > 100, px
