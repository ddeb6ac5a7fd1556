"""Scene: meshes, materials, instances, bounds, loading through trimesh (hierarchy, textures), bad files."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from conftest import asset, translate
from PIL import Image

import wgpu_csm as wc


def test_mesh_computes_missing_normals_and_validates():
    m = wc.Mesh([[0, 0, 0], [1, 0, 0], [0, 0, -1]], [0, 1, 2])
    np.testing.assert_allclose(m.normals, [[0, 1, 0]] * 3, atol=1e-6)
    assert m.uvs.shape == (3, 2)
    with pytest.raises(ValueError, match="non-finite"):
        wc.Mesh([[0, 0, 0], [1, np.nan, 0], [0, 0, 1]], [0, 1, 2])
    with pytest.raises(ValueError, match="indices"):
        wc.Mesh([[0, 0, 0], [1, 0, 0], [0, 0, 1]], [0, 1, 3])
    with pytest.raises(ValueError, match="multiple of 3"):
        wc.Mesh([[0, 0, 0], [1, 0, 0], [0, 0, 1]], [0, 1])
    with pytest.raises(ValueError, match="uvs"):
        wc.Mesh([[0, 0, 0], [1, 0, 0], [0, 0, 1]], [0, 1, 2], uvs=[[0, 0]])


def test_mesh_owns_read_only_arrays():
    """A renderer uploads a mesh once and caches its bounds: an edit in place would leave a stale image, so the
    mesh's arrays are its own copies, read-only, and cannot be replaced."""
    pos = np.array([[0, 0, 0], [1, 0, 0], [0, 0, -1]], np.float32)
    idx = np.array([0, 1, 2], np.uint32)
    nrm = np.array([[0, 1, 0]] * 3, np.float32)
    uv = np.zeros((3, 2), np.float32)
    m = wc.Mesh(pos, idx, nrm, uv)
    for name, given in (("positions", pos), ("indices", idx), ("normals", nrm), ("uvs", uv)):
        arr = getattr(m, name)
        assert not arr.flags.writeable and not np.may_share_memory(arr, given), name
        with pytest.raises(ValueError, match="read-only"):
            arr[0] = 1
        with pytest.raises(AttributeError, match=f"Mesh.{name} cannot be replaced.*new Mesh"):
            setattr(m, name, given)
    with pytest.raises(AttributeError, match="aabb"):
        m.aabb = wc.AABB((0, 0, 0), (1, 1, 1))
    pos[0, 0] = 5.0  # the caller's array stays its own, writable
    assert m.positions[0, 0] == 0.0 and m.aabb.max[0] == 1.0
    m.name = "renamed"  # other attributes stay assignable
    assert "renamed" in repr(m)


@pytest.mark.parametrize("mesh", [wc.box(1.0), wc.box((0.5, 2, 1)), wc.sphere(0.7), wc.plane(3.0)])
def test_builders_wind_counter_clockwise_outward(mesh):
    t = mesh.indices.reshape(-1, 3)
    p = mesh.positions
    face_n = np.cross(p[t[:, 1]] - p[t[:, 0]], p[t[:, 2]] - p[t[:, 0]])
    vertex_n = mesh.normals[t].mean(axis=1)
    assert np.all(np.einsum("ij,ij->i", face_n, vertex_n) > 0)


def test_material_validation():
    with pytest.raises(ValueError, match="alpha_mode"):
        wc.Material(alpha_mode="CUTOUT")
    with pytest.raises(ValueError, match="roughness"):
        wc.Material(roughness=1.5)
    with pytest.raises(ValueError, match="base_color"):
        wc.Material(base_color=(1, 0))
    assert wc.Material(alpha_mode="mask").alpha_mode == "MASK"
    tex = wc.Material(base_color_texture=np.zeros((4, 4, 3), np.uint8)).base_color_texture
    assert tex.shape == (4, 4, 4) and tex.dtype == np.uint8 and np.all(tex[..., 3] == 255)
    bad = np.full((2, 2, 3), 0.5)
    bad[0, 0, 1] = np.nan  # turned black in silence before
    with pytest.raises(ValueError, match="base_color_texture: a float image must hold finite values"):
        wc.Material(base_color_texture=bad)
    for shape in ((0, 0, 4), (2, 2, 5)):  # the message named only (H, W, 3|4), though grey images are taken too
        with pytest.raises(ValueError, match=r"an \(H, W\) or \(H, W, 1-4\) image of at least 1 x 1 pixels"):
            wc.Material(base_color_texture=np.zeros(shape, np.uint8))


def test_instances_share_meshes_and_bounds_cover_them():
    s = wc.Scene()
    cube = wc.box(1.0)
    for i in range(5):
        s.add(cube, None, translate(i * 2.0, 0, 0))
    assert len(s.meshes) == 1 and s.instance_count == 5
    np.testing.assert_allclose(s.aabb.min, [-0.5, -0.5, -0.5])
    np.testing.assert_allclose(s.aabb.max, [8.5, 0.5, 0.5])
    v = s.version
    s.set_transform(4, translate(20, 0, 0))
    assert s.version > v
    np.testing.assert_allclose(s.aabb.max, [20.5, 0.5, 0.5])
    with pytest.raises(IndexError):
        s.set_transform(5, np.eye(4))
    with pytest.raises(ValueError, match="transform"):
        s.add(cube, None, np.full((4, 4), np.nan))
    with pytest.raises(ValueError, match="singular"):
        s.add(cube, None, np.diag([1.0, 0.0, 1.0, 1.0]))


def test_a_mesh_box_holds_the_vertices_its_triangles_use(renderers):
    # Found by an outside check: one unused vertex 5e5 m away stretched the mesh's box, the shadow range followed it
    # and the cube's shadow vanished (0 of 38 ground pixels). Closed form: the box is the used vertices' own; and the
    # image with the stray vertex is the image without it, bit for bit.
    cube = wc.box(1.0)
    stray = wc.Mesh(np.vstack([cube.positions, [[5e5, 0, 0]]]), cube.indices)
    np.testing.assert_array_equal(stray.aabb.min, [-0.5] * 3)
    np.testing.assert_array_equal(stray.aabb.max, [0.5] * 3)
    cam = wc.Camera(position=(0, 6, 8), aspect=4 / 3)
    cam.look_at((0, 0, 0))
    sun = wc.DirectionalLight(direction=(0.3, -1.0, 0.2))
    frames = []
    for mesh in (cube, stray):
        s = wc.Scene()
        s.add(wc.plane(20.0))
        s.add(mesh, None, np.array([[1, 0, 0, 0], [0, 1, 0, 0.5], [0, 0, 1, 0], [0, 0, 0, 1.0]]))
        np.testing.assert_allclose(s.instance_vertex_aabbs()[1][1], [0.5, 1.0, 0.5])
        frames.append(renderers(80, 60).render(s, cam, [sun], outputs=("visibility",)).visibility)
    assert (frames[0][0] < 0.5).sum() > 0
    np.testing.assert_array_equal(frames[0], frames[1])


def test_empty_scene_has_empty_bounds():
    s = wc.Scene()
    assert s.aabb.is_empty and s.instance_count == 0


def _textured_quad(size=1.0) -> trimesh.Trimesh:
    h = size / 2
    verts = np.array([[-h, 0, -h], [-h, 0, h], [h, 0, h], [h, 0, -h]], float)
    faces = np.array([[0, 1, 2], [0, 2, 3]])
    uv = np.array([[0, 1], [0, 0], [1, 0], [1, 1]], float)
    img = Image.fromarray(np.dstack([np.full((8, 8), 255, np.uint8), np.zeros((8, 8), np.uint8),
                                     np.zeros((8, 8), np.uint8), np.full((8, 8), 255, np.uint8)]), "RGBA")
    mat = trimesh.visual.material.PBRMaterial(baseColorTexture=img, metallicFactor=0.0, roughnessFactor=0.7)
    return trimesh.Trimesh(verts, faces, visual=trimesh.visual.TextureVisuals(uv=uv, material=mat), process=False)


def test_gltf_round_trip_keeps_hierarchy_transforms_and_texture(tmp_path):
    ts = trimesh.Scene()
    quad = _textured_quad()
    parent = translate(5, 0, 0)
    ts.add_geometry(quad, node_name="a", geom_name="quad", transform=parent)
    # "b" is a child of "a" drawing the same mesh: world transform = parent @ local
    ts.graph.update(frame_from="a", frame_to="b", matrix=translate(0, 2, 0), geometry="quad")
    path = tmp_path / "two.glb"
    ts.export(path)
    s = wc.load(path)
    assert s.instance_count == 2 and len(s.meshes) == 1, "one shared mesh, two instances"
    np.testing.assert_allclose(sorted(t[1, 3] for t in s.transforms), [0.0, 2.0])
    np.testing.assert_allclose([t[0, 3] for t in s.transforms], [5.0, 5.0])
    mat = s.materials[0]
    assert mat.base_color_texture is not None and mat.base_color_texture.shape == (8, 8, 4)
    assert mat.base_color_texture[0, 0, 0] == 255 and mat.base_color_texture[0, 0, 1] == 0
    assert mat.roughness == pytest.approx(0.7)


def test_obj_and_ply_load(tmp_path):
    box = trimesh.creation.box((1, 2, 3))
    for ext in ("obj", "ply"):
        path = tmp_path / f"box.{ext}"
        box.export(path)
        s = wc.load(path)
        np.testing.assert_allclose(s.aabb.size, (1, 2, 3), atol=1e-6)


def test_bad_files_give_clear_errors(tmp_path):
    with pytest.raises(FileNotFoundError, match="not found"):
        wc.load(tmp_path / "missing.glb")
    junk = tmp_path / "junk.glb"
    junk.write_bytes(b"glTF\x02\x00\x00\x00garbage")
    with pytest.raises(wc.SceneLoadError, match="junk.glb"):
        wc.load(junk)
    empty = tmp_path / "empty.obj"
    empty.write_text("# nothing\n")
    with pytest.raises(wc.SceneLoadError):
        wc.load(empty)


def test_shared_assets_load():
    truck = wc.load(asset("CesiumMilkTruck.glb"))
    assert truck.instance_count >= 4 and any(m.base_color_texture is not None for m in truck.materials)
    alpha = wc.load(asset("AlphaBlendModeTest.glb"))
    modes = {m.alpha_mode for m in alpha.materials}
    assert modes == {"OPAQUE", "MASK", "BLEND"}
    assert {m.alpha_cutoff for m in alpha.materials if m.alpha_mode == "MASK"} >= {0.25, 0.75}


def test_scene_meshes_and_materials_cannot_be_changed_behind_the_renderer():
    """A renderer uploads a scene's meshes and materials once and follows the scene by ``version``: replacing an
    entry of ``scene.materials`` left the image stale, byte for byte (found by an outside robustness check). The
    lists refuse changes in place and the attributes replacement; a pickled copy (a Dask worker's) is the same."""
    import pickle

    s = wc.Scene(meshes=[wc.box(1.0)])
    s.add(wc.box(1.0), wc.Material(name="red", base_color=(1, 0, 0)))
    changes = [lambda: s.materials.__setitem__(0, wc.Material()), lambda: s.meshes.append(wc.sphere()),
               lambda: s.materials.pop(), lambda: s.meshes.__delitem__(0), lambda: s.materials.extend([]),
               lambda: s.meshes.clear()]
    for change in changes:
        with pytest.raises(TypeError, match=r"Scene\.(meshes|materials) cannot be changed in place.*Scene\.add"):
            change()
    for name in ("meshes", "materials"):
        with pytest.raises(AttributeError, match=f"Scene.{name} cannot be replaced"):
            setattr(s, name, [])
    assert len(s.meshes) == 2 and len(s.materials) == 1 and s.instance_count == 1
    copy = pickle.loads(pickle.dumps(s))
    assert [m.name for m in copy.materials] == ["red"] and copy.instance_count == 1
    with pytest.raises(TypeError, match="Scene.materials cannot be changed"):
        copy.materials[0] = wc.Material()
    copy.add(wc.sphere(), wc.Material())  # adding stays open
    assert len(copy.meshes) == 3 and len(copy.materials) == 2
    copy.add(copy.meshes[0], copy.materials[0])  # the copy's own objects are found, not added a second time
    assert len(copy.meshes) == 3 and len(copy.materials) == 2 and copy.instance_count == 3


def test_pickled_meshes_and_boxes_stay_read_only():
    """Dask workers get pickled scenes: a copy's mesh arrays and bounds must be as frozen as the original's."""
    import copy
    import pickle

    m = wc.box(1.0)
    for twin in (pickle.loads(pickle.dumps(m)), copy.deepcopy(m)):
        assert np.array_equal(twin.positions, m.positions)
        for arr in (twin.positions, twin.normals, twin.uvs, twin.indices, twin.aabb.min, twin.aabb.max):
            assert not arr.flags.writeable
    given = np.zeros(3)
    box = wc.AABB(given, np.ones(3))
    given[0] = 5.0  # the caller's array is copied, not frozen
    assert box.min[0] == 0.0 and given.flags.writeable
