"""Batch renders as datasets: every registered output in every file format reaches disk and reads back as the
frame's array; EXR channel names as other tools read them (parsed from the file's own header bytes); one
multi-channel EXR; ids with their table; cameras in OpenCV / OpenGL conventions; transforms.json; and the same
bytes from two Dask workers as from a local run."""

from __future__ import annotations

import json
import math
import os
import struct
import warnings

import numpy as np
import pytest
from PIL import Image

import wgpu_csm as wc
from wgpu_csm import conventions
from wgpu_csm.exr import read_exr
from wgpu_csm.outputs import OUTPUTS

SIZE = (40, 30)


def exr_channel_names(path) -> dict[str, int]:
    """Channel name -> pixel type (0 UINT, 1 HALF, 2 FLOAT) from the EXR header's 'channels' chlist attribute,
    read from the bytes themselves (OpenEXR file layout), independent of the library that wrote it."""
    data = open(path, "rb").read()
    assert data[:4] == b"\x76\x2f\x31\x01", "EXR magic number"
    pos = 8
    while data[pos] != 0:
        name_end = data.index(b"\0", pos)
        name = data[pos:name_end].decode()
        type_end = data.index(b"\0", name_end + 1)
        (size,) = struct.unpack_from("<i", data, type_end + 1)
        value = data[type_end + 5: type_end + 5 + size]
        if name == "channels":
            out, p = {}, 0
            while value[p] != 0:
                e = value.index(b"\0", p)
                (ptype,) = struct.unpack_from("<i", value, e + 1)
                out[value[p:e].decode()] = ptype
                p = e + 1 + 16
            return out
        pos = type_end + 5 + size
    raise AssertionError("no channels attribute")


def dataset_scene():
    s = wc.demo_scene()
    return s


def views(n=2):
    cams = []
    for k in range(n):
        c = wc.Camera(position=(6 * math.cos(k), 3.5, 6 * math.sin(k)), fov=math.radians(55))
        c.look_at((0, 0.6, 0))
        cams.append(c)
    return cams


def test_every_output_in_every_format_reads_back_as_the_frame(tmp_path):
    scene, cams = dataset_scene(), views(1)
    sun = wc.DirectionalLight(direction=(-0.4, -1, -0.3))
    names = tuple(OUTPUTS)
    frame = wc.Renderer(*SIZE).render(scene, _with_aspect(cams[0]), [sun], outputs=names, frame_index=0)
    for name, out in OUTPUTS.items():
        for fmt in out.file_formats:
            folder = tmp_path / f"{name}-{fmt.name}"
            m = wc.render_batch(scene, cams, [sun], outputs=(name,), formats={name: fmt.name}, out_dir=str(folder),
                                size=SIZE, progress=False, writers=0)
            files = m["frame_records"][0]["files"][name]
            files = files if isinstance(files, list) else [files]
            want = fmt.encode(getattr(frame, name), {"depth_png_scale": 0.001})
            assert len(files) == len(want), (name, fmt.name)
            for file, expected in zip(files, want, strict=True):
                path = folder / file
                assert path.suffix == "." + fmt.extension
                if fmt.extension == "png":
                    np.testing.assert_array_equal(np.asarray(Image.open(path)), expected, err_msg=f"{name} {fmt.name}")
                elif fmt.extension == "npy":
                    np.testing.assert_array_equal(np.load(path), expected, err_msg=f"{name} {fmt.name}")
                else:
                    got = read_exr(str(path))
                    assert set(got) == set(expected) == set(exr_channel_names(path)), (name, set(got))
                    for ch, arr in expected.items():
                        assert got[ch].dtype == arr.dtype
                        np.testing.assert_array_equal(got[ch], arr, err_msg=f"{name} {ch}")


def test_exr_channels_and_types_follow_convention(tmp_path):
    scene, cams = dataset_scene(), views(1)
    lights = [wc.DirectionalLight(direction=(-0.4, -1, -0.3)), wc.DirectionalLight(direction=(0.3, -1, 0.4))]
    exr = ("hdr", "depth", "normal", "visibility", "albedo", "instance_id", "material_id")
    m = wc.render_batch(scene, cams, [lights], outputs=exr, formats={o: "exr" for o in exr}, out_dir=str(tmp_path),
                        size=SIZE, progress=False, exr_multichannel=True)
    rec = m["frame_records"][0]
    assert set(rec["files"].values()) == {"00000.exr"}, "all exr outputs in one file"
    channels = exr_channel_names(tmp_path / "00000.exr")
    HALF, FLOAT, UINT = 1, 2, 0
    assert channels == {"R": FLOAT, "G": FLOAT, "B": FLOAT, "Z": FLOAT, "N.X": FLOAT, "N.Y": FLOAT, "N.Z": FLOAT,
                        "visibility.L0": FLOAT, "visibility.L1": FLOAT, "albedo.R": HALF, "albedo.G": HALF,
                        "albedo.B": HALF, "instance_id": UINT, "material_id": UINT}
    ids = m["ids"]
    assert ids["background"] == 0 and len(ids["instances"]) == scene.instance_count
    inst = read_exr(str(tmp_path / "00000.exr"))["instance_id"]
    seen = set(np.unique(inst)) - {0}
    assert seen and seen <= {e["id"] for e in ids["instances"]}


def test_manifest_cameras_and_transforms_json(tmp_path):
    scene, cams = dataset_scene(), views(3)
    m = wc.render_batch(scene, cams, [wc.DirectionalLight()], outputs=("color", "depth"), formats={"depth": "png16"},
                        out_dir=str(tmp_path), size=SIZE, progress=False, transforms_json=True)
    tj = json.loads((tmp_path / "transforms.json").read_text())
    assert tj["w"] == SIZE[0] and tj["h"] == SIZE[1] and tj["depth_unit_scale_factor"] == 0.001
    for cam, rec, fr in zip(cams, m["frame_records"], tj["frames"], strict=True):
        c = _with_aspect(cam)
        cc = rec["camera_conventions"]
        np.testing.assert_allclose(cc["K"], conventions.intrinsics(c, *SIZE))
        np.testing.assert_allclose(cc["world_to_camera"], conventions.world_to_camera_opencv(c))
        np.testing.assert_allclose(np.linalg.inv(cc["camera_to_world"]) @ np.append(cam.position, 1), [0, 0, 0, 1],
                                   atol=1e-9)
        assert fr["file_path"] == rec["files"]["color"] and (tmp_path / fr["file_path"]).is_file()
        assert (tmp_path / fr["depth_file_path"]).is_file()
        np.testing.assert_allclose(fr["transform_matrix"], cc["camera_to_world"])
    with pytest.raises(wc.batch.BatchError, match="fov"):
        other = cams[0].copy()
        other.fov = math.radians(30)
        wc.render_batch(scene, [cams[0], other], [], outputs=("color",), out_dir=str(tmp_path / "x"), size=SIZE,
                        progress=False, transforms_json=True)


def test_dask_workers_write_the_same_dataset_bytes(tmp_path):
    distributed = pytest.importorskip("distributed", reason="dask.distributed is part of the test extra")
    scene, cams = dataset_scene(), views(2)
    kw = dict(outputs=("color", "instance_id", "depth", "hdr"), formats={"instance_id": "png16", "depth": "exr",
                                                                           "hdr": "exr"},
              size=SIZE, progress=False)
    wc.render_batch(scene, cams, [wc.DirectionalLight()], out_dir=str(tmp_path / "local"), **kw)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0",
                                  silence_logs=40) as cluster, distributed.Client(cluster) as client:
        wc.render_batch(scene, cams, [wc.DirectionalLight()], out_dir=str(tmp_path / "dask"), client=client,
                        chunk_size=1, **kw)

    def files(folder):
        return {n: (folder / n).read_bytes() for n in sorted(os.listdir(folder)) if n != "manifest.json"}

    local, remote = files(tmp_path / "local"), files(tmp_path / "dask")
    assert local.keys() == remote.keys() and len(local) == 8 and local == remote


def _with_aspect(cam):
    c = cam.copy()
    c.aspect = SIZE[0] / SIZE[1]
    return c


def test_depth_beyond_a_16_bit_png_warns_and_a_larger_scale_holds_it(tmp_path):
    """A 16-bit depth PNG holds 65534 units of depth_png_scale (65.5 m at millimetres); farther pixels are written
    as 65535 ('beyond range'), which a transforms.json reader takes for 65.5 m. That was silent (found by an outside
    check: a 1000 m ground seen from 2 m, pixels up to 143 m stored as 65535). Now it warns and the manifest counts
    them per frame; a scale of centimetres holds them, to half a unit, against the frame's own float depth."""
    from wgpu_csm import cli

    s = wc.Scene()
    s.add(wc.plane(1000.0), wc.Material())
    cam = wc.Camera(position=(0, 2, 0), fov=math.radians(10), far=2000.0)  # rows 0.33 degrees apart: to 500 m
    kw = dict(outputs=("depth",), formats={"depth": "png16"}, size=SIZE, progress=False)
    with pytest.warns(UserWarning, match=r"pixels of 1 frame\(s\) lie beyond the 65.534 m a 16-bit depth PNG holds"):
        m = wc.render_batch(s, [cam], [], out_dir=str(tmp_path / "mm"), **kw)
    beyond = m["frame_records"][0]["depth_beyond_png_range"]
    depth = wc.Renderer(*SIZE).render(s, cam, [], outputs=("depth",)).depth
    far = np.isfinite(depth) & (depth > 65.5345)
    assert beyond == far.sum() > 0
    stored = np.asarray(Image.open(tmp_path / "mm" / "00000_depth.png"))
    assert np.all(stored[far] == 65535)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        m = wc.render_batch(s, [cam], [], out_dir=str(tmp_path / "cm"), depth_png_scale=0.01, **kw)
    assert "depth_beyond_png_range" not in m["frame_records"][0]
    stored = np.asarray(Image.open(tmp_path / "cm" / "00000_depth.png")).astype(np.float64)
    seen = np.isfinite(depth)
    assert np.all(np.abs(stored[seen] * 0.01 - depth[seen]) <= 0.005 + 1e-6 * depth[seen])
    # The CLI passes the scale through (it had no option for it) and into transforms.json.
    args = ["render", "--orbit", "1", "--size", "40x30", "--outputs", "color,depth", "--format", "depth=png16",
            "--depth-png-scale", "0.01", "--transforms-json", "--out", str(tmp_path / "cli"), "--no-progress"]
    assert cli.main(args) == 0
    tj = json.loads((tmp_path / "cli" / "transforms.json").read_text())
    assert tj["depth_unit_scale_factor"] == 0.01
    with pytest.raises(SystemExit) as usage:
        cli.main([*args[:-3], "--depth-png-scale", "0", "--out", str(tmp_path / "bad")])
    assert usage.value.code == 2



def test_drawn_pixels_nearer_than_half_a_png_unit_are_not_written_as_nothing_drawn(tmp_path):
    # Found by an outside check: at --depth-png-scale 20 every drawn pixel nearer than 10 m rounded to 0, which
    # means 'nothing drawn', in silence (the far end already warned). Now such pixels are written as 1, the
    # nearest value a drawn pixel can hold, counted per frame and warned about; judged against the float depth.
    s = wc.Scene()
    s.add(wc.plane(1000.0), wc.Material())
    cam = wc.Camera(position=(0, 2, 0), pitch=-0.4, far=2000.0)
    kw = dict(outputs=("depth",), formats={"depth": "png16"}, size=SIZE, progress=False, depth_png_scale=20.0)
    with pytest.warns(UserWarning, match=r"drawn pixels of 1 frame\(s\) lie nearer than the 10 m .* written as 1"):
        m = wc.render_batch(s, [cam], [], out_dir=str(tmp_path / "out"), **kw)
    depth = wc.Renderer(*SIZE).render(s, cam, [], outputs=("depth",)).depth
    near = np.isfinite(depth) & (depth < 10.0)
    assert m["frame_records"][0]["depth_below_png_range"] == near.sum() > 0
    stored = np.asarray(Image.open(tmp_path / "out" / "00000_depth.png"))
    seen = np.isfinite(depth)
    assert np.all(stored[near] == 1) and np.all(stored[seen] >= 1) and np.all(stored[~seen] == 0)
