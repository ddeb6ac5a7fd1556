"""Camera inputs: each bad one raises ValueError (TypeError for a wrong type) naming the argument and its range,
the camera unchanged; framing (focus_on, look_at) has no absolute size floor."""

from __future__ import annotations

import math

import numpy as np
import pytest

import wgpu_csm as wc

NAN, INF = float("nan"), float("inf")


# ---- camera ---------------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("kwargs", "error", "message"),
    [({"position": "abc"}, TypeError, "position must be 3 finite numbers"),
     ({"position": None}, TypeError, "position"),
     ({"position": (1, 2, "x")}, TypeError, "position"),
     ({"position": (1e16, 0, 0)}, ValueError, r"position.*\[-1e\+15, 1e\+15\]"),
     ({"yaw": "left"}, TypeError, "yaw"),
     ({"yaw": None}, TypeError, "yaw"),
     ({"yaw": INF}, ValueError, "yaw must be a finite number"),
     ({"pitch": math.pi / 2}, ValueError, r"pitch must be in \(-1.5708, 1.5708\) radians"),
     ({"pitch": "up"}, TypeError, "pitch"),
     ({"fov": 1e-9}, ValueError, r"fov must be in \[1e-06, 3.14159\] radians"),
     ({"fov": "wide"}, TypeError, "fov"),
     ({"near": 1e-13}, ValueError, r"near must be in \[1e-12, 1e\+15\] metres"),
     ({"near": NAN}, ValueError, "near"),
     ({"near": None}, TypeError, "near"),
     ({"far": 1e16}, ValueError, r"far must be in \[1e-12, 1e\+15\]"),
     ({"far": INF}, ValueError, "far"),
     ({"near": 1.0, "far": 1.0}, ValueError, "far must be > near"),
     ({"aspect": 1e-5}, ValueError, r"aspect must be in \[0.0001, 10000\]"),
     ({"aspect": "16:9"}, TypeError, "aspect"),
     ({"aspect": True}, TypeError, "aspect")],
)
def test_camera_arguments(kwargs, error, message):
    with pytest.raises(error, match=message):
        wc.Camera(**kwargs)
    cam = wc.Camera()
    before = repr(cam)
    with pytest.raises(error):
        for k, v in kwargs.items():
            setattr(cam, k, v)
    if len(kwargs) == 1:
        assert repr(cam) == before, "a rejected assignment leaves the camera unchanged"


def test_camera_look_at_and_focus_on_arguments():
    cam = wc.Camera(position=(1e-7, 0, 0))
    cam.look_at((0, 0, 0))  # 0.1 micrometre away: a real direction, no absolute floor
    np.testing.assert_allclose(cam.forward(), (-1, 0, 0), atol=1e-12)
    with pytest.raises(ValueError, match="target must differ"):
        cam.look_at((1e-7, 0, 0))
    with pytest.raises(TypeError, match="target"):
        cam.look_at("origin")
    with pytest.raises(TypeError, match="aabb"):
        cam.focus_on((0, 0, 0))


@pytest.mark.parametrize("size", [1e-6, 1e-3, 1.0, 1e4])
@pytest.mark.parametrize(("yaw", "pitch", "aspect"), [(0.0, -0.4, 4 / 3), (2.2, 0.3, 0.5)])
def test_focus_on_fills_the_view_at_any_size(size, yaw, pitch, aspect):
    centre = np.array([3.0, -2.0, 1.0]) * size
    box = wc.AABB(centre - np.array([0.5, 0.3, 0.2]) * size, centre + np.array([0.5, 0.3, 0.2]) * size)
    cam = wc.Camera(yaw=yaw, pitch=pitch, aspect=aspect)  # default near 0.1 m, far 1000 m
    cam.focus_on(box)
    ndc = []
    for corner in box.corners():
        c = cam.view_projection @ np.append(corner, 1.0)
        ndc.append(c[:3] / c[3])
    ndc = np.array(ndc)
    assert np.all(np.abs(ndc[:, :2]) <= 1.0 + 1e-9), "every corner in view"
    assert np.all((ndc[:, 2] > 0.0) & (ndc[:, 2] < 1.0)), "between the near and far planes (reverse-Z: 1..0)"
    # Filling the view: the bounding sphere touches the narrower field of view, so the box (inside the sphere)
    # spans at least a third of it. A camera left 1000 m away (the old 1 mm floor) spans ~0 for 1e-6 m.
    assert np.max(np.abs(ndc[:, :2])) > 0.3, np.max(np.abs(ndc[:, :2]))
    assert (cam.yaw, cam.pitch) == (yaw, pitch)
