"""Depth epochs of the shadow maps: a layer is redrawn over its last map without clearing it first.

Clearing a 2048 x 2048 depth32float layer is a 16 MB memset on lavapipe; on this project's 2-core machine the three
clears of the matched benchmark's moving frame cost ~8 ms of its ~47. So each redraw of a layer stores its depths
one binade higher than its last (each layer has its own epoch: the shadow pass draws again only the layers that
changed, and ShadowData.layer_depth_scale tells the forward pass each layer's): in epoch ``e`` (0 .. EPOCHS - 1)
the caster pass's viewport maps the reverse-Z light depth ``d`` (1 nearest the light, 0 at the far end of the
cascade's range) to ``2**(e - EPOCHS) * (1 + d)``, in ``[2**(e - EPOCHS), 2**(e - EPOCHS + 1)]``. Everything
drawn in an earlier epoch is smaller, so it loses every depth test (``greater``) against what is drawn now, and it
converts (``depth_of_stored``) to a depth below 0, which reads as nothing drawn, exactly as a cleared texel does.
After the last epoch the layer is cleared and epoch 0 starts again: one clear per EPOCHS redraws of the layer.

The epochs differ by powers of two, which scale every step of float arithmetic exactly: the rasteriser's
interpolation, the slope bias (a multiple of the stored depth's slope) and the conversion back. With the bias clamp
scaled the same way (``stored_clamp_exponent``), a map drawn in any epoch converts to the same depths bit for bit
(tests/test_shadow_epochs.py checks it against the maps the GPU drew), so an image does not depend on the epoch its
maps were drawn in, nor on what the renderer drew before. The cost is precision: ``1 + d`` keeps ``d`` on a 2**-23
grid, where a full-range map keeps it on a 2**-24 grid or finer.

Pure numbers and numpy; no wgpu here.
"""

from __future__ import annotations

import numpy as np

__all__ = ["EPOCHS", "first_epoch", "next_epoch", "needs_clear", "viewport_depth_range", "depth_scale",
           "stored_clamp_exponent", "depth_of_stored"]

EPOCHS = 16


def _check(epoch: int) -> int:
    if not 0 <= epoch < EPOCHS:
        raise ValueError(f"epoch must be in [0, {EPOCHS - 1}], got {epoch!r}")
    return int(epoch)


def first_epoch() -> int:
    """The epoch a renderer's maps start in before their first draw (the first draw wraps to epoch 0)."""
    return EPOCHS - 1


def next_epoch(epoch: int) -> int:
    """The epoch of the next redraw of the maps."""
    return (_check(epoch) + 1) % EPOCHS


def needs_clear(layer_epoch: int | None, epoch: int) -> bool:
    """Whether a layer last drawn in ``layer_epoch`` (None: never) must be cleared before it is drawn in ``epoch``:
    unless what it holds lies in an earlier, lower epoch."""
    return layer_epoch is None or layer_epoch >= epoch


def viewport_depth_range(epoch: int) -> tuple[float, float]:
    """(min_depth, max_depth) of the caster pass's viewport in ``epoch``: stored = min_depth * (1 + d)."""
    lo = 2.0 ** (_check(epoch) - EPOCHS)
    return lo, 2.0 * lo


def depth_scale(epoch: int) -> float:
    """The factor that takes a value stored in ``epoch`` back to ``1 + d`` (ShadowData.layer_depth_scale[layer])."""
    return 2.0 ** (EPOCHS - _check(epoch))


def stored_clamp_exponent(clamp_exponent: int, epoch: int) -> int:
    """The caster pipeline's bias clamp exponent in stored depth for a clamp of ``2**clamp_exponent`` of d."""
    return int(clamp_exponent) + _check(epoch) - EPOCHS


def depth_of_stored(stored, epoch: int) -> np.ndarray:
    """Reverse-Z light depth ``d`` of stored shadow-map values drawn in ``epoch`` (as shadow.wgsl reads them): texels
    holding nothing drawn in this epoch (cleared, or an earlier epoch's) read 0, as an empty texel of a cleared map."""
    d = np.asarray(stored, np.float32) * np.float32(depth_scale(epoch)) - np.float32(1.0)
    return np.maximum(d, np.float32(0.0))
