"""The output registry (wgpu_csm/outputs.py) drives what a frame hands back, the README's table and the batch
files: every registered output reaches numpy with the shape and dtype it declares, and a file in every format."""

from __future__ import annotations

import math
import pathlib
import re

import numpy as np

import wgpu_csm as wc
from wgpu_csm.frame import Frame
from wgpu_csm.outputs import FORWARD_TARGETS, OUTPUTS, TARGETS

README = pathlib.Path(__file__).resolve().parents[1] / "README.md"
W, H = 48, 32
# The leading "(H, W, ...)" of each doc, with L the number of lights.
SHAPE = re.compile(r"^\(([^)]*)\) (\w+)")


def test_registry_is_consistent():
    for name, out in OUTPUTS.items():
        assert out.target in TARGETS, name
        assert out.file_formats, f"{name} has no file format"
        assert SHAPE.match(out.doc), f"{name}: doc must start with its shape and dtype"
    for name in FORWARD_TARGETS:
        assert TARGETS[name].wgsl_type, f"forward target {name} needs its WGSL type"


def test_every_output_reaches_numpy_as_declared(renderers):
    r = renderers(W, H)
    cam = wc.Camera(position=(0, 3, 6), pitch=-0.45, aspect=W / H)
    lights = [wc.DirectionalLight(direction=(-0.4, -1, -0.3)), wc.DirectionalLight(direction=(0.5, -1, 0.2))]
    f = r.render(wc.demo_scene(), cam, lights, shadows=wc.ShadowConfig(contact_shadows=True),
                 outputs=tuple(OUTPUTS))
    assert isinstance(f, Frame) and set(f.arrays) == set(OUTPUTS)
    sizes = {"H": H, "W": W, "L": len(lights), "3": 3, "4": 4}
    for name, out in OUTPUTS.items():
        dims, dtype = SHAPE.match(out.doc).groups()
        want = tuple(sizes[d.strip()] for d in dims.split(","))
        value = getattr(f, name)
        assert value.shape == want and value.dtype == np.dtype(dtype), (name, value.shape, value.dtype)
        assert np.all(np.isfinite(value) | np.isinf(value)) and not np.isnan(value.astype(np.float64)).any(), name
    g = r.render(wc.demo_scene(), cam, lights, outputs=("depth",))
    assert g.color is None and g.depth is not None and "depth" in dir(g)


def test_readme_table_lists_the_registry():
    text = README.read_text()
    table = text.split("<!-- outputs-table")[1].split("<!-- end outputs-table -->")[0]
    rows = re.findall(r"^\| `(\w+)` \| (.*?) \| (.*?) \|$", table, re.M)
    assert [r[0] for r in rows] == list(OUTPUTS), "README's output table must list the registry in order"
    for name, doc, formats in rows:
        assert doc == OUTPUTS[name].doc, name
        assert formats == ", ".join(f.name for f in OUTPUTS[name].file_formats), name


def test_ids_and_albedo_name_what_each_pixel_sees(renderers):
    # Closed form: a top-down camera over boxes at known places; the pixel under each box's centre must carry that
    # box's instance and material (+1), the ground its own, the sky 0; albedo is the material's linear base colour
    # (float16 target: 1e-3).
    r = renderers(W, H)
    s = wc.Scene()
    ground_mat = wc.Material(base_color=(0.5, 0.5, 0.5, 1.0))
    s.add(wc.plane(6.0), ground_mat)
    mats = [wc.Material(base_color=(0.9, 0.1, 0.1, 1.0)), wc.Material(base_color=(0.1, 0.8, 0.2, 1.0))]
    places = [(-1.5, 0.0), (0.0, 0.8), (1.5, -0.6)]
    for k, (x, z) in enumerate(places):
        t = np.eye(4)
        t[:3, 3] = (x, 0.25, z)
        s.add(wc.box(0.5), mats[k % 2], t)
    cam = wc.Camera(position=(0, 8, 0), pitch=-math.pi / 2 + 1e-6, fov=math.radians(50), aspect=W / H)
    f = r.render(s, cam, [wc.DirectionalLight()], outputs=("instance_id", "material_id", "albedo", "depth"))
    vp = cam.copy()
    vp.aspect = W / H
    for k, (x, z) in enumerate(places):
        clip = vp.view_projection @ np.array([x, 0.5, z, 1.0])
        px = int((clip[0] / clip[3] * 0.5 + 0.5) * W)
        py = int((0.5 - clip[1] / clip[3] * 0.5) * H)
        assert f.instance_id[py, px] == k + 2, (k, f.instance_id[py, px])  # instance 0 is the ground
        assert f.material_id[py, px] == s.materials.index(mats[k % 2]) + 1
        np.testing.assert_allclose(f.albedo[py, px], mats[k % 2].base_color[:3], atol=1e-3)
    empty = np.isinf(f.depth)
    assert empty.any() and np.all(f.instance_id[empty] == 0) and np.all(f.material_id[empty] == 0)
    ground = f.instance_id == 1
    assert ground.mean() > 0.3 and np.all(f.material_id[ground] == s.materials.index(ground_mat) + 1)


def test_more_targets_than_one_pass_holds_match_each_target_alone(renderers):
    # Without MSAA every output is one forward pass, but a pass takes at most 8 colour attachments
    # (forward_pass.MAX_ATTACHMENTS) and all outputs need 9 targets: the rest go to a second pass. Every array
    # must equal the one rendered with that output alone, bit for bit (the same surface at each pixel centre).
    from wgpu_csm.passes.forward_pass import MAX_ATTACHMENTS

    assert len(FORWARD_TARGETS) > MAX_ATTACHMENTS
    r = renderers(W, H)
    r.msaa = 1
    try:
        cam = wc.Camera(position=(0, 3, 6), pitch=-0.45, aspect=W / H)
        sun = [wc.DirectionalLight(direction=(-0.4, -1, -0.3))]
        scene = wc.demo_scene()
        every = r.render(scene, cam, sun, shadows=wc.ShadowConfig(), outputs=tuple(OUTPUTS))
        for name in OUTPUTS:
            alone = r.render(scene, cam, sun, shadows=wc.ShadowConfig(), outputs=(name,))
            np.testing.assert_array_equal(getattr(every, name), getattr(alone, name), err_msg=name)
    finally:
        r.msaa = 4
