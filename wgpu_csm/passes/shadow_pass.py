"""ShadowPass (spec "Shadow Map Rendering", digest 5): one render pass per cascade layer into a reverse-Z
depth32float 2D-array texture. Opaque casters use a pipeline with no fragment stage; MASK casters an
alpha-tested one; BLEND casters are not drawn. Slope-scaled depth bias is negative under reverse-Z."""

from __future__ import annotations

import numpy as np
import wgpu

from ..drawlist import Draw
from ..gpu.resources import SceneGpu, create_buffer
from ..gpu.shaders import create_shader_module
from ..layouts import ALPHA_MODE_CODES, CASCADE_SLOT_STRIDE, MAX_LAYERS, column_major
from .common import SS, caster_bind_group, draw_instanced, storage_entry, uniform_entry, vertex_layout

DEPTH_FORMAT = wgpu.TextureFormat.depth32float
# The slope-scaled bias is capped per cascade at this many texels' world size of depth. The reference caps it
# at 0.005 in NDC depth, which is 0.5 m for a 100 m deep cascade: enough peter-panning to lose the contact
# shadows of small features. Receivers at grazing angles get their margin from the normal offset instead
# (an offset of d along the normal is d / (N.L) of light depth), so a small cap costs no acne.
SLOPE_BIAS_CLAMP_TEXELS = 2.0


def bias_clamp_exponent(texel_world_size: float, depth_range: float) -> int:
    """log2 of the depth-bias clamp for a cascade, rounded down to a power of two so that pipelines (which
    hold the clamp as fixed state) come from a small cache instead of being rebuilt as cascades change."""
    clamp = SLOPE_BIAS_CLAMP_TEXELS * texel_world_size / max(depth_range, 1e-9)
    return int(np.clip(np.floor(np.log2(max(clamp, 2.0**-40))), -40, -1))


def caster_cull_mode(policy: str, scene_gpu: SceneGpu, material: int, mesh: int) -> str:
    """The shadow pipeline's cull mode for one draw under a ShadowConfig.caster_cull policy."""
    if policy == "auto":
        return "back" if scene_gpu.mesh_closed[mesh] else "none"
    if policy == "material":
        return "none" if scene_gpu.material_double_sided[material] else "back"
    return "none"


class ShadowPass:
    def __init__(self, device, material_layout) -> None:
        self.device = device
        self.material_layout = material_layout
        self.layout0 = device.create_bind_group_layout(
            label="shadow.group0",
            entries=[
                uniform_entry(0, SS.VERTEX, dynamic=True),
                storage_entry(1, SS.VERTEX),
                storage_entry(2, SS.VERTEX),
                storage_entry(3, SS.FRAGMENT),
            ],
        )
        # Opaque casters have no fragment stage and need no material group.
        self.opaque_layout = device.create_pipeline_layout(bind_group_layouts=[self.layout0])
        self.masked_layout = device.create_pipeline_layout(bind_group_layouts=[self.layout0, material_layout])
        self.module = create_shader_module(device, "shadow_depth.wgsl")
        usage = wgpu.BufferUsage.UNIFORM | wgpu.BufferUsage.COPY_DST
        self.cascade_buffer = create_buffer(device, "cascade_slots", MAX_LAYERS * CASCADE_SLOT_STRIDE, usage)
        self._slots = np.zeros((MAX_LAYERS, CASCADE_SLOT_STRIDE // 4), np.float32)
        self._pipelines: dict[tuple, wgpu.GPURenderPipeline] = {}
        self._bind_group: tuple | None = None  # (scene_gpu, bind group) of the last scene drawn
        self.texture: wgpu.GPUTexture | None = None
        self.array_view = None
        self.layer_views: list = []
        self.resolution = 0
        self.layers = 0

    # -- resources
    def ensure_map(self, resolution: int, layers: int) -> None:
        """(Re)create the shadow map only when its resolution or layer count changes."""
        layers = max(1, layers)
        if self.texture is not None and self.resolution == resolution and self.layers == layers:
            return
        if self.texture is not None:
            self.texture.destroy()
        self.texture = self.device.create_texture(
            label="shadow_map",
            size=(resolution, resolution, layers),
            format=DEPTH_FORMAT,
            usage=wgpu.TextureUsage.RENDER_ATTACHMENT | wgpu.TextureUsage.TEXTURE_BINDING | wgpu.TextureUsage.COPY_SRC,
        )
        self.array_view = self.texture.create_view(dimension="2d-array", base_array_layer=0, array_layer_count=layers)
        self.layer_views = [
            self.texture.create_view(dimension="2d", base_array_layer=i, array_layer_count=1) for i in range(layers)
        ]
        self.resolution, self.layers = resolution, layers

    def _pipeline(self, masked: bool, cull: str, slope_bias: float, clamp_exp: int) -> wgpu.GPURenderPipeline:
        key = (masked, cull, float(slope_bias), clamp_exp)
        pipe = self._pipelines.get(key)
        if pipe is None:
            fragment = None
            if masked:
                fragment = {"module": self.module, "entry_point": "fs_masked", "targets": []}
            pipe = self.device.create_render_pipeline(
                label=f"shadow.{'masked' if masked else 'opaque'}.{cull}",
                layout=self.masked_layout if masked else self.opaque_layout,
                vertex={"module": self.module, "entry_point": "vs_main", "buffers": [vertex_layout(False)]},
                primitive={"topology": wgpu.PrimitiveTopology.triangle_list, "front_face": "ccw", "cull_mode": cull},
                depth_stencil={
                    "format": DEPTH_FORMAT,
                    "depth_write_enabled": True,
                    "depth_compare": wgpu.CompareFunction.greater,
                    "depth_bias": 0,
                    "depth_bias_slope_scale": -float(slope_bias),
                    # Negative: reverse-Z pushes caster depth toward 0, away from the light.
                    "depth_bias_clamp": -(2.0**clamp_exp),
                },
                fragment=fragment,
            )
            self._pipelines[key] = pipe
        return pipe

    def _bind_group0(self, scene_gpu: SceneGpu):
        if self._bind_group is None or self._bind_group[0] is not scene_gpu:
            self._bind_group = (scene_gpu, caster_bind_group(self.device, self.layout0, self.cascade_buffer, scene_gpu))
        return self._bind_group[1]

    # -- per frame
    def upload(self, view_projs: np.ndarray) -> None:
        """Write the (layers, 4, 4) light view-projections into their dynamic-offset slots."""
        n = len(view_projs)
        self._slots[:n, :16] = column_major(view_projs).reshape(n, 16)
        self.device.queue.write_buffer(self.cascade_buffer, 0, self._slots[:n])

    def record(self, encoder, scene_gpu: SceneGpu, layer_draws: list[list[Draw]], slope_bias: float,
               clamp_exps: list[int], caster_cull: str) -> None:
        bg0 = self._bind_group0(scene_gpu)
        groups = scene_gpu.groups
        for layer, draws in enumerate(layer_draws):
            rp = encoder.begin_render_pass(
                label=f"shadow layer {layer}",
                color_attachments=[],
                depth_stencil_attachment={
                    "view": self.layer_views[layer],
                    "depth_clear_value": 0.0,
                    "depth_load_op": wgpu.LoadOp.clear,
                    "depth_store_op": wgpu.StoreOp.store,
                },
            )
            current = None
            for d in draws:
                mat = int(groups.material[d.group])
                masked = scene_gpu.material_alpha[mat] == ALPHA_MODE_CODES["MASK"]
                cull = caster_cull_mode(caster_cull, scene_gpu, mat, int(groups.mesh[d.group]))
                pipe = self._pipeline(bool(masked), cull, slope_bias, clamp_exps[layer])
                if pipe is not current:
                    rp.set_pipeline(pipe)
                    rp.set_bind_group(0, bg0, [layer * CASCADE_SLOT_STRIDE])
                    current = pipe
                if masked:
                    rp.set_bind_group(1, scene_gpu.material_bind_groups[mat])
                draw_instanced(rp, scene_gpu, d)
            rp.end()

    def read_layer(self, layer: int) -> np.ndarray:
        """Read one shadow-map layer back as (res, res) float32 reverse-Z depth (a debug view, not per frame)."""
        if self.texture is None or not 0 <= layer < self.layers:
            raise ValueError(f"layer must be in [0, {self.layers - 1}], got {layer}")
        res = self.resolution
        data = self.device.queue.read_texture(
            {"texture": self.texture, "origin": (0, 0, layer), "aspect": wgpu.TextureAspect.depth_only},
            {"bytes_per_row": res * 4, "rows_per_image": res},
            (res, res, 1),
        )
        return np.frombuffer(data, np.float32).reshape(res, res).copy()
