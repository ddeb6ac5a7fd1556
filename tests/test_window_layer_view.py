"""The window's shadow-layer debug view, drawn into rendercanvas's offscreen canvas (no display needed): the
present shader takes each layer's stored values back from its depth epoch (shadow_epochs.py), so the casters show
as a spread of greys from far (dark) to near the light (bright), not as one flat grey."""

from __future__ import annotations

import numpy as np
import pytest

import wgpu_csm as wc

W, H = 1280, 720


def test_the_shadow_layer_view_shows_depths_not_stored_values():
    pytest.importorskip("imgui_bundle", reason="imgui-bundle comes with the test extra")
    from rendercanvas.offscreen import RenderCanvas

    from wgpu_csm.viewer import Viewer
    from wgpu_csm.window import WINDOW_DEBUG_VIEWS, WindowViewer

    scene, cam, sun = wc.demo_view(W / H)
    viewer = Viewer(scene, camera=cam, lights=[sun], size=(W, H))
    canvas = RenderCanvas(size=(W, H))
    win = WindowViewer(viewer, canvas)
    canvas.draw()
    x0 = int(win.panel_rect[2]) + 8  # right of the settings panel
    win.debug_choice = WINDOW_DEBUG_VIEWS.index("shadow layer")
    shown = 0
    for layer in range(viewer.renderer.shadow_layers):
        win.debug_layer = layer
        grey = np.asarray(canvas.draw())[:, x0:, 0]
        depth = viewer.renderer.shadow_map_layer(layer)
        if not np.any(depth > 0.0):
            assert grey.max() == 0, layer  # nothing drawn in this layer: black
            continue
        shown += 1
        # The layer's depths are spread over black..white (1st to 99th percentile of its drawn texels): the view
        # must show many levels and reach near white. Stored values read as depths gave 2 levels, 0 and 8.
        assert len(np.unique(grey)) > 50 and grey.max() > 200, (layer, len(np.unique(grey)), grey.max())
    assert shown >= 2
