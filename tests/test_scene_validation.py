"""Mesh, Material and Scene inputs: each bad one raises ValueError (TypeError for a wrong type) naming the array,
field or argument, and a rejected call changes nothing."""

from __future__ import annotations

import math

import numpy as np
import pytest

import wgpu_csm as wc
from wgpu_csm._validate import WrongTypeError

NAN, INF = float("nan"), float("inf")

# ---- meshes ---------------------------------------------------------------------------------------------------


TRI = [[0, 0, 0], [1, 0, 0], [0, 0, -1]]


@pytest.mark.parametrize(
    ("kwargs", "error", "message"),
    [({"positions": "abc"}, TypeError, "positions"),
     ({"positions": [[0, 0, 0], [1, 0, 0], [0, 0, 1e39]]}, ValueError, "positions beyond float32"),
     ({"positions": [[0, 0], [1, 0], [0, 1]]}, ValueError, r"positions must be an \(N, 3\) array"),
     ({"indices": [0, 1, 2.5]}, ValueError, "indices must be whole numbers"),
     ({"indices": [0, 1, NAN]}, ValueError, "indices"),
     ({"indices": [0, 1, -1]}, ValueError, r"indices must be in \[0, 2\]"),
     ({"indices": ["a", "b", "c"]}, TypeError, "indices"),
     ({"indices": [True, False, True]}, TypeError, "indices"),
     ({"normals": [[0, 1, 0], [0, 1, 0], [0, INF, 0]]}, ValueError, "non-finite"),
     ({"normals": [[0, 1, 0]]}, ValueError, "normals shape"),
     ({"uvs": [[0, 0], [1, 0], [NAN, 0]]}, ValueError, "uvs"),
     ({"uvs": "uv"}, TypeError, "uvs")],
)
def test_mesh_arguments(kwargs, error, message):
    args = {"positions": TRI, "indices": [0, 1, 2]} | kwargs
    with pytest.raises(error, match=message):
        wc.Mesh(**args)


def test_mesh_normals_normalised_without_overflow():
    # float32 (1e30, 1e30, 1e30) has a float32 norm of inf: the normal became zero. Scaled first, it is exact.
    m = wc.Mesh(TRI, [0, 1, 2], normals=np.full((3, 3), 1e30, np.float32))
    np.testing.assert_allclose(m.normals, np.full((3, 3), 1 / math.sqrt(3)), rtol=1e-6)
    m = wc.Mesh(TRI, np.array([0.0, 1.0, 2.0]), normals=[[0, 0, 0], [0, 2, 0], [0, 1e-40, 0]])
    np.testing.assert_allclose(m.normals, [[0, 1, 0]] * 3, atol=1e-7)  # zero row recomputed from the face


# ---- materials ------------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("kwargs", "error", "message"),
    [({"base_color": (255, 0, 0)}, ValueError, r"base_color must be 3 or 4 .*\[0, 1\]"),
     ({"base_color": (NAN, 0, 0)}, ValueError, "base_color"),
     ({"base_color": (-0.1, 0, 0)}, ValueError, "base_color"),
     ({"base_color": "red"}, TypeError, "base_color"),
     ({"metallic": -0.5}, ValueError, r"metallic must be in \[0, 1\]"),
     ({"metallic": NAN}, ValueError, "metallic"),
     ({"roughness": None}, TypeError, "roughness"),
     ({"roughness": "0.5"}, TypeError, "roughness"),
     ({"alpha_cutoff": INF}, ValueError, "alpha_cutoff"),
     ({"alpha_mode": 2}, TypeError, "alpha_mode"),
     ({"double_sided": "no"}, TypeError, "double_sided must be True or False"),
     ({"double_sided": 1}, TypeError, "double_sided"),
     ({"emissive": (1e7, 0, 0)}, ValueError, "emissive"),
     ({"emissive": (-1, 0, 0)}, ValueError, "emissive"),
     ({"base_color_texture": "tex.png"}, TypeError, "base_color_texture"),
     ({"base_color_texture": np.zeros((4, 4, 5))}, ValueError, "base_color_texture"),
     ({"base_color_texture": np.zeros((0, 4, 3))}, ValueError, "base_color_texture"),
     ({"base_color_texture": np.zeros((2, 2, 3), complex)}, TypeError, "base_color_texture")],
)
def test_material_arguments(kwargs, error, message):
    with pytest.raises(error, match=message):
        wc.Material(**kwargs)


def test_material_texture_conversions():
    t16 = np.full((2, 2, 3), 65535, np.uint16)
    assert np.all(wc.Material(base_color_texture=t16).base_color_texture[..., :3] == 255), "16-bit white is white"
    la = np.zeros((2, 2, 2), np.uint8)
    la[..., 0], la[..., 1] = 100, 50
    tex = wc.Material(base_color_texture=la).base_color_texture
    np.testing.assert_array_equal(tex[0, 0], (100, 100, 100, 50))
    mine = np.zeros((2, 2, 4), np.uint8)
    mat = wc.Material(base_color_texture=mine)
    mine[...] = 255  # the caller's array stays theirs: the material holds its own copy
    assert mat.base_color_texture.max() == 0


# ---- scenes ---------------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("transform", "error", "message"),
    [(np.full((4, 4), NAN), ValueError, "transform must be finite"),
     (np.diag([1.0, 1.0, 1.0, INF]), ValueError, "transform"),
     (np.diag([1e39, 1, 1, 1]), ValueError, "float32"),
     (np.eye(3), ValueError, r"4x4 matrix, got shape \(3, 3\)"),
     ("identity", TypeError, "transform"),
     ([[1, 0, 0, 0]] * 3 + [[5, 0, 0, 1]], ValueError, "affine.*transposed"),
     (np.diag([1.0, 0.0, 1.0, 1.0]), ValueError, "singular")],
)
def test_scene_transforms(transform, error, message):
    s = wc.Scene()
    with pytest.raises(error, match=message):
        s.add(wc.box(1.0), None, transform)
    assert s.instance_count == 0 and not s.meshes and not s.materials, "a rejected add changes nothing"
    s.add(wc.box(1.0))
    v = s.version
    with pytest.raises(error, match=message):
        s.set_transform(0, transform)
    assert s.version == v
    np.testing.assert_array_equal(s.transforms[0], np.eye(4))


def test_scene_add_and_set_transform_arguments():
    s = wc.Scene()
    with pytest.raises(TypeError, match="mesh must be a wgpu_csm.Mesh"):
        s.add("box")
    with pytest.raises(TypeError, match="material must be"):
        s.add(wc.box(1.0), "red")
    assert not s.meshes, "a rejected material must not leave its mesh behind"
    s.add(wc.box(1.0))
    with pytest.raises(TypeError, match="instance must be an integer"):
        s.set_transform(0.0, np.eye(4))
    with pytest.raises(IndexError, match="instance"):
        s.set_transform(1, np.eye(4))
    with pytest.raises(TypeError, match=r"meshes\[0\]"):
        wc.Scene(meshes=["box"])


def test_wrong_type_error_is_both_kinds():
    assert issubclass(WrongTypeError, TypeError) and issubclass(WrongTypeError, ValueError)


@pytest.mark.parametrize(
    ("build", "kwargs", "error", "message"),
    [(wc.plane, {"size": "abc"}, TypeError, "size must be 1 or 2 finite numbers"),
     (wc.plane, {"size": (1, 2, 3)}, ValueError, "size"),
     (wc.plane, {"size": -1.0}, ValueError, "size must be > 0"),
     (wc.plane, {"size": NAN}, ValueError, "size"),
     (wc.box, {"size": (1, 0, 1)}, ValueError, "size must be > 0"),
     (wc.box, {"size": None}, TypeError, "size"),
     (wc.sphere, {"radius": "big"}, TypeError, "radius"),
     (wc.sphere, {"radius": INF}, ValueError, "radius"),
     (wc.sphere, {"segments": 3.5}, TypeError, r"segments must be an integer in \[3, 4096\]"),
     (wc.sphere, {"rings": 1}, ValueError, r"rings must be an integer in \[2, 4096\]")],
)
def test_builders_name_their_arguments(build, kwargs, error, message):
    with pytest.raises(error, match=message):
        build(**kwargs)


def test_builders_accept_per_axis_sizes():
    np.testing.assert_allclose(wc.plane((2, 3)).aabb.size, (2, 0, 3))
    np.testing.assert_allclose(wc.box((1, 2, 3)).aabb.size, (1, 2, 3))
    np.testing.assert_allclose(wc.box(1e-6).aabb.size, (1e-6,) * 3, rtol=1e-6)
