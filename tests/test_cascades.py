"""compute_shadow_cascades (pure math, no GPU): PSSM splits, fit, Z extension, snapping, stable fit, edge cases."""

from __future__ import annotations

import math

import numpy as np
import pytest

import wgpu_csm as wc
from wgpu_csm.shadow import _slice_corners, distance_fade, light_rotation, pssm_splits, select_cascade

BIG = wc.AABB(np.array([-500.0, -5.0, -500.0]), np.array([500.0, 30.0, 500.0]))


def ndc(vp, p):
    p = np.atleast_2d(p)
    h = np.hstack([p, np.ones((len(p), 1))]) @ vp.T
    return h[:, :3] / h[:, 3:4]


def test_pssm_splits_closed_forms():
    near, far, n = 0.1, 100.0, 4
    i = np.arange(1, n + 1)
    np.testing.assert_allclose(pssm_splits(near, far, n, 0.0), near + (far - near) * i / n, rtol=1e-12)
    np.testing.assert_allclose(pssm_splits(near, far, n, 1.0), near * (far / near) ** (i / n), rtol=1e-12)
    # The reference renderer's worked examples, lambda 0.75
    np.testing.assert_allclose(pssm_splits(0.1, 55.0, 4, 0.75), [3.82, 8.65, 18.84, 55.0], atol=0.006)
    np.testing.assert_allclose(pssm_splits(0.1, 100.0, 4, 0.75), [6.69, 14.88, 32.09, 100.0], atol=0.006)


def test_cascades_use_config_splits_and_max_distance():
    cam = wc.Camera(near=0.1, far=1000.0)
    cfg = wc.ShadowConfig(max_distance=55.0, split_lambda=0.75)
    sc = wc.compute_shadow_cascades(cam, (0.3, -1, 0.2), cfg, BIG)
    np.testing.assert_allclose(sc.splits, pssm_splits(0.1, 55.0, 4, 0.75))
    np.testing.assert_allclose(sc.near, [0.1, *sc.splits[:-1]])
    # max_distance is capped by the far plane; None derives 1.5 x the scene diagonal
    cam.far = 40.0
    assert wc.compute_shadow_cascades(cam, (0, -1, 0), cfg, BIG).max_distance == 40.0
    small = wc.AABB(np.zeros(3), np.array([3.0, 4.0, 0.0]))
    assert wc.ShadowConfig().effective_max_distance(small, 1000.0) == pytest.approx(7.5)


CAMERAS = [
    wc.Camera(position=(0, 2, 5), yaw=0.0, pitch=-0.3, aspect=16 / 9),
    wc.Camera(position=(10, 1, -3), yaw=2.1, pitch=0.2, aspect=1.0, fov=math.radians(90)),
    wc.Camera(position=(-4, 8, 2), yaw=-0.8, pitch=-1.2, aspect=0.6, fov=math.radians(35)),
]
LIGHTS = [(0.3, -1.0, 0.2), (-1.0, -0.2, 0.1), (0.0, -1.0, 0.0), (0.0, 1.0, 0.0), (0.7, -0.05, -0.7)]


@pytest.mark.parametrize("blend", [0.0, 0.1, 0.5])
@pytest.mark.parametrize("fit", ["tight", "stable"])
@pytest.mark.parametrize("cam_i", range(len(CAMERAS)))
@pytest.mark.parametrize("light", LIGHTS)
def test_slice_corners_inside_their_cascade_and_scene_inside_depth_range(fit, cam_i, light, blend):
    cam = CAMERAS[cam_i]
    cfg = wc.ShadowConfig(max_distance=80.0, fit=fit, clip_to_scene=False, blend_width=blend)
    sc = wc.compute_shadow_cascades(cam, light, cfg, BIG)
    assert np.all(np.isfinite(sc.view_proj))
    eps = 1e-9
    for c in range(sc.count):
        # Cascade c > 0 also serves the blend band before its slice, where blend_cascade_shadow takes its map
        # without testing the point against the box: the band's corners must be inside as well.
        start = sc.near[c] * (1.0 - cfg.blend_width) if c > 0 else sc.near[c]
        p = ndc(sc.view_proj[c], _slice_corners(cam, start, sc.splits[c]))
        # Snapping moves the box by at most half a texel (1/res in NDC); the fit keeps corners inside that.
        slack = 1.0 / cfg.resolution + eps
        assert np.all(np.abs(p[:, :2]) <= 1.0 + slack), (c, np.abs(p[:, :2]).max())
        assert np.all((p[:, 2] >= -eps) & (p[:, 2] <= 1 + eps))
        s = ndc(sc.view_proj[c], BIG.corners())
        assert np.all((s[:, 2] >= -eps) & (s[:, 2] <= 1 + eps)), "casters anywhere in the scene must fit in Z"
        assert sc.texel_world_size[c] == pytest.approx(max(sc.width_x[c], sc.width_y[c]) / cfg.resolution)


def test_clip_to_scene_keeps_every_scene_point_of_the_slice_inside():
    rng = np.random.default_rng(3)
    scene = wc.AABB(np.array([-3.0, 0.0, -20.0]), np.array([3.0, 5.0, 2.0]))  # a narrow street
    cam = wc.Camera(position=(0, 1.7, 1.0), pitch=-0.1)
    tight = wc.compute_shadow_cascades(cam, (0.4, -1, -0.3), wc.ShadowConfig(clip_to_scene=False), scene)
    clip = wc.compute_shadow_cascades(cam, (0.4, -1, -0.3), wc.ShadowConfig(), scene)
    assert np.all(clip.width_x <= tight.width_x + 1e-9) and np.all(clip.width_y <= tight.width_y + 1e-9)
    assert clip.texel_world_size[-1] < 0.5 * tight.texel_world_size[-1], "the far cascade should shrink a lot"
    blend = wc.ShadowConfig().blend_width
    for c in range(clip.count):
        start = clip.near[c] * (1.0 - blend) if c > 0 else clip.near[c]  # the slice and the blend band before it
        corners = _slice_corners(cam, start, clip.splits[c])
        lo, hi = corners.min(0), corners.max(0)
        pts = rng.uniform(lo, hi, size=(4000, 3))
        inside_scene = np.all((pts >= scene.min) & (pts <= scene.max), axis=1)
        view = ((pts - cam.position) @ cam.forward())
        in_view = np.all(np.abs(ndc(cam.view_projection, pts)[:, :2]) <= 1.0, axis=1)
        in_slice = (view >= start) & (view <= clip.splits[c]) & in_view
        q = ndc(clip.view_proj[c], pts[inside_scene & in_slice])
        assert np.all(np.abs(q[:, :2]) <= 1.0 + 1.0 / 2048 + 1e-9)


def _texel_phase(vp, p, res):
    """Sub-texel position of world point p in the cascade's texel grid (0..1 in x and y)."""
    t = ndc(vp, p)[0, :2] * res / 2.0
    return np.mod(t, 1.0)


@pytest.mark.parametrize("fit", ["tight", "stable"])
def test_translation_moves_the_texel_grid_by_whole_texels(fit):
    rng = np.random.default_rng(7)
    cfg = wc.ShadowConfig(max_distance=60.0, fit=fit, clip_to_scene=False)
    cam = wc.Camera(position=(0.3, 2.0, 4.0), yaw=0.4, pitch=-0.35)
    light = (0.35, -1.0, 0.25)
    base = wc.compute_shadow_cascades(cam, light, cfg, BIG)
    probe = np.array([[1.234, 0.5, -2.71]])
    for _ in range(12):
        moved = cam.copy()
        moved.position = cam.position + rng.uniform(-40, 40, 3)
        sc = wc.compute_shadow_cascades(moved, light, cfg, BIG)
        for c in range(sc.count):
            np.testing.assert_allclose(sc.texel_world_size[c], base.texel_world_size[c], rtol=1e-9)
            # Same texel size and the origin snapped to a texel corner: every world point keeps its sub-texel phase.
            d = np.abs(_texel_phase(sc.view_proj[c], probe, cfg.resolution)
                       - _texel_phase(base.view_proj[c], probe, cfg.resolution))
            d = np.minimum(d, 1.0 - d)
            assert np.all(d < 2e-3), (c, d)  # 1/500 texel: float64 round-off over 40 m moves


def test_stable_fit_is_invariant_under_camera_rotation():
    cfg = wc.ShadowConfig(max_distance=60.0, fit="stable")
    light = (0.35, -1.0, 0.25)
    cam = wc.Camera(position=(0.3, 2.0, 4.0), yaw=0.0, pitch=-0.3)
    base = wc.compute_shadow_cascades(cam, light, cfg, BIG)
    probe = np.array([[1.234, 0.5, -2.71]])
    for yaw, pitch in ((0.7, -0.3), (2.5, 0.1), (-1.9, -0.8), (3.1, 0.5)):
        rot = cam.copy()
        rot.yaw, rot.pitch = yaw, pitch
        sc = wc.compute_shadow_cascades(rot, light, cfg, BIG)
        np.testing.assert_allclose(sc.texel_world_size, base.texel_world_size, rtol=1e-12)
        for c in range(sc.count):
            d = np.abs(_texel_phase(sc.view_proj[c], probe, cfg.resolution)
                       - _texel_phase(base.view_proj[c], probe, cfg.resolution))
            d = np.minimum(d, 1.0 - d)
            assert np.all(d < 1e-4), (yaw, c, d)
    # ...whereas the tight fit's texel size follows the rotation (the reference's known limitation).
    tight = wc.compute_shadow_cascades(cam, light, cfg.replace(fit="tight", clip_to_scene=False), BIG)
    cam2 = cam.copy()
    cam2.yaw = 0.7
    tight2 = wc.compute_shadow_cascades(cam2, light, cfg.replace(fit="tight", clip_to_scene=False), BIG)
    assert not np.allclose(tight.texel_world_size, tight2.texel_world_size)


@pytest.mark.parametrize("light", [(0, -1, 0), (0, 1, 0), (1e-4, -1, 0)])
def test_vertical_light_uses_the_fallback_up_vector(light):
    sc = wc.compute_shadow_cascades(CAMERAS[0], light, wc.ShadowConfig(), BIG)
    assert np.all(np.isfinite(sc.view_proj))
    for c in range(sc.count):
        assert np.linalg.matrix_rank(sc.view_proj[c][:3, :3]) == 3


@pytest.mark.parametrize("box", [None, wc.AABB.empty(), wc.AABB(np.ones(3), np.ones(3))])
def test_empty_or_zero_size_scene_gives_a_sane_default(box):
    cfg = wc.ShadowConfig()
    sc = wc.compute_shadow_cascades(CAMERAS[0], (0.2, -1, 0.1), cfg, box)
    for arr in (sc.view_proj, sc.splits, sc.texel_world_size, sc.width_x, sc.depth_range, sc.pcss_scale):
        assert np.all(np.isfinite(arr)) and not np.any(np.isnan(arr))
    assert np.all(sc.texel_world_size > 0)
    expected = 100.0 if box is None or box.is_empty or box.diagonal < 1e-4 else None
    assert sc.max_distance == expected


def test_bad_light_direction():
    with pytest.raises(ValueError, match="light_dir"):
        wc.compute_shadow_cascades(CAMERAS[0], (0, 0, 0), wc.ShadowConfig(), BIG)


def test_pcss_extents_follow_the_reference_formulas():
    cfg = wc.ShadowConfig(light_angular_diameter=0.01)
    sc = wc.compute_shadow_cascades(CAMERAS[0], (0.3, -1, 0.2), cfg, BIG)
    k = 2 * math.tan(0.005)
    np.testing.assert_allclose(sc.light_size_uv, k / sc.width_x)
    np.testing.assert_allclose(sc.pcss_scale, sc.depth_range * k / sc.width_x)
    np.testing.assert_allclose(sc.uv_scale_y, sc.width_x / sc.width_y)


def test_select_cascade_and_fade_cpu_mirror():
    splits = np.array([2.0, 5.0, 10.0, 20.0])
    idx, blend = select_cascade([0.5, 1.9, 1.85, 2.0, 4.9, 10.0, 19.9, 30.0], splits, 4, 0.1)
    np.testing.assert_array_equal(idx, [0, 0, 0, 1, 1, 3, 3, 3])
    # band of cascade 0 is [1.8, 2.0): 1.9 is halfway, 1.85 a quarter
    np.testing.assert_allclose(blend, [0, 0.5, 0.25, 0, 0.8, 0, 0, 0], atol=1e-12)
    idx1, blend1 = select_cascade([0.5, 50.0], splits, 1, 0.1)
    np.testing.assert_array_equal(idx1, [0, 0])
    np.testing.assert_array_equal(blend1, [0, 0])
    f = distance_fade([10.0, 90.0, 95.0, 100.0, 120.0], 100.0, 0.1)
    np.testing.assert_allclose(f, [1.0, 1.0, 0.5, 0.0, 0.0], atol=1e-12)


def test_mesh_plane_detects_planar_meshes_only():
    point, normal = wc.plane(4.0).plane
    np.testing.assert_allclose(np.abs(normal), [0, 1, 0], atol=1e-9)
    assert abs(point[1]) < 1e-9
    assert wc.box(1.0).plane is None and wc.sphere(0.5).plane is None


def test_planes_casting_nothing_under_a_ground_with_boxes_on_it():
    from wgpu_csm.shadow import planes_casting_nothing

    # instance 0: the ground (plane y = 0), 1: a box standing on it, 2: a box sunk 1 cm into it
    lo = np.array([[-20, 0, -20], [0, 0, 0], [3, -0.01, 3]], float)
    hi = np.array([[20, 0, 20], [1, 1, 1], [4, 1, 4]], float)
    plane = (np.zeros((1, 3)), np.array([[0.0, -1.0, 0.0]]), np.array([0]))  # normal sign does not matter
    sun = (-0.4, -1.0, -0.3)
    assert planes_casting_nothing(*plane, lo[:2], hi[:2], sun, 1e-6).tolist() == [True]
    assert planes_casting_nothing(*plane, lo, hi, sun, 1e-6).tolist() == [False]  # the sunk box is behind it
    assert planes_casting_nothing(*plane, lo[:2], hi[:2], (0.3, 1.0, 0.0), 1e-6).tolist() == [False]  # from below
    assert planes_casting_nothing(*plane, lo[:2], hi[:2], (1.0, 0.0, 0.0), 1e-6).tolist() == [False]  # along it
    # A sun 2e-4 rad above the horizon still lights the ground (N.L > EDGE_ON_N_DOT_L), so it must not be drawn.
    assert planes_casting_nothing(*plane, lo[:2], hi[:2], (1.0, -2e-4, 0.0), 1e-6).tolist() == [True]


def test_edge_on_cut_matches_the_forward_shader():
    import re

    from wgpu_csm.gpu.shaders import shader_dir
    from wgpu_csm.shadow import EDGE_ON_N_DOT_L

    text = (shader_dir() / "forward.wgsl").read_text(encoding="utf-8")
    assert float(re.search(r"const EDGE_ON_N_DOT_L: f32 = ([0-9.e-]+);", text).group(1)) == EDGE_ON_N_DOT_L


def test_caster_planes_keep_every_caster_that_can_shadow_the_slice():
    from wgpu_csm.shadow import aabbs_outside_planes, caster_planes

    cam = wc.Camera(position=(0, 2, 0), aspect=1.0)  # looks along -Z
    cfg = wc.ShadowConfig(cascade_count=2, max_distance=20.0)
    away = np.array([0.0, -1.0, -1.0])  # light travels down and away from the camera
    sc = wc.compute_shadow_cascades(cam, away, cfg, BIG)
    planes = caster_planes(cam, sc, away, 3.0, cfg.blend_width)[0]
    # Slice 0 ends at splits[0]; a box well beyond it (farther along the light's travel) cannot shadow it,
    # a box above the slice toward the light (behind the camera side) can.
    far = sc.splits[0] + 5.0
    lo = np.array([[-0.5, 0.0, -far - 1.0], [-0.5, 6.0, 3.0]])
    hi = np.array([[0.5, 1.0, -far], [0.5, 7.0, 4.0]])
    assert aabbs_outside_planes(planes, lo, hi).tolist() == [True, False]
    # Every point of the slice, moved back toward the light, stays inside: no possible caster is cut.
    corners = _slice_corners(cam, sc.near[0], sc.splits[0])
    steps = np.linspace(0.0, 30.0, 7)[:, None, None]
    back = (corners[None] - steps * away / np.linalg.norm(away)).reshape(-1, 3)
    assert np.all(back @ planes[:, :3].T + planes[:, 3] >= -1e-9)
    toward = -away  # light toward the camera: the near face takes the far face's role
    sc2 = wc.compute_shadow_cascades(cam, toward, cfg, BIG)
    p2 = caster_planes(cam, sc2, toward, 3.0, cfg.blend_width)[1]
    behind = np.array([[-0.5, 0.0, 5.0]]), np.array([[0.5, 1.0, 6.0]])  # behind the camera, the light going there
    assert aabbs_outside_planes(p2, *behind).tolist() == [True]


def test_shadow_volume_boxes_hold_every_point_the_casters_shadow():
    """Each caster box swept along the light up to its rays' exit from the scene box: ray points from random
    points of the box, at random distances, that are still inside the scene box lie inside the volume box."""
    from wgpu_csm.shadow import shadow_volume_boxes

    rng = np.random.default_rng(11)
    scene_lo, scene_hi = np.array([-20.0, 0.0, -30.0]), np.array([25.0, 12.0, 10.0])
    for light in [(0.3, -1.0, 0.2), (-1.0, -0.05, 0.1), (0.0, -1.0, 0.0), (0.2, 1.0, -0.4), (1.0, 0.0, 0.0)]:
        d = np.asarray(light, float) / np.linalg.norm(light)
        a = rng.uniform(scene_lo, scene_hi, size=(40, 3))
        b = rng.uniform(scene_lo, scene_hi, size=(40, 3))
        lo, hi = np.minimum(a, b), np.maximum(a, b)
        vlo, vhi = shadow_volume_boxes(lo, hi, light, scene_lo, scene_hi)
        assert np.all(vlo <= lo) and np.all(vhi >= hi)
        x = rng.uniform(lo[:, None, :], hi[:, None, :], size=(40, 200, 3))
        t = rng.uniform(0.0, 200.0, size=(40, 200, 1))
        y = x + t * d
        in_scene = np.all((y >= scene_lo) & (y <= scene_hi), axis=2)
        inside = np.all((y >= vlo[:, None, :] - 1e-9) & (y <= vhi[:, None, :] + 1e-9), axis=2)
        assert np.all(inside[in_scene]), light
        # Not the whole scene: a box low in the scene under a falling light ends at the floor.
        assert np.any(vhi - vlo < scene_hi - scene_lo - 1e-6)
        # Grown by a filter's reach (one set of boxes per reach): the ray points inside the grown scene box.
        reach = np.array([0.05, 0.5])
        glo, ghi = shadow_volume_boxes(lo, hi, light, scene_lo, scene_hi, reach)
        assert glo.shape == (2, 40, 3)
        np.testing.assert_allclose(shadow_volume_boxes(lo, hi, light, scene_lo - 0.5, scene_hi + 0.5)[0], glo[1],
                                   rtol=0, atol=1e-12)
        for k, r in enumerate(reach):
            in_grown = np.all((y >= scene_lo - r) & (y <= scene_hi + r), axis=2)
            inside = np.all((y >= glo[k][:, None, :] - 1e-9) & (y <= ghi[k][:, None, :] + 1e-9), axis=2)
            assert np.all(inside[in_grown]), (light, r)


def _near_slice(cam, y, start, end, reach):
    """Which points y (M, 3) lie within ``reach`` metres of the camera's view slice [start, end] (planar depth),
    from the camera's own projection: depth within reach of the range, NDC within reach of the image at that depth
    (plus SLICE_TEST_MARGIN for jittered sub-frames)."""
    from wgpu_csm.shadow import SLICE_TEST_MARGIN

    depth = (y - cam.position) @ cam.forward()
    clip = np.hstack([y, np.ones((len(y), 1))]) @ cam.view_projection.T
    w = np.maximum(clip[:, 3], 1e-9)
    half_y = np.maximum(depth, 1e-9) * math.tan(cam.fov / 2.0)
    slack = np.stack([reach / (half_y * cam.aspect), reach / half_y], axis=1) + SLICE_TEST_MARGIN
    in_view = np.all(np.abs(clip[:, :2] / w[:, None]) <= 1.0 + slack, axis=1) & (clip[:, 3] > 0)
    return in_view & (depth >= start - reach) & (depth <= end + reach)


@pytest.mark.parametrize("sun", [(-0.4, -1.0, -0.3), (0.0, -0.1, -1.0), (0.8, -0.25, 0.5)])
def test_casters_dropped_by_the_slice_tests_shadow_nothing_in_the_slice(sun):
    """The layer caster tests of a view (box inside the faces the light leaves through, shadow volume inside the
    faces it enters through): no ray from a dropped caster box comes within the filter's reach of the slice while
    inside the scene box grown by that reach (a tap beside a receiver on the floor reads below it), checked with
    points marched along the light against the camera's projection; and the volume test drops casters."""
    from wgpu_csm.plan import slice_caster_tests
    from wgpu_csm.shadow import aabbs_outside_planes, plan_shadows

    rng = np.random.default_rng(5)
    scene = wc.AABB(np.array([-20.0, 0.0, -40.0]), np.array([20.0, 3.0, 20.0]))
    centres = rng.uniform([-20, 0, -40], [20, 2, 20], size=(300, 3))
    lo, hi = centres - 0.5, np.minimum(centres + 0.5, scene.max)
    lo[:, 1] = np.maximum(lo[:, 1], 0.0)  # standing on the floor of the scene box, as on a ground
    cam = wc.Camera(position=(0, 8, 20), yaw=0.0, pitch=-0.38, aspect=16 / 9)
    light = wc.DirectionalLight(direction=sun)
    config = wc.ShadowConfig(max_distance=60.0, pcf_radius=1)
    shadow = plan_shadows(cam, [light], config, scene)
    box_planes, volume_tests = slice_caster_tests(cam, shadow, lo, hi, scene)
    d = np.asarray(sun) / np.linalg.norm(sun)
    sc = shadow.cascades[0]
    dropped_by_volume = 0
    for c in range(sc.count):
        kept_box = ~aabbs_outside_planes(box_planes[c], lo, hi)
        kept = kept_box & ~aabbs_outside_planes(*volume_tests[c])
        dropped_by_volume += int(np.sum(kept_box & ~kept))
        start = sc.near[c] * (1.0 - config.blend_width) if c else sc.near[c]
        reach = (2.0 + config.pcf_radius) * float(sc.texel_world_size[c])  # plan.slice_caster_tests' margin
        for k in np.flatnonzero(~kept):
            x = rng.uniform(lo[k], hi[k], size=(60, 3))
            y = (x[:, None, :] + np.linspace(0.0, 80.0, 321)[None, :, None] * d).reshape(-1, 3)  # 25 cm steps
            y = y[np.all((y >= scene.min - reach) & (y <= scene.max + reach), axis=1)]
            assert not np.any(_near_slice(cam, y, start, sc.splits[c], reach)), (c, k)
    assert dropped_by_volume > 10, "the volume test should drop the casters whose shadows end before the slice"


def test_a_caster_shadowing_the_band_through_the_filter_reach_is_kept():
    """A low box on the floor of the scene box under a grazing sun whose shadow volume, cut at the floor, ends
    three texels before the blend band of cascade 1: a PCF tap of a ground receiver at the band's start reads the
    texels beside it, where the caster's rays pass just below the floor, so the caster must stay in layer 1 (it was
    dropped while the volumes stopped at the scene box itself)."""
    from wgpu_csm.plan import slice_caster_tests
    from wgpu_csm.shadow import aabbs_outside_planes, plan_shadows

    cam = wc.Camera(position=(0, 2, 0), yaw=0.0, pitch=0.0, aspect=16 / 9)
    scene = wc.AABB(np.array([-50.0, 0.0, -100.0]), np.array([50.0, 3.0, 10.0]))
    sun = np.array([0.0, -0.1, -1.0])
    d = sun / np.linalg.norm(sun)
    config = wc.ShadowConfig(max_distance=60.0, pcf_radius=1)
    shadow = plan_shadows(cam, [wc.DirectionalLight(direction=tuple(sun))], config, scene)
    sc, c = shadow.cascades[0], 1
    start = sc.near[c] * (1.0 - config.blend_width)
    z_end = -(start - 3.01 * sc.texel_world_size[c])  # where the volume cut at the floor ends
    z_lo = z_end + 0.3 / -d[1] * -d[2]
    lo, hi = np.array([[-0.5, 0.0, z_lo]]), np.array([[0.5, 0.3, z_lo + 0.2]])
    box_planes, volume_tests = slice_caster_tests(cam, shadow, lo, hi, scene)
    assert not aabbs_outside_planes(box_planes[c], lo, hi)[0]
    assert not aabbs_outside_planes(*volume_tests[c])[0]


@pytest.mark.parametrize("cam_i", range(len(CAMERAS)))
def test_slice_planes_hold_the_jittered_slice(cam_i):
    """A jittered sub-frame sees a sliver beyond the unjittered frustum, so the caster tests' slice faces hold the
    slice widened by SLICE_TEST_MARGIN (as the receiver test does): its corners are inside every face, leaving
    and entering, and the margin's push-out only adds to that."""
    from wgpu_csm.shadow import SLICE_TEST_MARGIN, slice_planes

    cam = CAMERAS[cam_i]
    cfg = wc.ShadowConfig(max_distance=80.0, clip_to_scene=False)
    for light in LIGHTS:
        sc = wc.compute_shadow_cascades(cam, light, cfg, BIG)
        tan_half = math.tan(cam.fov / 2.0) * (1.0 + SLICE_TEST_MARGIN)
        for c, (leaving, entering) in enumerate(slice_planes(cam, sc, light, 0.0, cfg.blend_width)):
            start = sc.near[c] * (1.0 - cfg.blend_width) if c else sc.near[c]
            corners = _slice_corners(cam, start, sc.splits[c], tan_half)
            planes = np.concatenate([leaving, entering])
            assert len(planes) == 6
            dist = corners @ planes[:, :3].T + planes[:, 3]
            assert np.all(dist >= -1e-9 * max(1.0, sc.splits[c])), (c, dist.min())


@pytest.mark.parametrize("fit", ["tight", "stable"])
@pytest.mark.parametrize("light", LIGHTS)
def test_light_space_form_projects_as_the_matrices(fit, light):
    """cascade_light_space (what the forward pass projects with: the slot's rotation, then 8 numbers per layer)
    gives the same NDC as the cascade matrices for points anywhere in the scene, relative to a render origin as
    pack_shadow_data uses them; light space is right-handed with +z toward the light (receiver_lift's axis)."""
    from wgpu_csm.layouts import translation
    from wgpu_csm.shadow import cascade_light_space, light_rotation

    cam = CAMERAS[0]
    sc = wc.compute_shadow_cascades(cam, light, wc.ShadowConfig(max_distance=80.0, fit=fit), BIG)
    rot = light_rotation(light)
    np.testing.assert_allclose(rot @ rot.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(rot) == pytest.approx(1.0)
    np.testing.assert_allclose(rot[2], -np.asarray(light) / np.linalg.norm(light), atol=1e-12)
    origin = np.array([3.0, -1.0, 7.5])
    rel = sc.view_proj @ translation(origin)
    xy, off = cascade_light_space(rel, rot)
    pts = np.random.default_rng(5).uniform(BIG.min, BIG.max, (200, 3)) - origin
    q = pts @ rot.T
    for c in range(sc.count):
        want = ndc(rel[c], pts)
        got = np.c_[q[:, :2] @ xy[c, :2] + off[c, 0], q[:, :2] @ xy[c, 2:] + off[c, 1], off[c, 2] * q[:, 2] + off[c, 3]]
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-9 * np.abs(want).max())
    # A matrix with another rotation has no such form.
    tilted = rel.copy()
    tilted[:, :3, :3] = tilted[:, :3, :3] @ np.array([[1, 0, 0], [0, 0.8, -0.6], [0, 0.6, 0.8]])
    with pytest.raises(ValueError, match="layer 0's matrix has no light-space form"):
        cascade_light_space(tilted, rot)
    skewed = rel.copy()
    skewed[1, 0, :3] += 0.01 * np.linalg.norm(skewed[1, 0, :3]) * rot[1]  # x row leaning toward y: not orthogonal
    with pytest.raises(ValueError, match="layer 1's matrix .* x/y skew"):
        cascade_light_space(skewed, rot)
    projective = rel.copy()
    projective[2, 3, 2] = 0.5
    with pytest.raises(ValueError, match="layer 2's matrix"):
        cascade_light_space(projective, rot)


def test_small_camera_moves_keep_the_cascade_matrices_and_the_boxes_stay_tight():
    # The tight box's edges and every box's depth range lie on a power-of-two grid of 1/64 of the box
    # (shadow.BOX_GRID_BITS): a camera walking in ~1 mm steps changes a cascade's matrix only when one of its
    # slice's edges crosses a grid line (the shadow pass then keeps the other layers' maps), and each box is at
    # most 2/64 of its largest side wider than its slice's own light-space extent along each axis.
    cfg = wc.ShadowConfig(max_distance=60.0, clip_to_scene=False)
    light = (0.35, -1.0, 0.25)
    rot = light_rotation(light)
    cam = wc.Camera(position=(0.3, 2.0, 4.0), yaw=0.4, pitch=-0.35)
    steps = 200
    changes = np.zeros(cfg.cascade_count, int)
    prev = None
    for i in range(steps):
        moved = cam.copy()
        moved.position = cam.position + np.array([0.001, 0.0, -0.0007]) * i
        sc = wc.compute_shadow_cascades(moved, light, cfg, BIG)
        if prev is not None:
            changes += [not np.array_equal(a, b) for a, b in zip(sc.view_proj, prev, strict=True)]
        prev = sc.view_proj
        for c in range(sc.count):
            start = sc.near[c] * (1.0 - cfg.blend_width) if c > 0 else sc.near[c]
            ls = _slice_corners(moved, start, sc.splits[c]) @ rot.T
            extent = ls[:, :2].max(axis=0) - ls[:, :2].min(axis=0)
            width = np.array([sc.width_x[c], sc.width_y[c]])
            assert np.all(width >= extent - 1e-9), (i, c, width, extent)
            assert np.all(width <= extent + 2.0 / 64.0 * extent.max() + 1e-9), (i, c, width, extent)
    # Each edge moves ~1 mm a step against a grid of 1/128 to 1/64 of the box (>= 4 cm for these boxes): every
    # cascade keeps its matrix on most steps, the far ones on nearly all.
    assert np.all(changes <= steps // 4), changes
    assert changes[-1] <= steps // 20, changes


def _random_boxes(rng, k, spread=20.0):
    lo = rng.uniform(-spread, spread, (k, 3)) * np.array([1.0, 0.1, 1.0])
    return lo, lo + rng.uniform(0.01, 2.0, (k, 3))


@pytest.mark.parametrize("light", [(0.4, -1.0, -0.3), (-0.9, -0.15, 0.2), (0.0, -1.0, 0.0)])
def test_caster_footprint_holds_every_caster_and_the_filter_reach(light):
    """Every corner of every caster box projects inside the footprint, at least ``reach`` texels of a map of the
    footprint's own size from its edges (a smaller map has smaller texels, so the margin holds for it too)."""
    from wgpu_csm.shadow import caster_footprint

    rng = np.random.default_rng(3)
    lo, hi = _random_boxes(rng, 40)
    rot = light_rotation(light)
    res, reach = 2048, 3.0
    f_lo, f_hi = caster_footprint(rot, lo, hi, res, reach)
    corners = np.array([[(lo[i], hi[i])[(c >> a) & 1][a] for a in range(3)] for i in range(len(lo))
                        for c in range(8)]) @ rot[:2].T
    texel = (f_hi - f_lo) / res
    assert np.all(corners >= f_lo + reach * texel * (1 - 1e-9)) and np.all(corners <= f_hi - reach * texel * (1 - 1e-9))
    tight = corners.min(axis=0), corners.max(axis=0)  # and no looser than the boxes need
    grow = reach * np.max(tight[1] - tight[0]) / (res - 2 * reach)  # the longer side's texels, both axes
    np.testing.assert_allclose(f_lo, tight[0] - grow, rtol=0, atol=1e-9)
    np.testing.assert_allclose(f_hi, tight[1] + grow, rtol=0, atol=1e-9)
    assert caster_footprint(rot, lo[:0], hi[:0], res, reach) is None, "no caster: nothing to clip to"
    assert caster_footprint(rot, lo, hi, 8, reach) is None, "the reach would take the map: no clip"


@pytest.mark.parametrize("mode", ["pcf", "pcss"])
@pytest.mark.parametrize("light", [(0.4, -1.0, -0.3), (-0.9, -0.15, 0.2)])
def test_receivers_a_caster_can_shadow_lie_on_the_clipped_maps(mode, light):
    """The cascades clipped to the casters' footprint (compute_shadow_cascades(casters=...)): every point of a
    slice whose light-space XY a caster box covers, with the filter's reach around it, projects inside its
    cascade's map; and the clip never makes a map larger than the scene-wide one."""
    from wgpu_csm.shadow import filter_reach_texels

    rng = np.random.default_rng(5)
    lo, hi = _random_boxes(rng, 12, spread=6.0)
    cam = wc.Camera(position=(1.0, 1.7, 8.0), pitch=-0.4, yaw=0.3, aspect=16 / 9)
    cfg = wc.ShadowConfig(shadow_mode=mode, max_distance=80.0)
    scene = wc.AABB(np.array([-200.0, -1.0, -200.0]), np.array([200.0, 5.0, 200.0]))
    cut = wc.compute_shadow_cascades(cam, light, cfg, scene, casters=(lo, hi))
    whole = wc.compute_shadow_cascades(cam, light, cfg, scene)
    rot = light_rotation(light)
    corners = np.array([[(lo[i], hi[i])[(c >> a) & 1][a] for a in range(3)] for i in range(len(lo))
                        for c in range(8)]) @ rot[:2].T
    c_lo, c_hi = corners.min(axis=0), corners.max(axis=0)
    tested = 0
    for c in range(cut.count):
        assert cut.width_x[c] <= whole.width_x[c] * (1 + 1e-9) and cut.width_y[c] <= whole.width_y[c] * (1 + 1e-9)
        near = cut.near[c] * (1.0 - cfg.blend_width if c else 1.0)
        box = _slice_corners(cam, near, cut.splits[c])
        # Points of the slice (a random mix of its corners: the slice is convex), kept where a caster's outline
        # grown by the filter's reach in this map's texels covers them.
        w = rng.dirichlet(np.ones(8), 4000)
        pts = w @ box
        xy = pts @ rot[:2].T
        reach = filter_reach_texels(cfg) * np.array([cut.width_x[c], cut.width_y[c]]) / cfg.resolution
        under = np.all((xy >= c_lo - reach) & (xy <= c_hi + reach), axis=1)
        tested += under.sum()
        p = ndc(cut.view_proj[c], pts[under])
        assert np.all(np.abs(p[:, :2]) <= 1.0 + 1e-9), (c, np.abs(p[:, :2]).max())
    assert tested > 1000, "the test must hold points a caster can shadow"
    if mode == "pcf":  # (PCSS keeps texels wide enough for the widest penumbra: with this scene, unclipped)
        assert np.min(cut.width_x * cut.width_y / (whole.width_x * whole.width_y)) < 0.25, "the clip must act here"


@pytest.mark.parametrize("mode", ["pcf", "pcss"])
def test_the_second_fit_never_grows_a_cascade(mode):
    """plan_view's second fit (each cascade's own casters, ``cascade_casters``) clips inside the first fit's box
    (all the light's casters): the slice tests behind the masks took their margins from the first box's texels, so
    a larger second box (an empty mask, PCSS's penumbra guard about another middle, a footprint beside the slice)
    would have texels those margins do not cover (found in a second read of the change)."""
    rng = np.random.default_rng(11)
    lo, hi = _random_boxes(rng, 30, spread=40.0)
    cam = wc.Camera(position=(1.0, 1.7, 8.0), pitch=-0.3, yaw=0.3, aspect=16 / 9)
    cfg = wc.ShadowConfig(shadow_mode=mode, max_distance=80.0)
    scene = wc.AABB(np.array([-200.0, -1.0, -200.0]), np.array([200.0, 25.0, 200.0]))
    light = (0.4, -1.0, -0.3)
    first = wc.compute_shadow_cascades(cam, light, cfg, scene, casters=(lo, hi))
    for trial in range(20):
        masks = rng.random((4, len(lo))) < rng.choice([0.0, 0.1, 0.5])
        second = wc.compute_shadow_cascades(cam, light, cfg, scene, casters=(lo, hi), cascade_casters=masks)
        assert np.all(second.width_x <= first.width_x * (1 + 1e-9)), (trial, second.width_x, first.width_x)
        assert np.all(second.width_y <= first.width_y * (1 + 1e-9)), (trial, second.width_y, first.width_y)


def test_the_default_range_ends_where_the_scene_does_in_the_view():
    """max_distance=None: 1.5 x the diagonal, cut to the scene box's farthest view depth over 1 - fade_width (no
    receiver lies farther, and none of them fades), on steps of 2**(1/4) below the full range: a small move keeps
    the range (the maps are kept), a scaled scene scales it, an explicit range is left alone."""
    cfg = wc.ShadowConfig()
    box = wc.AABB((-150.0, 0.0, -150.0), (150.0, 25.0, 150.0))
    full = 1.5 * box.diagonal
    cam = wc.Camera(position=(0.0, 1.7, 0.0), far=5000.0)  # looking along -z: the farthest corner is 150 m deep
    md = cfg.effective_max_distance(box, cam.far, cam)
    need = 150.0 / (1.0 - cfg.distance_fade_width)
    assert need <= md < need * 2 ** 0.25 and md < full
    assert math.log2(full / md) * 4 == pytest.approx(round(math.log2(full / md) * 4), abs=1e-9)
    moved = cam.copy()
    moved.position = (0.01, 1.7, -0.01)
    assert cfg.effective_max_distance(box, cam.far, moved) == md
    big = wc.AABB(box.min * 1000, box.max * 1000)
    far_cam = wc.Camera(position=(0.0, 1700.0, 0.0), far=5e6)
    assert cfg.effective_max_distance(big, far_cam.far, far_cam) == pytest.approx(1000 * md, rel=1e-12)
    assert cfg.effective_max_distance(box, cam.far) == full  # without a camera: the full range
    assert wc.ShadowConfig(max_distance=900.0).effective_max_distance(box, cam.far, cam) == 900.0
    # A fade over nearly the whole range would start inside the scene at any cut: the full range is kept.
    assert wc.ShadowConfig(distance_fade_width=0.99).effective_max_distance(box, cam.far, cam) == full
    behind = wc.Camera(position=(0.0, 1.0, 400.0), yaw=math.pi)  # facing away from the scene
    assert cfg.effective_max_distance(box, behind.far, behind) == min(full, behind.far)
