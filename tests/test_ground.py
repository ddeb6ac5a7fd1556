"""A ground for loaded models (sized and placed from the model's box), found again when a scene has one, and
left out of the box that framing uses; the shared first views (model three-quarter view, demo view, sun)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import asset

import wgpu_csm as wc


def model_scene() -> wc.Scene:
    """A loaded-model stand-in: a post and a box, above nothing."""
    s = wc.Scene()
    s.add(wc.box((0.4, 2.0, 0.4)), wc.Material(base_color=(0.8, 0.2, 0.2, 1)), np.diag([1.0, 1, 1, 1]))
    t = np.eye(4)
    t[:3, 3] = (1.5, 1.0, -0.5)
    s.add(wc.box(0.5), None, t)
    return s


def test_add_ground_sizes_and_places_the_plane_from_the_model():
    s = model_scene()
    box = s.aabb
    g = wc.add_ground(s)
    assert g == 2 and s.instance_count == 3
    lo, hi = s.instance_aabbs()
    extent = float(np.max(box.size))
    np.testing.assert_allclose(hi[g, [0, 2]] - lo[g, [0, 2]], 4 * extent)
    np.testing.assert_allclose((lo[g] + hi[g])[[0, 2]] / 2, box.center[[0, 2]])
    assert box.min[1] - 1e-3 < lo[g, 1] < box.min[1], "just under the model's lowest point"
    assert s.materials[s.material_ids[g]].name == "ground"
    assert wc.find_ground(s) == g, "found again: a second viewer adds no second ground"
    np.testing.assert_allclose(wc.model_bounds(s).min, box.min)
    np.testing.assert_allclose(wc.model_bounds(s).max, box.max)
    np.testing.assert_allclose(wc.model_bounds(s, exclude=None).max[[0, 2]], hi[g, [0, 2]])
    with pytest.raises(ValueError, match="empty"):
        wc.add_ground(wc.Scene())
    with pytest.raises(ValueError, match="size_factor"):
        wc.add_ground(s, size_factor=0)


def test_the_ground_meets_a_rotated_model_at_its_lowest_vertex(renderers):
    # Found by an outside check: the ground went under the instance boxes (each mesh's box transformed), which a
    # rotation inflates: a sphere turned 45 degrees floated 0.2 m above its ground, the milk truck (rotated wheel
    # nodes) 7 cm. Judged by closed form (a sphere's lowest point is its centre minus its radius, whatever the
    # rotation; a UV sphere's ring vertices lie within 1 - cos(pi / 16) of it) and by trimesh's own bounds of the
    # file's vertices.
    s = wc.Scene()
    c, sn = math.cos(math.pi / 4), math.sin(math.pi / 4)
    t = np.array([[c, -sn, 0, 0], [sn, c, 0, 0.5], [0, 0, 1, 0], [0, 0, 0, 1]])
    s.add(wc.sphere(0.5), None, t)
    assert s.aabb.min[1] < -0.2, "the conservative box (what culling uses) is inflated"
    g = wc.add_ground(s)
    top = s.instance_aabbs()[1][g, 1]
    assert -0.5 * (1 - math.cos(math.pi / 16)) - 1e-3 < top <= 0.0
    # The rest of the library knows that ground by the same boxes (a second read found it lost: find_ground None,
    # model_bounds framing the ground, and the ground drawn into the maps because the sphere's inflated box reached
    # below it).
    assert wc.find_ground(s) == g
    np.testing.assert_allclose(wc.model_bounds(s).min[1], top, atol=1e-3)
    assert wc.model_bounds(s).size[0] < 1.01
    with pytest.raises(ValueError, match="exclude"):
        wc.model_bounds(s, exclude=5)
    with pytest.raises(ValueError, match="exclude"):
        wc.model_bounds(s, exclude="grund")

    import trimesh

    truck = wc.load(asset("CesiumMilkTruck.glb"))
    lowest = trimesh.load(asset("CesiumMilkTruck.glb"), force="scene").bounds[0, 1]
    g = wc.add_ground(truck)
    gap = lowest - truck.instance_aabbs()[1][g, 1]
    assert 0.0 < gap < 1e-3, gap  # the ground's 1e-4-of-the-diagonal hair below the wheels
    assert wc.find_ground(truck) == g and np.max(wc.model_bounds(truck).size) < 5.0

    from wgpu_csm.plan import layer_casters

    r = renderers(32, 24)
    r.render(truck, wc.model_view(wc.model_bounds(truck), aspect=4 / 3), [wc.DirectionalLight()])
    casters, _ = layer_casters(truck, r._scene_gpu(truck), [np.array([0.3, -1.0, 0.2])], *truck.instance_aabbs())
    assert not casters[0, g], "a ground with the whole truck above it casts nothing: it is not drawn into the maps"


def test_find_ground_knows_the_demo_scene_and_not_a_model():
    demo = wc.demo_scene()
    assert wc.find_ground(demo) == 0
    assert wc.model_bounds(demo).size[0] < 8, "the demo's objects, not its 24 m ground"
    assert wc.find_ground(model_scene()) is None
    assert wc.find_ground(wc.Scene()) is None


def test_a_loaded_model_casts_its_shadow_on_the_ground(renderers):
    s = model_scene()
    box = s.aabb
    cam = wc.model_view(box, aspect=4 / 3)
    r = renderers(96, 72)

    def shadow_on_ground():
        f = r.render(s, cam, [wc.sun_for(cam)], outputs=("visibility", "normal"))
        return int(((f.visibility[0] < 0.5) & (f.normal[..., 1] > 0.99)).sum())

    assert shadow_on_ground() == 0, "without a ground the shadow falls nowhere"
    wc.add_ground(s)
    assert shadow_on_ground() > 30, "with it, the shadow falls where the camera sees it"


def test_viewer_adds_a_ground_to_a_model_and_frames_the_model():
    from wgpu_csm.viewer import Viewer

    s = model_scene()
    box = s.aabb
    v = Viewer(s, size=(160, 90))
    assert v.ground_instance == 2 and s.instance_count == 3
    np.testing.assert_allclose(v.model_box.max, box.max)
    assert v.controller.focus_target is v.model_box
    Viewer(s, size=(160, 90))
    assert s.instance_count == 3, "the ground is found, not added twice"
    bare = model_scene()
    assert Viewer(bare, size=(160, 90), ground=False).ground_instance is None and bare.instance_count == 2
    demo = wc.demo_scene()
    assert Viewer(demo, size=(160, 90)).ground_instance == 0 and demo.instance_count == 7


def test_model_view_is_three_quarter_front_and_fits_the_box():
    box = wc.AABB(np.array([-1.0, 0, -0.5]), np.array([1.0, 1, 0.5]))
    cam = wc.model_view(box, aspect=16 / 9)
    assert cam.yaw == pytest.approx(math.radians(-45)) and cam.pitch == pytest.approx(math.radians(-25))
    offset = cam.position - box.center
    assert offset[0] > 0 and offset[2] > 0, "seen from +X and +Z: the front of models facing +Z or +X"
    ndc = [cam.view_projection @ np.append(c, 1) for c in box.corners()]
    ndc = np.array([p[:3] / p[3] for p in ndc])
    assert np.abs(ndc[:, :2]).max() <= 1.0 and np.abs(ndc[:, :2]).max() > 0.85


def test_demo_view_is_shared_and_its_sun_lights_what_the_camera_sees():
    scene, cam, sun = wc.demo_view(aspect=16 / 9)
    assert wc.find_ground(scene) == 0
    np.testing.assert_allclose(cam.position, (-4.5, 4.5, 7.5))
    np.testing.assert_allclose(sun.direction, wc.sun_for(cam).direction)
    # Behind the camera's right shoulder: light travels away from the camera and to its left.
    assert sun.direction @ cam.forward() > 0 and sun.direction @ cam.right() < 0 and sun.direction[1] < 0


def test_the_milk_truck_gets_a_ground_and_a_visible_shadow(renderers):
    s = wc.load(asset("CesiumMilkTruck.glb"))
    box = s.aabb
    wc.add_ground(s)
    cam = wc.model_view(box, aspect=4 / 3)
    f = renderers(96, 72).render(s, cam, [wc.sun_for(cam)], outputs=("visibility",))
    assert (f.visibility[0] < 0.5).mean() > 0.03


def test_scene_add_ground_is_the_public_helper():
    s = wc.Scene()
    s.add(wc.box(1.0), wc.Material())
    k = s.add_ground()
    assert k == 1 and wc.find_ground(s) == k


@pytest.mark.parametrize("offset", [1e4, 1e8, 1e12])
def test_model_view_frames_a_far_model_as_the_same_model_at_the_origin(offset):
    """fit_box solves relative to the box's centre: at 1e12 m the planes' offsets are ~1e12 and its slack test
    passed a position that cut the model off (|NDC y| 2.97 instead of 0.88; found by an outside robustness check)."""
    box = wc.AABB(np.array([-1.0, -1.0, 0.0]), np.array([1.0, 1.0, 0.0]))
    far = wc.AABB(box.min + (offset, 0, 0), box.max + (offset, 0, 0))

    def extent(b):
        cam = wc.model_view(b, aspect=4 / 3)
        h = np.hstack([b.corners(), np.ones((8, 1))]) @ cam.view_projection.T
        return cam.position - b.center, np.abs(h[:, :2] / h[:, 3:]).max(axis=0)

    (p0, e0), (p1, e1) = extent(box), extent(far)
    np.testing.assert_allclose(p1, p0, atol=1e-3 * max(1.0, offset * 1e-12))
    np.testing.assert_allclose(e1, e0, atol=1e-3)
    assert np.all(e1 <= 1.0)


def test_a_box_no_camera_can_frame_is_refused_naming_the_box():
    """A box so large or far that the camera would stand beyond camera.MAX_COORD: the error said only that a
    camera 'position must be in [-1e+15, 1e+15]', with no word of the box; the controller's F key and the
    viewer's first view go through the same fit_box."""
    huge = wc.AABB(np.zeros(3), np.full(3, 1e30))
    with pytest.raises(ValueError, match=r"cannot frame a box \(1e\+30, 1e\+30, 1e\+30\) m in size.*1e\+15"):
        wc.model_view(huge)
    cam = wc.Camera(position=(0, 0, 5))
    with pytest.raises(ValueError, match="cannot frame a box"):
        wc.fit_box(cam, huge)
    assert np.array_equal(cam.position, (0, 0, 5))
    edge = wc.AABB(np.array([9e14, 0.0, 0.0]), np.array([9.9e14, 1.0, 1.0]))  # framed from inside the range
    assert np.all(np.abs(wc.model_view(edge).position) <= 1e15)
