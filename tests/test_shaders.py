"""WGSL composition: includes pasted once, and a compile error names the source file and line."""

from __future__ import annotations

import pytest

from wgpu_csm.gpu import shaders
from wgpu_csm.gpu.device import get_context


def test_includes_are_pasted_once_and_lines_map_back():
    s = shaders.compose("forward.wgsl")
    assert s.code.count("struct FrameUniforms {") == 1, "structs.wgsl is included by several files but pasted once"
    assert "//!include" not in s.code
    line = next(i for i, t in enumerate(s.lines, 1) if t.startswith("fn blend_cascade_shadow"))
    file, number = s.locate(line)
    assert file == "shadow.wgsl"
    assert (shaders.shader_dir() / file).read_text().splitlines()[number - 1].startswith("fn blend_cascade_shadow")


def test_compile_error_names_the_wgsl_file_and_line():
    device = get_context().device
    with pytest.raises(shaders.WgslError, match=r"generated for forward\.wgsl>:2"):
        bad = "fn broken() {\n    let x: f32 = undefined_name;\n}\n"
        shaders.create_shader_module(device, "forward.wgsl", extra=bad)


def test_every_shader_compiles():
    device = get_context().device
    for name in ("forward.wgsl", "shadow_depth.wgsl", "accumulate.wgsl", "contact_shadows.wgsl"):
        extra = ""
        if name == "forward.wgsl":
            from wgpu_csm.passes.forward_pass import fragment_entry

            extra = fragment_entry(("color",))
        shaders.create_shader_module(device, name, extra=extra)


def test_quad_sum_adds_up_each_2x2_quad_on_this_driver():
    """PCSS shares its blocker search over 2 x 2 quads through shadow.wgsl's quad_sum (fine derivatives and the
    pixel's parity). Its own source, run in a fragment pass over a 10 x 6 target with a different value at every
    pixel, must give at each pixel the sum of its quad's four values, as numpy's 2 x 2 block sums (exact: small
    integers): a derivative whose sign or pairing differs from what quad_sum assumes shows here."""
    import re

    import numpy as np
    import wgpu

    text = (shaders.shader_dir() / "shadow.wgsl").read_text()
    quad_sum = re.search(r"^fn quad_sum\(.*?^}\n", text, re.S | re.M).group(0)
    source = quad_sum + """
@vertex
fn vs(@builtin(vertex_index) i: u32) -> @builtin(position) vec4f {
    let p = array<vec2f, 3>(vec2f(-1.0, -1.0), vec2f(3.0, -1.0), vec2f(-1.0, 3.0));
    return vec4f(p[i], 0.0, 1.0);
}

@fragment
fn fs(@builtin(position) pos: vec4f) -> @location(0) vec4f {
    let pixel = floor(pos.xy);
    let v = vec3f(pixel.x + 1.0, 16.0 * pixel.y, pixel.x * pixel.y + 3.0);
    let q = (vec2u(pos.xy) & vec2u(1u)) == vec2u(1u);
    return vec4f(quad_sum(v, q), 0.0);
}
"""
    device = get_context().device
    w, h = 10, 6
    target = device.create_texture(size=(w, h, 1), format="rgba32float",
                                   usage=wgpu.TextureUsage.RENDER_ATTACHMENT | wgpu.TextureUsage.COPY_SRC)
    module = device.create_shader_module(code=source)
    pipeline = device.create_render_pipeline(
        layout="auto", vertex={"module": module, "entry_point": "vs"},
        fragment={"module": module, "entry_point": "fs", "targets": [{"format": "rgba32float"}]},
        primitive={"topology": "triangle-list"})
    encoder = device.create_command_encoder()
    rp = encoder.begin_render_pass(color_attachments=[{"view": target.create_view(), "load_op": "clear",
                                                       "store_op": "store", "clear_value": (0, 0, 0, 0)}])
    rp.set_pipeline(pipeline)
    rp.draw(3)
    rp.end()
    device.queue.submit([encoder.finish()])
    got = np.frombuffer(device.queue.read_texture({"texture": target}, {"bytes_per_row": w * 16}, (w, h, 1)),
                        np.float32).reshape(h, w, 4)[..., :3]
    y, x = np.mgrid[0:h, 0:w].astype(np.float64)
    v = np.stack([x + 1.0, 16.0 * y, x * y + 3.0], axis=-1)
    blocks = v.reshape(h // 2, 2, w // 2, 2, 3).sum(axis=(1, 3))
    want = np.repeat(np.repeat(blocks, 2, axis=0), 2, axis=1)
    np.testing.assert_array_equal(got, want)
