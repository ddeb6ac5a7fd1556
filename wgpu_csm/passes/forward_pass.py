"""ForwardPass: reverse-Z depth (clear 0, compare greater), Cook-Torrance lighting with cascaded shadows,
tone-mapped sRGB colour plus the data targets the frame reads back (``outputs.TARGETS`` written by "forward").

One pipeline per (target set, alpha class, cull mode, shadow filter), built on first use and cached; the
fragment entry point is generated per target set. The pass builds its own group 0 from the frame data, the
scene's buffers, the shadow map and the contact mask.
"""

from __future__ import annotations

import wgpu

from ..gpu.bind_groups import BindGroupCache
from ..gpu.shaders import create_shader_module
from ..gpu.targets import DEPTH_FORMAT
from ..layouts import ALPHA_MODE_CODES, SHADOW_FILTER
from ..outputs import FORWARD_TARGETS, TARGETS
from .common import SS, draw_instanced, storage_entry, uniform_entry, vertex_layout

__all__ = ["ForwardPass", "fragment_entry"]

BLEND = ALPHA_MODE_CODES["BLEND"]
_BLEND_OVER = {
    "color": {"src_factor": "src-alpha", "dst_factor": "one-minus-src-alpha", "operation": "add"},
    "alpha": {"src_factor": "one", "dst_factor": "one-minus-src-alpha", "operation": "add"},
}


def fragment_entry(targets: tuple[str, ...]) -> str:
    """WGSL for ``fs_main`` writing the fields of ``Shaded`` that ``targets`` name, at locations 0..n-1."""
    fields = "\n".join(f"    @location({i}) {t}: {TARGETS[t].wgsl_type}," for i, t in enumerate(targets))
    copies = "\n".join(f"    out.{t} = s.{t};" for t in targets)
    return (
        f"struct FsOut {{\n{fields}\n}}\n\n@fragment\nfn fs_main(in: VsOut) -> FsOut {{\n"
        f"    let s = shade(in);\n    var out: FsOut;\n{copies}\n    return out;\n}}\n"
    )


class ForwardPass:
    def __init__(self, device, material_layout, frame_data, targets, shadow_pass) -> None:
        self.device = device
        self.frame_data = frame_data
        self.targets = targets
        self.shadow_pass = shadow_pass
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
        self._bind_groups = BindGroupCache()

    def module(self, targets: tuple[str, ...]):
        mod = self._modules.get(targets)
        if mod is None:
            mod = create_shader_module(self.device, "forward.wgsl", extra=fragment_entry(targets))
            self._modules[targets] = mod
        return mod

    def pipeline(self, targets: tuple[str, ...], blend: bool, cull: str, shadow_mode: str) -> wgpu.GPURenderPipeline:
        key = (targets, blend, cull, shadow_mode)
        pipe = self._pipelines.get(key)
        if pipe is None:
            color_targets = []
            for t in targets:
                entry = {"format": TARGETS[t].format}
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
                          "constants": {"SHADOW_FILTER": SHADOW_FILTER[shadow_mode]}},
            )
            self._pipelines[key] = pipe
        return pipe

    def _bind_group0(self, plan, sg):
        fd = self.frame_data
        shadow_view = self.shadow_pass.array_view if plan.shadow is not None else fd.no_shadow_view
        contact_view = self.targets.view("contact")
        key = (sg, sg.instance_buffer, sg.draw_ids_buffer, sg.material_buffer, fd.light_buffer, shadow_view,
               contact_view)
        return self._bind_groups.get(key, lambda: self.device.create_bind_group(
            layout=self.layout0,
            entries=[
                {"binding": 0, "resource": {"buffer": fd.frame_buffer}},
                {"binding": 1, "resource": {"buffer": fd.light_buffer}},
                {"binding": 2, "resource": {"buffer": sg.instance_buffer}},
                {"binding": 3, "resource": {"buffer": sg.draw_ids_buffer}},
                {"binding": 4, "resource": {"buffer": sg.material_buffer}},
                {"binding": 5, "resource": {"buffer": fd.shadow_buffer}},
                {"binding": 6, "resource": shadow_view},
                {"binding": 7, "resource": fd.gather_sampler},
                {"binding": 8, "resource": {"buffer": fd.poisson_buffer}},
                {"binding": 9, "resource": contact_view},
            ],
        ))

    def record(self, encoder, plan, sg) -> None:
        names = tuple(t for t in FORWARD_TARGETS if t in plan.forward_targets)
        attachments = []
        for t in names:
            clear = TARGETS[t].clear
            attachments.append({
                "view": self.targets.view(t),
                "clear_value": plan.background if clear is None else clear,
                "load_op": wgpu.LoadOp.clear,
                "store_op": wgpu.StoreOp.store,
            })
        rp = encoder.begin_render_pass(
            label="forward",
            color_attachments=attachments,
            depth_stencil_attachment={
                "view": self.targets.depth_view,
                "depth_clear_value": 0.0,
                "depth_load_op": wgpu.LoadOp.clear,
                "depth_store_op": wgpu.StoreOp.store,
            },
        )
        draws = plan.draws.camera
        if draws:
            shadow_mode = plan.shadow.shadow_mode if plan.shadow is not None else "hard"
            rp.set_bind_group(0, self._bind_group0(plan, sg))
            current = None
            # Opaque and masked first (draws are sorted by alpha mode), translucent last.
            for d in draws:
                blend = bool(sg.group_alpha[d.group] == BLEND)
                cull = "none" if sg.group_double_sided[d.group] else "back"
                pipe = self.pipeline(names, blend, cull, shadow_mode)
                if pipe is not current:
                    rp.set_pipeline(pipe)
                    current = pipe
                rp.set_bind_group(1, sg.material_bind_groups[int(sg.groups.material[d.group])])
                draw_instanced(rp, sg, d)
        rp.end()
