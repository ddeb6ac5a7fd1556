"""Loading: hidden (zero-scale) nodes are skipped, and every failure is a SceneLoadError that names the file.

All files are generated here (GLB by hand, see test_uv_orientation.write_glb; OBJ as text; garbage bytes).
"""

from __future__ import annotations

import json
import struct
import warnings

import numpy as np
import pytest
from test_uv_orientation import QUAD_INDICES, QUAD_POSITIONS, QUAD_UVS, quadrant_image, write_glb

import wgpu_csm as wc
from wgpu_csm.scene import SceneFileNotFoundError


def glb(path, extra_nodes=None, first_node=None, material=None):
    write_glb(path, QUAD_POSITIONS, QUAD_UVS, QUAD_INDICES, quadrant_image(), node_extra=extra_nodes)
    if first_node is None and material is None:
        return path
    data = bytearray(path.read_bytes())
    js_len = struct.unpack_from("<I", data, 12)[0]
    doc = json.loads(bytes(data[20:20 + js_len]))
    if first_node is not None:
        doc["nodes"][0].update(first_node)
    if material is not None:
        doc["materials"][0].update(material)
    js = json.dumps(doc).encode()  # allow_nan: Python writes NaN, which Python's (and trimesh's) reader accepts
    js += b" " * ((-len(js)) % 4)
    rest = bytes(data[20 + js_len:])
    out = struct.pack("<III", 0x46546C67, 2, 12 + 8 + len(js) + len(rest)) + struct.pack("<II", len(js), 0x4E4F534A)
    path.write_bytes(out + js + rest)
    return path


def test_zero_scale_nodes_are_hidden_not_errors(tmp_path):
    path = glb(tmp_path / "hidden.glb", extra_nodes=[{"mesh": 0, "name": "gone", "scale": [0, 0, 0]},
                                                     {"mesh": 0, "name": "kept", "translation": [2, 0, 0]}])
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a zero scale is glTF's idiom for hiding: no warning either
        s = wc.load(path)
    assert s.instance_count == 2
    np.testing.assert_allclose(sorted(t[0, 3] for t in s.transforms), [0.0, 2.0])


def test_flattened_node_is_left_out_with_a_warning(tmp_path):
    path = glb(tmp_path / "flat.glb", extra_nodes=[{"mesh": 0, "name": "squashed", "scale": [1, 0, 1]}])
    with pytest.warns(UserWarning, match="squashed"):
        s = wc.load(path)
    assert s.instance_count == 1


def test_every_node_hidden_is_an_error_naming_the_file(tmp_path):
    path = glb(tmp_path / "allhidden.glb", first_node={"scale": [0, 0, 0]})
    with pytest.raises(wc.SceneLoadError, match=r"allhidden\.glb.*hidden"):
        wc.load(path)


def test_tiny_uniform_scale_is_not_hidden(tmp_path):
    # A micrometre scale is a real scale (the check is relative to the matrix's largest scale, not absolute).
    s = wc.load(glb(tmp_path / "micro.glb", first_node={"scale": [1e-6, 1e-6, 1e-6]}))
    assert s.instance_count == 1
    np.testing.assert_allclose(s.aabb.size, (2e-6, 2e-6, 0.0), rtol=1e-6)


@pytest.mark.parametrize(
    ("node", "message"),
    [({"matrix": [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, float("nan"), 0, 0, 1]}, "NaN"),
     ({"scale": [1e39, 1, 1]}, "float32"),
     ({"matrix": [1, 0, 0, 2, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]}, "affine")],
)
def test_bad_node_transform_names_file_and_node(tmp_path, node, message):
    path = glb(tmp_path / "badnode.glb", first_node=node)
    with pytest.raises(wc.SceneLoadError, match=rf"badnode\.glb.*quad.*{message}"):
        wc.load(path)


def test_bad_material_factor_names_file_and_material(tmp_path):
    path = glb(tmp_path / "badmat.glb", material={"alphaMode": "MASK", "alphaCutoff": 2.0})
    with pytest.raises(wc.SceneLoadError, match=r"badmat\.glb.*quadrants.*alpha_cutoff"):
        wc.load(path)


def test_missing_file_is_a_scene_load_error_and_a_file_not_found_error(tmp_path):
    with pytest.raises(SceneFileNotFoundError, match="missing.glb") as info:
        wc.load(tmp_path / "missing.glb")
    assert isinstance(info.value, wc.SceneLoadError) and isinstance(info.value, FileNotFoundError)


@pytest.mark.parametrize(
    ("name", "content", "message"),
    [
        ("garbage.glb", bytes(range(256)) * 4, "garbage.glb"),
        ("truncated.glb", None, "truncated.glb"),
        ("empty.glb", b"", "empty.glb"),
        ("nothing.obj", b"# nothing here\n", r"nothing\.obj.*no triangle"),
        ("points.obj", b"v 0 0 0\nv 1 0 0\n", r"points\.obj"),
        ("nan.obj", b"v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n", r"nan\.obj.*non-finite"),
        ("bad_index.obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n", r"bad_index\.obj"),
        ("model.xyzzy", b"solid\n", r"model\.xyzzy.*unsupported format 'xyzzy'"),
        ("noext", b"glTF", r"noext.*unsupported format"),
        ("text.glb", b"this is not a model\n" * 10, "text.glb"),
        ("text.ply", b"ply\nformat ascii 1.0\nelement vertex 3\nend_header\n0 0\n", "text.ply"),
        # trimesh said 'FileNotFoundError: model.gltf', a name the user never gave
        ("text.gltf", b"this is not JSON", r"could not read .*text\.gltf: not glTF JSON"),
        ("badjson.glb", b"glTF\x02\x00\x00\x00\x1f\x00\x00\x00\x0b\x00\x00\x00JSON{not json} ",
         r"badjson\.glb: its GLB JSON chunk is not valid JSON"),
        ("short.glb", b"glTF\x02\x00\x00\x00\x20\x00\x00\x00\x0f\x27\x00\x00JSON{}",
         r"short\.glb: a broken glTF container: a chunk at byte 12 declares 9999 bytes, past the file's end"),
        # a model no camera can frame: the error named a camera position, not the file
        ("huge.obj", b"v 0 0 0\nv 1e30 0 0\nv 0 1e30 0\nf 1 2 3\n", r"huge\.obj: the model reaches 1e\+30 m.*1e\+15"),
    ],
)
def test_broken_files_give_scene_load_errors_naming_the_file(tmp_path, name, content, message):
    path = tmp_path / name
    if content is None:
        glb(tmp_path / "whole.glb")
        content = (tmp_path / "whole.glb").read_bytes()[:200]
    path.write_bytes(content)
    with pytest.raises(wc.SceneLoadError, match=message):
        wc.load(path)


def test_folder_and_non_path_arguments(tmp_path):
    with pytest.raises(wc.SceneLoadError, match="not a file"):
        wc.load(tmp_path)
    with pytest.raises(wc.SceneLoadError, match="path"):
        wc.load(12345)  # type: ignore[arg-type]


def test_from_trimesh_rejects_other_objects():
    with pytest.raises(wc.SceneLoadError, match="trimesh"):
        wc.Scene.from_trimesh("not a mesh")


def _glb(doc: dict, bin_chunk: bytes) -> bytes:
    js = json.dumps(doc).encode()
    js += b" " * (-len(js) % 4)
    bin_chunk += b"\0" * (-len(bin_chunk) % 4)
    body = struct.pack("<II", len(js), 0x4E4F534A) + js + struct.pack("<II", len(bin_chunk), 0x004E4942) + bin_chunk
    return struct.pack("<III", 0x46546C67, 2, 12 + len(body)) + body


@pytest.mark.parametrize("break_it", ["missing file", "not an image", "bad source"])
def test_a_gltf_texture_that_cannot_be_read_warns(tmp_path, break_it):
    """trimesh drops a glTF texture it cannot read without a word, and the model rendered untextured unnoticed
    (found by an outside robustness check): the loader decodes each material's texture from the file's JSON and
    warns, naming the file and the materials. The Duck's own file loads without a warning."""
    from conftest import asset

    from wgpu_csm.scene import _gltf_document

    src = asset("Duck.glb")
    doc, bin_chunk = _gltf_document(src)
    image = doc["images"][0]
    if break_it == "missing file":
        doc["images"][0] = {"uri": "no_such_image.png"}
    elif break_it == "not an image":
        view = doc["bufferViews"][image["bufferView"]]
        start, n = view.get("byteOffset", 0), view["byteLength"]
        bin_chunk = bin_chunk[:start] + b"\x00" * n + bin_chunk[start + n:]
    else:
        doc["textures"][0]["source"] = 7
    path = tmp_path / "duck.glb"
    path.write_bytes(_glb(doc, bin_chunk))
    with pytest.warns(UserWarning, match="duck.glb: the base colour texture of 1 material.s. cannot be read"):
        s = wc.load(str(path))
    assert s.materials[0].base_color_texture is None
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert wc.load(src).materials[0].base_color_texture is not None


OBJ_TRIANGLE = "v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 0 1\nusemtl red\nf 1/1 2/2 3/3\n"


@pytest.mark.parametrize("break_it", ["no library", "no texture", "not an image", "options"])
def test_an_obj_material_that_cannot_be_read_warns(tmp_path, break_it):
    """trimesh skips a missing material library or diffuse texture of an OBJ silently (the model rendered grey or
    untextured unnoticed), and a map_Kd line with options (-s, -o) too: the loader warns, naming the file and what
    it could not read. The whole set, library and image, loads without a warning and textured."""
    from PIL import Image

    obj = tmp_path / "tri.obj"
    obj.write_text("mtllib tri.mtl\n" + OBJ_TRIANGLE)
    (tmp_path / "tri.mtl").write_text("newmtl red\nKd 1 0 0\nmap_Kd red.png\n")
    Image.new("RGB", (4, 4), (255, 0, 0)).save(tmp_path / "red.png")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        texture = wc.load(obj).materials[0].base_color_texture
    assert texture is not None and (texture[..., :3] == (255, 0, 0)).all()
    message = r"tri\.obj: cannot read texture 'red\.png' of material 'red'"
    if break_it == "no library":
        (tmp_path / "tri.mtl").unlink()
        message = r"tri\.obj: cannot read material library 'tri\.mtl' \(not found\)"
    elif break_it == "no texture":
        (tmp_path / "red.png").unlink()
    elif break_it == "not an image":
        (tmp_path / "red.png").write_bytes(b"not a png")
    else:
        (tmp_path / "tri.mtl").write_text("newmtl red\nKd 1 0 0\nmap_Kd -s 1 1 1 red.png\n")
        message = r"tri\.obj: cannot read texture '-s 1 1 1 red\.png' of material 'red'"
    with pytest.warns(UserWarning, match=message):
        s = wc.load(obj)
    if break_it == "no library":  # trimesh's default material (a 2 x 2 grey image), not the library's red
        assert s.materials[0].base_color[:3] != (1.0, 0.0, 0.0)
    else:
        assert s.materials[0].base_color[:3] == (1.0, 0.0, 0.0) and s.materials[0].base_color_texture is None
