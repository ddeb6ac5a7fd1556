"""The Jupyter viewer's settings panel (ipywidgets): beside the view when the notebook is wide enough, below it
when not, the view shrinking to the notebook's width (a wrapping flex row; the canvas keeps its aspect ratio).

Sections (collapsible): view (frame time, exposure, debug view, adaptive resolution, frame button), sun, the
ShadowConfig fields in the groups of ``controls.SECTIONS`` with the ranges ``ShadowConfig.field_range`` gives,
and the cascade splits (a bar and a table, refreshed as the camera moves). Every control changes the viewer's
own objects in place (the user's ``sun`` keeps its colour, intensity and shadow switch). Exceptions raised by
callbacks are printed in the panel's output area, in the cell.
"""

from __future__ import annotations

import html
import math
import time
import traceback

from .controls import CONTROLS_HELP, DEBUG_VIEWS, EXPOSURE, LIGHT_CONTROLS, SECTIONS, cascade_table, control
from .light import sun_angles, sun_direction

__all__ = ["settings_panel", "SettingsPanel", "PANEL_WIDTH"]

PANEL_WIDTH = 340  # px
CASCADE_COLOURS = ["#ff3333", "#33ff33", "#3333ff", "#ffff33"]
READOUT_INTERVAL_S = 0.25


class SettingsPanel:
    """The widgets of the panel: ``widget`` (the whole view: canvas and panel), ``controls`` (ShadowConfig field ->
    widget), ``sun`` (azimuth, elevation, intensity, shadows), ``view`` (exposure, debug, adaptive), ``status``,
    ``cascades`` (HTML) and ``errors`` (an Output widget)."""

    def __init__(self, viewer, canvas) -> None:
        import ipywidgets as w

        self.w = w
        self.viewer = viewer
        self.canvas = canvas
        self._last_readout = 0.0
        self.errors = w.Output(layout=w.Layout(width="100%"))
        viewer.on_error = self.show_error
        wide = {"description_width": "112px"}
        full = w.Layout(width="97%")  # (their own margins: 100 % would overflow the section's border)
        self._wide, self._full = wide, full

        # View: frame time, exposure, debug view, adaptive resolution, frame.
        self.status = w.HTML(self._status_html(), layout=full)
        self.view = {
            "exposure": w.FloatLogSlider(value=viewer.exposure, base=10, min=math.log10(EXPOSURE[0]),
                                         max=math.log10(EXPOSURE[1]), step=0.01, description="exposure",
                                         readout_format=".2f", style=wide, layout=full),
            "debug": w.Dropdown(options=DEBUG_VIEWS, value=viewer.debug_view or "none", description="debug view",
                                style=wide, layout=full),
            "adaptive": w.Checkbox(value=viewer.adaptive, description="lower resolution while moving", indent=False,
                                   layout=full),
            "statistics": w.Checkbox(value=viewer.shadow_statistics, indent=False, layout=full,
                                     description="shadow statistics (pixels served, map use)"),
        }
        frame_button = w.Button(description="Frame the model (F)", layout=w.Layout(width="auto"))
        frame_button.on_click(self._guard(lambda _b: self._frame()))
        self.view["exposure"].observe(self._guard(lambda ch: self._set_view("exposure", ch["new"])), names="value")
        self.view["debug"].observe(self._guard(lambda ch: self._set_view("debug", ch["new"])), names="value")
        self.view["adaptive"].observe(self._guard(lambda ch: self._set_view("adaptive", ch["new"])), names="value")
        self.view["statistics"].observe(self._guard(lambda ch: self._set_view("statistics", ch["new"])),
                                        names="value")
        view_box = w.VBox([self.view["exposure"], self.view["debug"], self.view["adaptive"], self.view["statistics"],
                           frame_button])

        # Sun (the first light; a selector when there are several).
        self.light_index = 0
        self.sun = {
            "azimuth": w.FloatSlider(min=LIGHT_CONTROLS["azimuth"][0], max=LIGHT_CONTROLS["azimuth"][1], step=1,
                                     description="azimuth", style=wide, layout=full),
            "elevation": w.FloatSlider(min=LIGHT_CONTROLS["elevation"][0], max=LIGHT_CONTROLS["elevation"][1],
                                       step=1, description="elevation", style=wide, layout=full),
            "intensity": w.FloatSlider(min=LIGHT_CONTROLS["intensity"][0], max=LIGHT_CONTROLS["intensity"][1],
                                       step=0.1, description="intensity", style=wide, layout=full),
            "cast_shadows": w.Checkbox(description="casts shadows", indent=False, layout=full),
        }
        self._syncing = False
        self._sync_sun()
        for key, widget in self.sun.items():
            widget.observe(self._guard(lambda ch, key=key: self._set_sun(key, ch["new"])), names="value")
        sun_children = list(self.sun.values())
        if len(viewer.lights) > 1:
            pick = w.Dropdown(options=[(f"light {i}", i) for i in range(len(viewer.lights))], value=0,
                              description="light", style=wide, layout=full)
            pick.observe(self._guard(lambda ch: self._pick_light(ch["new"])), names="value")
            sun_children.insert(0, pick)
        sun_box = w.VBox(sun_children)

        # ShadowConfig, by section.
        self.controls: dict[str, object] = {}
        self._auto: dict[str, object] = {}
        diag = viewer.scene.aabb.diagonal if not viewer.scene.aabb.is_empty else None
        shadow_boxes = []
        for title, names in SECTIONS:
            items = []
            for name in names:
                items.extend(self._config_widget(control(name, diag)))
            shadow_boxes.append((title, w.VBox(items)))

        self.cascades = w.HTML(layout=full)
        self.refresh_cascades()
        sections = [("View", view_box, True), ("Sun", sun_box, True)]
        sections += [(t, b, i == 0) for i, (t, b) in enumerate(shadow_boxes)]
        sections += [("Cascades", self.cascades, False)]
        self.sections = {}
        accordions = []
        for title, box, open_ in sections:
            acc = w.Accordion(children=[box], titles=(title,), selected_index=0 if open_ else None,
                              layout=w.Layout(width="auto"))  # borders included: no overflow
            self.sections[title] = acc
            accordions.append(acc)
        help_text = w.HTML(f'<div style="font-size: 0.85em; line-height: 1.3; opacity: 0.75">Click the view first '
                           f'for the keys. {html.escape(CONTROLS_HELP)}</div>', layout=full)

        # Responsive layout: a wrapping row; the canvas keeps its aspect ratio and shrinks to the width available.
        vw, vh = viewer.size
        uid = f"wgpu-csm-{id(self):x}"
        canvas.add_class(f"{uid}-view")
        try:
            canvas.resizable = False  # its corner handle would fight the responsive width
        except Exception:  # noqa: BLE001 - not a jupyter_rfb widget
            pass
        css = (f".{uid}-view .renderview-wrapper {{ width: 100% !important; height: auto !important; "
               f"max-width: {vw}px; max-height: none !important; aspect-ratio: {vw} / {vh}; }}")
        self._style = w.HTML(f"<style>{css}</style>", layout=w.Layout(height="0px", margin="0", padding="0"))
        canvas.layout = w.Layout(flex=f"1 1 {min(vw, 400)}px", width="auto", max_width=f"{vw}px",
                                 min_width="200px")
        self.panel = w.VBox([self.status, *accordions, help_text, self.errors],
                            layout=w.Layout(flex=f"0 1 {PANEL_WIDTH}px", width=f"{PANEL_WIDTH}px",
                                            min_width="260px", max_width="100%", margin="0 4px"))
        self.panel.add_class("wgpu-csm-panel")
        self.widget = w.Box([canvas, self.panel, self._style],
                            layout=w.Layout(display="flex", flex_flow="row wrap", align_items="flex-start",
                                            width="100%"))
        self.widget.add_class("wgpu-csm-viewer")
        self.widget.panel = self  # reachable from the displayed widget
        viewer.add_frame_listener(self._after_frame)

    # -- building
    def _config_widget(self, c) -> list:
        w, cfg = self.w, self.viewer.shadows
        value = getattr(cfg, c.name)
        common = {"description": c.label, "style": self._wide, "layout": self._full, "tooltip": c.tip}
        if c.kind == "bool":
            widget = w.Checkbox(value=value, description=c.label, indent=False, layout=self._full,
                                tooltip=c.tip)
        elif c.kind == "choice":
            options = [(str(o), o) for o in c.choices]
            current = value.value if hasattr(value, "value") else value
            widget = w.Dropdown(options=options, value=current, **common)
        elif c.kind == "int":
            widget = w.IntSlider(value=int(value), min=int(c.lo), max=int(c.hi), step=1, **common)
        else:
            shown = c.to_display(value) if value is not None else (c.lo * c.hi) ** 0.5
            shown = min(max(shown, c.lo), c.hi)
            if c.log:
                widget = w.FloatLogSlider(value=shown, base=10, min=math.log10(c.lo), max=math.log10(c.hi),
                                          step=0.01, readout_format=".3g", **common)
            else:
                widget = w.FloatSlider(value=shown, min=c.lo, max=c.hi, step=c.step, readout_format=".3g",
                                       **common)
            if c.unit:
                widget.description = f"{c.label} ({c.unit})"
        widget.observe(self._guard(lambda ch, c=c: self._set_field(c, ch["new"])), names="value")
        self.controls[c.name] = widget
        if not c.optional:
            return [widget]
        auto = w.Checkbox(value=value is None, description=f"{c.label}: auto", indent=False, layout=self._full)
        widget.disabled = value is None
        auto.observe(self._guard(lambda ch, c=c: self._set_auto(c, ch["new"])), names="value")
        self._auto[c.name] = auto
        return [auto, widget]

    # -- callbacks (all guarded: an exception shows in the panel's output)
    def _guard(self, fn):
        def run(*args):
            try:
                fn(*args)
            except Exception as exc:  # noqa: BLE001
                self.show_error(exc)

        return run

    def show_error(self, exc: BaseException) -> None:
        text = "".join(traceback.format_exception(type(exc), exc, exc.__traceback__))
        self.errors.append_stderr(text)

    def _changed(self) -> None:
        self.refresh_cascades()
        self.viewer.request_draw()

    def _set_field(self, c, shown) -> None:
        if c.optional and self._auto[c.name].value:
            return
        setattr(self.viewer.shadows, c.name, c.from_display(shown))
        self._changed()

    def _set_auto(self, c, auto: bool) -> None:
        widget = self.controls[c.name]
        widget.disabled = auto
        setattr(self.viewer.shadows, c.name, None if auto else c.from_display(widget.value))
        self._changed()

    def _set_view(self, key: str, value) -> None:
        v = self.viewer
        if key == "exposure":
            v.exposure = value
        elif key == "debug":
            v.debug_view = None if value == "none" else value
        elif key == "statistics":
            v.shadow_statistics = bool(value)
        else:
            v.adaptive = bool(value)
        v.request_draw()

    def _light(self):
        return self.viewer.lights[self.light_index]

    def _sync_sun(self) -> None:
        light = self._light()
        az, el = (math.degrees(a) for a in sun_angles(light.direction))
        self._syncing = True
        try:
            lo, hi = LIGHT_CONTROLS["elevation"]
            self.sun["azimuth"].value = az
            self.sun["elevation"].value = min(max(el, lo), hi)
            self.sun["intensity"].value = min(light.intensity, LIGHT_CONTROLS["intensity"][1])
            self.sun["cast_shadows"].value = light.cast_shadows
        finally:
            self._syncing = False

    def _pick_light(self, index: int) -> None:
        self.light_index = int(index)
        self._sync_sun()

    def _set_sun(self, key: str, value) -> None:
        if self._syncing:
            return
        light = self._light()  # changed in place: the caller's object stays the viewer's light
        if key in ("azimuth", "elevation"):
            light.direction = sun_direction(math.radians(self.sun["azimuth"].value),
                                            math.radians(self.sun["elevation"].value))
        elif key == "intensity":
            light.intensity = value
        else:
            light.cast_shadows = bool(value)
        self._changed()

    def _frame(self) -> None:
        self.viewer.controller.frame()
        self.viewer.request_draw()

    # -- readouts
    def _status_html(self) -> str:
        return f'<div style="font-family: monospace; font-size: 0.9em">{html.escape(self.viewer.status())}</div>'

    def _after_frame(self, viewer) -> None:
        now = time.perf_counter()
        if now - self._last_readout < READOUT_INTERVAL_S and viewer._reduced:
            return  # at most 4 updates a second while moving; always after a full-quality frame
        self._last_readout = now
        self.status.value = self._status_html()
        self.refresh_cascades()

    def refresh_cascades(self) -> None:
        stats = self.viewer.cascade_statistics()
        if not stats:
            self.cascades.value = "<i>no shadow-casting light</i>"
            return
        headers, rows = cascade_table(stats)
        cells = "".join("<tr>" + "".join(f"<td>{html.escape(t)}</td>" for t in row) + "</tr>" for row in rows)
        far = stats[-1]["far_m"] if stats else 1.0
        bars = "".join(
            f'<rect x="{280 * s["near_m"] / far:.1f}" y="0" width="{280 * (s["far_m"] - s["near_m"]) / far:.1f}"'
            f' height="12" fill="{CASCADE_COLOURS[s["cascade"] % 4]}"/>' for s in stats)
        svg = f'<svg width="280" height="12">{bars}</svg><div>0 m &mdash; {far:.1f} m</div>'
        head = "".join(f"<th>{html.escape(t)}</th>" for t in headers)
        value = f'{svg}<table style="font-size: 0.9em"><tr>{head}</tr>{cells}</table>'
        if self.cascades.value != value:
            self.cascades.value = value


def settings_panel(viewer, canvas):
    """The canvas with its settings panel, as one ipywidgets Box (its ``panel`` attribute is the SettingsPanel)."""
    return SettingsPanel(viewer, canvas).widget
