"""ShadowPass (spec "Shadow Map Rendering"): one render pass per cascade layer into a reverse-Z depth32float
2D-array texture. Opaque casters use a pipeline with no fragment stage; MASK casters an alpha-tested one; BLEND
casters are not drawn. Slope-scaled depth bias is negative under reverse-Z, clamped per cascade
(``shadow.bias_clamp_exponent``). Each redraw stores its depths in the next depth epoch (``shadow_epochs.py``), over
the last maps without a clear; the layers are cleared once per ``EPOCHS`` redraws."""

from __future__ import annotations

import numpy as np
import wgpu

from ..gpu.targets import DEPTH_FORMAT
from ..shadow_epochs import (
    depth_of_stored,
    depth_scale,
    first_epoch,
    needs_clear,
    next_epoch,
    stored_clamp_exponent,
    viewport_depth_range,
)
from .casters import CasterPipelines
from .coarse_max import CoarseMax
from .common import same_key

__all__ = ["ShadowPass"]


class ShadowPass:
    def __init__(self, device, casters: CasterPipelines) -> None:
        self.device = device
        self.casters = casters
        self.texture: wgpu.GPUTexture | None = None
        self.array_view = None
        self.layer_views: list = []
        self.resolution = 0
        self.layers = 0
        # Layers drawn, and of those cleared first (once per EPOCHS redraws, or a first draw), since the pass was
        # made: a render's counts are the differences.
        self.totals = (0, 0)
        self.epoch = first_epoch()  # the depth epoch of the maps the forward pass reads (shadow_epochs.py)
        self.layer_epochs: list[int | None] = []  # the epoch each layer was last drawn in (None: never)
        self._drawn_key: tuple | None = None
        self._pending: tuple | None = None  # (key, epoch) of the redraw prepare() decided on
        self.coarse = CoarseMax(device)  # PCSS's coarse depth bounds of the layers (coarse_max.py)

    def _ensure_map(self, resolution: int, layers: int) -> None:
        """(Re)create the shadow map only when its resolution or layer count changes."""
        if self.texture is not None and self.resolution == resolution and self.layers == layers:
            return
        self.release()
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
        self.layer_epochs = [None] * layers
        self.coarse.ensure(resolution, layers)

    def prepare(self, plan, scene_gpu) -> float:
        """Decide before the frame's uniforms are written whether the maps are redrawn, and in which epoch; returns
        the factor the forward pass takes the maps' stored depths back with (``shadow_epochs.depth_scale``).
        Changes nothing the next frame relies on: ``record`` takes the decision over."""
        self._pending = None
        shadow = plan.shadow
        if shadow is None:
            return depth_scale(self.epoch)
        config = shadow.config
        self._ensure_map(config.resolution, shadow.layers)
        # The maps depend only on the scene, the layer matrices (relative to the render origin) and the caster
        # settings: when none changed since they were drawn (a still camera and sun, sub-frames of an
        # accumulation without light jitter), the maps on the GPU are still right and are not drawn again.
        # With the depth fit the GPU makes the matrices; its key holds what they depend on (docs/design.md).
        coarse = self.coarse.enabled and shadow.shadow_mode == "pcss"  # PCSS reads the maps' bounds too
        key = (scene_gpu, self.texture, plan.scene_version, plan.origin.tobytes(), shadow.layer_view_proj.tobytes(),
               config.slope_bias, config.caster_cull.value, shadow.bias_clamp_exponents,
               None if shadow.depth_fit is None else shadow.depth_fit.key, _layer_ids(plan.draws).tobytes(),
               plan.idle_layers, coarse)
        if same_key(key, self._drawn_key):
            return depth_scale(self.epoch)
        self._pending = (key, next_epoch(self.epoch))
        return depth_scale(self._pending[1])

    def record(self, encoder, plan, scene_gpu) -> None:
        shadow = plan.shadow
        if shadow is None or self._pending is None:
            return
        self._drawn_key, epoch = self._pending
        self.epoch = epoch
        self._pending = None
        config = shadow.config
        cull_of = _cull_policy(config.caster_cull.value, scene_gpu)
        lo, hi = viewport_depth_range(epoch)
        drawn, cleared = [], 0
        for layer, draws in enumerate(plan.draws.layers):
            if layer in plan.idle_layers:
                continue  # no visible surface reads this layer (plan.idle_shadow_layers): left as it was
            drawn.append(layer)
            # What the layer holds from an earlier epoch loses every depth test and reads as empty: no clear.
            clear = needs_clear(self.layer_epochs[layer], epoch)
            cleared += clear
            self.layer_epochs[layer] = epoch
            rp = encoder.begin_render_pass(
                label=f"shadow layer {layer}",
                color_attachments=[],
                depth_stencil_attachment={
                    "view": self.layer_views[layer],
                    "depth_clear_value": 0.0,
                    "depth_load_op": wgpu.LoadOp.clear if clear else wgpu.LoadOp.load,
                    "depth_store_op": wgpu.StoreOp.store,
                },
            )
            rp.set_viewport(0, 0, self.resolution, self.resolution, lo, hi)
            clamp = stored_clamp_exponent(shadow.bias_clamp_exponents[layer], epoch)
            self.casters.draw(rp, scene_gpu, draws, layer, cull_of, (config.slope_bias, clamp))
            rp.end()
        self.coarse.update(plan, scene_gpu, drawn)
        self.totals = (self.totals[0] + len(drawn), self.totals[1] + cleared)

    def invalidate(self) -> None:
        """Forget what the layers hold (a frame failed between record and submit): the next frame clears and
        redraws them all."""
        self._drawn_key = self._pending = None
        self.layer_epochs = [None] * self.layers

    def layer_depth_scale(self, layer: int) -> float:
        """The factor taking layer ``layer``'s stored values back to 1 + depth (0 while it was never drawn)."""
        epoch = self.layer_epochs[layer] if 0 <= layer < self.layers else None
        return 0.0 if epoch is None else depth_scale(epoch)

    def read_layer(self, layer: int) -> np.ndarray:
        """Read one shadow-map layer back as (res, res) float32 reverse-Z depth, 0 where nothing is drawn (a debug
        view, not per frame): the stored values taken back from the layer's depth epoch."""
        if self.texture is None or not 0 <= layer < self.layers:
            raise ValueError(f"layer must be in [0, {max(self.layers - 1, 0)}], got {layer}"
                             + ("" if self.texture is not None else " (no shadowed frame was rendered yet)"))
        res = self.resolution
        data = self.device.queue.read_texture(
            {"texture": self.texture, "origin": (0, 0, layer), "aspect": wgpu.TextureAspect.depth_only},
            {"bytes_per_row": res * 4, "rows_per_image": res},
            (res, res, 1),
        )
        stored = np.frombuffer(data, np.float32).reshape(res, res)
        epoch = self.layer_epochs[layer]
        return np.zeros((res, res), np.float32) if epoch is None else depth_of_stored(stored, epoch)

    def release(self) -> None:
        self.coarse.release()
        if self.texture is not None:
            self.texture.destroy()
        self.texture, self.array_view, self.layer_views = None, None, []
        self.resolution = self.layers = 0
        self.layer_epochs = []
        self._drawn_key = self._pending = None


def _cull_policy(policy: str, scene_gpu):
    """Cull mode per draw group under a ShadowConfig.caster_cull policy: 'auto' culls back faces of closed
    meshes only (exact), 'material' follows the material's double_sided, 'none' culls nothing."""
    if policy == "auto":
        return lambda g: "back" if scene_gpu.group_closed[g] else "none"
    if policy == "material":
        return lambda g: "none" if scene_gpu.group_double_sided[g] else "back"
    return lambda g: "none"


def _layer_ids(draws) -> np.ndarray:
    """The instance ids drawn into the shadow layers (after the camera's in ``draws.ids``): the caster culling
    depends on the camera too (slice faces), so the kept maps must have been drawn from the same casters."""
    return draws.ids[sum(d.count for d in draws.camera):]
