"""Texture orientation: glTF's v is top-down (WebGPU's), trimesh's is bottom-up (OpenGL's, OBJ's).

The loader must hand WebGPU the file's own UVs (glTF: bit for bit), so an image's top-left corner lands top-left
on screen. The files here are written by hand (GLB JSON + binary chunk, OBJ text) and read back by an
independent parser, so no part of the check goes through trimesh.
"""

from __future__ import annotations

import json
import math
import struct

import numpy as np
import pytest
import trimesh
from conftest import asset
from PIL import Image

import wgpu_csm as wc

# Quadrant colours of the test image (8x8 RGBA): top-left red, top-right green, bottom-left blue,
# bottom-right white. Any flip or mirror of the UVs moves red out of the top-left corner.
QUADRANTS = {"top_left": (255, 0, 0), "top_right": (0, 255, 0), "bottom_left": (0, 0, 255),
             "bottom_right": (255, 255, 255)}

# A quad in the XY plane facing +Z: top-left, top-right, bottom-left, bottom-right corners.
QUAD_POSITIONS = np.array([[-1, 1, 0], [1, 1, 0], [-1, -1, 0], [1, -1, 0]], np.float32)
# glTF UVs (top-down: v = 0 is the image's top row). Inset from the corners by odd amounts below 0.5, where
# trimesh's float32 flip (1 - v) rounds: a loader that flips trimesh's values back cannot reproduce these bits.
QUAD_UVS = np.array([[0.0123, 0.0311], [0.9871, 0.0123], [0.0311, 0.9871], [0.9689, 0.9777]], np.float32)
QUAD_INDICES = np.array([0, 2, 1, 1, 2, 3], np.uint16)  # counter-clockwise seen from +Z


def quadrant_image(size: int = 8) -> np.ndarray:
    img = np.zeros((size, size, 4), np.uint8)
    h = size // 2
    img[:h, :h, :3] = QUADRANTS["top_left"]
    img[:h, h:, :3] = QUADRANTS["top_right"]
    img[h:, :h, :3] = QUADRANTS["bottom_left"]
    img[h:, h:, :3] = QUADRANTS["bottom_right"]
    img[..., 3] = 255
    return img


def _png_bytes(img: np.ndarray) -> bytes:
    import io

    buf = io.BytesIO()
    Image.fromarray(img, "RGBA").save(buf, format="PNG")
    return buf.getvalue()


def write_glb(path, positions, uvs, indices, image, node_extra: list | None = None) -> None:
    """A minimal GLB 2.0: one mesh (POSITION, NORMAL, TEXCOORD_0, indices), one textured PBR material, one node
    (plus ``node_extra`` nodes drawing the same mesh). Written from the glTF spec, without trimesh."""
    normals = np.tile(np.array([0, 0, 1], np.float32), (len(positions), 1))
    png = _png_bytes(image)
    blobs = [positions.astype("<f4").tobytes(), normals.astype("<f4").tobytes(), uvs.astype("<f4").tobytes(),
             indices.astype("<u2").tobytes(), png]
    views, offset = [], 0
    binary = b""
    for blob in blobs:
        views.append({"buffer": 0, "byteOffset": offset, "byteLength": len(blob)})
        pad = (-len(blob)) % 4
        binary += blob + b"\0" * pad
        offset += len(blob) + pad
    n = len(positions)
    doc = {
        "asset": {"version": "2.0"},
        "scene": 0,
        "scenes": [{"nodes": list(range(1 + len(node_extra or [])))}],
        "nodes": [{"mesh": 0, "name": "quad"}] + list(node_extra or []),
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0, "NORMAL": 1, "TEXCOORD_0": 2}, "indices": 3,
                                    "material": 0}]}],
        "materials": [{"name": "quadrants", "pbrMetallicRoughness": {
            "baseColorTexture": {"index": 0}, "metallicFactor": 0.0, "roughnessFactor": 1.0}}],
        "textures": [{"source": 0, "sampler": 0}],
        "samplers": [{"magFilter": 9728, "minFilter": 9728}],
        "images": [{"bufferView": 4, "mimeType": "image/png"}],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": n, "type": "VEC3",
             "min": positions.min(axis=0).tolist(), "max": positions.max(axis=0).tolist()},
            {"bufferView": 1, "componentType": 5126, "count": n, "type": "VEC3"},
            {"bufferView": 2, "componentType": 5126, "count": n, "type": "VEC2"},
            {"bufferView": 3, "componentType": 5123, "count": len(indices), "type": "SCALAR"},
        ],
        "bufferViews": views[:3] + [dict(views[3], target=34963)] + views[4:],
        "buffers": [{"byteLength": len(binary)}],
    }
    doc["bufferViews"][0]["target"] = doc["bufferViews"][1]["target"] = doc["bufferViews"][2]["target"] = 34962
    js = json.dumps(doc).encode()
    js += b" " * ((-len(js)) % 4)
    total = 12 + 8 + len(js) + 8 + len(binary)
    with open(path, "wb") as fh:
        fh.write(struct.pack("<III", 0x46546C67, 2, total))
        fh.write(struct.pack("<II", len(js), 0x4E4F534A) + js)
        fh.write(struct.pack("<II", len(binary), 0x004E4942) + binary)


def read_glb_texcoords(path) -> list[np.ndarray]:
    """Every primitive's TEXCOORD_0 as stored in a GLB (JSON chunk + BIN chunk), float32, honouring byteStride."""
    with open(path, "rb") as fh:
        data = fh.read()
    magic, _, _ = struct.unpack_from("<III", data, 0)
    assert magic == 0x46546C67
    js_len, _ = struct.unpack_from("<II", data, 12)
    doc = json.loads(data[20:20 + js_len])
    bin_off = 20 + js_len
    bin_len, _ = struct.unpack_from("<II", data, bin_off)
    binary = data[bin_off + 8:bin_off + 8 + bin_len]
    out = []
    for mesh in doc["meshes"]:
        for prim in mesh["primitives"]:
            if "TEXCOORD_0" not in prim["attributes"]:
                continue
            acc = doc["accessors"][prim["attributes"]["TEXCOORD_0"]]
            view = doc["bufferViews"][acc["bufferView"]]
            assert acc["componentType"] == 5126 and acc["type"] == "VEC2"
            start = view.get("byteOffset", 0) + acc.get("byteOffset", 0)
            stride = view.get("byteStride", 8)
            out.append(np.array([struct.unpack_from("<2f", binary, start + i * stride) for i in range(acc["count"])],
                                np.float32))
    return out


@pytest.fixture
def quad_glb(tmp_path):
    path = tmp_path / "quad.glb"
    write_glb(path, QUAD_POSITIONS, QUAD_UVS, QUAD_INDICES, quadrant_image())
    return path


def test_glb_uvs_are_the_files_own_bits(quad_glb):
    stored = read_glb_texcoords(quad_glb)
    assert len(stored) == 1
    np.testing.assert_array_equal(stored[0], QUAD_UVS)  # the writer and the independent reader agree
    mesh = wc.load(quad_glb).meshes[0]
    # Exact: glTF's top-down v is WebGPU's, so the loaded UVs must be the accessor's float32 values, bit for bit.
    np.testing.assert_array_equal(mesh.uvs.view(np.uint32), stored[0].view(np.uint32))
    # The loaded texture is the image as stored: row 0 is its top row (red on the left).
    tex = wc.load(quad_glb).materials[0].base_color_texture
    np.testing.assert_array_equal(tex, quadrant_image())
    # Why exactness needed more than a flip: undoing trimesh's float32 "1 - v" loses bits for v < 0.5.
    flipped_back = np.float32(1.0) - (np.float32(1.0) - QUAD_UVS[:, 1])
    assert np.any(flipped_back != QUAD_UVS[:, 1]), "the test UVs must include values the float32 flip rounds"


def _quadrant_pixels(renderers, scene, w=64, h=48):
    r = renderers(w, h)
    cam = wc.Camera(position=(0, 0, 2.5), fov=math.radians(60), aspect=w / h)
    light = wc.DirectionalLight(direction=(0, 0, -1), intensity=3.0)
    frame = r.render(scene, cam, [light], shadows=None, outputs=("color",))
    px = {}
    for name, (x, y) in {"top_left": (-0.5, 0.5), "top_right": (0.5, 0.5), "bottom_left": (-0.5, -0.5),
                         "bottom_right": (0.5, -0.5)}.items():
        clip = cam.view_projection @ np.array([x, y, 0.0, 1.0])
        ndc = clip[:2] / clip[3]
        col = int((ndc[0] + 1) / 2 * w)
        row = int((1 - ndc[1]) / 2 * h)  # row 0 = top of the image
        px[name] = frame.color[row, col, :3].astype(int)
    return px


def _assert_quadrants(px):
    # Each quadrant centre is 8+ pixels from any colour edge at this size, so it shows its texel's colour under
    # a head-on white light: the dominant channel must be the texture's (>= 100 of 255 above the others), and
    # the white quadrant must have every channel within 40 of the others.
    for name, want in QUADRANTS.items():
        got = px[name]
        if want == (255, 255, 255):
            assert got.min() > 100 and got.max() - got.min() < 40, (name, got)
        else:
            c = int(np.argmax(want))
            others = [got[i] for i in range(3) if i != c]
            assert got[c] - max(others) >= 100, (name, got, "UVs flipped or mirrored?")


def test_glb_texture_renders_upright(renderers, quad_glb):
    _assert_quadrants(_quadrant_pixels(renderers, wc.load(quad_glb)))


def test_obj_texture_renders_upright(renderers, tmp_path):
    # OBJ's vt is bottom-up (v = 0 is the image's bottom row, as in OpenGL; Wavefront's convention, which
    # trimesh keeps as is): the same quad needs vt = 1 - v.
    Image.fromarray(quadrant_image(), "RGBA").save(tmp_path / "quadrants.png")
    (tmp_path / "quad.mtl").write_text("newmtl quadrants\nKd 1 1 1\nmap_Kd quadrants.png\n")
    lines = ["mtllib quad.mtl", "usemtl quadrants"]
    lines += [f"v {x} {y} {z}" for x, y, z in QUAD_POSITIONS]
    lines += [f"vt {float(u)!r} {1.0 - float(v)!r}" for u, v in QUAD_UVS.astype(np.float64)]
    tri = QUAD_INDICES.reshape(-1, 3) + 1
    lines += [f"f {a}/{a} {b}/{b} {c}/{c}" for a, b, c in tri]
    (tmp_path / "quad.obj").write_text("\n".join(lines) + "\n")
    scene = wc.load(tmp_path / "quad.obj")
    mesh = scene.meshes[0]
    # trimesh may reorder vertices: compare UVs per position. 1 - (1 - v) in float64, then float32: within one
    # float32 rounding (6e-8) of the intended v.
    for p, uv in zip(QUAD_POSITIONS, QUAD_UVS, strict=True):
        i = int(np.argmin(np.linalg.norm(mesh.positions - p, axis=1)))
        np.testing.assert_allclose(mesh.uvs[i], uv, rtol=0, atol=1e-7)
    _assert_quadrants(_quadrant_pixels(renderers, scene))


def test_round_trip_through_trimesh_export_is_exact(tmp_path, quad_glb):
    extra = [{"mesh": 0, "name": "moved", "translation": [3.0, 0.5, -2.0], "scale": [0.5, 0.5, 0.5]}]
    src = tmp_path / "two.glb"
    write_glb(src, QUAD_POSITIONS, QUAD_UVS, QUAD_INDICES, quadrant_image(), node_extra=extra)
    first = wc.load(src)
    out = tmp_path / "exported.glb"
    first.to_trimesh(as_scene=True).export(out)
    # The exported file holds the same UV bits (trimesh's export flips back in float64, which is exact).
    for stored in read_glb_texcoords(out):
        np.testing.assert_array_equal(stored.view(np.uint32), QUAD_UVS.view(np.uint32))
    again = wc.load(out)
    assert again.instance_count == first.instance_count == 2
    order_a = np.argsort(first.transforms[:, 0, 3])
    order_b = np.argsort(again.transforms[:, 0, 3])
    np.testing.assert_array_equal(again.transforms[order_b], first.transforms[order_a])
    for ma, mb in zip(first.meshes, again.meshes, strict=True):
        np.testing.assert_array_equal(mb.uvs.view(np.uint32), ma.uvs.view(np.uint32))
        np.testing.assert_array_equal(mb.positions, ma.positions)
        np.testing.assert_array_equal(mb.indices, ma.indices)
        np.testing.assert_allclose(mb.normals, ma.normals, rtol=0, atol=1e-7)
    a, b = first.materials[0], again.materials[0]
    np.testing.assert_array_equal(b.base_color_texture, a.base_color_texture)
    # trimesh stores baseColorFactor as 8-bit RGBA: factors survive to half a step of 1/255.
    np.testing.assert_allclose(b.base_color, a.base_color, rtol=0, atol=0.5 / 255 + 1e-12)
    assert (b.metallic, b.roughness, b.alpha_mode, b.double_sided) == (a.metallic, a.roughness, a.alpha_mode,
                                                                      a.double_sided)
    # The flat, world-space Trimesh carries the UVs too, in trimesh's bottom-up convention.
    flat = first.to_trimesh()
    np.testing.assert_array_equal(np.float32(1.0) - flat.visual.uv[:4, 1].astype(np.float32),
                                  np.float32(1.0) - (np.float32(1.0) - QUAD_UVS[:, 1]))


def test_round_trip_keeps_alpha_modes_and_instancing(tmp_path):
    s = wc.Scene()
    tex = quadrant_image()
    tex[..., 3] = np.linspace(0, 255, 8, dtype=np.uint8)[None, :]
    masked = wc.Material(base_color_texture=tex, alpha_mode="MASK", alpha_cutoff=0.25, double_sided=True,
                         emissive=(0.5, 0.25, 0.0), name="masked")
    blend = wc.Material(base_color=(0.2, 0.4, 0.6, 0.5), alpha_mode="BLEND", name="glass")
    quad = wc.plane(2.0)
    for x in (0.0, 3.0):
        t = np.eye(4)
        t[0, 3] = x
        s.add(quad, masked, t)
    s.add(wc.box(1.0), blend)
    path = tmp_path / "modes.glb"
    s.to_trimesh(as_scene=True).export(path)
    back = wc.load(path)
    assert back.instance_count == 3
    assert sorted(m.alpha_mode for m in back.materials) == ["BLEND", "MASK"]
    m = next(m for m in back.materials if m.alpha_mode == "MASK")
    assert m.alpha_cutoff == pytest.approx(0.25) and m.double_sided
    np.testing.assert_allclose(m.emissive, (0.5, 0.25, 0.0), rtol=0, atol=1e-6)
    np.testing.assert_array_equal(m.base_color_texture, tex)
    quad_mesh = next(mm for mm in back.meshes if mm.vertex_count == 4)
    np.testing.assert_array_equal(quad_mesh.uvs.view(np.uint32), quad.uvs.view(np.uint32))
    assert sum(1 for i in back.mesh_ids if back.meshes[i] is quad_mesh) == 2, "shared mesh stays instanced"


def _vertex_texels(mesh: wc.Mesh, tex: np.ndarray) -> np.ndarray:
    """The texel each vertex's UV points at (WebGPU convention, repeat wrap, nearest)."""
    h, w = tex.shape[:2]
    col = np.floor(np.mod(mesh.uvs[:, 0], 1.0) * w).astype(int) % w
    row = np.floor(np.mod(mesh.uvs[:, 1], 1.0) * h).astype(int) % h
    return tex[row, col, :3].astype(float)


@pytest.mark.parametrize("name", ["Duck.glb", "CesiumMilkTruck.glb", "AlphaBlendModeTest.glb"])
def test_real_assets_use_the_files_uvs(name):
    path = asset(name)
    scene = wc.load(path)
    stored = read_glb_texcoords(path)
    textured = [m for m in scene.meshes if np.any(m.uvs)]
    assert textured
    for mesh in textured:
        # Every loaded UV array is one of the file's accessors, bit for bit.
        assert any(s.shape == mesh.uvs.shape and np.array_equal(s.view(np.uint32), mesh.uvs.view(np.uint32))
                   for s in stored), f"{name}: {mesh.name}'s UVs are not the file's"


def _dark_fraction(mesh: wc.Mesh, tex: np.ndarray, flip: bool = False) -> float:
    uvs = mesh.uvs.copy()
    if flip:
        uvs[:, 1] = 1.0 - uvs[:, 1]
    texels = _vertex_texels(wc.Mesh(mesh.positions, mesh.indices, mesh.normals, uvs), tex)
    return float(np.mean(texels.max(axis=1) < 40))  # "dark": every channel below 40 of 255


def test_duck_and_milk_truck_sample_the_right_texels():
    # CPU-side and deterministic: which texel each vertex's UV points at. Measured with this loader:
    # Duck 4.3 % of vertices on dark texels (its eyes), 21.8 % with v flipped (the bug: black patches);
    # Milk Truck wheels 91.5 % dark (black tyres), 25.6 % flipped (the bug: white tyres).
    duck = wc.load(asset("Duck.glb"))
    tex = duck.materials[0].base_color_texture
    assert _dark_fraction(duck.meshes[0], tex) < 0.08
    assert _dark_fraction(duck.meshes[0], tex, flip=True) > 0.15
    truck = wc.load(asset("CesiumMilkTruck.glb"))
    wheels = next(m for m in truck.meshes if m.name.lower().startswith("wheel"))
    k = next(k for k in range(truck.instance_count) if truck.meshes[truck.mesh_ids[k]] is wheels)
    tex = truck.materials[truck.material_ids[k]].base_color_texture
    assert _dark_fraction(wheels, tex) > 0.8
    assert _dark_fraction(wheels, tex, flip=True) < 0.4


def test_trimesh_conventions_still_hold(tmp_path, quad_glb):
    """The loader's per-format rules rest on trimesh flipping glTF's v and keeping OBJ's: fail loudly if a
    trimesh release changes either."""
    g = next(iter(trimesh.load(quad_glb, force="scene", process=False).geometry.values()))
    np.testing.assert_allclose(g.visual.uv[:, 1], 1.0 - QUAD_UVS[:, 1].astype(np.float64), rtol=0, atol=1e-7)
    (tmp_path / "t.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0.25 0.125\nvt 0.5 0.75\nvt 0.875 0.5\n"
                                    "f 1/1 2/2 3/3\n")
    o = trimesh.load(tmp_path / "t.obj", force="mesh", process=False)
    np.testing.assert_allclose(np.sort(o.visual.uv[:, 1]), [0.125, 0.5, 0.75])
