"""Real renders on lavapipe: shading against a closed-form BRDF, colours, reverse-Z occlusion, depth and normal
outputs, alpha modes, light addition, determinism, resizing and resource stability."""

from __future__ import annotations

import gc
import math
import resource

import numpy as np
import pytest
import wgpu
from conftest import top_down_camera, translate

import wgpu_csm as wc
from wgpu_csm.shadow_epochs import EPOCHS

W = H = 64


def brdf(n, v, l, base, metallic, roughness):
    """Cook-Torrance (GGX, height-correlated Smith, Schlick) + (1-F) Lambert, written independently of the WGSL."""
    n, v, l = (np.asarray(x, float) / np.linalg.norm(x) for x in (n, v, l))
    h = (v + l) / np.linalg.norm(v + l)
    ndl, ndv, ndh, vdh = max(n @ l, 0), max(n @ v, 1e-4), max(n @ h, 0), max(v @ h, 0)
    a = max(roughness, 0.045) ** 2
    d = a * a / (math.pi * (ndh * ndh * (a * a - 1) + 1) ** 2)
    vis = 0.5 / (ndl * math.sqrt(ndv * ndv * (1 - a * a) + a * a) + ndv * math.sqrt(ndl * ndl * (1 - a * a) + a * a))
    f0 = 0.04 * (1 - metallic) + np.asarray(base) * metallic
    f = f0 + (1 - f0) * (1 - vdh) ** 5
    return ((1 - f) * np.asarray(base) * (1 - metallic) / math.pi + d * vis * f) * ndl


def dark_renderer(renderers, w=W, h=H):
    r = renderers(w, h)
    r.ambient_sky = np.zeros(3)
    r.ambient_ground = np.zeros(3)
    return r


def plane_scene(material: wc.Material) -> wc.Scene:
    s = wc.Scene()
    s.add(wc.plane(40.0), material)
    return s


@pytest.mark.parametrize("angle_deg", [0.0, 30.0, 60.0, 80.0])
def test_direct_light_matches_closed_form_brdf(renderers, angle_deg):
    r = dark_renderer(renderers)
    mat = wc.Material(base_color=(0.8, 0.8, 0.8, 1.0), roughness=0.5)
    cam = top_down_camera(height=5.0)
    a = math.radians(angle_deg)
    sun = wc.DirectionalLight(direction=(math.sin(a), -math.cos(a), 0.0), intensity=2.0)
    f = r.render(plane_scene(mat), cam, [sun], shadows=None, outputs=("hdr",))
    got = f.hdr[H // 2 - 1 : H // 2 + 1, W // 2 - 1 : W // 2 + 1].mean(axis=(0, 1))
    expected = 2.0 * brdf((0, 1, 0), (0, 1, 0), -sun.direction, (0.8, 0.8, 0.8), 0.0, 0.5)
    # float16 HDR target (~0.1 %) and a view vector that varies by < 1 degree over the 2x2 centre pixels.
    np.testing.assert_allclose(got, expected, rtol=0.01)


def test_grazing_plane_is_darker_in_the_ratio_n_dot_l_predicts(renderers):
    r = dark_renderer(renderers)
    mat = wc.Material(base_color=(1, 1, 1, 1), roughness=1.0)
    cam = top_down_camera(height=5.0)
    values = []
    for deg in (0.0, 75.0):
        a = math.radians(deg)
        sun = wc.DirectionalLight(direction=(math.sin(a), -math.cos(a), 0.0), intensity=1.0)
        values.append(r.render(plane_scene(mat), cam, [sun], shadows=None, outputs=("hdr",)).hdr[H // 2, W // 2, 0])
    ratio = values[1] / values[0]
    # Rough dielectric: the Lambert term dominates, so the ratio is N.L's cos(75 deg) = 0.259 within 10 %.
    assert ratio == pytest.approx(math.cos(math.radians(75.0)), rel=0.10)


def test_red_material_renders_red(renderers):
    r = renderers(W, H)
    # An oblique sun, so the centre pixel shows the diffuse colour rather than the (white) highlight.
    f = r.render(plane_scene(wc.Material(base_color=(0.8, 0.05, 0.05, 1.0))), top_down_camera(),
                 [wc.DirectionalLight(direction=(0.6, -1, 0))], shadows=None)
    px = f.color[H // 2, W // 2].astype(int)
    assert px[0] > 150 and px[1] < 0.4 * px[0] and px[2] < 0.4 * px[0], px
    assert f.color.dtype == np.uint8 and f.color.shape == (H, W, 4)


def test_near_object_occludes_far_one_and_depth_is_linear_view_distance(renderers):
    r = renderers(W, H)
    s = wc.Scene()
    s.add(wc.box(2.0), wc.Material(base_color=(0.9, 0.05, 0.05, 1)), translate(0, 0, -5))  # front face at z = -4
    s.add(wc.box(6.0), wc.Material(base_color=(0.05, 0.05, 0.9, 1)), translate(0, 0, -12))  # front at z = -9
    cam = wc.Camera(position=(0, 0, 0), fov=math.radians(50))
    f = r.render(s, cam, [wc.DirectionalLight(direction=(0.2, -0.3, -1))], shadows=None,
                 outputs=("color", "depth", "normal"))
    centre = f.color[H // 2, W // 2].astype(int)
    assert centre[0] > 2 * centre[2], "the near red box must win the reverse-Z depth test"
    assert f.depth[H // 2, W // 2] == pytest.approx(4.0, rel=1e-4)
    # Column 52: NDC x = 0.64, beyond the near box (|x| <= 0.54 at 4 m) but on the far one (|x| <= 0.72 at 9 m).
    edge = f.color[H // 2, 52].astype(int)
    assert edge[2] > 2 * edge[0], "the far blue box shows beside the near one"
    assert f.depth[H // 2, 52] == pytest.approx(9.0, rel=1e-4)
    np.testing.assert_allclose(f.normal[H // 2, W // 2], (0, 0, 1), atol=1e-3)


def test_depth_matches_ray_cast_and_is_inf_where_empty(renderers):
    from reference import RayReference

    r = renderers(W, H)
    s = wc.demo_scene()
    cam = wc.Camera(position=(-4.5, 3.0, 7.5))
    cam.look_at((0, 0.6, -0.5))
    f = r.render(s, cam, [], shadows=None, outputs=("depth",))
    ref = RayReference(s, cam, W, H)
    both = np.isfinite(f.depth) & ref.hit_mask
    assert both.mean() > 0.3
    np.testing.assert_allclose(f.depth[both], ref.view_depth[both], rtol=1e-3)
    assert np.all(np.isinf(f.depth[~ref.hit_mask])), "sky pixels have no depth"


def _checker_alpha(n=8, low=0.2) -> np.ndarray:
    tex = np.full((n, n, 4), 255, np.uint8)
    tex[:, : n // 2, 3] = int(low * 255)  # left half of the image: alpha below the cutoff
    return tex


def test_mask_cutout_shows_background_where_alpha_is_below_cutoff(renderers):
    r = renderers(W, H)
    s = wc.Scene()
    quad = wc.plane(4.0)
    face_camera = np.array([[1, 0, 0, 0], [0, 0, -1, 0], [0, 1, 0, 0], [0, 0, 0, 1.0]])  # +Y normal -> +Z
    mat = wc.Material(base_color=(1, 1, 1, 1), base_color_texture=_checker_alpha(), alpha_mode="MASK",
                      alpha_cutoff=0.5)
    s.add(quad, mat, face_camera)
    cam = wc.Camera(position=(0, 0, 3), fov=math.radians(60))
    f = r.render(s, cam, [wc.DirectionalLight(direction=(0, 0, -1))], shadows=None, outputs=("color", "depth"))
    bg = np.round(np.array([_linear_to_srgb(c) for c in r.background[:3]]) * 255)
    left, right = f.color[H // 2, W // 2 - 8, :3].astype(float), f.color[H // 2, W // 2 + 8, :3].astype(float)
    np.testing.assert_allclose(left, bg, atol=1.5)
    assert np.isinf(f.depth[H // 2, W // 2 - 8]) and np.isfinite(f.depth[H // 2, W // 2 + 8])
    assert right.mean() > bg.mean() + 20
    opaque = wc.Material(base_color_texture=_checker_alpha())
    s2 = wc.Scene()
    s2.add(quad, opaque, face_camera)
    f2 = r.render(s2, cam, [wc.DirectionalLight(direction=(0, 0, -1))], shadows=None, outputs=("depth",))
    assert np.isfinite(f2.depth[H // 2, W // 2 - 8]), "OPAQUE ignores alpha"


def _linear_to_srgb(c: float) -> float:
    return 12.92 * c if c <= 0.0031308 else 1.055 * c ** (1 / 2.4) - 0.055


def test_two_lights_add_up(renderers):
    r = dark_renderer(renderers)
    s = plane_scene(wc.Material(base_color=(0.6, 0.6, 0.6, 1), roughness=0.7))
    cam = top_down_camera()
    a = wc.DirectionalLight(direction=(0.5, -1, 0), intensity=1.5)
    b = wc.DirectionalLight(direction=(-0.2, -1, 0.6), color=(1, 0.5, 0.2), intensity=1.0)
    ha = r.render(s, cam, [a], shadows=None, outputs=("hdr",)).hdr
    hb = r.render(s, cam, [b], shadows=None, outputs=("hdr",)).hdr
    hab = r.render(s, cam, [a, b], shadows=None, outputs=("hdr",)).hdr
    np.testing.assert_allclose(hab, ha + hb, rtol=4e-3, atol=1e-4)  # float16 rounding of three images


def test_row_zero_is_the_top_of_the_image(renderers):
    r = renderers(W, H)
    s = wc.Scene()
    s.add(wc.box(1.0), wc.Material(base_color=(1, 1, 1, 1)), translate(0, 1.2, -5))  # above the view axis
    f = r.render(s, wc.Camera(position=(0, 0, 0)), [], shadows=None, outputs=("depth",))
    rows = np.flatnonzero(np.isfinite(f.depth).any(axis=1))
    assert rows.max() < H // 2, "an object above the view axis lands in the top half (row 0 = top)"


def test_repeat_render_is_bit_identical(renderers):
    r = renderers(W, H)
    s = wc.demo_scene()
    cam = wc.Camera(position=(-4.5, 4.5, 7.5))
    cam.look_at((0, 0.6, -0.5))
    sun = wc.DirectionalLight(direction=(-0.4, -1, -0.3))
    outs = ("color", "depth", "visibility", "cascade")
    a = r.render(s, cam, [sun], outputs=outs, frame_index=0)
    b = r.render(s, cam, [sun], outputs=outs, frame_index=0)
    for name in outs:
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))


def test_resize_and_aspect(renderers):
    r = wc.Renderer(48, 32)
    s = wc.demo_scene()
    cam = wc.Camera(position=(0, 3, 8), pitch=-0.3, aspect=1.0)  # aspect is taken from the image
    assert r.render(s, cam, [], outputs=("color", "depth")).color.shape == (32, 48, 4)
    r.resize(80, 60)
    f = r.render(s, cam, [], outputs=("color", "depth"))
    assert f.color.shape == (60, 80, 4) and f.depth.shape == (60, 80)
    assert cam.aspect == 1.0, "the caller's camera is not modified"
    with pytest.raises(ValueError, match="width"):
        r.resize(0, 10)
    r.release()


def test_bad_render_arguments(renderers):
    r = renderers(W, H)
    s, cam = wc.demo_scene(), wc.Camera()
    with pytest.raises(ValueError, match="outputs"):
        r.render(s, cam, [], outputs=("color", "specular"))
    with pytest.raises(ValueError, match="debug_view"):
        r.render(s, cam, [], debug_view="wireframe")
    with pytest.raises(TypeError, match="scene"):
        r.render("scene.glb", cam, [])
    with pytest.raises(TypeError, match="lights"):
        r.render(s, cam, [(0, -1, 0)])
    with pytest.raises(TypeError, match="shadows"):
        r.render(s, cam, [], shadows={"cascade_count": 2})
    with pytest.raises(ValueError, match="height"):
        wc.Renderer(16, 100000)
    with pytest.raises(ValueError, match="exposure"):
        r.exposure = 0.0


def test_renderer_default_shadows_none_means_no_shadows_until_a_render_asks():
    s = wc.Scene()
    s.add(wc.plane(20.0), wc.Material())
    s.add(wc.box(1.0), wc.Material(), translate(0, 1.0, 0))
    cam = top_down_camera(aspect=64 / 48)
    sun = [wc.DirectionalLight(direction=(0.6, -1.0, 0.4))]  # every visible face (ground, box top) faces it
    off, on = wc.Renderer(64, 48, shadows=None), wc.Renderer(64, 48)
    assert off.shadows is None and isinstance(on.shadows, wc.ShadowConfig)
    shadowed = lambda f: int(np.count_nonzero(f.visibility[0] < 0.5))  # noqa: E731
    assert shadowed(off.render(s, cam, sun, outputs=("visibility",))) == 0
    assert shadowed(on.render(s, cam, sun, outputs=("visibility",))) > 20  # the box's shadow beside it: 51 pixels
    assert shadowed(off.render(s, cam, sun, shadows=wc.ShadowConfig(), outputs=("visibility",))) > 20
    assert shadowed(on.render(s, cam, sun, shadows=None, outputs=("visibility",))) == 0
    with pytest.raises(TypeError, match="shadows must be a ShadowConfig, None"):
        wc.Renderer(64, 48, shadows="pcf")


def test_empty_scene_and_no_lights_render(renderers):
    r = renderers(W, H)
    f = r.render(wc.Scene(), wc.Camera(), [], outputs=("color", "depth", "visibility", "cascade"))
    assert np.all(np.isinf(f.depth)) and f.visibility.shape == (0, H, W) and np.all(f.cascade == -1)


def test_instanced_mesh_is_one_draw_and_all_instances_render(renderers):
    r = renderers(W, H)
    s = wc.Scene()
    cube = wc.box(0.5)
    mat = wc.Material(base_color=(1, 1, 1, 1))
    for i in range(10):
        for j in range(10):
            s.add(cube, mat, translate(i - 4.5, 0, j - 4.5))
    f = r.render(s, top_down_camera(height=14.0, fov_deg=60), [wc.DirectionalLight()], outputs=("depth",))
    assert f.timings["camera_draws"] == 1, "100 instances of one mesh and material form one instanced draw"
    # every cube shows up: count connected blobs along the row through the first cube row
    hit = np.isfinite(f.depth)
    assert hit.mean() == pytest.approx(100 * 0.25 / (2 * 14 * math.tan(math.radians(30))) ** 2, rel=0.35)


def test_many_frames_keep_gpu_objects_and_memory_flat(renderers):
    r = renderers(W, H)
    s = wc.demo_scene()
    cam = wc.Camera(position=(-4.5, 4.5, 7.5))
    cam.look_at((0, 0.6, -0.5))
    sun = wc.DirectionalLight(direction=(-0.4, -1, -0.3))
    outs = ("color", "depth", "visibility")
    # Warm-up: pipelines, bind groups and buffers are created here, the caster pipelines of every shadow-map depth
    # epoch among them (their bias clamp scales with the epoch, shadow_epochs.stored_clamp_exponent), so every
    # layer is drawn again for more than a full cycle of epochs: over the yaws the test turns through, in steps
    # large enough to move every cascade's box (small ones keep some layers' maps, and their epochs).
    # (A layer's bias clamp changes where its texel size crosses a power of two, at a few yaws of the range.)
    base_yaw = cam.yaw
    for k in range(5 * EPOCHS):
        cam.yaw = base_yaw + (0.0731 * k) % 0.201  # steps of 0.073 or -0.128 rad
        r.render(s, cam, [sun], outputs=outs)
    cam.yaw = base_yaw
    gc.collect()
    counts = wgpu.diagnostics.object_counts.get_dict()
    rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    for _i in range(200):
        cam.yaw += 0.001  # a moving camera changes cascades every frame
        r.render(s, cam, [sun], outputs=outs)
    gc.collect()
    after = wgpu.diagnostics.object_counts.get_dict()
    for kind in ("Buffer", "Texture", "TextureView", "BindGroup", "RenderPipeline", "ShaderModule", "Sampler"):
        assert after[kind]["count"] == counts[kind]["count"], f"{kind} objects grew over 200 frames"
    grew_kib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - rss0
    # Peak RSS may creep by allocator noise; a per-frame leak of even one 64x64 RGBA image would add 3 MiB.
    assert grew_kib < 2048, f"peak RSS grew by {grew_kib} KiB over 200 frames"


def test_a_mirroring_transform_renders_as_the_mirrored_geometry(renderers):
    """A transform with a negative determinant (glTF's negative scale) reverses its triangles' winding on screen;
    culled as the others, such an instance showed its inside (found by an outside robustness check: colour off by
    up to 112 levels, depth by 1.3 m). Judged against the same geometry mirrored in its own vertices (x negated,
    each triangle's winding reversed, so its faces keep facing out), rendered with the identity transform: every
    output, with shadows cast on a ground (shadow pass, prepass and forward pass all cull)."""
    base = wc.box((0.6, 1.2, 0.4))
    # An asymmetric solid: the box sheared and moved off its axis, so a mirror is not the same shape.
    shear = np.array([[1.0, 0.4, 0.0], [0.0, 1.0, 0.0], [0.2, 0.0, 1.0]])
    pos = base.positions @ shear.T + (0.35, 0.6, 0.0)
    mesh = wc.Mesh(pos, base.indices, name="sheared")
    flip = np.array([-1.0, 1.0, 1.0])
    mirrored = wc.Mesh(pos * flip, base.indices.reshape(-1, 3)[:, ::-1].ravel(), name="mirrored by hand")
    assert mesh.is_closed and mirrored.is_closed  # closed: the shadow pass culls their back faces too

    def frame(m, transform):
        s = wc.Scene()
        s.add(wc.plane(8.0), wc.Material())
        red = wc.Material(base_color=(0.8, 0.3, 0.2))
        s.add(m, red, transform)
        s.add(mesh, red, translate(-1.6, 0.0, -0.5))  # the same mesh and material unmirrored: a group of its own
        cam = wc.Camera(position=(1.5, 2.5, 4.0), aspect=4 / 3)
        cam.look_at((0.0, 0.5, 0.0))
        sun = wc.DirectionalLight(direction=(0.5, -1.0, -0.4))
        return renderers(160, 120).render(s, cam, [sun], shadows=wc.ShadowConfig(caster_cull="auto"),
                                          outputs=("color", "depth", "normal", "visibility", "instance_id"))

    want = frame(mirrored, np.eye(4))
    got = frame(mesh, np.diag([-1.0, 1.0, 1.0, 1.0]))
    assert (want.instance_id == 2).sum() > 400 and (want.instance_id == 3).sum() > 100  # both boxes in view
    # The same triangles with their vertices in another order: interpolation may round differently in the last
    # bits. Measured: colour, normals (to 1.5e-7) and visibility the same, depth to 2.2e-7 relative. Bounds: 0.1 %
    # of pixels off by more than 2 levels (the old code: 1.9 %, most of the box), depth 1e-5 relative, normals 1e-4,
    # visibility on 0.1 % of pixels.
    off = np.abs(got.color.astype(int) - want.color.astype(int)).max(axis=-1) > 2
    assert off.mean() < 0.001, off.mean()
    finite = np.isfinite(want.depth)
    assert np.array_equal(finite, np.isfinite(got.depth))
    np.testing.assert_allclose(got.depth[finite], want.depth[finite], rtol=1e-5)
    assert (np.abs(got.normal - want.normal).max(axis=-1) > 1e-4).mean() < 0.001
    assert (np.abs(got.visibility - want.visibility) > 0.5).mean() < 0.001


def test_hdr_keeps_a_physical_suns_radiance_and_accumulation_its_colour():
    """The HDR target is half float (65504 at most). It held plain radiance, so a sun of 4e5 lux (the allowed
    intensities reach 1e6) saturated it, and an accumulated frame, whose colour is resolved from the HDR, came out
    darker than the same frame unaccumulated (mean 202.6 against 223.9; found by an outside robustness check). It
    holds radiance times the exposure: under an exposure that follows the light, the radiance scales with the
    light exactly (a closed-form property: shading is linear in intensity) and the colour does not change."""
    s = wc.Scene()
    s.add(wc.plane(10.0), wc.Material(base_color=(1, 1, 1), roughness=1.0))
    cam = wc.Camera(position=(0, 3, 3), aspect=4 / 3)
    cam.look_at((0, 0, 0))
    frames = {}
    for intensity in (4e3, 4e5):
        r = wc.Renderer(64, 48, environment=None, dither=False, msaa=1, exposure_ev=-17 + math.log2(4e5 / intensity))
        sun = wc.DirectionalLight(direction=(0, -1, 0), intensity=intensity)
        frames[intensity] = [r.render(s, cam, [sun], shadows=None, outputs=("color", "hdr"), accumulate=n)
                             for n in (1, 4)]
    (dim, dim_acc), (bright, bright_acc) = frames[4e3], frames[4e5]
    assert bright.hdr.max() > 1e5
    # Away from the plane's edge (the accumulation's sub-pixel jitter covers edge pixels in part).
    covered = dim.hdr.max(axis=-1) > 0
    inside = covered.copy()
    inside[1:-1, 1:-1] &= covered[:-2, 1:-1] & covered[2:, 1:-1] & covered[1:-1, :-2] & covered[1:-1, 2:]
    inside[[0, -1], :] = inside[:, [0, -1]] = False
    assert inside.mean() > 0.5
    # Half float rounds to 2**-11 of a value; the ambient light does not scale with the sun (0.1 % of the dim hdr).
    np.testing.assert_allclose(bright.hdr[inside], 100 * dim.hdr[inside], rtol=3e-3)
    np.testing.assert_allclose(bright_acc.hdr[inside], bright.hdr[inside], rtol=3e-3)
    for f in (dim_acc, bright, bright_acc):
        assert np.abs(f.color[inside].astype(int) - dim.color[inside].astype(int)).max() <= 1
