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
    """Group 1 of every pass that reads a material: base colour texture, its sampler and the material's record
    (a uniform, bound per draw: a storage buffer indexed per pixel is read lane by lane on lavapipe, with a branch
    per lane, which cost 5-10 % of every frame)."""
    return device.create_bind_group_layout(
        label="material",
        entries=[
            {"binding": 0, "visibility": SS.FRAGMENT,
             "texture": {"sample_type": wgpu.TextureSampleType.float, "view_dimension": "2d"}},
            {"binding": 1, "visibility": SS.FRAGMENT, "sampler": {"type": wgpu.SamplerBindingType.filtering}},
            uniform_entry(2, SS.FRAGMENT),
        ],
    )


def storage_entry(binding: int, visibility) -> dict:
    return {"binding": binding, "visibility": visibility,
            "buffer": {"type": wgpu.BufferBindingType.read_only_storage}}


def uniform_entry(binding: int, visibility, dynamic: bool = False) -> dict:
    return {"binding": binding, "visibility": visibility,
            "buffer": {"type": wgpu.BufferBindingType.uniform, "has_dynamic_offset": dynamic}}


def draw_instanced(rp, scene_gpu, draw) -> None:
    """Bind a group's mesh and issue its instanced draw (``first_instance`` indexes the draw_ids list)."""
    vb, ib, count = scene_gpu.meshes[int(scene_gpu.groups.mesh[draw.group])]
    rp.set_vertex_buffer(0, vb)
    rp.set_index_buffer(ib, wgpu.IndexFormat.uint32)
    rp.draw_indexed(count, draw.count, 0, 0, draw.first)


def same_key(a: tuple, b: tuple | None, by_identity: int = 2) -> bool:
    """A pass's "already drawn for this key" test: the first items (GPU objects) compared by identity, the rest
    by value."""
    if b is None:
        return False
    n = by_identity
    return all(x is y for x, y in zip(a[:n], b[:n], strict=True)) and a[n:] == b[n:]
