"""Camera: conventions, reverse-Z projection against the spec's formula, caching, framing, bad input."""

import math

import numpy as np
import pytest
from pyglm import glm

import wgpu_csm as wc


def project(cam: wc.Camera, p) -> np.ndarray:
    c = cam.view_projection @ np.append(np.asarray(p, float), 1.0)
    return c[:3] / c[3]


def test_projection_matches_spec_formula():
    cam = wc.Camera(fov=math.radians(60), near=0.1, far=1000.0, aspect=16 / 9)
    n, f = 0.1, 1000.0
    p = cam.projection
    t = 1.0 / math.tan(math.radians(30))
    expected = np.zeros((4, 4))
    expected[0, 0] = t / (16 / 9)
    expected[1, 1] = t
    expected[2, 2] = n / (f - n)
    expected[2, 3] = n * f / (f - n)
    expected[3, 2] = -1.0
    np.testing.assert_allclose(p, expected, rtol=0, atol=1e-12)
    # z_ndc = (A z_eye + B) / (-z_eye), A = n/(f-n), B = n f/(f-n), at several eye depths
    a, b = n / (f - n), n * f / (f - n)
    for z in (-0.1, -0.5, -3.0, -77.0, -1000.0):
        clip = p @ np.array([0.0, 0.0, z, 1.0])
        assert clip[2] / clip[3] == pytest.approx((a * z + b) / (-z), rel=1e-12)


def test_reverse_z_near_one_far_zero_monotonic():
    cam = wc.Camera(position=(1, 2, 3), yaw=0.4, pitch=-0.2, near=0.5, far=200.0)
    fwd = cam.forward()
    depths = [project(cam, cam.position + fwd * d)[2] for d in np.geomspace(0.5, 200.0, 50)]
    assert depths[0] == pytest.approx(1.0, abs=1e-9)
    assert depths[-1] == pytest.approx(0.0, abs=1e-9)
    assert np.all(np.diff(depths) < 0), "depth must decrease strictly with distance (reverse-Z)"
    # linearize_depth inverts it.
    for d in (0.5, 2.0, 50.0, 200.0):
        z = project(cam, cam.position + fwd * d)[2]
        assert cam.linearize_depth(z) == pytest.approx(d, rel=1e-9)


@pytest.mark.parametrize(
    ("yaw", "pitch", "forward"),
    [
        (0.0, 0.0, (0, 0, -1)),
        (math.pi / 2, 0.0, (1, 0, 0)),
        (math.pi, 0.0, (0, 0, 1)),
        (-math.pi / 2, 0.0, (-1, 0, 0)),
        (0.0, math.pi / 4, (0, math.sqrt(0.5), -math.sqrt(0.5))),
        (0.0, -math.pi / 3, (0, -math.sqrt(3) / 2, -0.5)),
    ],
)
def test_forward_right_conventions(yaw, pitch, forward):
    cam = wc.Camera(yaw=yaw, pitch=pitch)
    np.testing.assert_allclose(cam.forward(), forward, atol=1e-12)
    r = cam.right()
    assert r[1] == 0.0, "right() must stay horizontal"
    np.testing.assert_allclose(r, (math.cos(yaw), 0, math.sin(yaw)), atol=1e-12)
    assert abs(np.dot(r, cam.forward())) < 1e-12
    # up() is cross(right, forward), with a positive Y component (no roll, no flip)
    assert cam.up()[1] > 0


def test_view_matches_glm_look_at():
    cam = wc.Camera(position=(1.5, -2.0, 7.0), yaw=0.7, pitch=0.3)
    eye, target = cam.position, cam.position + cam.forward()
    g = glm.lookAtRH(glm.vec3(*eye), glm.vec3(*target), glm.vec3(0, 1, 0))
    expected = np.array(g.to_list()).T  # pyglm lists columns
    np.testing.assert_allclose(cam.view, expected, atol=1e-6)
    np.testing.assert_allclose(cam.view_projection, cam.projection @ cam.view, atol=1e-12)
    np.testing.assert_allclose(cam.inv_view_projection @ cam.view_projection, np.eye(4), atol=1e-9)


def test_matrices_cached_until_an_input_changes():
    cam = wc.Camera()
    v1, p1 = cam.view, cam.projection
    assert cam.view is v1 and cam.projection is p1, "unchanged inputs must reuse the cached matrices"
    cam.yaw = 0.3
    assert cam.view is not v1
    assert cam.projection is p1 or np.array_equal(cam.projection, p1)
    cam.near = 0.2
    assert not np.array_equal(cam.projection, p1)
    with pytest.raises(ValueError):
        cam.view[0, 0] = 5.0  # cached matrices are read-only


def test_basis_is_forward_right_up_and_follows_every_change():
    cam = wc.Camera(yaw=0.4, pitch=-0.2)
    for change in (lambda c: setattr(c, "yaw", -1.1), lambda c: setattr(c, "pitch", 0.7),
                   lambda c: c.look_at((3.0, -2.0, 1.0))):
        b = cam.basis()
        assert cam.basis() is b  # kept while nothing changes
        np.testing.assert_array_equal(b, np.stack([cam.forward(), cam.right(), cam.up()]))
        np.testing.assert_allclose(b @ b.T, np.eye(3), atol=1e-12)  # orthonormal rows
        change(cam)
        np.testing.assert_array_equal(cam.basis(), np.stack([cam.forward(), cam.right(), cam.up()]))


def test_focus_on_frames_the_whole_box():
    box = wc.AABB(np.array([-3.0, 0.0, -1.0]), np.array([5.0, 2.0, 4.0]))
    for yaw, pitch in ((0.0, -0.6), (1.2, -0.3), (-2.5, 0.4)):
        for aspect in (0.5, 1.0, 16 / 9):
            cam = wc.Camera(yaw=yaw, pitch=pitch, aspect=aspect)
            cam.focus_on(box)
            for corner in box.corners():
                ndc = project(cam, corner)
                assert np.all(np.abs(ndc[:2]) <= 1.0 + 1e-9), (yaw, pitch, aspect, ndc)
                assert 0.0 < ndc[2] < 1.0
            assert (cam.yaw, cam.pitch) == (yaw, pitch), "framing keeps the orientation"


def test_focus_on_degenerate_box_keeps_position():
    cam = wc.Camera(position=(1, 2, 3))
    cam.focus_on(wc.AABB(np.ones(3), np.ones(3)))
    np.testing.assert_array_equal(cam.position, (1, 2, 3))
    cam.focus_on(wc.AABB.empty())
    np.testing.assert_array_equal(cam.position, (1, 2, 3))


def test_look_at():
    cam = wc.Camera(position=(0, 5, 5))
    cam.look_at((0, 0, 0))
    np.testing.assert_allclose(cam.forward(), np.array([0, -1, -1]) / math.sqrt(2), atol=1e-12)


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"near": 0.0}, "near"),
        ({"near": -1.0}, "near"),
        ({"near": 10.0, "far": 5.0}, "far"),
        ({"far": 0.1}, "far"),
        ({"fov": 0.0}, "fov"),
        ({"fov": math.pi}, "fov"),
        ({"fov": float("nan")}, "fov"),
        ({"aspect": 0.0}, "aspect"),
        ({"aspect": -2.0}, "aspect"),
        ({"position": (0, float("inf"), 0)}, "position"),
        ({"position": (0, 1)}, "position"),
        ({"yaw": float("nan")}, "yaw"),
        ({"pitch": 2.0}, "pitch"),
    ],
)
def test_bad_input_names_the_parameter(kwargs, name):
    with pytest.raises(ValueError, match=name):
        wc.Camera(**kwargs)


def test_rejected_assignment_leaves_camera_unchanged():
    cam = wc.Camera(near=0.1, far=100.0)
    view = cam.view.copy()
    with pytest.raises(ValueError, match="far"):
        cam.far = 0.05
    with pytest.raises(ValueError, match="position"):
        cam.position = (float("nan"), 0, 0)
    assert cam.far == 100.0 and cam.near == 0.1
    np.testing.assert_array_equal(cam.view, view)
