"""ForwardPass: reverse-Z depth (clear 0, compare greater), Cook-Torrance lighting with cascaded shadows,
tone-mapped sRGB colour plus the data targets the frame reads back (``outputs.TARGETS`` written by "forward").

One pipeline per (target set, alpha class, cull mode, shading constants (``shading_constants``: filter,
ambient, tone map, dither, debug view, contact, alpha test), sample count, jitter), built on first use
and cached; the fragment entry point is generated per target set. The pass builds its own group 0 from the frame
data, the scene's buffers, the shadow map and the contact mask; group 2 is the EnvironmentPass's (imaging
parameters, environment).

With MSAA or an accumulation's sub-pixel jitter (``plan.imaging.split_data_pass``) the pass is two render
passes: colour and HDR, multisampled (and jittered) and resolved; then, only when the frame needs them, the data
targets (normal/depth, visibility, cascade) in a single-sample, unjittered pass, so they hold the surface at each
pixel centre, never a blend across an edge (docs/design.md, "Anti-aliasing"). Where the environment is the
background, a full-screen triangle at the far plane shades the pixels (samples) no surface covered, after the
opaque surfaces and before the translucent ones.
"""

from __future__ import annotations

import wgpu

from ..gpu.bind_groups import BindGroupCache
from ..gpu.msaa import COLOUR_TARGETS, MultisampleTargets
from ..gpu.shaders import create_shader_module
from ..gpu.targets import DEPTH_FORMAT
from ..imaging import TONEMAPS
from ..layouts import ALPHA_MODE_CODES, DEBUG_MODE_CODES, MATERIAL, SHADOW_FILTER
from ..outputs import FORWARD_TARGETS, TARGETS
from .common import SS, draw_instanced, storage_entry, uniform_entry, vertex_layout

__all__ = ["ForwardPass", "fragment_entry", "background_entry", "filter_constants", "shading_constants",
           "image_constants"]

BLEND = ALPHA_MODE_CODES["BLEND"]
MASK = ALPHA_MODE_CODES["MASK"]
MAX_ATTACHMENTS = 8  # colour attachments of one render pass (WebGPU's guaranteed maxColorAttachments)
_BLEND_OVER = {
    "color": {"src_factor": "src-alpha", "dst_factor": "one-minus-src-alpha", "operation": "add"},
    "alpha": {"src_factor": "one", "dst_factor": "one-minus-src-alpha", "operation": "add"},
}


def filter_constants(shadow) -> tuple[tuple[str, int], ...]:
    """The forward pipeline's shadow constants for a frame's ShadowFrame (or None): SHADOW_FILTER, the chosen
    filter's loop counts (shadow.wgsl), since lavapipe unrolls a loop of constant count and runs a loop of uniform
    count ~1.5x slower, and SHADOW_SLOT_LOOP, whether there is more than one shadow slot (forward.wgsl). Frames
    without shadows get SHADOW_MODE_NONE, which compiles the lookup out."""
    if shadow is None:
        return (("SHADOW_FILTER", SHADOW_FILTER["none"]),)
    mode, config = shadow.shadow_mode, shadow.config
    counts: tuple = ()
    if mode == "pcf":
        counts = (("PCF_RADIUS", int(config.pcf_radius)),)
    elif mode == "pcss":
        blocker, taps = config.pcss_samples
        counts = (("PCSS_BLOCKER_SAMPLES", int(blocker)), ("PCSS_FILTER_SAMPLES", int(taps)))
    return (("SHADOW_FILTER", SHADOW_FILTER[mode]), *counts, ("SHADOW_SLOT_LOOP", int(len(shadow.slots) > 1)))


def image_constants(imaging) -> tuple[tuple[str, int], ...]:
    """The tone map and the dither as pipeline constants (tonemap.wgsl): lavapipe runs both sides of a branch even
    on a uniform, so the frame's choice is compiled in and the others compiled out."""
    return (("TONEMAP", TONEMAPS[imaging.tonemap]), ("DITHER", int(bool(imaging.dither))))


def shading_constants(plan) -> tuple[tuple[str, int], ...]:
    """Every pipeline constant of the forward fragment stage for a frame: the shadow filter (``filter_constants``),
    the ambient (hemisphere or environment), tone map, dither, debug view and contact shadows. Each frame's
    features are fixed for all its pixels, and on lavapipe a feature behind a uniform branch costs as much as one
    always on (measured on the matched benchmark: the unused environment, tone maps, dither and debug colours
    were about a fifth of the shadow-free frame), so each combination in use gets its own pipeline."""
    imaging = plan.imaging
    return (*filter_constants(plan.shadow), *image_constants(imaging),
            ("ENV_MODE", 0 if imaging.environment is None else 1),
            ("DEBUG_MODE", DEBUG_MODE_CODES[plan.debug_view]), ("CONTACT", int(bool(plan.contact))))


def fragment_entry(targets: tuple[str, ...]) -> str:
    """WGSL for ``fs_main`` writing the fields of ``Shaded`` that ``targets`` name, at locations 0..n-1."""
    fields = "\n".join(f"    @location({i}) {t}: {TARGETS[t].wgsl_type}," for i, t in enumerate(targets))
    copies = "\n".join(f"    out.{t} = s.{t};" for t in targets)
    return (
        f"struct FsOut {{\n{fields}\n}}\n\n@fragment\nfn fs_main(in: VsOut) -> FsOut {{\n"
        f"    let s = shade(in);\n    var out: FsOut;\n{copies}\n    return out;\n}}\n"
    )


def background_entry(targets: tuple[str, ...]) -> str:
    """WGSL for ``fs_background``: the environment into colour and HDR, zeros (masked off) for the others."""
    fields = "\n".join(f"    @location({i}) {t}: {TARGETS[t].wgsl_type}," for i, t in enumerate(targets))
    copies = "\n".join(f"    out.{t} = s.{t};" if t in COLOUR_TARGETS else f"    out.{t} = {TARGETS[t].wgsl_type}();"
                       for t in targets)
    return (
        f"struct BackgroundOut {{\n{fields}\n}}\n\n@fragment\n"
        f"fn fs_background(in: BackgroundVsOut) -> BackgroundOut {{\n"
        f"    let s = shade_background(in.clip.xy);\n    var out: BackgroundOut;\n{copies}\n    return out;\n}}\n"
    )


class ForwardPass:
    def __init__(self, device, material_layout, frame_data, targets, shadow_pass, environment,
                 quad_shared_search: bool = True) -> None:
        self.device = device
        self.frame_data = frame_data
        self.targets = targets
        self.shadow_pass = shadow_pass
        self.environment = environment  # EnvironmentPass: group 2
        # PCSS shares its blocker search over each 2 x 2 pixel quad (shadow.wgsl) where the backend has fine
        # derivatives: the renderer passes GpuContext.fine_derivatives.
        self.quad_shared_search = bool(quad_shared_search)
        # PCSS filters a penumbra of at most 1.5 texels with 8 taps (shadow.wgsl, PCSS_SMALL_FILTER); a test turns
        # it off to compare with the whole disk.
        self.small_filter = True
        self.material_layout = material_layout
        self.msaa = MultisampleTargets(device)
        self._dummy_material = None
        self.layout0 = device.create_bind_group_layout(
            label="forward.group0",
            entries=[
                uniform_entry(0, SS.VERTEX | SS.FRAGMENT),
                storage_entry(1, SS.FRAGMENT),
                storage_entry(2, SS.VERTEX),
                storage_entry(3, SS.VERTEX),
                uniform_entry(5, SS.VERTEX | SS.FRAGMENT),  # the vertex stage rotates into light space
                {"binding": 6, "visibility": SS.FRAGMENT,
                 "texture": {"sample_type": wgpu.TextureSampleType.depth, "view_dimension": "2d-array"}},
                {"binding": 7, "visibility": SS.FRAGMENT, "sampler": {"type": wgpu.SamplerBindingType.non_filtering}},
                storage_entry(8, SS.FRAGMENT),
                {"binding": 9, "visibility": SS.FRAGMENT,
                 "texture": {"sample_type": wgpu.TextureSampleType.unfilterable_float, "view_dimension": "2d"}},
                {"binding": 10, "visibility": SS.FRAGMENT,
                 "texture": {"sample_type": wgpu.TextureSampleType.unfilterable_float, "view_dimension": "2d-array"}},
            ],
        )
        self.pipeline_layout = device.create_pipeline_layout(
            bind_group_layouts=[self.layout0, material_layout, environment.layout])
        self._modules: dict[tuple[str, ...], object] = {}
        self._pipelines: dict[tuple, wgpu.GPURenderPipeline] = {}
        self._bind_groups = BindGroupCache()

    def module(self, targets: tuple[str, ...]):
        mod = self._modules.get(targets)
        if mod is None:
            mod = create_shader_module(self.device, "forward.wgsl", extra=fragment_entry(targets))
            self._modules[targets] = mod
        return mod

    def pipeline(self, targets: tuple[str, ...], blend: bool, cull: str, constants: tuple, samples: int = 1,
                 jitter: bool = False, early_z: bool = False) -> wgpu.GPURenderPipeline:
        """``constants``: the fragment stage's pipeline constants (``shading_constants``). ``early_z``: the depth
        buffer already holds the opaque surfaces (the depth prepass), so opaque draws test equal without writing."""
        key = (targets, blend, cull, constants, samples, jitter, early_z)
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
                vertex={"module": self.module(targets), "entry_point": "vs_main", "buffers": [vertex_layout(True)],
                        **({"constants": {"JITTER": 1}} if jitter else {})},
                primitive={"topology": wgpu.PrimitiveTopology.triangle_list, "front_face": "ccw", "cull_mode": cull},
                depth_stencil={
                    "format": DEPTH_FORMAT,
                    "depth_write_enabled": not blend and not early_z,
                    # Opaque without early z: greater-equal, so that of two surfaces at the same depth the one drawn
                    # last wins, as the equal test against the prepass decides (a decal on the ground shows whether
                    # or not the frame takes the prepass).
                    "depth_compare": wgpu.CompareFunction.equal if early_z and not blend
                    else wgpu.CompareFunction.greater if blend else wgpu.CompareFunction.greater_equal,
                },
                multisample={"count": samples},
                fragment={"module": self.module(targets), "entry_point": "fs_main", "targets": color_targets,
                          "constants": dict(constants)},
            )
            self._pipelines[key] = pipe
        return pipe

    def background_pipeline(self, targets: tuple[str, ...], samples: int, constants: tuple) -> wgpu.GPURenderPipeline:
        """``constants``: the tone map and dither (``image_constants``)."""
        key = ("background", targets, samples, constants)
        pipe = self._pipelines.get(key)
        if pipe is None:
            module = create_shader_module(self.device, "environment.wgsl", extra=background_entry(targets))
            color_targets = [{"format": TARGETS[t].format, **({} if t in COLOUR_TARGETS else {"write_mask": 0})}
                             for t in targets]
            pipe = self.device.create_render_pipeline(
                label=f"forward.background.{'+'.join(targets)}",
                layout=self.pipeline_layout,
                vertex={"module": module, "entry_point": "vs_background", "buffers": []},
                primitive={"topology": wgpu.PrimitiveTopology.triangle_list},
                depth_stencil={"format": DEPTH_FORMAT, "depth_write_enabled": False,
                               "depth_compare": wgpu.CompareFunction.equal},
                multisample={"count": samples},
                fragment={"module": module, "entry_point": "fs_background", "targets": color_targets,
                          "constants": dict(constants)},
            )
            self._pipelines[key] = pipe
        return pipe

    def _material_placeholder(self):
        """A material group for the background when no surface was drawn before it (the layout needs one)."""
        if self._dummy_material is None:
            tex = self.device.create_texture(size=(1, 1, 1), format="rgba8unorm",
                                             usage=wgpu.TextureUsage.TEXTURE_BINDING)
            record = self.device.create_buffer(size=MATERIAL.itemsize, usage=wgpu.BufferUsage.UNIFORM)
            self._dummy_material = self.device.create_bind_group(layout=self.material_layout, entries=[
                {"binding": 0, "resource": tex.create_view()},
                {"binding": 1, "resource": self.frame_data.material_sampler},
                {"binding": 2, "resource": {"buffer": record}}])
        return self._dummy_material

    def _bind_group0(self, plan, sg):
        fd = self.frame_data
        shadow_view = self.shadow_pass.array_view if plan.shadow is not None else fd.no_shadow_view
        contact_view = self.targets.view("contact")
        coarse_view = self.shadow_pass.coarse.bound_view(plan)
        key = (sg, sg.instance_buffer, sg.draw_ids_buffer, fd.light_buffer, shadow_view,
               contact_view, coarse_view)
        return self._bind_groups.get(key, lambda: self.device.create_bind_group(
            layout=self.layout0,
            entries=[
                {"binding": 0, "resource": {"buffer": fd.frame_buffer}},
                {"binding": 1, "resource": {"buffer": fd.light_buffer}},
                {"binding": 2, "resource": {"buffer": sg.instance_buffer}},
                {"binding": 3, "resource": {"buffer": sg.draw_ids_buffer}},
                {"binding": 5, "resource": {"buffer": fd.shadow_buffer}},
                {"binding": 6, "resource": shadow_view},
                {"binding": 7, "resource": fd.gather_sampler},
                {"binding": 8, "resource": {"buffer": fd.poisson_buffer}},
                {"binding": 9, "resource": contact_view},
                {"binding": 10, "resource": coarse_view},
            ],
        ))

    def invalidate(self) -> None:
        """Nothing to forget when a frame fails before submit: this pass keeps no recorded work across frames."""

    def record(self, encoder, plan, sg) -> None:
        names = tuple(t for t in FORWARD_TARGETS if t in plan.forward_targets)
        imaging = plan.imaging
        background = imaging.environment is not None and imaging.show_environment
        if not imaging.split_data_pass:
            self._draw(encoder, plan, sg, names[:MAX_ATTACHMENTS], 1, False, background, False)
            data = names[MAX_ATTACHMENTS:]
        else:
            colour = tuple(t for t in names if t in COLOUR_TARGETS)
            data = tuple(t for t in names if t not in COLOUR_TARGETS)
            if colour:
                self._draw(encoder, plan, sg, colour, imaging.msaa, imaging.jitter != (0.0, 0.0), background, False)
        # Data targets beyond one pass's attachments go to further single-sample passes.
        for k in range(0, len(data), MAX_ATTACHMENTS):
            self._draw(encoder, plan, sg, data[k:k + MAX_ATTACHMENTS], 1, False, False, True)

    def _draw(self, encoder, plan, sg, names, samples: int, jitter: bool, background: bool, data_only: bool):
        """One render pass over the camera's draws into ``names`` (multisampled and resolved when samples > 1)."""
        if samples > 1:
            self.msaa.ensure(*plan.size, samples)
        attachments = []
        for t in names:
            clear = TARGETS[t].clear
            attachment = {
                "view": self.targets.view(t),
                "clear_value": plan.background if clear is None else clear,
                "load_op": wgpu.LoadOp.clear,
                "store_op": wgpu.StoreOp.store,
            }
            if samples > 1:
                attachment.update(view=self.msaa.view(t), resolve_target=self.targets.view(t),
                                  store_op=wgpu.StoreOp.discard)
            attachments.append(attachment)
        # Early z: a single-sample, unjittered pass starts from the depth prepass (same vertex positions, bit for
        # bit: @invariant) and shades each pixel once.
        early_z = plan.early_z and samples == 1 and not jitter
        if early_z:
            depth = {"view": self.targets.prepass_view, "depth_load_op": wgpu.LoadOp.load,
                     "depth_store_op": wgpu.StoreOp.store}
        else:
            depth = {"view": self.msaa.view("depth") if samples > 1 else self.targets.depth_view,
                     "depth_clear_value": 0.0, "depth_load_op": wgpu.LoadOp.clear,
                     "depth_store_op": wgpu.StoreOp.discard if samples > 1 else wgpu.StoreOp.store}
        rp = encoder.begin_render_pass(
            label="forward data" if data_only else "forward",
            color_attachments=attachments,
            depth_stencil_attachment=depth,
        )
        draws = plan.draws.camera
        if draws or background:
            rp.set_bind_group(0, self._bind_group0(plan, sg))
            rp.set_bind_group(2, self.environment.bind_group)
        material_bound = False
        if draws:
            constants = shading_constants(plan)
            if plan.shadow is not None and plan.shadow.shadow_mode == "pcss":  # the test only where bounds are bound
                constants += (("PCSS_COARSE_TEST", int(self.shadow_pass.coarse.bound_view(plan) is not
                                                       self.shadow_pass.coarse.never_view)),
                              ("PCSS_QUAD_SHARED", int(self.quad_shared_search)),
                              ("PCSS_SMALL_FILTER", int(self.small_filter)))
            current = None
            # Opaque and masked first (draws are sorted by alpha mode), translucent last.
            for d in draws:
                blend = bool(sg.group_alpha[d.group] == BLEND)
                if blend and data_only:
                    break  # translucent surfaces write no data
                if blend and background:
                    self._draw_background(rp, plan, names, samples, material_bound)
                    background, current = False, None
                cull = "none" if sg.group_double_sided[d.group] else sg.group_back_face[d.group]
                masked = bool(sg.group_alpha[d.group] == MASK)
                pipe = self.pipeline(names, blend, cull, (*constants, ("ALPHA_TESTED", int(masked))), samples,
                                     jitter, early_z)
                if pipe is not current:
                    rp.set_pipeline(pipe)
                    current = pipe
                rp.set_bind_group(1, sg.material_bind_groups[int(sg.groups.material[d.group])])
                material_bound = True
                draw_instanced(rp, sg, d)
        if background:
            self._draw_background(rp, plan, names, samples, material_bound)
        rp.end()

    def _draw_background(self, rp, plan, names, samples: int, material_bound: bool) -> None:
        rp.set_pipeline(self.background_pipeline(names, samples, image_constants(plan.imaging)))
        if not material_bound:
            rp.set_bind_group(1, self._material_placeholder())
        rp.draw(3, 1, 0, 0)
