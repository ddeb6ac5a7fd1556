"""ShadowPass (spec "Shadow Map Rendering"): one render pass per cascade layer into a reverse-Z depth32float
2D-array texture. Opaque casters use a pipeline with no fragment stage; MASK casters an alpha-tested one; BLEND
casters are not drawn. Slope-scaled depth bias is negative under reverse-Z, clamped per cascade
(``shadow.bias_clamp_exponent``). A layer is drawn again only when its matrix, its casters or the scene changed;
each redraw stores its depths in the layer's next depth epoch (``shadow_epochs.py``), over its last map without a
clear, so a layer is cleared once per ``EPOCHS`` redraws."""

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
    def __init__(self, device, casters: CasterPipelines, coarse_bounds: bool = True) -> None:
        """``coarse_bounds``: build PCSS's coarse bounds (coarse_max.py; the renderer turns them off on CPU adapters,
        where the test they serve only costs)."""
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
        # Per layer: the epoch it was last drawn in (None: never, shadow_epochs.py) and what it was drawn from.
        self.layer_epochs: list[int | None] = []
        self._layer_keys: list[tuple | None] = []
        self._pending: list[tuple[int, tuple, int]] = []  # (layer, key, epoch) of the redraws prepare() decided on
        self.coarse = CoarseMax(device)  # PCSS's coarse depth bounds of the layers (coarse_max.py)
        self.coarse.enabled = bool(coarse_bounds)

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
        self._layer_keys = [None] * layers
        self.coarse.ensure(resolution, layers)

    def prepare(self, plan, scene_gpu) -> tuple[float, ...]:
        """Decide before the frame's uniforms are written which layers are redrawn, each in its next epoch; returns
        per layer the factor the forward pass takes its stored depths back with (``shadow_epochs.depth_scale``).
        Changes nothing the next frame relies on: ``record`` takes the decision over."""
        self._pending = []
        shadow = plan.shadow
        if shadow is None:
            return ()
        config = shadow.config
        self._ensure_map(config.resolution, shadow.layers)
        # A layer's map depends only on the scene, its matrix (relative to the render origin), its casters and the
        # caster settings: when none changed since it was drawn (a still camera and sun, a small move that leaves
        # the cascade's box where it was, compute_shadow_cascades), the map on the GPU is still right and is not
        # drawn again. With the depth fit the GPU makes every layer's matrix from the camera's depth prepass: its key
        # holds what the fit's inputs depend on beyond the scene (docs/design.md), and the image size the prepass has.
        coarse = self.coarse.enabled and shadow.shadow_mode == "pcss"  # PCSS reads the maps' bounds too
        fitted = None if shadow.depth_fit is None else (shadow.depth_fit.key, plan.size)
        common = (scene_gpu, self.texture, plan.scene_version, plan.origin.tobytes(), config.slope_bias,
                  config.caster_cull.value, fitted, coarse)
        ids, lists = plan.draws.ids, plan.draws.layers
        scales = []
        for layer in range(shadow.layers):
            epoch = self.layer_epochs[layer]
            if layer not in plan.idle_layers:  # no visible surface reads an idle layer: left as it was
                casters = [ids[d.first:d.first + d.count].tobytes() for d in lists[layer]]
                key = common + (shadow.layer_view_proj[layer].tobytes(), shadow.bias_clamp_exponents[layer],
                                tuple(casters))
                if not same_key(key, self._layer_keys[layer]):
                    epoch = next_epoch(first_epoch() if epoch is None else epoch)
                    self._pending.append((layer, key, epoch))
            scales.append(1.0 if epoch is None else depth_scale(epoch))
        return tuple(scales)

    def record(self, encoder, plan, scene_gpu) -> None:
        shadow = plan.shadow
        if shadow is None:
            return
        pending, self._pending = self._pending, []
        config = shadow.config
        cull_of = _cull_policy(config.caster_cull.value, scene_gpu)
        cleared = 0
        for layer, key, epoch in pending:
            # What the layer holds from an earlier epoch loses every depth test and reads as empty: no clear.
            clear = needs_clear(self.layer_epochs[layer], epoch)
            cleared += clear
            self.layer_epochs[layer] = epoch
            self._layer_keys[layer] = key
            lo, hi = viewport_depth_range(epoch)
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
            self.casters.draw(rp, scene_gpu, plan.draws.layers[layer], layer, cull_of, (config.slope_bias, clamp))
            rp.end()
        drawn = [layer for layer, _, _ in pending]
        self.coarse.update(plan, scene_gpu, drawn)
        self.totals = (self.totals[0] + len(drawn), self.totals[1] + cleared)

    def invalidate(self) -> None:
        """Forget what the layers hold (a frame failed between record and submit): the next frame clears and
        redraws them all."""
        self._pending = []
        self.layer_epochs = [None] * self.layers
        self._layer_keys = [None] * self.layers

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
        self.layer_epochs, self._layer_keys, self._pending = [], [], []


def _cull_policy(policy: str, scene_gpu):
    """Cull mode per draw group under a ShadowConfig.caster_cull policy: 'auto' culls back faces of closed
    meshes only (exact), 'material' follows the material's double_sided, 'none' culls nothing."""
    if policy == "auto":
        return lambda g: scene_gpu.group_back_face[g] if scene_gpu.group_closed[g] else "none"
    if policy == "material":
        return lambda g: "none" if scene_gpu.group_double_sided[g] else scene_gpu.group_back_face[g]
    return lambda g: "none"
