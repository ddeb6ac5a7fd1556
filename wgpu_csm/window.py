"""Desktop window with a Dear ImGui settings panel (imgui-bundle through wgpu-py's ImGui renderer).

The scene is rendered without a readback; a fullscreen pass copies the colour target (or one shadow-map layer,
as a debug view) onto the window's texture, and ImGui draws the panel over it. The controller ignores the
mouse and keyboard while the panel wants them.
"""

from __future__ import annotations

import dataclasses
import enum
import math
import time

import numpy as np
import wgpu

from .gpu.device import get_context
from .gpu.resources import create_buffer
from .gpu.shaders import create_shader_module
from .light import DirectionalLight, sun_direction
from .shadow import ShadowConfig
from .viewer import Viewer, _cursor_capture

__all__ = ["WindowViewer", "run_window"]

# Panel ranges for the numeric ShadowConfig fields (the config validates whatever comes in anyway).
FLOAT_RANGES = {
    "split_lambda": (0.0, 1.0), "slope_bias": (0.0, 10.0), "normal_offset": (0.0, 5.0), "blend_width": (0.0, 0.5),
    "distance_fade_width": (0.0, 1.0), "light_angular_diameter": (0.0005, 0.2), "contact_distance": (0.01, 5.0),
    "contact_thickness": (0.001, 0.1), "max_distance": (1.0, 2000.0),
}
INT_RANGES = {"cascade_count": (1, 4), "pcf_radius": (0, 5), "contact_steps": (2, 64)}
RESOLUTIONS = [512, 1024, 2048, 4096]
DEBUG_VIEWS = ["none", "cascades", "visibility", "normals", "shadow layer"]


class WindowViewer:
    """Draws a ``Viewer``'s scene into a rendercanvas window with a settings panel."""

    def __init__(self, viewer: Viewer, canvas) -> None:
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
        viewer.controller.ui_wants_mouse = lambda: io.want_capture_mouse
        viewer.controller.ui_wants_keyboard = lambda: io.want_capture_keyboard
        viewer.controller.capture_cursor = _cursor_capture(canvas)
        module = create_shader_module(self.device, "present.wgsl")
        self.pipeline = self.device.create_render_pipeline(
            layout="auto",
            vertex={"module": module, "entry_point": "vs_main"},
            primitive={"topology": "triangle-list"},
            fragment={"module": module, "entry_point": "fs_main", "targets": [{"format": fmt}]},
        )
        self.params = create_buffer(self.device, "present.params", 16,
                                    wgpu.BufferUsage.UNIFORM | wgpu.BufferUsage.COPY_DST)
        self.encode_srgb = 0 if fmt.endswith("-srgb") else 1
        self._bound = None
        self.debug_layer = 0
        self.debug_choice = 0
        self.frames = 0
        self._last_time: float | None = None
        canvas.add_event_handler(self._on_event, "*")
        canvas.request_draw(self._draw)

    def _on_event(self, event) -> None:
        if event.get("event_type") == "close":
            self.viewer.close()
            return
        self.viewer.controller.handle_event(event)

    def _bind_group(self, color_view, shadow_view):
        key = (color_view, shadow_view)
        if self._bound is None or any(a is not b for a, b in zip(self._bound[0], key, strict=True)):
            bg = self.device.create_bind_group(
                layout=self.pipeline.get_bind_group_layout(0),
                entries=[{"binding": 0, "resource": {"buffer": self.params}},
                         {"binding": 1, "resource": color_view},
                         {"binding": 2, "resource": shadow_view}],
            )
            self._bound = (key, bg)
        return self._bound[1]

    def _draw(self) -> None:
        from .renderer import Renderer

        v = self.viewer
        now = time.perf_counter()
        dt = 0.0 if self._last_time is None else min(now - self._last_time, 0.1)
        self._last_time = now
        v.controller.update(dt)
        w, h = (max(1, int(x)) for x in self.canvas.get_physical_size())
        if v.renderer is None:
            v.renderer = Renderer(w, h)
        else:
            v.renderer.resize(w, h)
        r = v.renderer
        shadow_layer = DEBUG_VIEWS[self.debug_choice] == "shadow layer"
        debug = None if self.debug_choice in (0, 4) else DEBUG_VIEWS[self.debug_choice]
        r.render(v.scene, v.camera, v.lights, shadows=v.shadows, debug_view=debug, readback=False)
        shadow_view = r.shadow_map_view
        layers = max(1, r.shadow_layers)
        mode = 1 if shadow_layer and r.shadow_layers else 0
        self.device.queue.write_buffer(self.params, 0, np.array(
            [mode, min(self.debug_layer, layers - 1), self.encode_srgb, 0], np.uint32))
        encoder = self.device.create_command_encoder(label="present")
        rp = encoder.begin_render_pass(color_attachments=[{
            "view": self.context.get_current_texture().create_view(), "load_op": "clear", "store_op": "store",
            "clear_value": (0, 0, 0, 1)}])
        rp.set_pipeline(self.pipeline)
        rp.set_bind_group(0, self._bind_group(r.color_view, shadow_view))
        rp.draw(3)
        rp.end()
        self.device.queue.submit([encoder.finish()])
        self.gui.render()
        self.frames += 1
        self.canvas.request_draw(self._draw)  # the panel is interactive: keep drawing (rendercanvas paces it)

    # -- the panel
    def _panel(self) -> None:
        imgui, v = self.imgui, self.viewer
        imgui.set_next_window_size((430, 0), imgui.Cond_.first_use_ever)
        imgui.begin("wgpu-csm")
        if v.shadows is not None and imgui.collapsing_header("Shadows", imgui.TreeNodeFlags_.default_open):
            self._config_widgets(v.shadows)
        if imgui.collapsing_header("Lights", imgui.TreeNodeFlags_.default_open):
            for i, light in enumerate(v.lights):
                self._light_widgets(i, light)
        if imgui.collapsing_header("Debug view", imgui.TreeNodeFlags_.default_open):
            _, self.debug_choice = imgui.combo("view", self.debug_choice, DEBUG_VIEWS)
            if DEBUG_VIEWS[self.debug_choice] == "shadow layer":
                layers = max(1, v.renderer.shadow_layers if v.renderer else 1)
                _, self.debug_layer = imgui.slider_int("layer", self.debug_layer, 0, layers - 1)
        if imgui.collapsing_header("Cascade statistics", imgui.TreeNodeFlags_.default_open):
            for s in v.cascade_statistics():
                imgui.text(f"{s['cascade']}: {s['near_m']:7.2f} - {s['far_m']:7.2f} m   "
                           f"{s['texels_per_m']:7.0f} texels/m  {s['frustum_px_per_m']:6.0f} px/m")
        imgui.end()

    def _config_widgets(self, cfg: ShadowConfig) -> None:
        imgui = self.imgui
        for f in dataclasses.fields(cfg):
            if not f.init:
                continue
            name, value = f.name, getattr(cfg, f.name)
            if isinstance(value, enum.Enum):
                options = [m.value for m in type(value)]
                changed, idx = imgui.combo(name, options.index(value.value), options)
                if changed:
                    setattr(cfg, name, options[idx])
            elif isinstance(value, bool):
                changed, new = imgui.checkbox(name, value)
                if changed:
                    setattr(cfg, name, new)
            elif name == "resolution":
                changed, idx = imgui.combo(name, RESOLUTIONS.index(value), [str(r) for r in RESOLUTIONS])
                if changed:
                    setattr(cfg, name, RESOLUTIONS[idx])  # only the shadow map is rebuilt
            elif name in INT_RANGES:
                changed, new = imgui.slider_int(name, value, *INT_RANGES[name])
                if changed:
                    setattr(cfg, name, new)
            elif name == "max_distance":
                auto = value is None
                changed, auto_new = imgui.checkbox("max_distance auto", auto)
                if changed:
                    cfg.max_distance = None if auto_new else 100.0
                if not auto_new:
                    changed, new = imgui.slider_float(name, cfg.max_distance or 100.0, *FLOAT_RANGES[name])
                    if changed:
                        cfg.max_distance = new
            elif name in FLOAT_RANGES:
                changed, new = imgui.slider_float(name, value, *FLOAT_RANGES[name])
                if changed:
                    setattr(cfg, name, new)

    def _light_widgets(self, i: int, light: DirectionalLight) -> None:
        imgui = self.imgui
        d = -light.direction
        yaw, pitch = math.degrees(math.atan2(d[0], -d[2])), math.degrees(math.asin(float(np.clip(d[1], -1, 1))))
        imgui.push_id(i)
        imgui.text(f"light {i}")
        c1, yaw = imgui.slider_float("yaw", yaw, -180.0, 180.0)
        c2, pitch = imgui.slider_float("pitch", pitch, -89.0, 89.0)
        if c1 or c2:
            light.direction = sun_direction(math.radians(yaw), math.radians(pitch))
        changed, color = imgui.color_edit3("colour", list(light.color))
        if changed:
            light.color = color
        changed, intensity = imgui.slider_float("intensity", light.intensity, 0.0, 20.0)
        if changed:
            light.intensity = intensity
        changed, cast = imgui.checkbox("casts shadows", light.cast_shadows)
        if changed:
            light.cast_shadows = cast
        imgui.pop_id()


def run_window(viewer: Viewer, max_frames: int | None = None) -> WindowViewer:
    """Open a window on ``viewer``'s scene; with ``max_frames``, close after that many frames (smoke tests)."""
    from rendercanvas.auto import RenderCanvas, loop

    canvas = RenderCanvas(size=viewer.size, title="wgpu-csm")
    win = WindowViewer(viewer, canvas)
    if max_frames is not None:
        def stop_when_done():
            if win.frames >= max_frames:
                canvas.close()
            else:
                loop.call_later(0.05, stop_when_done)

        loop.call_later(0.05, stop_when_done)
    loop.run()
    return win
