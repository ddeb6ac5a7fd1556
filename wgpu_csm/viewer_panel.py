"""ipywidgets settings beside the Jupyter viewer: shadow settings, the sun, and the cascade split table."""

from __future__ import annotations

import math

from .light import DirectionalLight, sun_direction


def settings_panel(viewer, canvas):
    import ipywidgets as w

    cfg = viewer.shadows
    sun = viewer.lights[0]
    d = -sun.direction
    yaw0, pitch0 = math.degrees(math.atan2(d[0], -d[2])), math.degrees(math.asin(max(-1.0, min(1.0, d[1]))))
    controls = {
        "shadow_mode": w.Dropdown(options=["hard", "pcf", "pcss"], value=cfg.shadow_mode.value, description="mode"),
        "cascade_count": w.IntSlider(value=cfg.cascade_count, min=1, max=4, description="cascades"),
        "split_lambda": w.FloatSlider(value=cfg.split_lambda, min=0, max=1, step=0.05, description="lambda"),
        "pcf_radius": w.IntSlider(value=cfg.pcf_radius, min=0, max=5, description="PCF radius"),
        "slope_bias": w.FloatSlider(value=cfg.slope_bias, min=0, max=10, step=0.1, description="slope bias"),
        "normal_offset": w.FloatSlider(value=cfg.normal_offset, min=0, max=5, step=0.1, description="normal off."),
        "blend_width": w.FloatSlider(value=cfg.blend_width, min=0, max=0.5, step=0.01, description="blend"),
        "contact_shadows": w.Checkbox(value=cfg.contact_shadows, description="contact shadows"),
    }
    sun_yaw = w.FloatSlider(value=yaw0, min=-180, max=180, step=1, description="sun yaw")
    sun_pitch = w.FloatSlider(value=pitch0, min=1, max=90, step=1, description="sun pitch")
    debug = w.Dropdown(options=[("none", None), ("cascades", "cascades"), ("visibility", "visibility")],
                       value=None, description="debug")
    table = w.HTML()

    colors = ["#ff3333", "#33ff33", "#3333ff", "#ffff33"]

    def refresh_table():
        stats = viewer.cascade_statistics()
        rows = "".join(f"<tr><td>{s['cascade']}</td><td>{s['near_m']:.2f}-{s['far_m']:.2f} m</td>"
                       f"<td>{s['texels_per_m']:.0f}</td></tr>" for s in stats)
        # The split distances as a bar over [0, max_distance] (the cascade debug colours).
        far = stats[-1]["far_m"] if stats else 1.0
        bars = "".join(
            f'<rect x="{300 * s["near_m"] / far:.1f}" y="0" width="{300 * (s["far_m"] - s["near_m"]) / far:.1f}"'
            f' height="14" fill="{colors[s["cascade"] % 4]}"/>' for s in stats)
        svg = f'<svg width="300" height="14">{bars}</svg><div>0 m &mdash; {far:.1f} m</div>'
        table.value = f"{svg}<table><tr><th>cascade</th><th>range</th><th>texels/m</th></tr>{rows}</table>"

    def on_change(_change=None):
        for name, widget in controls.items():
            setattr(viewer.shadows, name, widget.value)
        viewer.lights[0] = DirectionalLight(direction=sun_direction(math.radians(sun_yaw.value),
                                                                    math.radians(sun_pitch.value)),
                                            color=sun.color, intensity=sun.intensity)
        viewer.debug_view = debug.value
        refresh_table()
        viewer._request()

    for widget in (*controls.values(), sun_yaw, sun_pitch, debug):
        widget.observe(on_change, names="value")
    refresh_table()
    return w.HBox([canvas, w.VBox([*controls.values(), sun_yaw, sun_pitch, debug, table])])
