"""Viewer on an offscreen rendercanvas (and a recording stand-in canvas): events drive the camera, draws present
rendered frames, draws happen only when something changed, and the Jupyter panel edits the viewer in place."""

from __future__ import annotations

import asyncio
import math

import numpy as np
import pytest
from rendercanvas.offscreen import RenderCanvas

import wgpu_csm as wc
from wgpu_csm.viewer import CPU_SIZE, Viewer, cascade_statistics


def ev(kind, **kw):
    return {"event_type": kind, "modifiers": (), **kw}


class Bitmap:
    def __init__(self):
        self.images = []

    def set_bitmap(self, image):
        self.images.append(np.asarray(image).copy())


class RecordingCanvas:
    """The rendercanvas calls the viewer makes, recorded: draws requested, bitmaps presented."""

    def __init__(self, size):
        self.size = size
        self.context = Bitmap()
        self.requests = 0
        self.handlers = []
        self.cursor = "default"

    def get_context(self, kind):
        assert kind == "bitmap"
        return self.context

    def get_physical_size(self):
        return self.size

    def get_logical_size(self):
        return tuple(float(v) for v in self.size)

    def add_event_handler(self, fn, *types):
        self.handlers.append(fn)

    def request_draw(self, fn=None):
        self.requests += 1
        self.draw_fn = fn

    def set_cursor(self, cursor):
        self.cursor = cursor

    def send(self, event):
        for fn in self.handlers:
            fn(event)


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
    assert second.shape == first.shape, "a frame rendered smaller while moving is brought to the canvas size"
    assert np.abs(second.astype(int) - first.astype(int)).mean() > 1, "the drag turned the view"
    viewer.close()
    assert viewer.renderer is None


def test_draws_only_when_something_changed_and_settles_at_full_resolution():
    async def scenario():
        viewer = Viewer(wc.demo_scene(), size=(96, 64), adaptive=True)
        viewer.target_fps = 1e6  # any frame is too slow: moving frames use the smallest scale
        canvas = RecordingCanvas((96, 64))
        viewer.attach(canvas)
        assert canvas.requests == 1
        viewer._draw()
        viewer._draw()  # two still frames: full size, and nothing asks for more
        assert viewer.render_size == (96, 64) and canvas.requests == 1
        # A held key: every frame asks for the next one, at a reduced resolution.
        canvas.send(ev("key_down", key="w"))
        assert canvas.requests == 2
        viewer._draw()
        assert canvas.requests == 3 and viewer.render_size == (36, 24)
        assert canvas.context.images[-1].shape == (64, 96, 4)
        z = viewer.camera.position[2]
        canvas.send(ev("key_up", key="w"))
        viewer._draw()  # integrates the rest of the hold; the camera has stopped
        assert viewer.camera.position[2] < z and not viewer.controller.is_moving
        requests = canvas.requests
        await asyncio.sleep(0.3)  # the settle timer asks for one full-quality frame
        assert canvas.requests == requests + 1
        viewer._draw()
        assert viewer.render_size == (96, 64) and viewer.status().startswith("96x64")
        assert canvas.requests == requests + 1, "and then nothing more"
        viewer.close()

    asyncio.run(scenario())


def test_placeholder_first_frame_and_errors_do_not_stop_the_viewer():
    viewer = Viewer(wc.demo_scene(), size=(80, 48))
    canvas = RecordingCanvas((80, 48))
    viewer.attach(canvas, placeholder=True)
    viewer._draw()
    assert viewer.renderer is None, "the placeholder comes before any GPU work"
    placeholder = canvas.context.images[-1]
    assert placeholder.shape == (48, 80, 4) and placeholder[..., :3].std() > 1 and canvas.requests == 2
    errors = []
    viewer.on_error = errors.append
    viewer.add_frame_listener(lambda v: 1 / 0)
    viewer._draw()
    assert len(errors) == 1 and isinstance(errors[0], ZeroDivisionError)
    assert viewer.last_frame is not None, "the frame was drawn all the same"
    viewer.close()


def test_default_size_and_adaptive_follow_the_adapter():
    from wgpu_csm.gpu.device import get_context

    viewer = Viewer(wc.demo_scene())
    if get_context().is_cpu:
        assert viewer.size == CPU_SIZE and viewer.adaptive
    else:
        assert viewer.size == (960, 540) and not viewer.adaptive


def test_cascade_statistics_follow_the_splits():
    cam = wc.Camera(aspect=16 / 9)
    sc = wc.compute_shadow_cascades(cam, (0.3, -1, 0.2), wc.ShadowConfig(max_distance=60.0), None)
    stats = cascade_statistics(sc, cam, 2048)
    assert [s["far_m"] for s in stats] == pytest.approx(list(sc.splits))
    assert stats[0]["near_m"] == pytest.approx(cam.near)
    dens = [s["texels_per_m"] for s in stats]
    assert dens == sorted(dens, reverse=True), "nearer cascades are denser"
    assert Viewer(wc.demo_scene(), size=(64, 36)).cascade_statistics()[0]["cascade"] == 0


def test_closing_the_canvas_releases_the_renderer():
    viewer = Viewer(wc.demo_scene(), size=(48, 32))
    canvas = RenderCanvas(size=(48, 32))
    viewer.attach(canvas)
    canvas.draw()
    assert viewer.renderer is not None
    canvas.close()
    canvas._process_events()
    assert viewer.renderer is None, "a closed viewer frees its render targets, shadow map and scene buffers"


@pytest.fixture
def panel():
    pytest.importorskip("ipywidgets", reason="ipywidgets comes with the test extra")
    jupyter = pytest.importorskip("rendercanvas.jupyter", reason="jupyter_rfb comes with the test extra")
    from wgpu_csm.viewer_panel import settings_panel

    sun = wc.DirectionalLight(direction=wc.sun_direction(1.0, 0.6), color=(1.0, 0.8, 0.6), intensity=2.5,
                              cast_shadows=False)
    viewer = Viewer(wc.demo_scene(), lights=[sun], size=(64, 48))
    widget = settings_panel(viewer, jupyter.RenderCanvas(size=(64, 48)))
    return viewer, widget.panel, sun


def test_jupyter_panel_changes_the_users_objects_in_place(panel):
    viewer, p, sun = panel
    cfg = viewer.shadows
    p.controls["shadow_mode"].value = "pcss"
    p.controls["cascade_count"].value = 2
    p.controls["resolution"].value = 1024
    p.controls["fit"].value = "stable"
    p.controls["light_angular_diameter"].value = 1.0  # degrees
    assert viewer.shadows is cfg and cfg.shadow_mode == "pcss" and cfg.cascade_count == 2
    assert cfg.resolution == 1024 and cfg.fit == "stable"
    assert cfg.light_angular_diameter == pytest.approx(math.radians(1.0))
    p.sun["elevation"].value = 20.0
    assert viewer.lights[0] is sun, "the user's sun stays the viewer's light"
    assert -sun.direction[1] == pytest.approx(np.sin(np.radians(20.0)))
    assert sun.cast_shadows is False and sun.intensity == 2.5 and tuple(sun.color) == (1.0, 0.8, 0.6)
    p.sun["cast_shadows"].value = True
    assert sun.cast_shadows is True
    p.view["exposure"].value = 2.0
    assert viewer.exposure == pytest.approx(2.0)
    assert p.view["debug"].value == "none", "the debug dropdown starts on a choice, not blank"
    p.view["debug"].value = "cascades"
    assert viewer.debug_view == "cascades"
    p._auto["max_distance"].value = False
    assert cfg.max_distance == pytest.approx(p.controls["max_distance"].value)
    p._auto["max_distance"].value = True
    assert cfg.max_distance is None


def test_jupyter_panel_cascade_table_follows_the_camera_and_errors_show(panel):
    viewer, p, _ = panel
    assert "no shadow-casting light" in p.cascades.value
    p.sun["cast_shadows"].value = True
    table = p.cascades.value
    assert "<svg" in table and table.count("<rect") == 4, "the split plot shows one bar per cascade"
    viewer.camera.position = viewer.camera.position + (0, 30, 0)  # far higher: other splits
    p._after_frame(viewer)
    assert p.cascades.value != table
    p.controls["cascade_count"].value = 2
    assert p.cascades.value.count("<rect") == 2
    viewer.shadows = None  # a change the panel cannot apply: the exception is shown, not lost
    p.controls["pcf_radius"].value = 3
    assert p.errors.outputs and "AttributeError" in p.errors.outputs[-1]["text"]


@pytest.mark.parametrize(("kw", "error", "message"), [
    (dict(size=(0, 0)), ValueError, r"size: width must be an integer in \[1, 8192\], got 0"),  # ZeroDivisionError
    (dict(size=(64, 0)), ValueError, r"size: height must be an integer"),
    (dict(size=(-64, 48)), ValueError, r"size: width must be"),  # named 'aspect' before
    (dict(size=(10**9, 48)), ValueError, r"size: width must be"),
    (dict(size=64), ValueError, r"size must be \(width, height\)"),
    (dict(camera="x"), TypeError, "camera must be a wgpu_csm.Camera or None, got str"),  # an AttributeError
    (dict(lights=[1, 2]), TypeError, r"lights\[0\] must be a wgpu_csm.DirectionalLight, got int"),  # first draw
    (dict(shadows="pcf"), TypeError, "shadows must be a wgpu_csm.ShadowConfig or None, got str"),
])
def test_viewer_arguments_are_checked_before_the_scene_changes(kw, error, message):
    """Bad Viewer arguments failed with bare errors, or only at the first draw (found by an outside check), and a
    ground had already been added to the user's scene."""
    scene = wc.Scene()
    scene.add(wc.box(1.0), wc.Material())
    with pytest.raises(error, match=message):
        Viewer(scene, **kw)
    assert scene.instance_count == 1, "no ground added for a refused viewer"
