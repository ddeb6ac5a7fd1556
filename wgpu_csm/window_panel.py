"""The desktop window's Dear ImGui settings panel (WindowViewer draws it over the scene each frame).

Sections come from ``controls.SECTIONS`` (the same as the Jupyter panel's); every ShadowConfig field's range
from ``ShadowConfig.field_range``. The panel edits the viewer's objects in place and asks for a redraw.
"""

from __future__ import annotations

import math

from .controls import CONTROLS_HELP, DEBUG_VIEWS, EXPOSURE, LIGHT_CONTROLS, SECTIONS, cascade_table
from .light import DirectionalLight, sun_angles, sun_direction
from .shadow import ShadowConfig
from .window_stats import STATS_INTERVAL_S

__all__ = ["WindowPanel", "WINDOW_DEBUG_VIEWS", "PANEL_POS", "PANEL_WIDTH", "STATS_LABEL"]

PANEL_POS = (8.0, 8.0)
PANEL_WIDTH = 380.0
WINDOW_DEBUG_VIEWS = [*DEBUG_VIEWS, "shadow layer"]
STATS_LABEL = "shadow statistics (pixels served, map use)"


class WindowPanel:
    """The panel's widgets, mixed into WindowViewer (which holds ``imgui``, ``viewer``, ``stats`` (a
    ``window_stats.ShadowStatsSampler``) and the panel state). ``item_rects`` keeps where the last frame drew the
    items that tests click (a section header, the statistics checkbox), by label, in logical pixels."""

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
        opened = imgui.collapsing_header(title, imgui.TreeNodeFlags_.default_open if default_open else 0)
        self._remember(title)
        return opened

    def _remember(self, label: str) -> None:
        lo, hi = self.imgui.get_item_rect_min(), self.imgui.get_item_rect_max()
        self.item_rects[label] = (lo.x, lo.y, hi.x, hi.y)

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
        """The cascade table (``controls.cascade_table``, as the Jupyter panel's). With the statistics checkbox on,
        it shows the last read-back frame's ``Viewer.cascade_statistics()`` (pixels served, map use); off, the
        current cascades' ranges and densities."""
        imgui, v = self.imgui, self.viewer
        changed, on = imgui.checkbox(STATS_LABEL, v.shadow_statistics)
        self._remember(STATS_LABEL)
        if changed:
            v.shadow_statistics = on
            self.stats.sync(on)
            v.request_draw()
        if imgui.is_item_hovered():
            imgui.set_tooltip(f"reads a frame back every {STATS_INTERVAL_S:g} s, with a depth prepass and a "
                              "compute pass over it")
        stats = self.stats.table if self.stats.enabled and self.stats.table is not None else None
        if self.stats.enabled and stats is None:
            imgui.text_disabled("gathering...")
        if stats is None:
            stats = v.cascade_statistics()
        if not stats:
            imgui.text("no shadow-casting light")
            self.table_shown = ([], [])
            return
        headers, rows = cascade_table(stats, frustum=True)
        self.table_shown = (headers, rows)
        flags = imgui.TableFlags_.borders_inner_h | imgui.TableFlags_.sizing_fixed_fit  # columns fit their text
        if imgui.begin_table("cascades", len(headers), flags):
            for head in headers:
                imgui.table_setup_column(head)
            imgui.table_headers_row()
            for row in rows:
                imgui.table_next_row()
                for col, text in enumerate(row):
                    imgui.table_set_column_index(col)
                    imgui.text(text)
            imgui.end_table()
