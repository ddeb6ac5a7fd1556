"""Soft shadows: Poisson disks, PCSS penumbra widths against geometry, accumulation against a ray-traced
area-light reference, receiver-plane bias, reproducibility."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from conftest import translate
from reference import RayReference

import wgpu_csm as wc
from wgpu_csm.light import disc_samples, jittered_light
from wgpu_csm.poisson import (
    BLOCKER_QUAD_TAPS,
    BLOCKER_SAMPLES,
    FILTER_SAMPLES,
    SMALL_FILTER_POINTS,
    SMALL_FILTER_TAPS,
    half_plane_discrepancy,
    poisson_disk,
    quad_shares,
)


@pytest.mark.parametrize(("points", "n", "seed"), [(BLOCKER_SAMPLES, 32, 42), (FILTER_SAMPLES, 49, 43)])
def test_poisson_disks_are_reproducible_and_well_spread(points, n, seed):
    assert points.shape == (n, 2)
    disk = poisson_disk(n, seed)
    if points is FILTER_SAMPLES:  # the small filter's points first; the first 16, 25 and 49 the same sets
        for k in (16, 25, 49):
            assert sorted(map(tuple, points[:k])) == sorted(map(tuple, disk[:k]))
        np.testing.assert_array_equal(points[:SMALL_FILTER_TAPS], disk[list(SMALL_FILTER_POINTS)])
        disk = points
    np.testing.assert_array_equal(points, disk)
    assert np.all(np.hypot(points[:, 0], points[:, 1]) <= 1.0)
    d = np.hypot(*(points[:, None, :] - points[None, :, :]).transpose(2, 0, 1))
    d[np.diag_indices(n)] = np.inf
    assert d.min() >= 0.7 / math.sqrt(n) - 1e-12
    # the low/medium presets use prefixes; each prefix still covers all four quadrants of the disc
    for k in (16, 25):
        prefix = points[: min(k, n)]
        assert len({(x > 0, y > 0) for x, y in prefix}) == 4


def test_small_filter_points_are_the_most_even_eight_of_the_first_sixteen():
    """PCSS filters a small penumbra with the filter disk's first 8 points (shadow.wgsl SMALL_FILTER_TAPS): every
    8-point subset of seed 43's first 16 searched again by the half-plane discrepancy (the largest error in the
    share of the disc behind a straight edge), computed here on its own, not with poisson.py's function."""
    disk = poisson_disk(49, 43)[:16]
    subsets = np.array(list(itertools.combinations(range(16), SMALL_FILTER_TAPS)))
    angles = np.linspace(0.0, 2.0 * math.pi, 90, endpoint=False)
    proj = np.sort(disk[subsets] @ np.stack([np.cos(angles), np.sin(angles)]), axis=1)  # (S, 8, 90)
    area = (np.arccos(proj) - proj * np.sqrt(1.0 - proj**2)) / math.pi  # of the disc beyond each point's line
    share = (SMALL_FILTER_TAPS - np.arange(SMALL_FILTER_TAPS))[None, :, None] / SMALL_FILTER_TAPS
    worst = np.maximum(np.abs(area - share), np.abs(area - share + 1.0 / SMALL_FILTER_TAPS)).max(axis=(1, 2))
    best = int(np.argmin(worst))
    assert tuple(subsets[best]) == SMALL_FILTER_POINTS
    assert half_plane_discrepancy(FILTER_SAMPLES[:SMALL_FILTER_TAPS]) == pytest.approx(worst[best], abs=1e-12)
    # Against the 8 points that came first before: 0.36 (a quadrant empty); the chosen 0.21.
    assert worst[best] < 0.22 < 0.35 < half_plane_discrepancy(disk[:8])


def test_blocker_search_literals_are_the_poisson_points():
    """shadow.wgsl writes the blocker search's 32 taps out with the disk's points as literals: the innermost ring
    (poisson.BLOCKER_QUAD_TAPS row 0) nearest the centre first, of which every pixel takes the first two and a search
    per pixel all four; then the outer rings dealt out to the pixels of a 2 x 2 quad (rows 1-7, one point per quad
    place). Each literal parses to the float32 that the `poisson` buffer holds (bit for bit), so unrolling changed no
    number."""
    import re

    from wgpu_csm.gpu.shaders import shader_dir

    text = (shader_dir() / "shadow.wgsl").read_text()

    def body(name):
        b = text[text.index(f"fn {name}"):]
        return b[:b.index("\n}\n")]

    point = r"vec2f\(([-0-9.e]+), ([-0-9.e]+)\)"
    core = re.findall(r"blocker_tap\(acc, p, f, disk_offset\(" + point + r", axes\)\)", body("pcss_blocker_core"))
    shares = re.findall(r"quad_disk_offset\(q, axes,\s*" + r",\s*".join([point] * 4) + r"\)\)",
                        body("pcss_blocker_share"))
    want = BLOCKER_SAMPLES.astype(np.float32)
    got_core = np.array([[float(v) for v in t] for t in core], dtype=np.float32)
    got_shares = np.array([[float(v) for v in t] for t in shares], dtype=np.float32).reshape(-1, 4, 2)
    assert got_core.shape == (4, 2) and got_shares.shape == (7, 4, 2)
    ring = BLOCKER_QUAD_TAPS[0]
    ring = ring[np.argsort(np.hypot(BLOCKER_SAMPLES[ring, 0], BLOCKER_SAMPLES[ring, 1]), kind="stable")]
    np.testing.assert_array_equal(got_core.view(np.uint32), want[ring].view(np.uint32))
    np.testing.assert_array_equal(got_shares.view(np.uint32), want[BLOCKER_QUAD_TAPS[1:]].view(np.uint32))


def test_the_quad_deal_gives_each_pixel_the_disk_from_centre_to_rim():
    """poisson.quad_shares against the points themselves: every point goes to exactly one pixel of the quad, the
    first 16 (the low and medium presets) in the first four taps; each pixel's 4 taps of a 16 take one point from
    each ring of radii (ranked), and reach three quadrants at least, so that no pixel searches only the disk's
    centre or one side."""
    assert sorted(BLOCKER_QUAD_TAPS[:4].ravel()) == list(range(16))
    assert sorted(BLOCKER_QUAD_TAPS[4:].ravel()) == list(range(16, 32))
    for block in (slice(0, 16), slice(16, 32)):
        pts = BLOCKER_SAMPLES[block]
        taps = quad_shares(pts)
        ring = np.empty(16, int)
        ring[np.argsort(np.hypot(pts[:, 0], pts[:, 1]), kind="stable")] = np.arange(16) // 4
        for j in range(4):
            mine = taps[:, j]
            assert sorted(ring[mine]) == [0, 1, 2, 3]
            assert len({(x > 0, y > 0) for x, y in pts[mine]}) >= 3
    with pytest.raises(ValueError, match="points must be"):
        quad_shares(BLOCKER_SAMPLES)


def plates_scene(heights) -> wc.Scene:
    """Thin plates 3 m long (x in [-1.5, 1.5]) at several heights, 1.2 m apart along z, over a ground plane."""
    s = wc.Scene()
    s.add(wc.plane(30.0), wc.Material())
    for i, h in enumerate(heights):
        s.add(wc.box((3.0, 0.02, 1.0)), wc.Material(), translate(0.0, h, (i - (len(heights) - 1) / 2) * 1.6))
    return s


THETA = 0.1  # sun angular diameter in radians: a wide light so penumbrae span many pixels
ELEVATION = math.radians(60)


def penumbra_width(vis_row: np.ndarray, x: np.ndarray) -> float:
    """10 %-90 % width of a visibility profile rising from shadow (0) to light (1) along x."""
    lo = np.interp(0.1, vis_row, x)
    hi = np.interp(0.9, vis_row, x)
    return hi - lo


def measure_widths(renderers, heights, config, accumulate=1, jitter=False, camera_z=0.0):
    W, H = 320, 240
    r = renderers(W, H)
    s = plates_scene(heights)
    cam_h = 7.0
    cam = wc.Camera(position=(2.2, cam_h, camera_z), pitch=-math.pi / 2 + 1e-5, fov=math.radians(40),
                    aspect=W / H)
    sun = wc.DirectionalLight(direction=(math.cos(ELEVATION), -math.sin(ELEVATION), 0.0))  # travels +x
    f = r.render(s, cam, [sun], shadows=config, outputs=("visibility", "depth"), accumulate=accumulate,
                 jitter_light=jitter)
    # Looking straight down: columns run along +x, rows along +z (row 0 = -z); ground pixels are 7 m deep.
    half_h = cam_h * math.tan(math.radians(20))
    xs = 2.2 + ((np.arange(W) + 0.5) / W * 2 - 1) * half_h * W / H
    zs = camera_z + ((np.arange(H) + 0.5) / H * 2 - 1) * half_h
    ground = np.isclose(f.depth, cam_h, rtol=1e-3)
    widths = []
    for i, h in enumerate(heights):
        zc = (i - (len(heights) - 1) / 2) * 1.6
        edge_x = 1.5 + h / math.tan(ELEVATION)  # where the plate's +x edge casts its shadow
        rows = np.abs(zs - zc) < 0.3
        full = expected_width(h) / 0.687
        cols = (np.abs(xs - edge_x) < 1.2 * full + 0.05) & (xs > 1.55)  # beyond the plate itself
        block = f.visibility[0][np.ix_(rows, cols)]
        assert ground[np.ix_(rows, cols)].all(), "the profile must lie on visible ground"
        profile = block.mean(axis=0)  # average along the edge: PCSS noise cancels
        widths.append(penumbra_width(np.maximum.accumulate(profile), xs[cols]))
    return np.array(widths)


def expected_width(h: float) -> float:
    # Blocker-receiver distance along the light d = h / sin(e); the full penumbra perpendicular to the light is
    # d * 2 tan(theta / 2), stretched by 1 / sin(e) on the ground. A uniform disc light (or PCSS's disc
    # filter) spreads 10 %-90 % of the edge over 0.687 of the full width (the disc segment-area function).
    d = h / math.sin(ELEVATION)
    return 0.687 * d * 2 * math.tan(THETA / 2) / math.sin(ELEVATION)


def test_pcss_penumbra_grows_with_distance_as_geometry_predicts(renderers):
    heights = (0.6, 1.2, 2.4)
    cfg = wc.ShadowConfig(shadow_mode="pcss", light_angular_diameter=THETA, pcss_quality="high", cascade_count=1,
                          max_distance=20.0)
    got = measure_widths(renderers, heights, cfg, accumulate=8)
    want = np.array([expected_width(h) for h in heights])
    # The measured width is the geometric one plus a constant blur of about one pixel (2.1 cm here: the pixel
    # footprint and the bilinear taps). So fit width = a + b * height: the growth b must match geometry within
    # 15 % (blocker depths are averaged over texels), the offset a must stay under two pixels.
    b, a = np.polyfit(heights, got, 1)
    b_want = expected_width(1.0)
    assert b == pytest.approx(b_want, rel=0.15), (got, want)
    assert 0.0 <= a < 2 * 0.0213, (got, want)
    assert got[0] < got[1] < got[2]


def test_penumbra_is_the_same_in_different_cascades(renderers):
    heights = (1.2,)
    base = dict(shadow_mode="pcss", light_angular_diameter=THETA, pcss_quality="high", accumulate=None)
    base.pop("accumulate")
    one = measure_widths(renderers, heights, wc.ShadowConfig(cascade_count=1, max_distance=20.0, **base),
                         accumulate=8)
    # Four cascades with a split at 5 m: the plate (7 m below the camera) falls into a later, coarser cascade.
    four = measure_widths(renderers, heights, wc.ShadowConfig(cascade_count=4, max_distance=20.0,
                                                              split_lambda=0.9, **base), accumulate=8)
    np.testing.assert_allclose(four, one, rtol=0.2)


def soft_reference(scene, cam, w, h, direction, theta, samples=64):
    """Fraction of the sun's disc visible from each pixel's surface point (trimesh rays over the disc)."""
    ref = RayReference(scene, cam, w, h)
    sun = wc.DirectionalLight(direction=direction)
    acc = np.zeros((h, w))
    for offset in disc_samples(samples, seed=7):
        acc += np.nan_to_num(ref.visibility(jittered_light(sun, offset, theta / 2).direction))
    vis = acc / samples
    vis[~ref.hit_mask] = np.nan
    return vis


def test_accumulated_pcss_is_closest_to_the_ray_traced_soft_shadow(renderers):
    W, H = 192, 144
    r = renderers(W, H)
    s = wc.Scene()
    s.add(wc.plane(30.0), wc.Material())
    s.add(wc.box((0.3, 2.5, 0.3)), wc.Material(), translate(0.0, 1.25, 0.0))
    s.add(wc.box((1.2, 0.05, 1.2)), wc.Material(), translate(-1.2, 0.9, 0.8))
    cam = wc.Camera(position=(0.0, 4.5, 5.0), aspect=W / H)
    cam.look_at((-0.3, 0.0, 0.0))
    direction = wc.sun_direction(math.radians(200), math.radians(50))
    theta = 0.08
    ref = soft_reference(s, cam, W, H, direction, theta)
    # Judge where the reference is not fully lit (umbra and penumbra): elsewhere every method is trivially 1.
    ok = ~np.isnan(ref) & (ref < 0.999)
    sun = wc.DirectionalLight(direction=direction)
    pcss = wc.ShadowConfig(shadow_mode="pcss", light_angular_diameter=theta, pcss_quality="high")
    errors = {}
    for name, cfg, acc, jitter in (("pcf", wc.ShadowConfig(pcf_radius=1, light_angular_diameter=theta), 1, False),
                                   ("pcss", pcss, 1, False), ("pcss_acc", pcss, 16, False),
                                   ("hard_jitter_acc", pcss.replace(shadow_mode="hard"), 32, True)):
        f = r.render(s, cam, [sun], shadows=cfg, outputs=("visibility",), accumulate=acc, jitter_light=jitter,
                     seed=1)
        errors[name] = float(np.abs(f.visibility[0][ok] - ref[ok]).mean())
    assert errors["pcss_acc"] < errors["pcss"] < errors["pcf"], errors
    # Measured on lavapipe over the shadowed pixels: accumulated PCSS 0.011, single-frame PCSS 0.019, PCF 0.083,
    # jittered hard shadows accumulated 0.010. The bound leaves room for rasterisation differences.
    assert errors["pcss_acc"] < 0.02, errors
    assert errors["hard_jitter_acc"] < errors["pcf"], errors


def poles_scene() -> wc.Scene:
    """Twelve 10 cm poles 1.5 m tall in a diagonal row 1-23 m from the camera: thin casters whose soft shadows are
    a pixel or two wide far away, where a pixel covers several shadow texels."""
    s = wc.Scene()
    s.add(wc.plane(60.0), wc.Material())
    for i in range(12):
        s.add(wc.box((0.1, 1.5, 0.1)), wc.Material(), translate(-3.0 + 0.6 * i, 0.75, -1.0 - 2.0 * i))
    return s


def poles_view(renderers, theta: float):
    """The poles seen from 2 m up at 256 x 192 under a sun of angular diameter ``theta``: (renderer, scene, camera,
    sun direction, the ray-traced soft visibility, the pixels it does not see fully lit)."""
    W, H = 256, 192
    s = poles_scene()
    cam = wc.Camera(position=(0.0, 2.0, 4.0), aspect=W / H)
    cam.look_at((0.0, 0.0, -10.0))
    direction = wc.sun_direction(math.radians(70), math.radians(35))
    ref = soft_reference(s, cam, W, H, direction, theta)
    ok = ~np.isnan(ref) & (ref < 0.999)
    assert ok.sum() > 500
    return renderers(W, H), s, cam, direction, ref, ok


def test_quad_shared_and_per_pixel_blocker_searches_against_the_ray_traced_area_light(renderers):
    """PCSS shares its blocker search over each 2 x 2 pixel quad where the backend has fine derivatives, and searches
    per pixel elsewhere (GpuContext.fine_derivatives, ForwardPass.quad_shared_search). Both judged against the
    ray-traced area light on thin casters, accumulated over 16 frames: the shared search must be as good as the
    per-pixel one (it takes the disk's two points nearest the centre at every pixel; dealt out like the outer rings,
    these far poles' blockers were missed and the error was 1.6x the per-pixel search's)."""
    r, s, cam, direction, ref, ok = poles_view(renderers, 0.1)
    cfg = wc.ShadowConfig(shadow_mode="pcss", light_angular_diameter=0.1, pcss_quality="medium", cascade_count=1,
                          max_distance=30.0)
    assert r.forward_pass.quad_shared_search is r.context.fine_derivatives is True  # lavapipe: Vulkan
    errors = {}
    try:
        for shared in (True, False):
            r.forward_pass.quad_shared_search = shared
            v = r.render(s, cam, [wc.DirectionalLight(direction=direction)], shadows=cfg, outputs=("visibility",),
                         accumulate=16, seed=1).visibility[0]
            errors[shared] = float(np.abs(v[ok] - ref[ok]).mean())
    finally:
        r.forward_pass.quad_shared_search = r.context.fine_derivatives
    # Measured on lavapipe: shared 0.021, per pixel 0.031 (the search of the code before the sharing). The bounds
    # leave room for rasterisation differences; the per-pixel search is the reference the sharing must not lose to.
    assert errors[True] < 0.03 and errors[False] < 0.045, errors
    assert errors[True] <= errors[False] * 1.1, errors


def test_small_penumbra_filter_against_the_ray_traced_area_light(renderers):
    """PCSS filters a penumbra of at most 1.5 texels with 8 taps (shadow.wgsl SMALL_FILTER_TAPS) instead of the
    preset's 25: judged against the ray-traced area light on the thin poles with a small sun (0.02 rad over 1024
    texels: most of their penumbrae 1-3 texels wide), in one frame and over 16, beside the whole disk."""
    r, s, cam, direction, ref, ok = poles_view(renderers, 0.02)
    cfg = wc.ShadowConfig(shadow_mode="pcss", light_angular_diameter=0.02, pcss_quality="medium", cascade_count=1,
                          max_distance=30.0, resolution=1024)
    sun = wc.DirectionalLight(direction=direction)
    vis = {}
    try:
        for small in (True, False):
            r.forward_pass.small_filter = small
            for acc in (1, 16):
                vis[small, acc] = r.render(s, cam, [sun], shadows=cfg, outputs=("visibility",), accumulate=acc,
                                           seed=1).visibility[0]
    finally:
        r.forward_pass.small_filter = True
    errors = {k: float(np.abs(v[ok] - ref[ok]).mean()) for k, v in vis.items()}
    # The small filter is in use: pixels of the penumbrae change (measured 237 on lavapipe).
    assert (np.abs(vis[True, 1] - vis[False, 1]) > 1e-6).sum() > 100
    # Measured on lavapipe: 8 taps 0.0453 (one frame), 0.0454 (16); the whole disk 0.0464, 0.0462. The bound: no
    # worse than the whole disk by more than 5 % (rasterisation differences between drivers). (This judge alone is
    # not enough: on thin poles PCSS is brighter than the ray tracer, so a filter too dark can read better.)
    for acc in (1, 16):
        assert errors[True, acc] <= 1.05 * errors[False, acc], errors
    # Both average the same disk, so over 16 rotations they agree at every pixel of the penumbrae: measured mean
    # 0.0046 and largest 0.0100 over 192 pixels (one frame: 0.031 and 0.26, the 8 taps' noise). Bounds 2-3x.
    band = np.zeros_like(ok)
    for small in (True, False):
        band |= (vis[small, 16] > 0.02) & (vis[small, 16] < 0.98)
    apart = np.abs(vis[True, 16] - vis[False, 16])[band]
    assert band.sum() > 100 and apart.mean() < 0.01 and apart.max() < 0.03, (band.sum(), apart.mean(), apart.max())


def test_receiver_plane_bias_removes_acne_on_grazing_surfaces(renderers):
    W, H = 160, 120
    r = renderers(W, H)
    s = wc.Scene()
    s.add(wc.plane(40.0), wc.Material())
    # Hidden under the ground, a box keeps the ground in the shadow maps (a plane with nothing behind it casts
    # nothing and is not drawn, shadow.planes_casting_nothing), so the ground receives its own depths.
    s.add(wc.box(1.0), wc.Material(), translate(0.0, -3.0, -2.0))
    cam = wc.Camera(position=(0.0, 3.0, 6.0), aspect=W / H)
    cam.look_at((0.0, 0.0, -2.0))
    sun = wc.DirectionalLight(direction=wc.sun_direction(math.radians(30), math.radians(6)))  # nearly parallel
    counts = {}
    for bias in (True, False):
        cfg = wc.ShadowConfig(pcf_radius=3, normal_offset=0.3, slope_bias=0.5, receiver_plane_bias=bias,
                              resolution=1024)
        v = r.render(s, cam, [sun], shadows=cfg, outputs=("visibility",)).visibility[0]
        # Nothing casts a shadow here: any pixel darkened by more than 10 % is self-shadowing (acne). Without
        # the receiver plane, the far half of a wide PCF kernel lies "below" the tilted receiver.
        counts[bias] = int(np.count_nonzero(v < 0.9))
    assert counts[False] > 1000, counts  # the effect is there to remove
    assert counts[True] <= 0.05 * counts[False], counts


def test_accumulation_is_reproducible_and_seeds_differ_only_in_noise(renderers):
    W, H = 128, 96
    r = renderers(W, H)
    s = wc.demo_scene()
    cam = wc.Camera(position=(-4.5, 4.5, 7.5), aspect=W / H)
    cam.look_at((0, 0.6, -0.5))
    sun = wc.DirectionalLight(direction=(-0.4, -1.0, -0.3))
    cfg = wc.ShadowConfig(shadow_mode="pcss", light_angular_diameter=0.05)
    outs = ("color", "visibility", "hdr")
    a = r.render(s, cam, [sun], shadows=cfg, outputs=outs, accumulate=8, seed=3, jitter_light=True)
    b = r.render(s, cam, [sun], shadows=cfg, outputs=outs, accumulate=8, seed=3, jitter_light=True)
    c = r.render(s, cam, [sun], shadows=cfg, outputs=outs, accumulate=8, seed=4, jitter_light=True)
    for name in outs:
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    diff = np.abs(a.visibility - c.visibility)
    assert diff.max() > 0, "another seed gives other noise"
    assert diff.mean() < 0.01 and diff.max() < 0.5, "...but only noise: the shadows are the same"
    assert np.abs(a.color.astype(int) - c.color.astype(int)).mean() < 1.0


def test_accumulate_argument_validation(renderers):
    r = renderers(32, 32)
    s, cam = wc.demo_scene(), wc.Camera()
    with pytest.raises(ValueError, match="accumulate"):
        r.render(s, cam, [], accumulate=0)
    with pytest.raises(ValueError, match="seed"):
        r.render(s, cam, [], accumulate=2, seed=-1)
    with pytest.raises(ValueError, match="debug_view"):
        r.render(s, cam, [], accumulate=2, debug_view="cascades")


def test_pcss_keeps_a_thin_fence_near_the_camera_on_a_large_ground(renderers):
    """PCSS keeps each cascade's texels no smaller than the widest penumbra it can show needs
    (shadow._pcss_least_width). From the scene's whole light depth (a 400 m ground under a 10 degree sun: ~400 m),
    the first cascade of a fence of 2.5 cm slats 1-4 m away was 26 m wide instead of the casters' 4.3 m; from the
    highest caster over the cascade to the bottom of its slice, much less. Judged against the ray-traced area light
    (the sun's 0.00925 rad, 32 rays over its disc) at 256 x 144: measured 0.116 mean absolute error in the
    penumbrae and 0.77 % of pixels grossly wrong (|error| > 0.5), against 0.298 and 10.8 % with the scene's depth;
    0.041 and 0.08 % once the default range also ends where the scene does in the view (shadow.view_reach). PCF on
    the same view, for scale, 0.46-0.69 % wrong against hard shadows. Bounds: 2 % wrong and 0.2 of error."""
    from test_shadows import fence_scene

    w, h = 256, 144
    s, cam = fence_scene(400.0)
    cam.aspect = w / h
    direction = wc.sun_direction(math.radians(20), math.radians(10))
    ref = soft_reference(s, cam, w, h, direction, 0.00925, samples=32)
    ok = ~np.isnan(ref)
    v = renderers(w, h).render(s, cam, [wc.DirectionalLight(direction=direction)], outputs=("visibility",),
                               shadows=wc.ShadowConfig(shadow_mode="pcss")).visibility[0]
    gross = float((np.abs(v[ok] - ref[ok]) > 0.5).mean())
    penumbra = ok & (ref < 0.999)
    error = float(np.abs(v[penumbra] - ref[penumbra]).mean())
    assert gross < 0.02 and error < 0.2, (gross, error)
