"""Desktop window with a Dear ImGui settings panel (imgui-bundle through wgpu-py's ImGui renderer).

The scene is rendered without a readback; a fullscreen pass copies the colour target (or one shadow-map layer,
normalised to the depths the scene covers, as a debug view) onto the window's texture, and ImGui draws the panel
over it. The controller ignores the mouse and keyboard while the panel wants them.

Frames are drawn only when something changed: an input event (the panel needs those too), a setting, a held
movement key, or the full-resolution frame that follows a moving one (``Viewer.adaptive``). An input event that
changes nothing the scene depends on (hovering the panel) redraws the panel over the last image without
rendering the scene again. Each frame waits for the GPU, so input is never more than a frame behind.
"""

from __future__ import annotations

import math
import sys
import time

import numpy as np
import wgpu

from .controls import CONTROLS_HELP, DEBUG_VIEWS, EXPOSURE, LIGHT_CONTROLS, SECTIONS, control
from .gpu.device import get_context
from .gpu.resources import create_buffer
from .gpu.shaders import create_shader_module
from .light import DirectionalLight, sun_angles, sun_direction
from .shadow import ShadowConfig
from .viewer import Viewer, _cursor_capture

__all__ = ["WindowViewer", "run_window", "PANEL_WIDTH", "WINDOW_DEBUG_VIEWS"]

PANEL_POS = (8.0, 8.0)
PANEL_WIDTH = 380.0
WINDOW_DEBUG_VIEWS = [*DEBUG_VIEWS, "shadow layer"]
_INPUT_EVENTS = ("pointer_down", "pointer_up", "pointer_move", "pointer_enter", "pointer_leave", "double_click",
                 "wheel", "key_down", "key_up", "char", "resize")  # (by name: "*" handlers run after these)
_EXTRA_FRAMES = 2  # ImGui settles hover and open states a frame or two after an input


class WindowViewer:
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

    def _size(self) -> tuple[int, int]:
        return tuple(max(1, int(x)) for x in self.canvas.get_physical_size())

    def _draw_frame(self) -> None:
        v = self.viewer
        imgui = self.imgui
        t0 = time.perf_counter()
        v.controller.update()
        size = self._size()
        settle = v._reduced and not v._interacting()
        rendered = self._scene_key(size) != self._rendered_key or settle or v.renderer is None
        if rendered:
            v.render_frame(size, readback=False, advance=False)
            self._rendered_key = self._scene_key(size)
            self.scene_renders += 1
        r = v.renderer
        mode = 1 if WINDOW_DEBUG_VIEWS[self.debug_choice] == "shadow layer" and r.shadow_layers else 0
        layers = max(1, r.shadow_layers)
        layer = min(self.debug_layer, layers - 1)
        lo, hi = self._layer_depth_range(layer) if mode else (0.0, 1.0)
        params = np.zeros(8, np.uint32)
        params[:3] = (mode, layer, self.encode_srgb)
        params[4:6] = np.array([lo, hi], np.float32).view(np.uint32)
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

    # -- the panel
    def _panel(self) -> None:
        imgui, v = self.imgui, self.viewer
        _, display_h = imgui.get_io().display_size
        if self.label_width is None:  # the label column fits the longest label: none is cut off
            # (checkbox labels follow the box whatever the item width)
            labels = [self._label(c) for c in self._controls.values() if c.kind != "bool"]
            labels += ["elevation (deg)", "azimuth (deg)", "debug view", "exposure", "intensity", "colour"]
            spacing = imgui.get_style().item_inner_spacing.x + imgui.get_style().window_padding.x
            self.label_width = max(imgui.calc_text_size(t).x for t in labels) + spacing + 4.0
        width = max(PANEL_WIDTH, self.label_width + 200.0)
        imgui.set_next_window_pos(PANEL_POS, imgui.Cond_.first_use_ever)
        # Width fixed, height fitted to the open sections but never beyond the window (then it scrolls).
        imgui.set_next_window_size((width, 0.0), imgui.Cond_.always)
        imgui.set_next_window_size_constraints((width, 0.0), (width, max(100.0, display_h - 2 * PANEL_POS[1])))
        expanded, _ = imgui.begin("wgpu-csm settings")
        pos, size = imgui.get_window_pos(), imgui.get_window_size()
        self.panel_rect = (pos.x, pos.y, size.x, size.y)
        self.panel_collapsed = not expanded
        if expanded:
            imgui.push_item_width(-self.label_width)
            try:
                self._view_widgets()
                if self._header("Lights", True):
                    for i, light in enumerate(v.lights):
                        self._light_widgets(i, light)
                if v.shadows is not None:
                    for k, (title, names) in enumerate(SECTIONS):
                        if self._header(title, k == 0):
                            imgui.push_id(title)
                            for name in names:
                                self._config_widget(v.shadows, name)
                            imgui.pop_id()
                if self._header("Cascade statistics", False):
                    self._statistics()
                if self._header("Controls", False):
                    imgui.text_wrapped(CONTROLS_HELP + " · the triangle in the title bar folds this panel")
            finally:
                imgui.pop_item_width()
        imgui.end()

    def _header(self, title: str, default_open: bool) -> bool:
        imgui = self.imgui
        if self.expand_sections:
            imgui.set_next_item_open(True, imgui.Cond_.always)
        return imgui.collapsing_header(title, imgui.TreeNodeFlags_.default_open if default_open else 0)

    @staticmethod
    def _label(c) -> str:
        return f"{c.label} ({c.unit})" if c.unit else c.label

    def _view_widgets(self) -> None:
        imgui, v = self.imgui, self.viewer
        if not self._header("View", True):
            return
        imgui.text(v.status())
        _, self.debug_choice = imgui.combo("debug view", self.debug_choice, WINDOW_DEBUG_VIEWS)
        choice = WINDOW_DEBUG_VIEWS[self.debug_choice]
        v.debug_view = None if choice in ("none", "shadow layer") else choice
        if choice == "shadow layer":
            layers = max(1, v.renderer.shadow_layers if v.renderer else 1)
            _, self.debug_layer = imgui.slider_int("layer", self.debug_layer, 0, layers - 1)
        changed, exposure = imgui.slider_float("exposure", v.exposure, *EXPOSURE, "%.2f",
                                               imgui.SliderFlags_.logarithmic)
        if changed:
            v.exposure = max(exposure, EXPOSURE[0])
        _, v.adaptive = imgui.checkbox("lower resolution while moving", v.adaptive)
        if imgui.button("Frame the model (F)"):
            v.controller.frame()

    def _config_widget(self, cfg: ShadowConfig, name: str) -> None:
        imgui = self.imgui
        c = self._controls[name]
        value = getattr(cfg, name)
        label = self._label(c)
        if c.kind == "bool":
            changed, new = imgui.checkbox(label, value)
        elif c.kind == "choice":
            options = [str(o) for o in c.choices]
            current = value.value if hasattr(value, "value") else value
            changed, idx = imgui.combo(label, list(c.choices).index(current), options)
            new = c.choices[idx]
        elif c.kind == "int":
            changed, new = imgui.slider_int(label, int(value), int(c.lo), int(c.hi))
        else:
            if c.optional:
                auto = value is None
                changed, auto_new = imgui.checkbox(f"{c.label}: auto", auto)
                if changed:
                    setattr(cfg, name, None if auto_new else c.from_display((c.lo * c.hi) ** 0.5))
                    return
                if auto:
                    return
            flags = imgui.SliderFlags_.logarithmic if c.log else 0
            changed, shown = imgui.slider_float(label, float(c.to_display(value)), c.lo, c.hi, "%.3g", flags)
            new = c.from_display(shown)
        if c.tip and imgui.is_item_hovered():
            imgui.set_tooltip(c.tip)
        if changed:
            setattr(cfg, name, new)  # resolution: only the shadow map is rebuilt

    def _light_widgets(self, i: int, light: DirectionalLight) -> None:
        imgui = self.imgui
        az, el = (math.degrees(a) for a in sun_angles(light.direction))
        imgui.push_id(i)
        if len(self.viewer.lights) > 1:
            imgui.text(f"light {i}")
        c1, az = imgui.slider_float("azimuth (deg)", az, *LIGHT_CONTROLS["azimuth"], "%.1f")
        c2, el = imgui.slider_float("elevation (deg)", el, *LIGHT_CONTROLS["elevation"], "%.1f")
        if c1 or c2:
            light.direction = sun_direction(math.radians(az), math.radians(el))
        changed, color = imgui.color_edit3("colour", list(light.color))
        if changed:
            light.color = color
        changed, intensity = imgui.slider_float("intensity", light.intensity, *LIGHT_CONTROLS["intensity"])
        if changed:
            light.intensity = intensity
        changed, cast = imgui.checkbox("casts shadows", light.cast_shadows)
        if changed:
            light.cast_shadows = cast
        imgui.pop_id()

    def _statistics(self) -> None:
        imgui = self.imgui
        stats = self.viewer.cascade_statistics()
        if not stats:
            imgui.text("no shadow-casting light")
            return
        if imgui.begin_table("cascades", 4, imgui.TableFlags_.borders_inner_h):
            for head in ("#", "range (m)", "texels/m", "px/m"):
                imgui.table_setup_column(head)
            imgui.table_headers_row()
            for s in stats:
                imgui.table_next_row()
                for col, text in enumerate((str(s["cascade"]), f"{s['near_m']:.1f}-{s['far_m']:.1f}",
                                            f"{s['texels_per_m']:.0f}", f"{s['frustum_px_per_m']:.0f}")):
                    imgui.table_set_column_index(col)
                    imgui.text(text)
            imgui.end_table()


def run_window(viewer: Viewer, max_frames: int | None = None, frame_model: bool = True) -> WindowViewer:
    """Open a window on ``viewer``'s scene; with ``max_frames``, close after that many frames (smoke tests) and
    print what was drawn (frames, scene renders, panel size) on stderr."""
    from rendercanvas.auto import RenderCanvas, loop

    canvas = RenderCanvas(size=viewer.size, title="wgpu-csm", update_mode="ondemand", max_fps=60)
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
