"""Shadow layers no visible surface reads (plan.idle_shadow_layers): the receiver test against sampled points of the
boxes, and on the GPU that skipping them changes no pixel even when the skipped layers hold another view's maps."""

from __future__ import annotations

import math

import numpy as np

import wgpu_csm as wc
from wgpu_csm.shadow import cascade_depth_ranges, pssm_splits, slices_with_receivers


def _visible_depths(camera, points):
    """Planar view depths of the points inside the camera's frustum (the unwidened one)."""
    rel = points - camera.position
    depth = rel @ camera.forward()
    tan_half = math.tan(camera.fov / 2.0)
    x, y = rel @ camera.right(), rel @ camera.up()
    inside = (depth > camera.near) & (np.abs(x) <= depth * tan_half * camera.aspect) & (np.abs(y) <= depth * tan_half)
    return depth[inside]


def test_a_slice_said_empty_holds_no_visible_point_of_any_box():
    # Judge: points sampled densely in each box (a 9^3 lattice: corners, faces, interior), kept where the camera
    # sees them; the cascade of every such point must be one the test calls used. The converse (used but empty) is
    # allowed, the test being conservative, but over these views it must find empty slices at all.
    empty = 0
    t = np.linspace(0.0, 1.0, 9)
    grid = np.stack(np.meshgrid(t, t, t, indexing="ij"), -1).reshape(-1, 3)
    for seed in range(40):
        rng = np.random.default_rng(seed)
        cam = wc.Camera(position=rng.uniform(-5, 5, 3) + (0, 6, 0), yaw=rng.uniform(-3, 3),
                        pitch=rng.uniform(-1.4, 0.3), fov=math.radians(rng.uniform(30, 90)),
                        aspect=rng.uniform(0.5, 2.0), near=0.1)
        centres = rng.uniform(-15, 15, (12, 3)) * (1, 0.3, 1)
        sizes = rng.uniform(0.2, 4.0, (12, 3))
        lo, hi = centres - sizes / 2, centres + sizes / 2
        ranges = cascade_depth_ranges(cam.near, pssm_splits(cam.near, 40.0, 4, 0.75), 0.1)
        used = slices_with_receivers(cam, ranges, lo, hi)
        empty += int(np.sum(~used))
        for a, b in zip(lo, hi, strict=True):
            depths = _visible_depths(cam, a + grid * (b - a))
            for c, (start, end) in enumerate(ranges):
                if np.any((depths >= start) & (depths <= end)):
                    assert used[c], f"seed {seed}: cascade {c} holds a visible point but was called empty"
    assert empty >= 10, empty


def test_a_view_from_above_leaves_the_first_cascades_idle():
    # Eye 8 m above a ground looking down at 22 degrees (the matched benchmark's view): the nearest visible ground
    # is ~8.8 m away, so the slices nearer than that hold no surface.
    cam = wc.Camera(position=(0, 8, 20), fov=math.radians(60), aspect=16 / 9, near=0.1)
    cam.look_at((0, 0, 0))
    lo, hi = np.array([[-20.0, 0.0, -20.0]]), np.array([[20.0, 0.0, 20.0]])
    ranges = cascade_depth_ranges(0.1, [4.14, 9.35, 20.3, 60.0], 0.1)
    assert slices_with_receivers(cam, ranges, lo, hi).tolist() == [False, True, True, True]
    assert slices_with_receivers(cam, ranges, lo[:0], hi[:0]).tolist() == [False] * 4


def _scene():
    s = wc.Scene()
    s.add(wc.plane(40.0), wc.Material(base_color=(0.6, 0.6, 0.6, 1.0), roughness=0.9))
    for x in (-6.0, -2.0, 2.0, 6.0):
        for z in (-6.0, 0.0, 6.0):
            t = np.eye(4)
            t[:3, 3] = (x, 0.75, z)
            s.add(wc.box(1.5), wc.Material(base_color=(0.8, 0.3, 0.2, 1.0)), t)
    return s


def test_skipped_layers_are_never_read(renderers):
    # View A (eye near the ground) uses every cascade; view B (high above, looking down) leaves cascade 0 idle, so
    # its layer still holds A's map. B's image must equal B rendered by a renderer whose layer 0 never held
    # anything: bit for bit, since the same pipelines draw the same maps for the cascades B reads.
    scene, sun = _scene(), wc.DirectionalLight(direction=(-0.4, -1.0, -0.3))
    shadows = wc.ShadowConfig(resolution=1024, max_distance=40.0)
    near_view = wc.Camera(position=(0.5, 1.2, 4.0), fov=math.radians(60), aspect=4 / 3)
    near_view.look_at((0, 0.5, 0))
    high_view = wc.Camera(position=(0, 9, 14), fov=math.radians(60), aspect=4 / 3)
    high_view.look_at((0, 0, 0))
    r = renderers(160, 120)
    r.render(scene, near_view, [sun], shadows=shadows)
    assert r.last_timings["shadow_maps_drawn"] == 4
    b = r.render(scene, high_view, [sun], shadows=shadows, outputs=("color", "visibility", "cascade"))
    assert r.last_timings["shadow_maps_drawn"] < 4
    assert 0 not in np.unique(b.cascade)
    fresh = wc.Renderer(160, 120, msaa=r.msaa, environment=None, background=r.background, dither=False)
    ref = fresh.render(scene, high_view, [sun], shadows=shadows, outputs=("color", "visibility", "cascade"))
    np.testing.assert_array_equal(b.color, ref.color)
    np.testing.assert_array_equal(b.visibility, ref.visibility)
    fresh.release()
