"""Layouts and vertex formats shared by the passes."""

from __future__ import annotations

import wgpu

VERTEX_STRIDE = 32  # position (12) + normal (12) + uv (8), see Mesh.interleaved

SS = wgpu.ShaderStage


def vertex_layout(with_normal: bool) -> dict:
    attrs = [{"shader_location": 0, "offset": 0, "format": wgpu.VertexFormat.float32x3}]
    if with_normal:
        attrs.append({"shader_location": 1, "offset": 12, "format": wgpu.VertexFormat.float32x3})
    attrs.append({"shader_location": 2, "offset": 24, "format": wgpu.VertexFormat.float32x2})
    return {"array_stride": VERTEX_STRIDE, "step_mode": wgpu.VertexStepMode.vertex, "attributes": attrs}


def material_bind_group_layout(device) -> wgpu.GPUBindGroupLayout:
    """Group 1 of every pass that reads a material: base colour texture + its sampler."""
    return device.create_bind_group_layout(
        label="material",
        entries=[
            {"binding": 0, "visibility": SS.FRAGMENT,
             "texture": {"sample_type": wgpu.TextureSampleType.float, "view_dimension": "2d"}},
            {"binding": 1, "visibility": SS.FRAGMENT, "sampler": {"type": wgpu.SamplerBindingType.filtering}},
        ],
    )


def storage_entry(binding: int, visibility) -> dict:
    return {"binding": binding, "visibility": visibility,
            "buffer": {"type": wgpu.BufferBindingType.read_only_storage}}


def uniform_entry(binding: int, visibility, dynamic: bool = False) -> dict:
    return {"binding": binding, "visibility": visibility,
            "buffer": {"type": wgpu.BufferBindingType.uniform, "has_dynamic_offset": dynamic}}
