"""Camera parameters in other tools' conventions (wgpu_csm.conventions), checked against the rendered image:
markers at known world points are found where OpenCV's K and world_to_camera put them."""

from __future__ import annotations

import math

import numpy as np
import pytest

import wgpu_csm as wc
from wgpu_csm import conventions

W, H = 160, 120
POINTS = np.array([[0.0, 0.0, 0.0], [1.2, 0.4, -0.5], [-1.0, -0.3, 0.8], [0.3, 0.9, 1.1], [-0.7, 0.6, -1.2]])


def marker_scene(radius=0.1):
    s = wc.Scene()
    ball = wc.sphere(radius, segments=24, rings=12)
    for p in POINTS:
        t = np.eye(4)
        t[:3, 3] = p
        s.add(ball, wc.Material(), t)
    return s


@pytest.mark.parametrize("pose", [((3.0, 1.5, 4.0), 50), ((-4.0, 2.5, -2.0), 35), ((0.5, 4.0, 0.2), 55)])
def test_known_points_land_where_opencv_k_and_extrinsics_put_them(renderers, pose):
    position, fov_deg = pose
    r = renderers(W, H)
    cam = wc.Camera(position=position, fov=math.radians(fov_deg), aspect=W / H)
    cam.look_at((0.0, 0.2, 0.0))
    f = r.render(marker_scene(), cam, [wc.DirectionalLight()], shadows=None, outputs=("instance_id", "depth"))
    K = conventions.intrinsics(cam, W, H)
    w2c = conventions.world_to_camera_opencv(cam)
    rows, cols = np.mgrid[0:H, 0:W]
    errors = []
    for k, p in enumerate(POINTS):
        pc = w2c @ np.append(p, 1.0)
        assert pc[2] > 0, "OpenCV cameras look along +z"
        u, v = (K @ (pc[:3] / pc[2]))[:2]
        mask = f.instance_id == k + 1
        assert mask.sum() >= 4, "marker visible"
        # The centroid of a small sphere's pixels is its centre's projection (perspective shifts it by well under
        # 0.1 px at these sizes); half a pixel is the bound the conventions must meet.
        cu, cv = cols[mask].mean(), rows[mask].mean()
        assert abs(cu - u) < 0.5 and abs(cv - v) < 0.5, (k, (cu, cv), (u, v))
        errors += [cu - u, cv - v]
        # Planar depth at the marker's nearest pixel is the OpenCV z of the sphere's near surface.
        near = f.depth[mask].min()
        assert pc[2] - 0.1 - 0.02 < near <= pc[2], (near, pc[2])
    # Measured: centroid errors up to 0.19 px, mean |error| 0.07 px. A half-pixel slip in the principal point (the
    # classic convention bug) would move every marker by 0.5 px and the mean past 0.3.
    assert np.mean(np.abs(errors)) < 0.15, np.round(errors, 3)


def test_camera_to_world_is_the_pose_and_transforms_json_agrees():
    cams = []
    for az in (0.0, 1.3, 2.9):
        c = wc.Camera(position=(4 * math.cos(az), 1.5, 4 * math.sin(az)), fov=math.radians(45), aspect=W / H)
        c.look_at((0, 0, 0))
        cams.append(c)
    tj = conventions.transforms_json(cams, W, H, [f"{i:05d}_color.png" for i in range(3)],
                                     depth_file_paths=[f"{i:05d}_depth.png" for i in range(3)], depth_unit_scale=0.001)
    assert tj["w"] == W and tj["h"] == H and tj["cx"] == W / 2 and tj["cy"] == H / 2
    assert tj["fl_x"] == pytest.approx((W / 2) / math.tan(tj["camera_angle_x"] / 2))
    assert tj["fl_y"] == pytest.approx((H / 2) / math.tan(math.radians(45) / 2))
    for cam, fr in zip(cams, tj["frames"], strict=True):
        c2w = np.array(fr["transform_matrix"])
        np.testing.assert_allclose(c2w[:3, 3], cam.position, atol=1e-12)  # the pose's translation
        np.testing.assert_allclose(-c2w[:3, 2], cam.forward(), atol=1e-12)  # OpenGL: looks along -z
        np.testing.assert_allclose(c2w[:3, 1] @ np.cross(cam.right(), cam.forward()), 1.0, atol=1e-12)
        # nerfstudio's pixel centres sit at +0.5: a world point projects to the same pixel in both conventions.
        p = np.array([0.3, 0.2, -0.1, 1.0])
        pc = np.linalg.inv(c2w) @ p  # OpenGL camera space
        u_ns = tj["fl_x"] * pc[0] / -pc[2] + tj["cx"] - 0.5
        v_ns = -tj["fl_y"] * pc[1] / -pc[2] + tj["cy"] - 0.5
        K, w2c = conventions.intrinsics(cam, W, H), conventions.world_to_camera_opencv(cam)
        q = w2c @ p
        u_cv, v_cv = (K @ (q[:3] / q[2]))[:2]
        assert u_ns == pytest.approx(u_cv) and v_ns == pytest.approx(v_cv)
        assert fr["depth_file_path"].endswith("_depth.png")
    with pytest.raises(ValueError, match="fov"):
        cams[1].fov = math.radians(60)
        conventions.transforms_json(cams, W, H, ["a", "b", "c"])
