"""What the settings panels show, in one place for both of them (Jupyter's ipywidgets, the window's Dear ImGui):
the sections, readable labels, and each control's range, read from ``ShadowConfig.field_range`` so a panel never
offers a value the config refuses. No UI toolkit is imported here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .shadow import ShadowConfig

__all__ = ["Control", "SECTIONS", "LABELS", "control", "LIGHT_CONTROLS", "EXPOSURE", "DEBUG_VIEWS", "CONTROLS_HELP",
           "cascade_table"]

# Sections in panel order; the first two are open by default.
SECTIONS: list[tuple[str, list[str]]] = [
    ("Shadows", ["shadow_mode", "cascade_count", "resolution", "fit", "split_lambda", "max_distance"]),
    ("Filtering", ["pcf_radius", "pcss_quality", "light_angular_diameter", "pcss_blocker_early_out"]),
    ("Bias", ["slope_bias", "normal_offset", "receiver_plane_bias", "caster_cull", "clip_to_scene"]),
    ("Blending", ["blend_width", "distance_fade_width"]),
    ("Contact shadows", ["contact_shadows", "contact_steps", "contact_distance", "contact_thickness"]),
]

LABELS = {
    "shadow_mode": "filter", "cascade_count": "cascades", "resolution": "resolution", "fit": "fit",
    "split_lambda": "split lambda", "max_distance": "max distance", "pcf_radius": "PCF radius",
    "pcss_quality": "PCSS quality", "light_angular_diameter": "light size", "pcss_blocker_early_out": "early out",
    "slope_bias": "slope bias", "normal_offset": "normal offset", "receiver_plane_bias": "receiver plane",
    "caster_cull": "caster cull", "clip_to_scene": "clip to scene", "blend_width": "blend width",
    "distance_fade_width": "fade width", "contact_shadows": "enabled", "contact_steps": "steps",
    "contact_distance": "distance", "contact_thickness": "thickness",
}

# Display units: the panel shows value * scale.
_DISPLAY = {"light_angular_diameter": (180.0 / math.pi, "deg"), "max_distance": (1.0, "m"),
            "contact_distance": (1.0, "m"), "contact_thickness": (1.0, "m")}
_LOG = {"light_angular_diameter", "max_distance", "contact_distance", "contact_thickness"}
_TIPS = {
    "shadow_mode": "hard: one comparison; pcf: a filtered grid; pcss: soft, contact-hardening",
    "fit": "stable keeps the texel grid fixed while the camera turns (no shimmer)",
    "split_lambda": "0 linear, 1 logarithmic cascade splits",
    "max_distance": "shadow range in metres of view depth (auto: 1.5 x the scene, cut where it ends in view)",
    "light_angular_diameter": "the light's size for PCSS (the sun is 0.53 degrees)",
    "normal_offset": "receiver offset in cascade texels",
    "receiver_plane_bias": "compare each shadow texel with the receiver's plane",
    "caster_cull": "auto culls back faces of closed meshes only",
    "clip_to_scene": "tight fit: texels only where a caster can shadow",
    "blend_width": "fraction of each split over which cascades cross-fade",
    "distance_fade_width": "fraction of the range over which shadows fade out",
}


@dataclass(frozen=True)
class Control:
    """One panel control for a ShadowConfig field.

    ``kind`` is "int", "float", "choice" or "bool". Numbers: the slider runs over [lo, hi] in display units
    (value * scale), on a log scale when ``log``; ``optional`` fields (None allowed) get an "auto" switch.
    """

    name: str
    label: str
    kind: str
    lo: float = 0.0
    hi: float = 1.0
    step: float = 0.01
    choices: tuple = ()
    scale: float = 1.0
    unit: str = ""
    log: bool = False
    optional: bool = False
    tip: str = ""

    def to_display(self, value):
        return value if self.kind in ("choice", "bool") or value is None else value * self.scale

    def from_display(self, shown):
        if self.kind == "int":
            return int(round(shown))
        if self.kind == "float":
            return min(max(float(shown) / self.scale, self.lo / self.scale), self.hi / self.scale)
        return shown


def control(name: str, scene_diagonal: float | None = None) -> Control:
    """The panel control for ShadowConfig field ``name``; ``scene_diagonal`` (m) sizes the max-distance slider."""
    r = ShadowConfig.field_range(name)
    label, tip = LABELS.get(name, name.replace("_", " ")), _TIPS.get(name, "")
    if r["kind"] in ("bool", "choice"):
        return Control(name, label, r["kind"], choices=tuple(r.get("choices", ())), tip=tip)
    scale, unit = _DISPLAY.get(name, (1.0, ""))
    lo, hi = float(r["min"]), float(r["max"])
    if name == "max_distance":  # the validator allows up to 1e7 m; offer what the scene can use
        d = scene_diagonal if scene_diagonal and scene_diagonal > 0 else 100.0
        lo, hi = max(lo, 0.01 * d), min(hi, 20.0 * d)
    elif r["min_open"]:
        lo = hi / 1000.0
    if r["kind"] == "int":
        return Control(name, label, "int", lo, hi, 1, tip=tip)
    step = 10 ** math.floor(math.log10((hi - lo) / 100.0)) if hi > lo else 0.01
    return Control(name, label, "float", lo * scale, hi * scale, step * scale, scale=scale, unit=unit,
                   log=name in _LOG, optional=bool(r["optional"]), tip=tip)


# The lights' controls (display units: degrees) and the view's.
LIGHT_CONTROLS = {"azimuth": (-180.0, 180.0), "elevation": (0.0, 90.0), "intensity": (0.0, 20.0)}
EXPOSURE = (0.05, 8.0)
DEBUG_VIEWS = ["none", "cascades", "visibility", "normals", "texel_density"]  # the window adds "shadow layer"
CONTROLS_HELP = ("left-drag orbit · right-drag look · middle or Shift+left-drag pan · wheel zoom · "
                 "WASD fly, Space/E up, Ctrl/Q down, Shift faster · F frame the model")


def _metres(x: float) -> str:
    return f"{x:.2f}" if x < 10 else f"{x:.1f}" if x < 100 else f"{x:.0f}"


def _density(x: float) -> str:
    return f"{x:.0f}" if x >= 10 else f"{x:.2g}"


def cascade_table(stats: list[dict], frustum: bool = False) -> tuple[list[str], list[list[str]]]:
    """The cascade table both panels show, as text: (column headers, one row per cascade) from
    ``Viewer.cascade_statistics()``: the cascade, its view-depth range in metres, its shadow texels per metre
    (1 / texel world size), and with the statistics gathered (``pixel_share`` present) the share of the visible
    pixels it serves and the share of its map they land on. ``frustum`` adds the reference UI's density (texels
    over the frustum's width at the far split, ``frustum_px_per_m``)."""
    served = bool(stats) and "pixel_share" in stats[0]
    headers = ["#", "range (m)", "texels/m"] + (["px/m"] if frustum else []) + (["pixels", "map used"] if served
                                                                              else [])
    rows = []
    for s in stats:
        row = [str(s["cascade"]), f"{_metres(s['near_m'])}-{_metres(s['far_m'])}", _density(s["texels_per_m"])]
        if frustum:
            row.append(_density(s["frustum_px_per_m"]))
        if served:
            row += [f"{100 * s['pixel_share']:.0f} %", f"{100 * s['coverage']:.0f} %"]
        rows.append(row)
    return headers, rows
