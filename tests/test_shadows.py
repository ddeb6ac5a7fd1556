"""Cascaded shadows on the GPU, judged by trimesh ray casting from the same camera.

Metrics (tests/reference.py): over pixels that both the renderer and the ray caster see, ``wrong_rate`` is the
share whose visibility differs by more than 0.5 and ``iou`` the intersection over union of the shadowed sets.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import asset, translate
from reference import RayReference, compare

import wgpu_csm as wc
from wgpu_csm.shadow import distance_fade, select_cascade

W, H = 160, 120


def caster_scene() -> wc.Scene:
    s = wc.Scene()
    grey = wc.Material(base_color=(0.5, 0.5, 0.5, 1.0), roughness=0.9)
    s.add(wc.plane(40.0), grey)
    s.add(wc.box(1.0), grey, translate(0, 0.5, 0))
    s.add(wc.box((0.1, 3.0, 0.1)), grey, translate(2.0, 1.5, -1.0))  # a thin pole
    s.add(wc.sphere(0.6), grey, translate(-2.0, 0.6, 1.0))
    return s


def view_camera() -> wc.Camera:
    cam = wc.Camera(position=(0, 3, 7), aspect=W / H)
    cam.look_at((0, 0.5, 0))
    return cam


@pytest.fixture(scope="module")
def ref():
    return RayReference(caster_scene(), view_camera(), W, H)


@pytest.mark.parametrize("mode", ["hard", "pcf"])
@pytest.mark.parametrize(("azimuth", "elevation"), [(30, 70), (120, 40), (200, 15), (300, 5)])
def test_visibility_matches_ray_casting(renderers, ref, mode, azimuth, elevation):
    r = renderers(W, H)
    d = wc.sun_direction(math.radians(azimuth), math.radians(elevation))
    cfg = wc.ShadowConfig(shadow_mode=mode)
    f = r.render(caster_scene(), view_camera(), [wc.DirectionalLight(direction=d)], shadows=cfg,
                 outputs=("visibility",))
    c = compare(f.visibility[0], ref.visibility(d))
    # Disagreement is confined to shadow edges, where a 160x120 pixel is a few shadow texels wide:
    # measured 0.0-0.3 %; the bound leaves room for rasterisation differences between Mesa releases.
    assert c["wrong_rate"] < 0.01, c
    assert c["iou"] > 0.95, c


def test_no_acne_on_lit_surfaces_at_any_sun_height(renderers):
    """Surfaces the ray caster finds lit, away from shadow edges, must be lit: no self-shadowing stripes."""
    r = renderers(W, H)
    s = wc.Scene()
    s.add(wc.plane(60.0), wc.Material())
    s.add(wc.sphere(1.0, 48, 24), wc.Material(), translate(0, 1.0, 0))
    cam = wc.Camera(position=(0, 4, 9), aspect=W / H)
    cam.look_at((0, 0.5, 0))
    ref = RayReference(s, cam, W, H)
    for elevation in (80, 30, 10, 3, 1.5):
        d = wc.sun_direction(math.radians(40), math.radians(elevation))
        vis_ref = ref.visibility(d)
        f = r.render(s, cam, [wc.DirectionalLight(direction=d)], outputs=("visibility",))
        lit = vis_ref == 1.0
        # Away from shadow boundaries: erode the lit set by 2 pixels.
        core = lit.copy()
        for dy, dx in ((0, 1), (0, -1), (1, 0), (-1, 0), (0, 2), (0, -2), (2, 0), (-2, 0)):
            core &= np.roll(lit, (dy, dx), axis=(0, 1))
        false_shadow = np.count_nonzero(core & (f.visibility[0] < 0.5))
        assert false_shadow <= max(2, 0.001 * core.sum()), (elevation, false_shadow, core.sum())


def _alpha_quad_scene(mode: str) -> wc.Scene:
    s = wc.Scene()
    s.add(wc.plane(20.0), wc.Material())
    tex = np.full((8, 8, 4), 255, np.uint8)
    tex[:, :4, 3] = 40  # u < 0.5 (world x < 0 for this quad): alpha 0.16, below the cutoff
    quad = wc.Material(base_color_texture=tex, alpha_mode=mode, alpha_cutoff=0.5, double_sided=True)
    s.add(wc.plane(2.0), quad, translate(0, 1.0, 0))
    return s


@pytest.mark.parametrize(("mode", "holes", "solid"), [("MASK", True, True), ("OPAQUE", False, True),
                                                       ("BLEND", True, False)])
def test_alpha_modes_of_shadow_casters(renderers, mode, holes, solid):
    """A 2x2 m quad 1 m above the ground, its x < 0 half transparent (alpha 0.16 < cutoff 0.5)."""
    r = renderers(W, H)
    s = _alpha_quad_scene(mode)
    cam = wc.Camera(position=(0, 6, 0.01), pitch=-math.pi / 2 + 0.01, aspect=W / H, fov=math.radians(50))
    sun = wc.DirectionalLight(direction=(0.0, -1.0, -1.0))  # the shadow lands 1 m toward -z, beside the quad
    f = r.render(s, cam, [sun], outputs=("visibility",))
    ref = RayReference(s, cam, W, H)  # used for world positions of the pixels only
    p = ref.points.reshape(H, W, 3)
    ground = ref.hit_mask & (np.abs(p[..., 1]) < 1e-3)
    # Ground points whose ray to the sun crosses the quad at z in [-0.9, -0.4], x well inside one half.
    band = ground & (p[..., 2] > -1.9) & (p[..., 2] < -1.4)
    left = band & (p[..., 0] > -0.8) & (p[..., 0] < -0.2)
    right = band & (p[..., 0] > 0.2) & (p[..., 0] < 0.8)
    assert left.sum() > 20 and right.sum() > 20
    v = f.visibility[0]
    assert bool(v[left].mean() > 0.95) == holes, f"{mode}: light through the transparent half: {v[left].mean()}"
    assert bool(v[right].mean() < 0.05) == solid, f"{mode}: shadow of the opaque half: {v[right].mean()}"
    # The judge of the next test agrees with this closed form: its alpha test lets the rays through the cut half.
    v_ref = ref.visibility(sun.direction)
    assert bool(np.all(v_ref[left] == 1.0)) == holes and bool(np.all(v_ref[right] == 0.0)) == solid, mode


def _alpha_test_model_scene() -> wc.Scene:
    """glTF-Sample-Assets' AlphaBlendModeTest without its backdrop, on a ground: three MASK quads cutting one alpha
    gradient at 0.25, 0.5 and 0.75 (with opaque frames and ticks), an OPAQUE and two BLEND ones."""
    src = wc.load(asset("AlphaBlendModeTest.glb"))
    s = wc.Scene()
    for mi, ma, t in zip(src.mesh_ids, src.material_ids, src.transforms, strict=True):
        if src.meshes[mi].name != "BedMesh":  # the backdrop would hide the quads' shadows
            s.add(src.meshes[mi], src.materials[ma], t)
    s.add(wc.plane(30.0), wc.Material(base_color=(0.6, 0.6, 0.6, 1.0)))
    return s


@pytest.mark.parametrize("mode", ["hard", "pcf"])
@pytest.mark.parametrize(("azimuth", "elevation"), [(200, 35), (150, 20)])
def test_shadows_of_a_real_models_alpha_masked_quads_match_alpha_tested_rays(renderers, mode, azimuth, elevation):
    """The masked caster pipeline cuts each quad's shadow where the file's own texture alpha crosses that material's
    cutoff: judged by rays alpha-tested at the nearest texel of the same image (tests/reference.py)."""
    w, h = 256, 192
    r = renderers(w, h)
    s = _alpha_test_model_scene()
    cam = wc.Camera(position=(0.0, 5.0, 5.0), aspect=w / h, fov=math.radians(55))
    cam.look_at((0.0, 0.0, -2.0))
    d = wc.sun_direction(math.radians(azimuth), math.radians(elevation))
    f = r.render(s, cam, [wc.DirectionalLight(direction=d)], shadows=wc.ShadowConfig(shadow_mode=mode),
                 outputs=("visibility", "depth"))
    ref = RayReference(s, cam, w, h)
    # Pixels where the two see the same surface: the quads' cut edges seen from the camera differ by a texel of
    # the texture's filtering (the renderer samples it bilinearly with mipmaps, the rays take the nearest texel),
    # and there one sees the quad and the other the ground (244 of 49,152 pixels).
    with np.errstate(invalid="ignore"):
        same = np.isfinite(f.depth) & ref.hit_mask & (np.abs(f.depth - ref.view_depth) < 0.02 * ref.view_depth)
    v_ref = ref.visibility(d)
    # The same filtering moves where a gradient crosses the cutoff by up to a texel of the mip level the shadow map
    # samples, so the shadow edges a cut makes may shift by a pixel: judged away from the reference's edges (pixels
    # whose 4-neighbours all share their visibility), and loosely over every pixel.
    lit = np.nan_to_num(v_ref, nan=1.0) > 0.5
    edge = np.zeros_like(lit)
    for axis in (0, 1):
        for step in (1, -1):
            edge |= lit != np.roll(lit, step, axis=axis)
    core = compare(f.visibility[0], v_ref, same & ~edge)
    every = compare(f.visibility[0], v_ref, same)
    # Measured (256 x 192 / 320 x 240 / 480 x 360): away from edges IoU 0.995-1.0 / 0.999 / 0.990-0.998 and at most
    # 5 / 1 / 31 pixels wrong; over every pixel IoU 0.970-0.992 / 0.992-0.994 / 0.979-0.988. Against rays that
    # ignore the alpha test (each quad's whole rectangle casting) the same images score IoU 0.53-0.57 and 1.6-2.8 %
    # wrong away from edges: the bounds tell a shadow cut at the cutoff from one that is not.
    assert core["iou"] > 0.98 and core["wrong_rate"] < 0.001, core
    assert every["iou"] > 0.95, every


def test_cascade_output_matches_cpu_select_cascade(renderers):
    r = renderers(W, H)
    s = caster_scene()
    cam = wc.Camera(position=(0, 1.5, 12), pitch=-0.12, aspect=W / H)
    cfg = wc.ShadowConfig(max_distance=30.0, blend_width=0.1)
    f = r.render(s, cam, [wc.DirectionalLight(direction=(0.3, -1, -0.2))], shadows=cfg,
                 outputs=("cascade", "depth"))
    sc = f.cascades[0]
    d = f.depth
    seen = np.isfinite(d)
    idx, _ = select_cascade(d, sc.splits, cfg.cascade_count, cfg.blend_width)
    expected = np.where(seen & (d < sc.max_distance), idx, -1)
    # Pixels within 0.1 % of a boundary may round either way in float32.
    bounds = np.concatenate([sc.splits, [sc.max_distance]])
    near_boundary = np.any(np.abs(d[..., None] - bounds) < 1e-3 * bounds, axis=-1)
    ok = ~near_boundary
    np.testing.assert_array_equal(f.cascade[ok], expected[ok])
    assert set(np.unique(f.cascade[seen])) >= {0, 1, 2, 3}, "this view spans all four cascades"
    assert np.all(f.cascade[~seen] == -1)


def test_distance_fade_scales_shadows_out_at_max_distance(renderers):
    r = renderers(W, H)
    s = wc.Scene()
    s.add(wc.plane((6.0, 80.0)), wc.Material(), translate(0, 0, -35))
    s.add(wc.box((8.0, 0.2, 80.0)), wc.Material(), translate(0, 3.0, -35))  # a roof shading the whole strip
    cam = wc.Camera(position=(0, 1.0, 2.0), pitch=-0.05, aspect=W / H, far=200.0)
    cfg = wc.ShadowConfig(max_distance=40.0, distance_fade_width=0.25, shadow_mode="hard")
    f = r.render(s, cam, [wc.DirectionalLight(direction=(0, -1, 0))], shadows=cfg, outputs=("visibility", "depth"))
    ground = np.isfinite(f.depth) & (f.depth > 1.0)
    ref = RayReference(s, cam, W, H)
    ground &= ref.hit_mask & (np.abs(ref.points.reshape(H, W, 3)[..., 1]) < 1e-3)
    d, v = f.depth[ground], f.visibility[0][ground]
    expected = 1.0 - distance_fade(d, 40.0, 0.25)  # umbra everywhere: visibility = 1 - fade
    np.testing.assert_allclose(v, expected, atol=0.02)  # float16 output (1e-3) plus smoothstep slope x depth
    assert np.all(v[d > 40.0] == 1.0) and np.all(v[d < 29.0] < 0.01)


@pytest.mark.parametrize("count", [1, 2, 3, 4])
def test_every_cascade_count_renders_correct_shadows(renderers, ref, count):
    r = renderers(W, H)
    d = wc.sun_direction(math.radians(120), math.radians(35))
    f = r.render(caster_scene(), view_camera(), [wc.DirectionalLight(direction=d)],
                 shadows=wc.ShadowConfig(cascade_count=count), outputs=("visibility", "cascade"))
    c = compare(f.visibility[0], ref.visibility(d))
    assert c["wrong_rate"] < 0.01 and c["iou"] > 0.95, (count, c)
    assert f.cascade.max() <= count - 1 and (count == 1 or f.cascade.max() >= 1)


@pytest.mark.parametrize("mode", ["pcf", "pcss"])
def test_two_lights_each_match_their_own_reference(renderers, ref, mode):
    # Two shadow-casting lights take the slot loop (forward.wgsl, SHADOW_SLOT_LOOP); PCSS's quad-shared blocker
    # search runs inside it, once per slot.
    r = renderers(W, H)
    d1 = wc.sun_direction(math.radians(60), math.radians(35))
    d2 = wc.sun_direction(math.radians(250), math.radians(25))
    a, b = wc.DirectionalLight(direction=d1), wc.DirectionalLight(direction=d2, color=(0.4, 0.5, 1.0))
    r.shadows = wc.ShadowConfig(shadow_mode=mode)
    # The same frame_index both times: PCSS turns its Poisson disks by it.
    f = r.render(caster_scene(), view_camera(), [a, b], outputs=("visibility",), frame_index=0)
    for plane, d in zip(f.visibility, (d1, d2), strict=True):
        c = compare(plane, ref.visibility(d))
        assert c["wrong_rate"] < 0.01 and c["iou"] > 0.95, c
    b.cast_shadows = False
    g = r.render(caster_scene(), view_camera(), [a, b], outputs=("visibility",), frame_index=0)
    assert np.all(g.visibility[1] == 1.0), "a light without shadows is fully visible"
    np.testing.assert_array_equal(g.visibility[0], f.visibility[0])
    assert g.cascades[1] is None


def test_up_to_four_lights_cast_shadows(renderers, ref):
    r = renderers(W, H)
    dirs = [wc.sun_direction(math.radians(az), math.radians(40)) for az in (0, 70, 140, 210, 280)]
    lights = [wc.DirectionalLight(direction=d, intensity=0.5) for d in dirs]
    # (the fifth was dropped in silence: an outside check)
    with pytest.warns(UserWarning, match=r"5 lights have cast_shadows=True; the first 4 get shadows, lights \[4\]"):
        f = r.render(caster_scene(), view_camera(), lights, outputs=("visibility",))
    for i in range(4):
        assert compare(f.visibility[i], ref.visibility(dirs[i]))["wrong_rate"] < 0.01
    assert np.all(f.visibility[4] == 1.0) and f.cascades[4] is None, "the fifth caster has no shadow slot"


@pytest.mark.parametrize("mode", ["hard", "pcf"])
def test_a_ground_under_a_sun_at_the_horizon_does_not_shadow_itself(renderers, mode):
    # Found by an outside check: with the sun 2e-4 to 1e-3 rad above the horizon the ground was drawn into the maps
    # (shadow.planes_casting_nothing kept planes within 1e-3 of the light's rays) and striped itself with acne over
    # ~40 % of its pixels; lighting calls a surface lit from N.L > 1e-4, so that is where a plane must stop casting.
    # Judged by ray casting; the tolerance, 1 % of pixels, is the suite's usual allowance for shadow-edge pixels
    # (these shadows run ~2 km, their edges cross the image).
    r = renderers(W, H)
    s, cam = caster_scene(), view_camera()
    ref = RayReference(s, cam, W, H)
    for elevation in (2e-4, 6e-4):
        sun = (1.0, -elevation, 0.0)
        f = r.render(s, cam, [wc.DirectionalLight(direction=sun)], outputs=("visibility",),
                     shadows=wc.ShadowConfig(shadow_mode=mode))
        c = compare(f.visibility[0], ref.visibility(sun))
        assert c["wrong_rate"] < 0.01 and c["false_shadow"] < 0.005, (elevation, c)


def test_a_depth_range_of_a_million_metres_does_not_shadow_the_ground(renderers):
    # Found by an outside check: one mesh (a cube with a 0.1 m triangle 1e6 m below it) keeps the ground in the maps
    # (something lies behind it) and stretches the cascades' depth range to ~1e6 m, where a float32 depth rounds to
    # ~0.1 m: the ground shadowed itself over 6.6 % of the image. The receiver is compared a few float32 ulps nearer
    # the light (shadow.wgsl STORED_ONE). Judged by ray casting, with the suite's 1 % allowance for edge pixels.
    cube = wc.box(1.0)
    far = np.array([[0, -1e6, 0], [0.1, -1e6, 0], [0, -1e6, 0.1]])
    mesh = wc.Mesh(np.vstack([cube.positions, far]), np.concatenate([cube.indices, [24, 26, 25]]))
    s = wc.Scene()
    s.add(wc.plane(20.0))
    s.add(mesh, None, translate(0, 0.5, 0))
    cam = wc.Camera(position=(0, 6, 8), aspect=W / H)
    cam.look_at((0, 0, 0))
    sun = (0.3, -1.0, 0.2)
    f = renderers(W, H).render(s, cam, [wc.DirectionalLight(direction=sun)], outputs=("visibility",))
    c = compare(f.visibility[0], RayReference(s, cam, W, H).visibility(sun))
    assert c["wrong_rate"] < 0.01 and c["false_shadow"] < 0.005, c


def test_shadow_map_layers_and_rebuild_only_on_change(renderers):
    r = renderers(W, H)
    s, cam = caster_scene(), view_camera()
    # A box under the ground keeps the ground in the maps (a plane with nothing behind it casts nothing and is
    # not drawn, shadow.planes_casting_nothing).
    s.add(wc.box(1.0), wc.Material(), translate(0, -2.0, 0))
    sun = wc.DirectionalLight(direction=(0.3, -1, 0.2))
    full = 1.5 * s.aabb.diagonal  # the default range before its cut to the view (cascade 0 then serves pixels)
    r.render(s, cam, [sun], shadows=wc.ShadowConfig(resolution=1024, max_distance=full))
    tex = r.shadow_pass.texture
    r.render(s, cam, [sun], shadows=wc.ShadowConfig(resolution=1024, pcf_radius=3, max_distance=full))
    assert r.shadow_pass.texture is tex, "changing a filter setting must not rebuild the shadow map"
    layer = r.shadow_map_layer(0)
    assert layer.shape == (1024, 1024) and 0.0 <= layer.min() and layer.max() <= 1.0
    assert (layer > 0).mean() > 0.5, "cascade 0 sees the ground plane everywhere"
    r.render(s, cam, [sun], shadows=wc.ShadowConfig(resolution=512))
    assert r.shadow_pass.texture is not tex and r.shadow_map_layer(3).shape == (512, 512)
    with pytest.raises(ValueError, match="layer"):
        r.shadow_map_layer(4)


def test_cascade_debug_view_tints_by_cascade(renderers):
    r = renderers(W, H)
    s = caster_scene()
    cam = wc.Camera(position=(0, 1.5, 12), pitch=-0.12, aspect=W / H)
    cfg = wc.ShadowConfig(max_distance=30.0)
    f = r.render(s, cam, [wc.DirectionalLight(direction=(0.3, -1, -0.2))], shadows=cfg,
                 outputs=("color", "cascade"), debug_view="cascades")
    c = f.color[..., :3].astype(int)
    red = (f.cascade == 0) & (c[..., 0] > c[..., 1] + 20)
    green = (f.cascade == 1) & (c[..., 1] > c[..., 0] + 20)
    assert red.sum() > 0.5 * (f.cascade == 0).sum() and green.sum() > 0.5 * (f.cascade == 1).sum()


def test_shadow_maps_are_reused_only_while_nothing_they_depend_on_changes(renderers):
    r = renderers(W, H)
    fresh = wc.Renderer(W, H)  # draws its maps anew for every state below
    s, cam = caster_scene(), view_camera()
    # The default range before its cut to the view: every layer serves pixels, so a fresh renderer draws all 4.
    cfg = wc.ShadowConfig(resolution=1024, max_distance=1.5 * s.aabb.diagonal)
    sun = wc.DirectionalLight(direction=(0.3, -1, 0.2))

    other_sun = wc.DirectionalLight(direction=(1.0, -0.2, 0.0))

    def both(expect_redraw: bool = True):
        f = r.render(s, cam, [sun], shadows=cfg, outputs=("visibility",))
        assert (f.timings["shadow_maps_drawn"] > 0) == expect_redraw, "maps redrawn exactly when they must be"
        fresh.render(s, cam, [other_sun], shadows=cfg, outputs=("visibility",))  # dirties fresh's maps
        g = fresh.render(s, cam, [sun], shadows=cfg, outputs=("visibility",))
        assert g.timings["shadow_maps_drawn"] == 4
        np.testing.assert_array_equal(f.visibility, g.visibility)
        return f.visibility

    first = both()
    np.testing.assert_array_equal(both(expect_redraw=False), first)  # same state: the kept maps are right
    sun.direction = (-0.4, -1, 0.1)  # each change below must redraw the maps
    moved_sun = both()
    s.set_transform(1, translate(1.0, 0.5, 0.0))  # move the box
    moved_box = both()
    cfg.slope_bias = 2.0
    both()
    cam.yaw += 0.05
    both()
    assert not np.array_equal(moved_sun, first) and not np.array_equal(moved_box, moved_sun)
    fresh.release()


def fence_scene(ground: float) -> tuple[wc.Scene, wc.Camera]:
    """Two rows of 2.5 cm slats 1 m tall, 1-4 m from a camera at eye height, on a square ground of side
    ``ground``: thin casters near the camera, whose shadow stripes are a few centimetres wide."""
    s = wc.Scene()
    s.add(wc.plane(ground), wc.Material())
    slat = wc.box((0.025, 1.0, 0.02))
    turn = np.array([[0, 0, 1, 0], [0, 1, 0, 0], [-1, 0, 0, 0], [0, 0, 0, 1.0]])
    for i in range(40):
        s.add(slat, wc.Material(), translate(-1.0, 0.5, -0.5 - 0.1 * i) @ turn)
        s.add(slat, wc.Material(), translate(-1.0 + 0.1 * i, 0.5, -3.0))
    return s, wc.Camera(position=(0.3, 1.7, 0.5), pitch=-0.45, yaw=-0.1)


@pytest.mark.parametrize("elevation", [9, 25])
def test_thin_casters_near_the_camera_keep_their_shadows_on_any_ground(renderers, elevation):
    """The default max_distance grows with the scene (1.5 x its diagonal), and with it the first slice: on a 400 m
    ground it reaches 54 m, and a map of that slice has texels of 4 cm against 2.5 cm slats. Clipped to the
    casters' light-space footprint (the ground casts nothing), each map covers only where a shadow can fall, so
    the fence keeps the same texels on a 60 m and a 400 m ground. Measured at 320 x 180 (the defaults, sun at 9 /
    25 degrees): IoU 0.982 / 0.986 and 0.46 / 0.24 % of pixels wrong on either ground; without the clip
    (clip_to_scene=False, the scene-wide box, over the full default range) 0.940 / 0.950 and 1.6 / 0.9 % on 60 m,
    0.65 / 0.56 and 10.2 / 8.7 % on 400 m. Bounds: 0.6 % wrong (the 1 % of the project's target, with room for
    rasterisation) and the two grounds within 0.005 of IoU of each other."""
    w, h = 320, 180
    r = renderers(w, h)
    d = wc.sun_direction(math.radians(60), math.radians(elevation))
    ious = []
    for ground in (60.0, 400.0):
        s, cam = fence_scene(ground)
        cam.aspect = w / h
        ref = RayReference(s, cam, w, h).visibility(d)
        f = r.render(s, cam, [wc.DirectionalLight(direction=d)], outputs=("visibility",))
        c = compare(f.visibility[0], ref)
        assert c["wrong_rate"] < 0.006, (ground, c)
        ious.append(c["iou"])
        whole = r.render(s, cam, [wc.DirectionalLight(direction=d)], outputs=("visibility",),
                         shadows=wc.ShadowConfig(clip_to_scene=False, max_distance=1.5 * s.aabb.diagonal))
        assert compare(whole.visibility[0], ref)["wrong_rate"] > 0.008, "the scene-wide box must lose the fence"
    assert abs(ious[0] - ious[1]) < 0.005, ious


@pytest.mark.parametrize("where", [(1e12, 0.0, 0.0), (0.0, 0.0, -1e9), (-3e10, 5.0, 2e10)])
def test_a_far_object_beside_the_scene_leaves_its_shadows(renderers, where):
    """A 10 cm box 1e9-1e12 m away (a stray object in a loaded file) stretched every cascade's depth range to it,
    and float32 depth then lost 40 % of the shadows (found by an outside robustness check). Each cascade's range
    now reaches only the casters and receivers in its light-space column (shadow.column_depths): the shadows match
    the render without the box (measured: 0.01 % of pixels flip at 1e12, by PCF's texel placement) and the depth
    ranges stay the scene's size."""
    r = renderers(W, H)
    cam = view_camera()
    sun = wc.DirectionalLight(direction=(-0.4, -1.0, -0.3))
    base = r.render(caster_scene(), cam, [sun], outputs=("visibility",))
    s = caster_scene()
    s.add(wc.box(0.1), wc.Material(), translate(*where))
    f = r.render(s, cam, [sun], outputs=("visibility",))
    flipped = np.abs(f.visibility[0] - base.visibility[0]) > 0.5
    assert flipped.mean() < 0.001 and (base.visibility[0] < 0.5).mean() > 0.005, flipped.mean()  # 0.8 % shadowed
    # With the shadow range given (the default grows with the scene's diagonal, which the box stretches), the same
    # slices: their depth ranges are the scene's, not a trillion metres.
    fixed = wc.ShadowConfig(max_distance=60.0)
    a = r.render(caster_scene(), cam, [sun], shadows=fixed, outputs=("visibility",)).cascades[0].depth_range
    b = r.render(s, cam, [sun], shadows=fixed, outputs=("visibility",)).cascades[0].depth_range
    assert np.all(b < 1.5 * a), (a, b)


def lattice_and_far_buildings() -> tuple[wc.Scene, wc.Camera]:
    """A lattice of 2 cm bars 1.5 m in front of the camera on a 300 m ground, and buildings 120 m away."""
    s = wc.Scene()
    g = wc.Material()
    s.add(wc.plane(300.0), g)
    for i in range(6):
        s.add(wc.box((0.02, 0.8, 0.02)), g, translate(-0.5 + 0.2 * i, 0.4, -1.5))
        s.add(wc.box((1.2, 0.02, 0.02)), g, translate(0.0, 0.1 + 0.13 * i, -1.5))
    s.add(wc.box((0.6, 0.6, 0.6)), g, translate(0.9, 0.3, -2.5))
    for i in range(8):
        s.add(wc.box((10.0, 25.0, 10.0)), g, translate(-60 + 16 * i, 12.5, -120))
    return s, wc.Camera(position=(0, 1.1, 0.3), pitch=-0.3, far=1000)


@pytest.mark.parametrize("elevation", [60, 20])
def test_near_casters_get_their_own_footprint_though_far_buildings_cast_too(renderers, elevation):
    """All casters together span the lattice and the buildings, so one footprint for every cascade would leave the
    first cascade as wide as its slice; each cascade is fitted to the casters that can shadow its own slice (the
    slice tests: a building 120 m away cannot reach the first slice under these suns). Measured at 320 x 180
    (suns at 60 / 20 degrees): wrong 0.03 / 0.03 %; one footprint of all casters for every cascade 2.1 / 0.7 %, no
    clip 2.2 / 0.8 %. Bound 0.3 %."""
    w, h = 320, 180
    r = renderers(w, h)
    s, cam = lattice_and_far_buildings()
    cam.aspect = w / h
    d = wc.sun_direction(math.radians(30 if elevation == 60 else 100), math.radians(elevation))
    ref = RayReference(s, cam, w, h).visibility(d)
    f = r.render(s, cam, [wc.DirectionalLight(direction=d)], outputs=("visibility",))
    assert compare(f.visibility[0], ref)["wrong_rate"] < 0.003


@pytest.mark.parametrize("elevation", [9, 25])
def test_a_ground_something_pierces_keeps_the_near_shadows(renderers, elevation):
    """A ground with nothing behind it casts nothing and is left out of the maps and their footprint; one thing
    reaching below it (a post sunk into the ground, a foundation) made it a caster, and its box, the whole ground,
    took every cascade's footprint to the scene's size: the fence near the camera lost its shadows (a railing on an
    800 m ground read IoU 0.13-0.67 in an outside accuracy check). The ground is still drawn, but in the footprint it
    stands for the boxes it can shadow (plan.caster_boxes). Judged against ray casting at 320 x 180 on the 400 m
    ground with a 1 m box half sunk 30 m away, sun at 9 / 25 degrees: measured 0.43 / 0.22 % of pixels wrong (0.44 /
    0.22 % without the box), 4.13 / 2.19 % with the ground's own box in the footprint. Bound: 0.6 %, as the fence
    test's."""
    w, h = 320, 180
    s, cam = fence_scene(400.0)
    s.add(wc.box(1.0), wc.Material(), translate(20.0, 0.0, -30.0))  # half below the ground
    cam.aspect = w / h
    d = wc.sun_direction(math.radians(60), math.radians(elevation))
    ref = RayReference(s, cam, w, h).visibility(d)
    f = renderers(w, h).render(s, cam, [wc.DirectionalLight(direction=d)], outputs=("visibility",))
    c = compare(f.visibility[0], ref)
    assert c["wrong_rate"] < 0.006, c


def test_the_ray_reference_judges_a_centimetre_scene_as_the_same_scene_in_metres():
    """The judge itself: its shadow rays started 1 mm off the surface, 8 % of a 12 mm ball's radius in a centimetre
    scene, and it then disagreed with the same scene in metres on 0.1-0.8 % of pixels (found by an outside check;
    2.0 % here). Its offset follows the scene's size now: the two must agree but for a few pixels (float32 ray
    casting on the two scales; measured 3 of 31,129). Bound: 0.1 %."""
    def scene(k: float) -> tuple[wc.Scene, wc.Camera]:
        s = wc.Scene()
        s.add(wc.plane(10.0 * k), wc.Material())
        s.add(wc.sphere(1.2 * k), wc.Material(), translate(0.0, 1.2 * k, 0.0))
        s.add(wc.box((0.05 * k, 2.0 * k, 0.05 * k)), wc.Material(), translate(1.5 * k, 1.0 * k, 0.5 * k))
        cam = wc.Camera(position=(0.0, 3.0 * k, 6.0 * k), aspect=16 / 9, near=0.01 * k)
        cam.look_at((0.0, 0.5 * k, 0.0))
        return s, cam

    d = wc.sun_direction(math.radians(40), math.radians(30))
    metres = RayReference(*scene(1.0), 320, 180).visibility(d)
    centimetres = RayReference(*scene(0.01), 320, 180).visibility(d)
    seen = ~np.isnan(metres) & ~np.isnan(centimetres)
    assert seen.mean() > 0.5
    assert (metres[seen] != centimetres[seen]).mean() < 0.001


def test_the_ray_judge_puts_a_grazing_shadow_edge_where_geometry_does():
    """The judge itself against closed form: a wall 0.2 m high and 0.1 m thick under a sun 3 degrees up ends its
    shadow on the ground at z = 0.05 + 0.2 / tan(3 deg) = 3.866 m. Seen at 2.6 mm a pixel, every ground pixel more
    than 3 mm from that line is judged as geometry says. (Shadow rays stepped 1 mm along the normal judged the
    ground 19 mm away, 1 mm / tan(3 deg): seven rows of pixels wrong.) And a face exactly edge-on to the sun is dark,
    as the visibility output defines it (N.L < 1e-4), whatever sign float noise gives its N.L."""
    w = h = 200
    s = wc.Scene()
    s.add(wc.plane(40.0), wc.Material())
    s.add(wc.box((10.0, 0.2, 0.1)), wc.Material(), translate(0.0, 0.1, 0.0))
    edge = 0.05 + 0.2 / math.tan(math.radians(3.0))
    cam = wc.Camera(position=(0.0, 3.0, edge + 0.01), pitch=-math.pi / 2 + 1e-3, fov=math.radians(10.0), aspect=1.0)
    ref = RayReference(s, cam, w, h)
    p = ref.points.reshape(h, w, 3)
    ground = ref.hit_mask & (np.abs(p[..., 1]) < 1e-6)
    v = ref.visibility(wc.sun_direction(0.0, math.radians(3.0)))  # the sun toward -z: its light travels +z
    away = ground & (np.abs(p[..., 2] - edge) > 3e-3)
    assert away.sum() > 0.9 * w * h and (ground & (p[..., 2] < edge)).sum() > 1000
    np.testing.assert_array_equal(v[away], np.where(p[..., 2][away] > edge, 1.0, 0.0))

    side = wc.Camera(position=(0.0, 0.1, -3.0), aspect=1.0, fov=math.radians(20.0))
    side.look_at((0.0, 0.1, 0.0))  # the wall's -z face
    ref = RayReference(s, side, 64, 64)
    face = ref.hit_mask & (np.abs(ref.points.reshape(64, 64, 3)[..., 2] + 0.05) < 1e-6)
    d = wc.sun_direction(math.radians(90.0), math.radians(25.0))  # along x: N.L of the z faces is float noise,
    assert face.sum() > 100 and 0.0 < d[2] < 1e-15  # here +5.5e-17 for this face (`N.L > 0` called it lit)
    assert np.all(ref.visibility(d)[face] == 0.0)
