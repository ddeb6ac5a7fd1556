"""Desktop window with a Dear ImGui settings panel (imgui-bundle through wgpu-py's ImGui renderer).

The scene is rendered without a readback; a fullscreen pass copies the colour target (or one shadow-map layer,
normalised to the depths the scene covers, as a debug view) onto the window's texture, and ImGui draws the panel
over it. The controller ignores the mouse and keyboard while the panel wants them.

Frames are drawn only when something changed: an input event (the panel needs those too), a setting, a held
movement key, or the full-resolution frame that follows a moving one (``Viewer.adaptive``). An input event that
changes nothing the scene depends on (hovering the panel) redraws the panel over the last image without
rendering the scene again. Each frame waits for the GPU, so input is never more than a frame behind.

With the panel's "shadow statistics" checkbox (``Viewer.shadow_statistics``) on, one scene render in
``window_stats.STATS_INTERVAL_S`` is read back for ``Frame.shadow_stats``, and the cascade table shows that frame's
``Viewer.cascade_statistics()`` (``window_stats.py``).
"""

from __future__ import annotations

import sys
import time

import numpy as np
import wgpu

from .controls import SECTIONS, control
from .gpu.device import get_context
from .gpu.resources import create_buffer
from .gpu.shaders import create_shader_module
from .viewer import Viewer, _cursor_capture
from .window_panel import PANEL_POS, PANEL_WIDTH, WINDOW_DEBUG_VIEWS, WindowPanel
from .window_stats import ShadowStatsSampler

__all__ = ["WindowViewer", "run_window", "PANEL_WIDTH", "WINDOW_DEBUG_VIEWS"]

_INPUT_EVENTS = ("pointer_down", "pointer_up", "pointer_move", "pointer_enter", "pointer_leave", "double_click",
                 "wheel", "key_down", "key_up", "char", "resize")  # (by name: "*" handlers run after these)
_EXTRA_FRAMES = 2  # ImGui settles hover and open states a frame or two after an input


class WindowViewer(WindowPanel):
    """Draws a ``Viewer``'s scene into a rendercanvas window with a settings panel.

    ``frame_model``: fit the viewer's model into the part of the window the panel leaves free (orientation kept).
    """

    def __init__(self, viewer: Viewer, canvas, frame_model: bool = True) -> None:
        from imgui_bundle import imgui
        from wgpu.utils.imgui import ImguiRenderer

        self.imgui = imgui
        self.viewer = viewer
        self.canvas = canvas
        ctx = get_context()
        self.device = ctx.device
        self.context = canvas.get_wgpu_context()
        fmt = self.context.get_preferred_format(ctx.adapter)
        self.context.configure(device=self.device, format=fmt)
        self.gui = ImguiRenderer(self.device, canvas, fmt)
        self.gui.set_gui(self._panel)
        io = imgui.get_io()
        io.set_ini_filename("")  # no imgui.ini beside the user's files
        c = viewer.controller
        c.ui_wants_mouse = lambda: io.want_capture_mouse
        c.ui_wants_keyboard = lambda: io.want_capture_keyboard
        c.capture_cursor = _cursor_capture(canvas)
        c.free_region = self.free_region
        c.viewport = tuple(float(v) for v in canvas.get_logical_size())
        module = create_shader_module(self.device, "window_present.wgsl")
        self.pipeline = self.device.create_render_pipeline(
            layout="auto",
            vertex={"module": module, "entry_point": "vs_main"},
            primitive={"topology": "triangle-list"},
            fragment={"module": module, "entry_point": "fs_main", "targets": [{"format": fmt}]},
        )
        self.sampler = self.device.create_sampler(mag_filter="linear", min_filter="linear")
        bu = wgpu.BufferUsage
        self.params = create_buffer(self.device, "present.params", 32, bu.UNIFORM | bu.COPY_DST | bu.COPY_SRC)
        self._fence = create_buffer(self.device, "frame fence", 4, bu.COPY_DST | bu.MAP_READ)
        self.encode_srgb = 0 if fmt.endswith("-srgb") else 1
        self._bound = None
        self.debug_layer = 0
        self.debug_choice = 0
        self.frames = 0  # window frames drawn (panel included)
        self.scene_renders = 0  # of which the scene was rendered
        self.panel_rect: tuple[float, float, float, float] | None = None  # x, y, w, h
        self.panel_collapsed = False
        self.label_width: float | None = None
        self.expand_sections = False  # open every section (screenshots, the fit test)
        self.item_rects: dict[str, tuple[float, float, float, float]] = {}  # panel items by label: x0, y0, x1, y1
        self.stats = ShadowStatsSampler()  # shadow statistics: which renders are read back, the table shown
        self.table_shown: tuple[list[str], list[list[str]]] | None = None  # the cascade table last drawn, as text
        self.latencies: list[float] = []  # input event -> its frame finished on the GPU, seconds
        self._pending_input: float | None = None
        self._rendered_key = None
        self._layer_range = None
        self._extra = _EXTRA_FRAMES
        diag = viewer.scene.aabb.diagonal if not viewer.scene.aabb.is_empty else None
        self._controls = {n: control(n, diag) for _, names in SECTIONS for n in names}
        viewer.use_canvas(canvas, self._draw)
        if frame_model:
            c.frame()
        # Every event asks for a frame, before ImGui may stop it (ImGui learns the mouse left the panel only by
        # drawing); the controller gets what ImGui does not take, and key releases always.
        canvas.add_event_handler(self._on_any_event, *_INPUT_EVENTS, order=-200)
        canvas.add_event_handler(self._on_key_up, "key_up", order=-100)
        canvas.add_event_handler(self._on_event, "*")
        canvas.request_draw(self._draw)

    # -- events and scheduling
    def _on_any_event(self, event) -> None:
        if self._pending_input is None:
            self._pending_input = float(event.get("time_stamp", time.perf_counter()))
        self._extra = _EXTRA_FRAMES
        self.canvas.request_draw(self._draw)

    def _on_event(self, event) -> None:
        kind = event.get("event_type")
        if kind == "close":
            self.viewer.close()
            return
        if kind in ("before_draw", "animate"):
            return
        try:
            if self.viewer.controller.handle_event(event):
                self.viewer._last_input = time.perf_counter()
        except Exception as exc:  # noqa: BLE001 - a bad event must not end the window
            self.viewer.report(exc)

    def _on_key_up(self, event) -> None:
        self.viewer.controller.handle_event(event)  # releases always reach the controller

    def free_region(self) -> tuple[float, float, float, float] | None:
        """The part of the window the panel does not cover, (x0, y0, x1, y1) in logical pixels."""
        w, h = (float(v) for v in self.canvas.get_logical_size())
        if self.panel_rect is None:
            px, _, pw, _ = (*PANEL_POS, PANEL_WIDTH, 0.0)
        else:
            px, _, pw, _ = self.panel_rect
            if self.panel_collapsed:
                return (0.0, 0.0, w, h)
        right = px + pw + 8.0
        return (right, 0.0, w, h) if w - right > 0.25 * w else (0.0, 0.0, w, h)

    def _scene_key(self, size) -> tuple:
        v = self.viewer
        cfg = v.shadows
        lights = tuple((tuple(lt.direction), tuple(lt.color), lt.intensity, lt.cast_shadows) for lt in v.lights)
        return (v.camera.version, None if cfg is None else (id(cfg), cfg.version), lights, v.debug_view,
                v.scene.version, v.exposure, tuple(size), v.adaptive)

    def _bind_group(self, color_view, shadow_view):
        key = (color_view, shadow_view)
        if self._bound is None or any(a is not b for a, b in zip(self._bound[0], key, strict=True)):
            bg = self.device.create_bind_group(
                layout=self.pipeline.get_bind_group_layout(0),
                entries=[{"binding": 0, "resource": {"buffer": self.params}},
                         {"binding": 1, "resource": color_view},
                         {"binding": 2, "resource": shadow_view},
                         {"binding": 3, "resource": self.sampler}],
            )
            self._bound = (key, bg)
        return self._bound[1]

    def _draw(self) -> None:
        v = self.viewer
        try:
            self._draw_frame()
        except Exception as exc:  # noqa: BLE001 - report and keep the window alive
            v.report(exc)
            return
        # What comes next: another frame while keys move the camera or the panel settles, the full-quality one
        # after moving, or one because the panel changed a setting during this frame.
        size = self._size()
        if v.frames == 1:
            self._rendered_key = None  # a second scene render, so the readout shows a frame time, not compilation
        if self._scene_key(size) != self._rendered_key or self._extra > 0:
            self._extra -= 1
            self.canvas.request_draw(self._draw)
        v.after_draw()
        self.stats.schedule(lambda: self.canvas.request_draw(self._draw))  # the read-back render the table waits for

    def _size(self) -> tuple[int, int]:
        return tuple(max(1, int(x)) for x in self.canvas.get_physical_size())

    def _draw_frame(self) -> None:
        v = self.viewer
        imgui = self.imgui
        t0 = time.perf_counter()
        v.controller.update()
        size = self._size()
        settle = v._reduced and not v._interacting()
        self.stats.sync(v.shadow_statistics)
        gather = self.stats.due()  # statistics need a read-back render; one in STATS_INTERVAL_S at most
        rendered = (self._scene_key(size) != self._rendered_key or settle or v.renderer is None
                    or (gather and self.stats.stale))
        if rendered:
            v.render_frame(size, readback=gather, advance=False)
            self.stats.rendered(v, gather)
            self._rendered_key = self._scene_key(size)
            self.scene_renders += 1
        r = v.renderer
        mode = 1 if WINDOW_DEBUG_VIEWS[self.debug_choice] == "shadow layer" and r.shadow_layers else 0
        layers = max(1, r.shadow_layers)
        layer = min(self.debug_layer, layers - 1)
        lo, hi = self._layer_depth_range(layer) if mode else (0.0, 1.0)
        params = np.zeros(8, np.uint32)
        params[:3] = (mode, layer, self.encode_srgb)
        scale = r.shadow_pass.layer_depth_scale(layer) if mode else 0.0
        params[4:7] = np.array([lo, hi, scale], np.float32).view(np.uint32)
        self.device.queue.write_buffer(self.params, 0, params)
        encoder = self.device.create_command_encoder(label="present")
        rp = encoder.begin_render_pass(color_attachments=[{
            "view": self.context.get_current_texture().create_view(), "load_op": "clear", "store_op": "store",
            "clear_value": (0, 0, 0, 1)}])
        rp.set_pipeline(self.pipeline)
        rp.set_bind_group(0, self._bind_group(r.color_view, r.shadow_map_view))
        rp.draw(3)
        rp.end()
        self.device.queue.submit([encoder.finish()])
        imgui.set_current_context(self.gui.imgui_context)
        self.gui.render()
        self._wait_gpu()  # the frame is done: no frames queue up behind the input
        if rendered:
            v.record_frame_time(time.perf_counter() - t0)  # GPU included
        if self._pending_input is not None:
            self.latencies.append(time.perf_counter() - self._pending_input)
            self._pending_input = None
        self.frames += 1

    def _wait_gpu(self) -> None:
        """Block until the GPU has finished everything submitted: a 4-byte copy submitted last, then mapped
        (submissions complete in order; queue.on_submitted_work_done does not work in every wgpu-py release)."""
        encoder = self.device.create_command_encoder(label="frame fence")
        encoder.copy_buffer_to_buffer(self.params, 0, self._fence, 0, 4)
        self.device.queue.submit([encoder.finish()])
        self._fence.map_sync(wgpu.MapMode.READ)
        self._fence.unmap()

    def _layer_depth_range(self, layer: int) -> tuple[float, float]:
        """The depths drawn in shadow-map ``layer`` (1st to 99th percentile of the texels a caster covers), so
        the debug view spreads them from black to white. Read back once per change of the maps."""
        v = self.viewer
        frame = v.last_frame
        cascades = tuple(c for c in (getattr(frame, "cascades", None) or []) if c is not None)
        key = (layer, v.scene.version, None if v.shadows is None else v.shadows.version,
               tuple(c.view_proj.tobytes() for c in cascades))
        if self._layer_range is not None and self._layer_range[0] == key:
            return self._layer_range[1]
        lo, hi = 0.0, 1.0
        try:
            depth = np.asarray(v.renderer.shadow_map_layer(layer))
            drawn = depth[depth > 0.0]  # 0 is the cleared far plane: nothing there
            if drawn.size:
                lo, hi = (float(x) for x in np.percentile(drawn, [1.0, 99.0]))
                if hi - lo < 1e-6:
                    lo, hi = max(0.0, lo - 1e-3), min(1.0, hi + 1e-3)
        except Exception:  # noqa: BLE001 - no map yet: show the raw depths
            pass
        self._layer_range = (key, (lo, hi))
        return lo, hi


def run_window(viewer: Viewer, max_frames: int | None = None, frame_model: bool = True) -> WindowViewer:
    """Open a window on ``viewer``'s scene; with ``max_frames``, close after that many frames (smoke tests) and
    print what was drawn (frames, scene renders, panel size) on stderr."""
    from rendercanvas.auto import loop

    from .viewer import open_canvas

    canvas = open_canvas(viewer.size, update_mode="ondemand", max_fps=60)
    win = WindowViewer(viewer, canvas, frame_model=frame_model)
    if max_frames is not None:
        def stop_when_done():  # draws on demand: ask for frames until there are enough
            if win.frames >= max_frames:
                canvas.close()
            else:
                canvas.request_draw(win._draw)
                loop.call_later(0.05, stop_when_done)

        loop.call_later(0.05, stop_when_done)
    loop.run()
    if max_frames is not None and win.panel_rect is not None:
        x, y, w, h = win.panel_rect
        print(f"panel at {x:.0f},{y:.0f} size {w:.0f}x{h:.0f}", file=sys.stderr)
    return win
