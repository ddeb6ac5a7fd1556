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
