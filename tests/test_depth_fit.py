"""ShadowConfig(fit="depth"): cascades fitted on the GPU to what the camera sees (docs/design.md, "Depth fit"), the
shadow statistics and the texel_density output.

Judged by what must be true: the reduction equals the prepass read back (bit for bit), every visible sample lies in
its fitted cascade, shadows agree with ray casting, an empty view keeps the tight fit, a 1 cm camera move moves the
texel grid by whole texels and flips no more pixels than the geometry does.
"""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
import wgpu
from conftest import translate
from reference import RayReference, compare
from scipy.spatial import ConvexHull
from test_layouts import MATS, SCALARS, VECS, assert_light_space_form

import wgpu_csm as wc
from wgpu_csm import shadow_fit
from wgpu_csm.gpu.shaders import shader_dir
from wgpu_csm.shadow import light_basis, select_cascade

W, H = 160, 120


def scene_and_camera():
    """Casters on a ground plane seen from 9 m: nothing in view nearer than ~5 m, max_distance 40 m."""
    s = wc.Scene()
    grey = wc.Material(base_color=(0.5, 0.5, 0.5, 1.0), roughness=0.9)
    s.add(wc.plane(60.0), grey)
    s.add(wc.box(1.0), grey, translate(0, 0.5, 0))
    s.add(wc.box((0.1, 3.0, 0.1)), grey, translate(2.0, 1.5, -1.0))
    s.add(wc.sphere(0.6), grey, translate(-2.0, 0.6, 1.0))
    s.add(wc.box((0.04, 1.2, 0.04)), grey, translate(-0.8, 0.6, 2.0))
    cam = wc.Camera(position=(0, 4.0, 8.0), aspect=W / H)
    cam.look_at((0, 0.5, 0))
    return s, cam


CFG = wc.ShadowConfig(fit="depth", max_distance=40.0)


def sun(azimuth=120.0, elevation=35.0):
    return wc.DirectionalLight(direction=wc.sun_direction(math.radians(azimuth), math.radians(elevation)))


def read_prepass(r) -> np.ndarray:
    """The depth prepass as (H, W) float32 reverse-Z depth."""
    data = r.device.queue.read_texture(
        {"texture": r.targets.prepass_depth, "aspect": wgpu.TextureAspect.depth_only},
        {"bytes_per_row": r.width * 4, "rows_per_image": r.height}, (r.width, r.height, 1))
    return np.frombuffer(data, np.float32).reshape(r.height, r.width).copy()


# ---- layouts ---------------------------------------------------------------------------------------------------


def _wgsl_struct_layouts(path) -> dict[str, tuple[dict[str, int], int]]:
    """Field offsets and size of every struct in a WGSL file (storage rules; FitParams is a uniform)."""
    text = path.read_text()
    structs = {name: body for name, body in re.findall(r"struct\s+(\w+)\s*\{(.*?)\}", text, re.S)}
    known: dict[str, tuple[int, int]] = {}

    def size_align(t: str) -> tuple[int, int]:
        t = re.sub(r"atomic<(\w+)>", r"\1", t)
        if t in SCALARS:
            return SCALARS[t]
        if t in VECS:
            return VECS[t][:2]
        if t in MATS:
            return MATS[t][:2]
        if t in known:
            return known[t]
        m = re.fullmatch(r"array<(.+),\s*(\d+)>", t)
        if m:
            size, align = size_align(m.group(1))
            return -(-size // align) * align * int(m.group(2)), align
        raise AssertionError(f"unhandled WGSL type {t}")

    out = {}
    for name, body in structs.items():
        offset, align_max, offsets = 0, 1, {}
        for line in body.splitlines():
            line = line.split("//")[0].strip()
            if not line:
                continue
            fname, ftype = (p.strip() for p in line.rstrip(",").split(":", 1))
            size, align = size_align(ftype)
            offset = -(-offset // align) * align
            offsets[fname] = offset
            offset += size
            align_max = max(align_max, align)
        total = -(-offset // align_max) * align_max
        known[name] = (total, align_max)
        out[name] = (offsets, total)
    return out


@pytest.mark.parametrize(("name", "dtype"), [("FitSlot", shadow_fit.FIT_SLOT), ("FitParams", shadow_fit.FIT_PARAMS),
                                             ("FitResult", shadow_fit.FIT_RESULT)])
def test_fit_dtypes_match_the_wgsl_structs(name, dtype):
    offsets, size = _wgsl_struct_layouts(shader_dir() / "depth_fit.wgsl")[name]
    assert dtype.itemsize == size, (name, dtype.itemsize, size)
    assert list(offsets) == list(dtype.names), name
    for field, off in offsets.items():
        assert dtype.fields[field][1] == off, (name, field, dtype.fields[field][1], off)


def test_caster_extents_hold_every_corner_exactly():
    """The casters' extent along the 8 fit directions is that of their boxes' corners (to float32, rounded
    outward), relative to the render origin; no caster: lo > hi."""
    rng = np.random.default_rng(7)
    lo = rng.normal(0, 50, (40, 3)) + [1e4, 0.0, 1e4]  # far from the world origin, near the render origin
    hi = lo + rng.uniform(0, 3, (40, 3))
    origin = np.array([1e4, 0.0, 1e4])
    rot = np.stack(light_basis(wc.sun_direction(1.0, 0.4)))
    got_lo, got_hi = shadow_fit.caster_extents(lo, hi, rot, origin)
    corners = np.array([[(lo[i], hi[i])[(k >> a) & 1][a] for a in range(3)] for i in range(40) for k in range(8)])
    along = ((corners - origin) @ rot[:2].T) @ shadow_fit.DIRECTIONS_2D.T
    assert got_lo.dtype == np.float32 and np.all(got_lo <= along.min(axis=0)) and np.all(got_hi >= along.max(axis=0))
    np.testing.assert_allclose(got_lo, along.min(axis=0), rtol=0, atol=1e-4)  # float32 of ~100 m: ~4e-6 m
    np.testing.assert_allclose(got_hi, along.max(axis=0), rtol=0, atol=1e-4)
    none_lo, none_hi = shadow_fit.caster_extents(np.zeros((0, 3)), np.zeros((0, 3)), rot, origin)
    assert np.all(none_lo > none_hi)


# ---- the reduction ---------------------------------------------------------------------------------------------


def test_reduction_is_the_exact_min_and_max_of_the_prepass(renderers):
    r = renderers(W + 1, H + 1)  # odd sizes: the 2 x 2 gathers reach past the image edge
    scene, cam = scene_and_camera()
    cfg = CFG.replace(max_distance=12.0)  # part of the ground lies beyond the shadow range
    f = r.render(scene, cam, [sun()], shadows=cfg, outputs=("depth",))
    raw = read_prepass(r)
    result = r.depth_fit_pass.read_result()
    p = cam.projection
    raw_far = np.float32(p[2, 3] / 12.0 - p[2, 2])
    seen = (raw > 0) & (raw >= raw_far)
    assert 0 < seen.sum() < (raw > 0).sum(), "the view must cross the end of the shadow range"
    assert result["depth"][0] == raw[seen].max().view(np.uint32), "nearest sample"
    assert np.uint32(~result["depth"][1]) == raw[seen].min().view(np.uint32), "farthest sample"
    assert result["depth"][2] == seen.sum()
    # Per 8 x 8 tile too.
    tiles = np.frombuffer(r.device.queue.read_buffer(r.depth_fit_pass.tiles_buffer), np.float32)
    ty, tx = -(-raw.shape[0] // 8), -(-raw.shape[1] // 8)
    tiles = tiles[: tx * ty * 2].reshape(ty, tx, 2)
    pad = np.zeros((ty * 8, tx * 8), np.float32)
    pad[: raw.shape[0], : raw.shape[1]] = np.where(seen, raw, 0)
    blocks = pad.reshape(ty, 8, tx, 8).transpose(0, 2, 1, 3).reshape(ty, tx, 64)
    np.testing.assert_array_equal(tiles[..., 0], blocks.max(axis=-1))
    lo = np.where(blocks > 0, blocks, 2.0).min(axis=-1)
    np.testing.assert_array_equal(tiles[..., 1], lo.astype(np.float32))
    # The depth output (the forward pass's own interpolated depth) agrees, and the fitted range holds it within one
    # quantisation step (2^(1/8)) outward.
    d = f.depth[seen & np.isfinite(f.depth)]
    near, far = float(cam.linearize_depth(raw[seen].max())), float(cam.linearize_depth(raw[seen].min()))
    assert abs(d.min() - near) < 1e-4 * near and abs(d.max() - far) < 1e-4 * far
    dmin, dmax = result["range"][:2]
    step = 2 ** (1 / 8) * (1 + 1e-5)
    assert dmin <= near and near / dmin < step and dmax >= far * (1 - 1e-6) and min(dmax, 12.0) / far < step


def under_casters(points, scene, light_dir, casters) -> np.ndarray:
    """True for the points whose ray toward the light crosses the box of one of the ``casters`` (instance ids),
    ignoring which side of it they are: in light space (x, y across the rays), within the convex outline of the
    box's 8 corners. Only those points can those casters shadow."""
    right, up, _ = light_basis(light_dir)
    axes = np.stack([right, up])
    lo, hi = scene.instance_aabbs()
    p = np.c_[points @ axes.T, np.ones(len(points))]
    out = np.zeros(len(points), bool)
    for i in casters:
        corners = np.array([[(lo[i], hi[i])[(k >> a) & 1][a] for a in range(3)] for k in range(8)]) @ axes.T
        out |= np.all(p @ ConvexHull(corners).equations.T <= 1e-9, axis=1)
    return out


def test_every_visible_sample_a_caster_can_shadow_lies_inside_its_fitted_cascade(renderers):
    """Every visible sample under a caster (in its light-space extent: the ground plane casts nothing here, the
    other instances are the casters) projects inside its cascade's map, a filter's reach from the edge; a sample
    outside its map reads lit, so the ray-cast reference must find it lit."""
    r = renderers(W, H)
    scene, cam = scene_and_camera()
    ref = RayReference(scene, cam, W, H)
    light = sun()
    vis_ref = ref.visibility(light.direction)[ref.hit_mask]
    pts = ref.points.reshape(-1, 3)[ref.hit]
    shadowable = under_casters(pts, scene, light.direction, range(1, scene.instance_count))
    assert 0.05 < shadowable.mean() < 0.95
    for mode in ("pcf", "pcss"):
        cfg = CFG.replace(shadow_mode=mode, pcf_radius=2)
        f = r.render(scene, cam, [light], shadows=cfg, outputs=("cascade",))
        sc = f.cascades[0]
        assert sc.view_proj.shape == (4, 4, 4) and np.all(np.diff(sc.splits) > 0)
        depth = ref.view_depth[ref.hit_mask]
        keep = depth < sc.max_distance
        idx, blend = select_cascade(depth[keep], sc.splits, 4, cfg.blend_width)
        hom = np.c_[pts[keep], np.ones(keep.sum())]
        margin = (cfg.pcf_radius + 1) / cfg.resolution if mode == "pcf" else 2 / cfg.resolution
        for c in range(4):
            for sel in (idx == c, (idx == c - 1) & (blend > 0)):  # its slice, and the band blended into it
                ndc = hom[sel] @ sc.view_proj[c].T
                uv = np.c_[ndc[:, 0] * 0.5 + 0.5, 0.5 - ndc[:, 1] * 0.5]
                inside = np.all((uv >= margin) & (uv <= 1 - margin), axis=1) & (ndc[:, 2] <= 1) & (ndc[:, 2] >= 0)
                under = shadowable[keep][sel]
                assert inside[under].all(), (mode, c, (~inside[under]).sum())
                assert np.all(vis_ref[keep][sel][~inside] == 1.0), (mode, c)
        # The GPU's splits reach the forward pass: the cascade output is select_cascade of the decoded splits.
        seen = ref.hit_mask & (ref.view_depth < sc.max_distance)
        want, _ = select_cascade(ref.view_depth, sc.splits, 4, cfg.blend_width)
        bounds = np.r_[sc.splits[:-1], sc.max_distance]
        far_from_edges = ~np.any(np.abs(ref.view_depth[..., None] - bounds) < 2e-2 * bounds, axis=-1)
        ok = seen & far_from_edges & (f.cascade >= 0)
        assert (f.cascade[ok] == want[ok]).mean() > 0.995


def test_the_fitted_light_space_form_projects_as_the_fitted_matrices(renderers):
    """The depth fit writes each layer's matrix and its light-space form (cascade_xy, cascade_offset, which the
    forward pass projects with) on the GPU; read back, the form over the uploaded light_rotation gives the
    matrix's NDC for points all over the scene, for both slots of two lights (float32 arithmetic on both sides:
    1e-5 of the NDC range)."""
    from wgpu_csm.layouts import SHADOW_UNIFORMS

    r = renderers(W, H)
    scene, cam = scene_and_camera()
    lights = [sun(45, 35), sun(250, 25)]  # the first turns some of the fit's boxes in its plane (cs, sn != 1, 0)
    r.render(scene, cam, lights, shadows=CFG, outputs=("color",))
    sd = np.frombuffer(r.device.queue.read_buffer(r.frame_data.shadow_buffer), SHADOW_UNIFORMS)[0]
    assert np.abs(sd["cascade_xy"][:4, [1, 2]]).max() > 0.1, "no turned box: the case is not tested"
    pts = np.random.default_rng(3).uniform(scene.aabb.min, scene.aabb.max, (300, 3))
    for slot, light in enumerate(lights):
        rot = sd["light_rotation"][slot, :, :3].T.astype(np.float64)  # stored as columns
        np.testing.assert_allclose(rot, shadow_fit.light_rotation(light.direction), atol=1e-6)
        for c in range(4):
            assert_light_space_form(sd, slot, slot * 4 + c, pts)


# ---- shadows --------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("mode", ["hard", "pcf", "pcss"])
@pytest.mark.parametrize(("azimuth", "elevation"), [(30, 70), (120, 35), (200, 12), (300, 4)])
def test_visibility_matches_ray_casting(renderers, mode, azimuth, elevation):
    r = renderers(W, H)
    scene, cam = scene_and_camera()
    light = sun(azimuth, elevation)
    f = r.render(scene, cam, [light], shadows=CFG.replace(shadow_mode=mode, light_angular_diameter=0.002),
                 outputs=("visibility",))
    c = compare(f.visibility[0], RayReference(scene, cam, W, H).visibility(light.direction))
    # As for the tight fit (tests/test_shadows.py): disagreement only at shadow edges, 0.0-0.4 % measured.
    assert c["wrong_rate"] < 0.01 and c["iou"] > 0.95, c


@pytest.mark.parametrize("count", [1, 2, 3])
def test_every_cascade_count(renderers, count):
    r = renderers(W, H)
    scene, cam = scene_and_camera()
    light = sun(200, 15)
    f = r.render(scene, cam, [light], shadows=CFG.replace(cascade_count=count), outputs=("visibility", "cascade"))
    c = compare(f.visibility[0], RayReference(scene, cam, W, H).visibility(light.direction))
    assert c["wrong_rate"] < 0.01 and c["iou"] > 0.95, (count, c)
    assert f.cascades[0].count == count and f.cascade.max() == count - 1


def test_depth_fit_at_half_the_resolution_is_as_accurate_as_the_tight_fit(renderers):
    """The view of the issue: the camera 21 m from the origin, max_distance 60 m, nothing within ~15 m, so PSSM's
    first cascade serves no pixel. The depth fit at 1024 must be at least as accurate as the tight fit at 2048
    (measured over these suns at 256 x 144: wrong 0.003 vs 0.007 %, IoU 0.985 vs 0.982; the tight fit at 1024:
    0.027 %, 0.918); the bound leaves 10 % for driver differences."""
    w, h = 256, 144
    r = renderers(w, h)
    scene, _ = scene_and_camera()
    cam = wc.Camera(position=(0, 7.0, 19.8), aspect=w / h)
    cam.look_at((0, 0.5, 0))
    ref = RayReference(scene, cam, w, h)
    totals = {"tight": [0.0, 0.0], "depth": [0.0, 0.0]}
    for azimuth, elevation in ((60, 50), (150, 25), (240, 10)):
        light = sun(azimuth, elevation)
        vis_ref = ref.visibility(light.direction)
        for fit, res in (("tight", 2048), ("depth", 1024)):
            cfg = CFG.replace(fit=fit, resolution=res, max_distance=60.0)
            f = r.render(scene, cam, [light], shadows=cfg, outputs=("visibility",))
            c = compare(f.visibility[0], vis_ref)
            totals[fit][0] += c["wrong_rate"]
            totals[fit][1] += 1.0 - c["iou"]
    assert totals["depth"][0] <= 1.1 * totals["tight"][0], totals
    assert totals["depth"][1] <= 1.1 * totals["tight"][1], totals


def van_on_ground():
    """A van-sized body with thin ledges, wheels and a mirror arm on a 60 m ground, seen from ~8 m (the truck view of
    benchmarks/shadow_accuracy.py): the ground fills the view around the van."""
    s = wc.Scene()
    grey = wc.Material(base_color=(0.6, 0.6, 0.6, 1.0), roughness=0.8)
    s.add(wc.plane(60.0), grey)
    s.add(wc.box((4.8, 2.2, 2.4)), grey, translate(0, 1.4, 0))  # the body, 0.3 m above the ground
    for i in range(4):
        s.add(wc.box((0.7, 0.6, 0.3)), grey, translate(-1.6 + 3.2 * (i % 2), 0.3, -1.05 + 2.1 * (i // 2)))
    for y in (1.2, 1.8, 2.3):  # ledges 3 cm thick and 3 cm proud of the sides: shadows centimetres wide
        s.add(wc.box((4.0, 0.03, 2.46)), grey, translate(0, y, 0))
    s.add(wc.box((0.04, 0.04, 0.5)), grey, translate(2.0, 2.0, 1.45))
    s.add(wc.box((0.25, 0.3, 0.04)), grey, translate(2.0, 2.0, 1.7))
    cam = wc.Camera(position=(6.0, 2.0, 6.0))
    cam.look_at((0, 1.3, 0))
    return s, cam


def test_casters_on_a_large_ground_get_the_texels(renderers):
    """Issue 14's worst case: a model on a large ground seen from a few metres. The ground casts nothing (it is not
    drawn into the maps), and a caster shadows only what lies within its light-space extent, so a cascade serving
    pixels under the van is no wider than the van's light-space outline (its diameter, quantised up by 2^(1/8),
    plus the filter's reach; 10 texels a side allowed for the margins and the snap). Sized to the ground around
    the van as well (the earlier fit: 10.4 m boxes for a 5.8 m van), the depth fit at 1024 lost the ledges'
    contact shadows. The tight fit's boxes are cut to the casters' light-space footprint on the CPU the same way
    (compute_shadow_cascades), so the bound holds for its cascades too. Measured at 320 x 180 over these suns, wrong
    in sum: the depth fit at 1024 0.060 % (0.33 % before its cut to the casters), the tight fit at 2048 0.054 %
    (0.095 % before its cut); both must stay under the uncut tight fit's 0.095 %."""
    w, h = 320, 180
    r = renderers(w, h)
    scene, cam = van_on_ground()
    cam.aspect = w / h
    ref = RayReference(scene, cam, w, h)
    pts = ref.points.reshape(-1, 3)[ref.hit]
    lo, hi = scene.instance_aabbs()
    casters = range(1, scene.instance_count)
    totals = {"tight": 0.0, "depth": 0.0}
    for azimuth, elevation in ((30, 60), (100, 20), (200, 6)):
        light = sun(azimuth, elevation)
        right, up, _ = light_basis(light.direction)
        corners = np.array([[(lo[i], hi[i])[(k >> a) & 1][a] for a in range(3)] for i in casters
                            for k in range(8)]) @ np.stack([right, up]).T
        diameter = np.max(np.linalg.norm(corners[:, None] - corners[None], axis=-1))
        under = under_casters(pts, scene, light.direction, casters)
        vis_ref = ref.visibility(light.direction)
        for fit, res in (("tight", 2048), ("depth", 1024)):
            f = r.render(scene, cam, [light], shadows=CFG.replace(fit=fit, resolution=res, max_distance=None),
                         outputs=("visibility",))
            totals[fit] += compare(f.visibility[0], vis_ref)["wrong_rate"]
            sc = f.cascades[0]
            idx, _ = select_cascade(ref.view_depth[ref.hit_mask], sc.splits, 4, CFG.blend_width)
            side = np.maximum(sc.width_x, sc.width_y)
            for c in np.unique(idx[under]):
                assert side[c] <= 2 ** (1 / 8) * (diameter + 2 * 10 * side[c] / res), (fit, azimuth, elevation, c,
                                                                                         side[c], diameter)
    assert totals["depth"] < 0.00095 and totals["tight"] < 0.00095, totals


def test_two_lights_and_accumulated_pcss(renderers):
    r = renderers(W, H)
    scene, cam = scene_and_camera()
    ref = RayReference(scene, cam, W, H)
    a, b = sun(60, 40), sun(250, 25)
    f = r.render(scene, cam, [a, b], shadows=CFG, outputs=("visibility",))
    for plane, light in zip(f.visibility, (a, b), strict=True):
        c = compare(plane, ref.visibility(light.direction))
        assert c["wrong_rate"] < 0.01 and c["iou"] > 0.95, c
    assert f.cascades[0] is not None and not np.allclose(f.cascades[0].view_proj, f.cascades[1].view_proj)
    g = r.render(scene, cam, [a], shadows=CFG.replace(shadow_mode="pcss", light_angular_diameter=0.002),
                 outputs=("visibility",), accumulate=3, seed=1)
    c = compare(g.visibility[0], ref.visibility(a.direction))
    assert c["wrong_rate"] < 0.01 and c["iou"] > 0.95, c


def test_empty_view_falls_back_to_the_tight_fit(renderers):
    r = renderers(W, H)
    scene, cam = scene_and_camera()
    sky = cam.copy()
    sky.pitch = math.radians(80)
    light = sun()
    f = r.render(scene, sky, [light], shadows=CFG, outputs=("visibility", "depth", "texel_density"),
                 shadow_stats=True)
    assert np.all(np.isinf(f.depth)) and np.all(f.visibility == 1) and np.all(f.texel_density == 0)
    assert r.depth_fit_pass.read_result()["range"][3] == 0, "no samples: the GPU keeps the uploaded cascades"
    # The CPU's tight fit of the same view (its boxes cut to the casters, compute_shadow_cascades).
    tight = r.render(scene, sky, [light], shadows=CFG.replace(fit="tight"), outputs=("visibility",)).cascades[0]
    np.testing.assert_array_equal(f.cascades[0].view_proj, tight.view_proj)
    assert all(s.pixels == 0 for s in f.shadow_stats[0])
    # And the next frame with something in view fits again.
    g = r.render(scene, cam, [light], shadows=CFG, outputs=("visibility",))
    assert r.depth_fit_pass.read_result()["range"][3] == 1 and not np.allclose(g.cascades[0].view_proj,
                                                                               tight.view_proj)


def test_translucent_receivers_in_front_of_everything_are_covered(renderers):
    """A translucent pane nearer than any opaque surface is shaded with shadows but is not in the prepass: the
    fit covers it by its box, so every point of the pane projects inside the cascade that shades it."""
    r = renderers(W, H)
    scene, cam = scene_and_camera()
    vertical = np.array([[1, 0, 0, 0], [0, 0, -1, 0], [0, 1, 0, 0], [0, 0, 0, 1.0]])
    scene.add(wc.plane(1.2), wc.Material(base_color=(0.3, 0.6, 1.0, 0.4), alpha_mode="BLEND", double_sided=True),
              translate(0.3, 3.6, 6.6) @ vertical)
    f = r.render(scene, cam, [sun()], shadows=CFG, outputs=("hdr",))
    sc = f.cascades[0]
    u, v = np.meshgrid(np.linspace(-0.6, 0.6, 9), np.linspace(-0.6, 0.6, 9))
    pane = np.c_[0.3 + u.ravel(), 3.6 + v.ravel(), np.full(u.size, 6.6)]
    depth = (pane - cam.position) @ cam.forward()
    assert depth.max() < 2.0, "the pane is nearer than any opaque surface"
    idx, _ = select_cascade(depth, sc.splits, 4, CFG.blend_width)
    for c in np.unique(idx):
        ndc = np.c_[pane[idx == c], np.ones((idx == c).sum())] @ sc.view_proj[c].T
        uv = np.c_[ndc[:, 0] * 0.5 + 0.5, 0.5 - ndc[:, 1] * 0.5]
        assert np.all((uv > 0) & (uv < 1)), c


# ---- temporal stability -----------------------------------------------------------------------------------------


def test_a_one_centimetre_move_keeps_the_texel_grid_and_the_shadows(renderers):
    r = renderers(W, H)
    scene, cam = scene_and_camera()
    light = sun(150, 25)
    moved = cam.copy()
    moved.position = cam.position + 0.01 * cam.right()
    f0 = r.render(scene, cam, [light], shadows=CFG, outputs=("visibility",))
    b0 = r.depth_fit_pass.read_result()["boxes"].copy()
    f1 = r.render(scene, moved, [light], shadows=CFG, outputs=("visibility",))
    b1 = r.depth_fit_pass.read_result()["boxes"].copy()
    # Same widths (quantised), same box axes, and the box moved by whole texels.
    for layer in range(4):
        (lo0, w0), (lo1, w1) = (b0[3 * layer, :2], b0[3 * layer, 2:]), (b1[3 * layer, :2], b1[3 * layer, 2:])
        if not np.array_equal(w0, w1):
            continue  # a width class changed: allowed, rarely (checked below)
        assert b0[3 * layer + 1, 3] == b1[3 * layer + 1, 3], "box axes"
        texels = (lo1 - lo0) / (w0 / CFG.resolution)
        np.testing.assert_allclose(texels, np.round(texels), atol=2e-3)
    same = sum(np.array_equal(b0[3 * i, 2:], b1[3 * i, 2:]) for i in range(4))
    assert same >= 3, "a 1 cm move changes at most one cascade's width class"
    # Shadow flips beyond the geometry's own: bound 0.1 % of the pixels (measured here 0.0 %, 0.01-0.05 % for the
    # tight and stable fits; on average over benchmarks/shadow_shimmer.py's views 0.04-0.05 % against 0.05-0.09 %
    # tight and 0.07-0.15 % stable).
    r0 = RayReference(scene, cam, W, H).visibility(light.direction)
    r1 = RayReference(scene, moved, W, H).visibility(light.direction)
    ok = ~np.isnan(r0) & ~np.isnan(r1)
    flips = (f0.visibility[0] > 0.5) != (f1.visibility[0] > 0.5)
    geometric = (r0 > 0.5) != (r1 > 0.5)
    assert (flips & ~geometric & ok).sum() <= 0.001 * ok.sum(), (flips & ~geometric & ok).sum()


# ---- statistics and texel density -------------------------------------------------------------------------------


@pytest.mark.parametrize("fit", ["tight", "stable", "depth"])
def test_shadow_stats_count_every_visible_pixel_once(renderers, fit):
    r = renderers(W, H)
    scene, cam = scene_and_camera()
    cfg = CFG.replace(fit=fit)
    f = r.render(scene, cam, [sun(), wc.DirectionalLight(direction=(0, -1, 0), cast_shadows=False)], shadows=cfg,
                 outputs=("depth", "cascade"), shadow_stats=True)
    stats = f.shadow_stats[0]
    assert f.shadow_stats[1] is None, "a light without shadows has no statistics"
    assert [s.cascade for s in stats] == [0, 1, 2, 3]
    counts = np.bincount(f.cascade[f.cascade >= 0], minlength=4)
    got = np.array([s.pixels for s in stats])
    assert abs(got.sum() - counts.sum()) <= 0.002 * counts.sum(), (got, counts)
    assert np.all(np.abs(got - counts) <= 0.01 * counts.sum() + 2), (got, counts)  # boundaries may round either way
    sc = f.cascades[0]
    for s in stats:
        assert 0.0 <= s.coverage <= 1.0 and s.texel_world_size == pytest.approx(sc.texel_world_size[s.cascade])
        if s.pixels:
            assert sc.near[s.cascade] * 0.999 <= s.depth_min <= s.depth_max <= sc.splits[s.cascade] * 1.001
            # The tight fit's boxes are cut to the casters' light-space footprint (compute_shadow_cascades): a slice
            # whose pixels no caster can shadow may have none of them on its map (here cascade 3's).
            assert s.coverage > 0 or (fit == "tight" and s.cascade == 3)
    if fit == "tight":
        assert stats[0].pixels == 0, "nothing within PSSM's first slice: a quarter of the texels serve no pixel"
    if fit == "depth":
        assert all(s.pixels > 0 for s in stats), "the depth fit spreads the cascades over what is seen"
    assert set(stats[0].as_dict()) >= {"pixels", "depth_min", "depth_max", "texel_world_size", "coverage"}


def test_texel_density_is_texels_per_pixel(renderers):
    """Top-down view of a plane under an overhead sun: a pixel's footprint is 2 h tan(fov/2) / H metres everywhere,
    so the density is that over the cascade's texel (the square root of the texel's area)."""
    r = renderers(W, H)
    s = wc.Scene()
    s.add(wc.plane(40.0), wc.Material())
    s.add(wc.box(0.5), wc.Material(), translate(3.0, 0.25, 3.0))
    cam = wc.Camera(position=(0, 10, 0), pitch=-math.pi / 2 + 1e-6, fov=math.radians(40), aspect=W / H)
    for fit in ("tight", "depth"):
        f = r.render(s, cam, [wc.DirectionalLight(direction=(0, -1, 0))], shadows=CFG.replace(fit=fit),
                     outputs=("texel_density", "cascade", "normal"))
        ground = (f.cascade >= 0) & (f.normal[..., 1] > 0.99)
        footprint = 2 * 10 * math.tan(math.radians(20)) / H
        sc = f.cascades[0]
        c = np.bincount(f.cascade[ground]).argmax()
        texel = math.sqrt(sc.width_x[c] * sc.width_y[c]) / CFG.resolution
        sel = ground & (f.cascade == c)
        np.testing.assert_allclose(np.median(f.texel_density[sel]), footprint / texel, rtol=0.02)
        assert np.all(f.texel_density[f.cascade < 0] == 0)
    img = shadow_fit.density_image(f)
    assert img.size == (W, H)
    with pytest.raises(ValueError, match="texel_density"):
        shadow_fit.density_image(r.render(s, cam, [], outputs=("color",)))


def test_the_default_fit_and_bad_values():
    assert wc.ShadowConfig().fit == wc.CascadeFit.TIGHT  # depth is opt-in: +25 % of the matched frame (README)
    assert wc.ShadowConfig(fit="depth").fit == wc.CascadeFit.DEPTH
    with pytest.raises(ValueError, match="'depth'"):
        wc.ShadowConfig(fit="sdsm")


@pytest.mark.parametrize("scale", [1e-6, 1e3])
def test_the_fit_has_no_absolute_sizes(renderers, scale):
    """A scene scaled by ``scale`` casts the same shadow with the depth fit (widths are quantised to powers of
    2^(1/8), which a scale need not keep, so a few edge pixels may differ; measured 0-2 of 14880 from 1e-9 to
    1e3)."""
    r = renderers(W, H)
    scene, cam = scene_and_camera()
    light = sun(150, 25)

    def scaled(k):
        s = wc.Scene()
        for mi, ma, t in zip(scene.mesh_ids, scene.material_ids, scene.transforms, strict=True):
            s.add(scene.meshes[mi], scene.materials[ma], np.diag([k, k, k, 1.0]) @ t)
        c = wc.Camera(position=cam.position * k, yaw=cam.yaw, pitch=cam.pitch, near=cam.near * k, far=cam.far * k,
                      aspect=cam.aspect)
        return s, c

    base = r.render(*scaled(1.0), [light], shadows=CFG, outputs=("visibility", "depth"))
    got = r.render(*scaled(scale), [light], shadows=CFG.replace(max_distance=40.0 * scale),
                   outputs=("visibility", "depth"))
    drawn = np.isfinite(base.depth)
    np.testing.assert_allclose(got.cascades[0].texel_world_size / scale, base.cascades[0].texel_world_size,
                               rtol=0.1)
    differ = np.count_nonzero((base.visibility[0] < 0.5)[drawn] != (got.visibility[0] < 0.5)[drawn])
    assert differ <= 0.002 * drawn.sum(), differ


def test_a_still_view_keeps_its_fit_and_any_change_fits_again(renderers):
    r = renderers(W, H)
    scene, cam = scene_and_camera()
    light = sun()
    cfg = CFG.replace()

    def frame():
        return r.render(scene, cam, [light], shadows=cfg, outputs=("visibility",))

    first = frame()
    assert first.timings["depth_fit_run"]
    again = frame()
    assert not again.timings["depth_fit_run"] and again.timings["shadow_maps_drawn"] == 0
    np.testing.assert_array_equal(again.visibility, first.visibility)
    np.testing.assert_array_equal(again.cascades[0].view_proj, first.cascades[0].view_proj)
    for change in (lambda: setattr(cfg, "normal_offset", 1.0), lambda: setattr(light, "direction", (0.2, -1, 0.1)),
                   lambda: setattr(cam, "yaw", cam.yaw + 0.01), lambda: scene.set_transform(1, translate(0.5, 0.5, 0))):
        change()
        f = frame()
        assert f.timings["depth_fit_run"]
        fresh = wc.Renderer(W, H).render(scene, cam, [light], shadows=cfg, outputs=("visibility",))
        np.testing.assert_array_equal(f.visibility, fresh.visibility)
        assert not frame().timings["depth_fit_run"]


def test_a_resize_fits_again_and_the_maps_follow(renderers):
    # The depth fit reads the camera's depth prepass, which a resize rebuilds at the new size: the fit runs again,
    # and the maps drawn under the old fit must be drawn again under the new one (their key holds the image size).
    # Judge: a fresh renderer at the new size. The small first size makes the two fits differ.
    scene, _ = scene_and_camera()
    light = sun()
    cfg = CFG.replace()
    for i in range(3):
        a = 0.9 * i
        cam = wc.Camera(position=(9.0 * math.cos(a), 2.0 + i, 9.0 * math.sin(a)), aspect=1.5)
        cam.look_at((0.0, 0.5, 0.0))
        r = wc.Renderer(24, 16)  # its own: the shared renderers keep their size
        r.render(scene, cam, [light], shadows=cfg, outputs=("visibility",))
        r.resize(192, 128)
        f = r.render(scene, cam, [light], shadows=cfg, outputs=("visibility",))
        r.release()
        assert f.timings["depth_fit_run"]
        want = renderers(192, 128).render(scene, cam, [light], shadows=cfg, outputs=("visibility",))
        for got_c, want_c in zip(f.cascades, want.cascades, strict=True):
            np.testing.assert_array_equal(got_c.view_proj, want_c.view_proj)
        assert np.array_equal(f.visibility.view(np.uint8), want.visibility.view(np.uint8)), (i, f.timings)


def test_a_scene_of_no_size_fits_without_numpy_warnings(renderers):
    """One degenerate triangle (every vertex at the origin): the depth fit's cull box had zero width and numpy
    warned of a division by zero while building a NaN matrix (found by an outside check)."""
    import warnings

    s = wc.Scene()
    s.add(wc.Mesh(np.zeros((3, 3), np.float32), [0, 2, 1]), wc.Material())
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        f = renderers(64, 48).render(s, wc.Camera(position=(0, 1, 3), aspect=4 / 3), [wc.DirectionalLight()],
                                     shadows=wc.ShadowConfig(fit="depth"), outputs=("color", "visibility"))
    assert np.all(np.isfinite(f.visibility))
