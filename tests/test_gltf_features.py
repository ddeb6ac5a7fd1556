"""What a model file says that trimesh loses or misreads, judged by the file's own bytes or closed form (each found
by an outside check): flat normals where a glTF primitive has none, normalized integer UVs, percent-encoded URIs,
base colour factors beyond 8 bits, textured materials without a diffuse colour (OBJ, PLY), and a warning naming
every glTF feature that changes the look and is not drawn."""

from __future__ import annotations

import io
import json
import struct
import warnings

import numpy as np
import pytest
from conftest import asset
from PIL import Image

import wgpu_csm as wc

CUBE = np.array([[x, y, z] for x in (-0.5, 0.5) for y in (-0.5, 0.5) for z in (-0.5, 0.5)], np.float32)
# 12 outward-wound triangles over the 8 corners (index = 4 x + 2 y + z).
CUBE_FACES = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
                       [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]], np.uint16)
QUAD = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], np.float32)
QUAD_FACES = np.array([[0, 1, 2], [0, 2, 3]], np.uint16)
QUAD_UV = np.array([[0, 1], [1, 1], [1, 0], [0, 0]], np.float32)


def _png(colour=(255, 0, 0)) -> bytes:
    buf = io.BytesIO()
    Image.new("RGBA", (4, 4), (*colour, 255)).save(buf, format="PNG")
    return buf.getvalue()


class Gltf:
    """A minimal glTF 2.0 writer (from the spec, without trimesh): one buffer, accessors, one mesh of one
    primitive, one node; images embedded in the buffer or written beside a .gltf."""

    def __init__(self) -> None:
        self.binary = b""
        self.doc = {"asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0]}], "nodes": [{"mesh": 0}],
                    "meshes": [{"primitives": [{"attributes": {}}]}], "accessors": [], "bufferViews": []}

    def view(self, blob: bytes) -> int:
        self.doc["bufferViews"].append({"buffer": 0, "byteOffset": len(self.binary), "byteLength": len(blob)})
        self.binary += blob + b"\0" * ((-len(blob)) % 4)
        return len(self.doc["bufferViews"]) - 1

    def accessor(self, array: np.ndarray, kind: str, normalized: bool = False) -> int:
        component = {np.dtype(np.float32): 5126, np.dtype(np.uint16): 5123, np.dtype(np.uint8): 5121}[array.dtype]
        acc = {"bufferView": self.view(array.astype(array.dtype.newbyteorder("<")).tobytes()),
               "componentType": component, "count": len(array), "type": kind}
        if normalized:
            acc["normalized"] = True
        if kind == "VEC3" and array.dtype == np.float32:
            acc["min"], acc["max"] = array.min(axis=0).tolist(), array.max(axis=0).tolist()
        self.doc["accessors"].append(acc)
        return len(self.doc["accessors"]) - 1

    def primitive(self, positions, faces, **attributes) -> dict:
        prim = self.doc["meshes"][0]["primitives"][0]
        prim["attributes"]["POSITION"] = self.accessor(positions, "VEC3")
        prim["indices"] = self.accessor(faces.reshape(-1), "SCALAR")
        for name, (array, kind, normalized) in attributes.items():
            prim["attributes"][name] = self.accessor(array, kind, normalized)
        return prim

    def textured_material(self, image_uri: str | None = None, **material) -> None:
        image = {"uri": image_uri} if image_uri else {"bufferView": self.view(_png()), "mimeType": "image/png"}
        self.doc.update(images=[image], textures=[{"source": 0}])
        pbr = material.pop("pbr", {})
        self.doc["materials"] = [{"pbrMetallicRoughness": {"baseColorTexture": {"index": 0}, **pbr}, **material}]
        self.doc["meshes"][0]["primitives"][0]["material"] = 0

    def save_glb(self, path) -> None:
        self.doc["buffers"] = [{"byteLength": len(self.binary)}]
        js = json.dumps(self.doc).encode()
        js += b" " * ((-len(js)) % 4)
        with open(path, "wb") as fh:
            fh.write(struct.pack("<III", 0x46546C67, 2, 12 + 8 + len(js) + 8 + len(self.binary)))
            fh.write(struct.pack("<II", len(js), 0x4E4F534A) + js)
            fh.write(struct.pack("<II", len(self.binary), 0x004E4942) + self.binary)

    def save_gltf(self, path, bin_name: str, bin_uri: str) -> None:
        self.doc["buffers"] = [{"byteLength": len(self.binary), "uri": bin_uri}]
        (path.parent / bin_name).write_bytes(self.binary)
        path.write_text(json.dumps(self.doc))


def _load_quiet(path) -> wc.Scene:
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        return wc.load(path)


def test_a_gltf_primitive_without_normals_gets_flat_ones(tmp_path):
    # glTF 2.0: "When normals are not specified, client implementations MUST calculate flat normals". trimesh made
    # smooth ones: a cube's face shaded like a ball (normal.z 0.58-1 across one face). Closed form: each
    # triangle's normal is the axis its face looks along, outward.
    g = Gltf()
    g.primitive(CUBE, CUBE_FACES)
    g.save_glb(tmp_path / "cube.glb")
    mesh = _load_quiet(tmp_path / "cube.glb").meshes[0]
    tri = mesh.indices.reshape(-1, 3)
    corners = mesh.positions[tri]  # (12, 3, 3)
    centre = corners.mean(axis=1)
    axis = np.argmax(np.abs(centre), axis=1)
    expected = np.zeros((12, 3), np.float32)
    expected[np.arange(12), axis] = np.sign(centre[np.arange(12), axis])
    np.testing.assert_allclose(mesh.normals[tri], np.repeat(expected[:, None], 3, axis=1), atol=1e-6)
    np.testing.assert_array_equal(np.sort(np.unique(corners.reshape(-1, 3), axis=0), axis=0),
                                  np.sort(CUBE, axis=0))
    assert mesh.is_closed, "still one closed surface (its back faces may be culled from the shadow pass)"


@pytest.mark.parametrize("dtype, full", [(np.uint16, 65535), (np.uint8, 255)])
def test_normalized_integer_uvs_are_read_as_the_file_defines_them(tmp_path, dtype, full):
    # Core glTF 2.0 allows TEXCOORD_0 as normalized unsigned bytes or shorts; trimesh passed the integers on (the
    # UVs came out 65535 times too large). The file's own bytes, divided by the integer that means 1.0.
    raw = (QUAD_UV * full).astype(dtype)
    g = Gltf()
    g.primitive(QUAD, QUAD_FACES, NORMAL=(np.tile(np.float32([0, 0, 1]), (4, 1)), "VEC3", False),
                TEXCOORD_0=(raw, "VEC2", True))
    g.textured_material()
    g.save_glb(tmp_path / "quad.glb")
    mesh = _load_quiet(tmp_path / "quad.glb").meshes[0]
    np.testing.assert_array_equal(mesh.uvs, (raw / full).astype(np.float32))


def test_percent_encoded_uris_name_the_files_they_encode(tmp_path):
    # glTF URIs are RFC 3986: 'my data.bin' is written 'my%20data.bin'. trimesh looked for the encoded name: the
    # buffer failed to load, the image was dropped without a word.
    (tmp_path / "red texture.png").write_bytes(_png())
    g = Gltf()
    g.primitive(QUAD, QUAD_FACES, TEXCOORD_0=(QUAD_UV, "VEC2", False))
    g.textured_material(image_uri="red%20texture.png")
    g.save_gltf(tmp_path / "quad.gltf", "my data.bin", "my%20data.bin")
    scene = _load_quiet(tmp_path / "quad.gltf")
    texture = scene.materials[0].base_color_texture
    assert texture is not None and (texture[..., :3] == (255, 0, 0)).all()


def test_base_colour_factors_keep_the_files_precision(tmp_path):
    # trimesh keeps 8 bits of baseColorFactor: 0.002 became 0.0039 (96 % too bright), 0.01 became 0.0118.
    written = [0.01, 0.002, 0.3333, 0.5]
    g = Gltf()
    g.primitive(QUAD, QUAD_FACES, TEXCOORD_0=(QUAD_UV, "VEC2", False))
    g.textured_material(pbr={"baseColorFactor": written, "metallicFactor": 0.0})
    g.save_glb(tmp_path / "quad.glb")
    np.testing.assert_allclose(_load_quiet(tmp_path / "quad.glb").materials[0].base_color, written, rtol=1e-7)


@pytest.mark.parametrize("change, feature", [
    (lambda d: d["materials"][0]["pbrMetallicRoughness"].update(metallicRoughnessTexture={"index": 0}),
     "metallicRoughnessTexture"),
    (lambda d: d["materials"][0].update(normalTexture={"index": 0}), "normalTexture"),
    (lambda d: d["materials"][0].update(emissiveTexture={"index": 0}), "emissiveTexture"),
    (lambda d: d["materials"][0]["pbrMetallicRoughness"]["baseColorTexture"].update(texCoord=1), "texCoord"),
    (lambda d: (d["materials"][0]["pbrMetallicRoughness"]["baseColorTexture"].update(
        extensions={"KHR_texture_transform": {"scale": [0.5, 0.5]}}),
        d.update(extensionsUsed=["KHR_texture_transform"])), "KHR_texture_transform"),
    (lambda d: (d.update(samplers=[{"wrapS": 33071}]), d["textures"][0].update(sampler=0),
                d["accessors"][d["meshes"][0]["primitives"][0]["attributes"]["TEXCOORD_0"]].update(
                    min=[0.0, 0.0], max=[2.0, 1.0])), "wrap"),
    (lambda d: (d["materials"][0].update(extensions={"KHR_materials_emissive_strength": {"emissiveStrength": 4}}),
                d.update(extensionsUsed=["KHR_materials_emissive_strength"])), "KHR_materials_emissive_strength"),
])
def test_glTF_features_that_are_not_drawn_are_named(tmp_path, change, feature):
    g = Gltf()
    g.primitive(QUAD, QUAD_FACES, TEXCOORD_0=(QUAD_UV, "VEC2", False))
    g.textured_material(name="stone")
    change(g.doc)
    g.save_glb(tmp_path / "quad.glb")
    with pytest.warns(UserWarning, match=rf"quad\.glb: drawn without these glTF features.*{feature}.*stone"):
        wc.load(tmp_path / "quad.glb")


def test_vertex_colours_are_named_when_not_drawn(tmp_path):
    g = Gltf()
    colours = np.array([[1, 0, 0, 1], [0, 1, 0, 1], [0, 0, 1, 1], [1, 1, 1, 1]], np.float32)
    g.primitive(QUAD, QUAD_FACES, COLOR_0=(colours, "VEC4", False))
    g.save_glb(tmp_path / "quad.glb")
    with pytest.warns(UserWarning, match=r"vertex colours \(COLOR_0\)"):
        wc.load(tmp_path / "quad.glb")
    ply = tmp_path / "quad.ply"
    ply.write_text("ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
                   "property uchar red\nproperty uchar green\nproperty uchar blue\nelement face 1\n"
                   "property list uchar int vertex_indices\nend_header\n0 0 0 255 0 0\n1 0 0 0 255 0\n0 1 0 0 0 255\n"
                   "3 0 1 2\n")
    with pytest.warns(UserWarning, match=r"quad\.ply: vertex colours are not drawn"):
        wc.load(ply)


@pytest.mark.parametrize("name", ["Duck.glb", "CesiumMilkTruck.glb"])
def test_plain_models_load_without_warnings(name):
    _load_quiet(asset(name))


def test_textured_materials_without_a_diffuse_colour_show_their_texture(tmp_path):
    # An OBJ material with map_Kd but no Kd, and any textured PLY, came out at trimesh's placeholder grey (102/255,
    # 0.133 linear) times the texture: 13 % of it. A Kd given is kept.
    (tmp_path / "red.png").write_bytes(_png())
    obj = "v -1 -1 0\nv 1 -1 0\nv 1 1 0\nvt 0 0\nvt 1 0\nvt 1 1\nusemtl {m}\nf 1/1 2/2 3/3\n"
    (tmp_path / "a.mtl").write_text("newmtl plain\nmap_Kd red.png\nnewmtl tinted\nKd 0.4 0.4 0.4\nmap_Kd red.png\n")
    for material, expected in (("plain", 1.0), ("tinted", (0.4 + 0.055) / 1.055)):
        path = tmp_path / f"{material}.obj"
        path.write_text("mtllib a.mtl\n" + obj.format(m=material))
        mat = _load_quiet(path).materials[0]
        assert mat.base_color_texture is not None
        linear = expected if expected == 1.0 else expected ** 2.4
        np.testing.assert_allclose(mat.base_color[:3], linear, rtol=1e-5)
    ply = tmp_path / "quad.ply"
    ply.write_text("ply\nformat ascii 1.0\ncomment TextureFile red.png\nelement vertex 3\nproperty float x\n"
                   "property float y\nproperty float z\nproperty float s\nproperty float t\nelement face 1\n"
                   "property list uchar int vertex_indices\nend_header\n0 0 0 0 0\n1 0 0 1 0\n0 1 0 0 1\n3 0 1 2\n")
    mat = _load_quiet(ply).materials[0]
    assert mat.base_color_texture is not None and mat.base_color[:3] == (1.0, 1.0, 1.0)


def test_a_wrap_mode_inside_the_unit_square_is_not_warned_about(tmp_path):
    g = Gltf()
    g.primitive(QUAD, QUAD_FACES, TEXCOORD_0=(QUAD_UV, "VEC2", False))
    g.textured_material()
    g.doc.update(samplers=[{"wrapS": 33071, "wrapT": 33071, "magFilter": 9728}])
    g.doc["textures"][0]["sampler"] = 0
    g.doc["accessors"][g.doc["meshes"][0]["primitives"][0]["attributes"]["TEXCOORD_0"]].update(min=[0, 0], max=[1, 1])
    g.save_glb(tmp_path / "quad.glb")
    _load_quiet(tmp_path / "quad.glb")


def test_normalized_uvs_inside_the_unit_square_are_not_warned_about_and_sparse_accessors_are(tmp_path):
    # A second read found both: min/max of a normalized accessor hold the stored integers (255 means 1.0), and a
    # sparse accessor (trimesh draws its base values) went unnamed.
    g = Gltf()
    g.primitive(QUAD, QUAD_FACES, TEXCOORD_0=((QUAD_UV * 255).astype(np.uint8), "VEC2", True))
    g.textured_material()
    g.doc.update(samplers=[{"wrapS": 33071, "wrapT": 33071}])
    g.doc["textures"][0]["sampler"] = 0
    g.doc["accessors"][g.doc["meshes"][0]["primitives"][0]["attributes"]["TEXCOORD_0"]].update(min=[0, 0],
                                                                                               max=[255, 255])
    g.save_glb(tmp_path / "quad.glb")
    _load_quiet(tmp_path / "quad.glb")
    position = g.doc["accessors"][g.doc["meshes"][0]["primitives"][0]["attributes"]["POSITION"]]
    position["sparse"] = {"count": 1,
                          "indices": {"bufferView": g.view(np.uint16([0]).tobytes()), "componentType": 5123},
                          "values": {"bufferView": g.view(np.float32([[0, 0, 1]]).tobytes())}}
    g.save_glb(tmp_path / "sparse.glb")
    with pytest.warns(UserWarning, match=r"sparse accessors \(their base values are drawn\) \(POSITION of mesh"):
        wc.load(tmp_path / "sparse.glb")
