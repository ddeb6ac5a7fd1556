"""Viewer on an offscreen rendercanvas: events drive the camera, draws present rendered frames."""

from __future__ import annotations

import numpy as np
import pytest
from rendercanvas.offscreen import RenderCanvas

import wgpu_csm as wc
from wgpu_csm.viewer import Viewer, cascade_statistics


def ev(kind, **kw):
    return {"event_type": kind, "modifiers": (), **kw}


def test_viewer_draws_and_a_drag_changes_the_image():
    viewer = Viewer(wc.demo_scene(), size=(96, 64))
    canvas = RenderCanvas(size=(96, 64))
    viewer.attach(canvas)
    first = np.asarray(canvas.draw()).copy()
    assert first.shape == (64, 96, 4) and first[..., :3].std() > 5
    yaw = viewer.camera.yaw
    canvas.submit_event(ev("pointer_down", x=10, y=10, button=2, buttons=(2,)))
    canvas.submit_event(ev("pointer_move", x=40, y=12, button=0, buttons=(2,)))
    canvas.submit_event(ev("pointer_up", x=40, y=12, button=2, buttons=()))
    canvas._process_events()  # what rendercanvas's event loop does before each draw (no loop runs offscreen)
    assert viewer.camera.yaw == pytest.approx(yaw + 30 * 0.003)
    second = np.asarray(canvas.draw())
    assert np.abs(second.astype(int) - first.astype(int)).mean() > 1, "the drag turned the view"
    viewer.close()
    assert viewer.renderer is None


def test_cascade_statistics_follow_the_splits():
    cam = wc.Camera(aspect=16 / 9)
    sc = wc.compute_shadow_cascades(cam, (0.3, -1, 0.2), wc.ShadowConfig(max_distance=60.0), None)
    stats = cascade_statistics(sc, cam, 2048)
    assert [s["far_m"] for s in stats] == pytest.approx(list(sc.splits))
    assert stats[0]["near_m"] == pytest.approx(cam.near)
    dens = [s["texels_per_m"] for s in stats]
    assert dens == sorted(dens, reverse=True), "nearer cascades are denser"
    assert Viewer(wc.demo_scene()).cascade_statistics()[0]["cascade"] == 0


def test_closing_the_canvas_releases_the_renderer():
    viewer = Viewer(wc.demo_scene(), size=(48, 32))
    canvas = RenderCanvas(size=(48, 32))
    viewer.attach(canvas)
    canvas.draw()
    assert viewer.renderer is not None
    canvas.close()
    canvas._process_events()
    assert viewer.renderer is None, "a closed viewer frees its render targets, shadow map and scene buffers"


def test_jupyter_settings_panel_drives_the_viewer():
    pytest.importorskip("ipywidgets", reason="ipywidgets comes with the test extra")
    jupyter = pytest.importorskip("rendercanvas.jupyter", reason="jupyter_rfb comes with the test extra")
    from wgpu_csm.viewer_panel import settings_panel

    viewer = Viewer(wc.demo_scene(), size=(64, 48))
    panel = settings_panel(viewer, jupyter.RenderCanvas(size=(64, 48)))
    widgets = {getattr(c, "description", ""): c for c in panel.children[1].children}
    widgets["mode"].value = "pcss"
    widgets["cascades"].value = 2
    widgets["sun pitch"].value = 20.0
    assert viewer.shadows.shadow_mode == "pcss" and viewer.shadows.cascade_count == 2
    assert -viewer.lights[0].direction[1] == pytest.approx(np.sin(np.radians(20.0)))
    table = panel.children[1].children[-1].value
    assert "<svg" in table and table.count("<rect") == 2, "the split plot shows one bar per cascade"
