"""No absolute size floors: a micrometre scene renders (and shadows) like the metre one scaled down, and
Camera.focus_on frames a 1e-6 m object as it frames a 1e4 m one."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import box_on_plane

import wgpu_csm as wc

W, H = 96, 72


def scaled_scene(scale: float) -> wc.Scene:
    """The conftest box-on-plane scene with every instance transform scaled by ``scale``."""
    base = box_on_plane()
    s = wc.Scene()
    k = np.diag([scale, scale, scale, 1.0])
    for mi, ma, t in zip(base.mesh_ids, base.material_ids, base.transforms, strict=True):
        s.add(base.meshes[mi], base.materials[ma], k @ t)
    return s


def scaled_camera(scale: float) -> wc.Camera:
    cam = wc.Camera(position=(4.0 * scale, 3.0 * scale, 5.0 * scale), near=0.1 * scale, far=1000.0 * scale,
                    aspect=W / H)
    cam.look_at((0.0, 0.5 * scale, 0.0))
    return cam


SUNS = [(1.0, -0.7, 0.6), (-0.235, -0.423, 0.875)]  # the second, lower, showed a size-dependent epsilon
MODES = ["hard", "pcf", "pcss"]


def scaled_frame(renderers, scale: float, mode: str, sun):
    return renderers(W, H).render(scaled_scene(scale), scaled_camera(scale), [wc.DirectionalLight(direction=sun)],
                                  shadows=wc.ShadowConfig(shadow_mode=mode), outputs=("visibility", "depth"))


@pytest.fixture(scope="module")
def metre_frames(renderers):
    return {(mode, sun): scaled_frame(renderers, 1.0, mode, sun) for mode in MODES for sun in SUNS}


@pytest.mark.parametrize("sun", SUNS)
@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("scale", [1e-9, 1e-6, 1e3])
def test_scaled_scene_casts_the_same_shadow(renderers, metre_frames, scale, mode, sun):
    metre_frame = metre_frames[(mode, sun)]
    f = scaled_frame(renderers, scale, mode, sun)
    drawn = np.isfinite(metre_frame.depth)
    np.testing.assert_array_equal(np.isfinite(f.depth), drawn)  # same coverage
    # Depth scales with the scene: float32 depth keeps 1e-4 relative where the reference has it (here on CPU and
    # GPU alike the whole chain is scale-free, so only float32 rounding separates the two).
    np.testing.assert_allclose(f.depth[drawn] / scale, metre_frame.depth[drawn], rtol=1e-4)
    ref = metre_frame.visibility[0][drawn]
    got = f.visibility[0][drawn]
    assert (ref < 0.5).mean() > 0.03, "the reference frame must show a shadow (measured 4.7 % and 3.9 % of pixels)"
    # Same shadow to within 10 pixels (0.2 % of the ~5000 drawn) off by more than 0.05 of visibility: the
    # cascades are the metre ones scaled, so only float32 rounding can move a filtered value (measured on lavapipe:
    # 0 pixels for hard and PCF at every scale, 2-6 for PCSS; the old 1 mm floors gave 51 at 1e-6, and a
    # receiver-plane epsilon on the unnormalised gradient gave 50 (PCF) and 26 (PCSS) at 1e-9 under the second sun).
    differ = int(np.count_nonzero(np.abs(ref - got) > 0.05))
    assert differ <= 10, f"{differ} pixels differ at scale {scale}"


def test_focus_on_micrometre_object_renders_it(renderers):
    size = 1e-6
    s = wc.Scene()
    s.add(wc.box(1.0), wc.Material(base_color=(0.8, 0.2, 0.2, 1)), np.diag([size, size, size, 1.0]))
    cam = wc.Camera(yaw=0.5, pitch=-0.4, aspect=W / H)
    cam.focus_on(s.aabb)
    f = renderers(W, H).render(s, cam, [wc.DirectionalLight()], shadows=None, outputs=("depth",))
    # The box's bounding sphere fills the narrower (vertical) field of view: the box covers a large share of the
    # image (a unit cube's silhouette is >= 1/3 of the sphere's disc, which is pi/4 of the height squared).
    assert np.isfinite(f.depth).mean() > 0.15


def test_micrometre_transforms_are_accepted():
    s = wc.Scene()
    s.add(wc.box(1.0), None, np.diag([1e-6, 1e-6, 1e-6, 1.0]))  # det 1e-18: not "singular"
    np.testing.assert_allclose(s.aabb.size, (1e-6, 1e-6, 1e-6))
    with pytest.raises(ValueError, match="singular"):
        s.add(wc.box(1.0), None, np.diag([1.0, 1e-14, 1.0, 1.0]))  # squashed relative to its own scale


def test_micrometre_mesh_normals_match_the_metre_ones():
    m = wc.sphere(0.5)
    tiny = wc.Mesh(m.positions * np.float32(1e-9), m.indices)  # computed normals, no area floor
    big = wc.Mesh(m.positions, m.indices)
    np.testing.assert_allclose(tiny.normals, big.normals, rtol=0, atol=1e-5)


def test_cascades_scale_with_the_scene():
    cfg = wc.ShadowConfig()
    d = (1.0, -0.7, 0.6)
    ref = wc.compute_shadow_cascades(scaled_camera(1.0), d, cfg, scaled_scene(1.0).aabb)
    for fit in ("tight", "stable"):
        cfg = wc.ShadowConfig(fit=fit)
        ref = wc.compute_shadow_cascades(scaled_camera(1.0), d, cfg, scaled_scene(1.0).aabb)
        for scale in (1e-6, 1e-3):
            got = wc.compute_shadow_cascades(scaled_camera(scale), d, cfg, scaled_scene(scale).aabb)
            # Box sizes scale with the scene up to their grids, whose power-of-two quanta do not scale by 1e-3 or
            # 1e-6 (shadow.BOX_GRID_BITS): the tight box holds its slice plus up to 2 quanta of at most 1/64 of its
            # largest side, the stable fit's radius up to 1/64 of itself, the depth range up to 2/64 of itself.
            for got_w, ref_w, ref_other in ((got.width_x, ref.width_x, ref.width_y),
                                            (got.width_y, ref.width_y, ref.width_x)):
                np.testing.assert_allclose(got_w / scale, ref_w, rtol=0,
                                           atol=2.0 / 64.0 * np.maximum(ref_w, ref_other).max() * 1.0001)
            np.testing.assert_allclose(got.splits / scale, ref.splits, rtol=1e-9)
            np.testing.assert_allclose(got.depth_range / scale, ref.depth_range, rtol=2.0 / 64.0)


@pytest.mark.parametrize("scale", [1.0, 100.0])
@pytest.mark.parametrize("sun", [(0.0, -1.0, 0.0), (0.94, -0.342, 0.0)])
def test_faces_along_the_sun_read_shadowed_at_every_scale(renderers, scale, sun):
    """A wall exactly parallel to the sun's rays (N.L = 0: the box's sides under a sun overhead, its +-z sides under
    a sun with no z) cannot see the light, as the ray-cast reference says; the derivative normal's float32 noise
    (up to 2e-5 of N.L here) used to decide it pixel by pixel: 90 % of those pixels 0 at metre scale, 60 % at 100 m,
    the rest 1 or between."""
    f = renderers(2 * W, 2 * H).render(scaled_scene(scale), scaled_camera(scale), [wc.DirectionalLight(direction=sun)],
                                       shadows=wc.ShadowConfig(), outputs=("visibility", "normal"))
    n = f.normal[..., :3]
    along = (np.linalg.norm(n, axis=-1) > 0.5) & (np.abs(n @ np.asarray(sun)) < 1e-6)
    assert along.sum() > 200, "the view must show the parallel sides"
    assert np.all(f.visibility[0][along] == 0.0), int((f.visibility[0][along] != 0).sum())
