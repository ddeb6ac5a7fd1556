"""ForwardPass: reverse-Z depth (clear 0, compare greater), Cook-Torrance lighting with cascaded shadows,
tone-mapped sRGB colour plus optional extra targets (normal + view depth, shadow visibility, cascade index,
linear HDR). One pipeline per (target set, alpha mode class, cull mode), built on first use and cached."""

from __future__ import annotations

import wgpu

from ..drawlist import Draw
from ..gpu.resources import SceneGpu
from ..gpu.shaders import create_shader_module
from ..layouts import ALPHA_MODE_CODES
from .common import SS, draw_instanced, storage_entry, uniform_entry, vertex_layout

DEPTH_FORMAT = wgpu.TextureFormat.depth32float

# Render targets by output name, in attachment order: (WGSL type, texture format, bytes per pixel).
TARGETS = {
    "color": ("vec4f", wgpu.TextureFormat.rgba8unorm_srgb, 4),
    "normal_depth": ("vec4f", wgpu.TextureFormat.rgba32float, 16),
    "visibility": ("vec4f", wgpu.TextureFormat.rgba16float, 8),
    "cascade": ("i32", wgpu.TextureFormat.r8sint, 1),
    "hdr": ("vec4f", wgpu.TextureFormat.rgba16float, 8),
}


def fragment_entry(targets: tuple[str, ...]) -> str:
    """WGSL for ``fs_main`` writing the fields of ``Shaded`` that ``targets`` name, at locations 0..n-1."""
    fields = "\n".join(f"    @location({i}) {t}: {TARGETS[t][0]}," for i, t in enumerate(targets))
    copies = "\n".join(f"    out.{t} = s.{t};" for t in targets)
    return (
        f"struct FsOut {{\n{fields}\n}}\n\n@fragment\nfn fs_main(in: VsOut) -> FsOut {{\n"
        f"    let s = shade(in);\n    var out: FsOut;\n{copies}\n    return out;\n}}\n"
    )
CLEAR = {
    "normal_depth": (0.0, 0.0, 0.0, 0.0),
    "visibility": (1.0, 1.0, 1.0, 1.0),
    "cascade": (-1, 0, 0, 0),
    "hdr": (0.0, 0.0, 0.0, 0.0),
}

_BLEND_OVER = {
    "color": {"src_factor": "src-alpha", "dst_factor": "one-minus-src-alpha", "operation": "add"},
    "alpha": {"src_factor": "one", "dst_factor": "one-minus-src-alpha", "operation": "add"},
}


class ForwardPass:
    def __init__(self, device, material_layout) -> None:
        self.device = device
        self.layout0 = device.create_bind_group_layout(
            label="forward.group0",
            entries=[
                uniform_entry(0, SS.VERTEX | SS.FRAGMENT),
                storage_entry(1, SS.FRAGMENT),
                storage_entry(2, SS.VERTEX),
                storage_entry(3, SS.VERTEX),
                storage_entry(4, SS.FRAGMENT),
                uniform_entry(5, SS.FRAGMENT),
                {"binding": 6, "visibility": SS.FRAGMENT,
                 "texture": {"sample_type": wgpu.TextureSampleType.depth, "view_dimension": "2d-array"}},
                {"binding": 7, "visibility": SS.FRAGMENT, "sampler": {"type": wgpu.SamplerBindingType.non_filtering}},
                storage_entry(8, SS.FRAGMENT),
                {"binding": 9, "visibility": SS.FRAGMENT,
                 "texture": {"sample_type": wgpu.TextureSampleType.unfilterable_float, "view_dimension": "2d"}},
            ],
        )
        self.pipeline_layout = device.create_pipeline_layout(bind_group_layouts=[self.layout0, material_layout])
        self._modules: dict[tuple[str, ...], object] = {}
        self._pipelines: dict[tuple, wgpu.GPURenderPipeline] = {}

    def module(self, targets: tuple[str, ...]):
        mod = self._modules.get(targets)
        if mod is None:
            mod = create_shader_module(self.device, "forward.wgsl", extra=fragment_entry(targets))
            self._modules[targets] = mod
        return mod

    def pipeline(self, targets: tuple[str, ...], blend: bool, cull: str, filter_code: int) -> wgpu.GPURenderPipeline:
        key = (targets, blend, cull, filter_code)
        pipe = self._pipelines.get(key)
        if pipe is None:
            color_targets = []
            for t in targets:
                entry = {"format": TARGETS[t][1]}
                if blend:
                    if t in ("color", "hdr"):
                        entry["blend"] = _BLEND_OVER
                    else:
                        entry["write_mask"] = 0  # translucent surfaces leave the data outputs alone
                color_targets.append(entry)
            pipe = self.device.create_render_pipeline(
                label=f"forward.{'blend' if blend else 'opaque'}.{cull}.{'+'.join(targets)}",
                layout=self.pipeline_layout,
                vertex={"module": self.module(targets), "entry_point": "vs_main", "buffers": [vertex_layout(True)]},
                primitive={"topology": wgpu.PrimitiveTopology.triangle_list, "front_face": "ccw", "cull_mode": cull},
                depth_stencil={
                    "format": DEPTH_FORMAT,
                    "depth_write_enabled": not blend,
                    "depth_compare": wgpu.CompareFunction.greater,
                },
                fragment={"module": self.module(targets), "entry_point": "fs_main", "targets": color_targets,
                          "constants": {"SHADOW_FILTER": filter_code}},
            )
            self._pipelines[key] = pipe
        return pipe

    def record(self, encoder, targets: dict, depth_view, bind_group0, scene_gpu: SceneGpu | None,
               draws: list[Draw], background: tuple, filter_code: int) -> None:
        names = tuple(t for t in TARGETS if t in targets)
        attachments = []
        for t in names:
            attachments.append({
                "view": targets[t],
                "clear_value": background if t == "color" else CLEAR[t],  # colour clears to the background
                "load_op": wgpu.LoadOp.clear,
                "store_op": wgpu.StoreOp.store,
            })
        rp = encoder.begin_render_pass(
            label="forward",
            color_attachments=attachments,
            depth_stencil_attachment={
                "view": depth_view,
                "depth_clear_value": 0.0,
                "depth_load_op": wgpu.LoadOp.clear,
                "depth_store_op": wgpu.StoreOp.store,
            },
        )
        if scene_gpu is not None and draws:
            groups = scene_gpu.groups
            rp.set_bind_group(0, bind_group0)
            current = None
            # Opaque and masked first (draws are sorted by alpha mode), translucent last.
            for d in draws:
                mat = int(groups.material[d.group])
                blend = scene_gpu.material_alpha[mat] == ALPHA_MODE_CODES["BLEND"]
                cull = "none" if scene_gpu.material_double_sided[mat] else "back"
                pipe = self.pipeline(names, bool(blend), cull, filter_code)
                if pipe is not current:
                    rp.set_pipeline(pipe)
                    current = pipe
                rp.set_bind_group(1, scene_gpu.material_bind_groups[mat])
                draw_instanced(rp, scene_gpu, d)
        rp.end()
