"""Shadow diagnostics as the viewers show them: the texel-density debug view paints what the texel_density
output measures, and the viewer's cascade table carries the pixels each cascade serves."""

from __future__ import annotations

import math

import numpy as np

import wgpu_csm as wc
from wgpu_csm.shadow_fit import density_colors
from wgpu_csm.viewer import Viewer

W, H = 96, 64


def test_texel_density_debug_view_paints_the_density_output(renderers):
    r = renderers(W, H)
    scene, cam, sun = wc.demo_view(aspect=W / H)
    cfg = wc.ShadowConfig(resolution=512)
    f = r.render(scene, cam, [sun], shadows=cfg, outputs=("color", "texel_density"), debug_view="texel_density",
                 frame_index=0)
    want = density_colors(f.texel_density).astype(int)  # sRGB false colours of the measured density
    got = f.color[..., :3].astype(int)
    served = f.texel_density > 0
    assert served.mean() > 0.3
    # The shader mixes the same 5-stop ramp in linear light and the target encodes sRGB, so mid-ramp colours
    # differ a little from the sRGB-space interpolation of density_colors: compare the dominant channel, and
    # every channel within 64/255.
    assert np.mean(np.argmax(got[served], axis=1) == np.argmax(want[served], axis=1)) > 0.9
    assert np.mean(np.abs(got[served] - want[served]).max(axis=1) <= 64) > 0.9


def test_viewer_statistics_show_the_pixels_each_cascade_serves():
    scene, cam, sun = wc.demo_view(aspect=W / H)
    v = Viewer(scene, camera=cam, lights=[sun], shadows=wc.ShadowConfig(resolution=512), size=(W, H), ground=False)
    v.render_frame((W, H))
    plain = v.cascade_statistics()
    assert plain and "pixel_share" not in plain[0]
    v.shadow_statistics = True
    v.render_frame((W, H))
    stats = v.cascade_statistics()
    assert len(stats) == 4 and math.isclose(sum(s["pixel_share"] for s in stats), 1.0, rel_tol=1e-9)
    assert all(0.0 <= s["coverage"] <= 1.0 for s in stats) and any(s["pixel_share"] > 0 for s in stats)
    # The ranges are the cascades the frame used.
    used = v.last_frame.cascades[0]
    assert [s["far_m"] for s in stats] == [float(x) for x in used.splits]


def test_shadow_stats_is_a_list_per_light_even_without_shadows(renderers):
    """frame.shadow_stats[0] is documented as None for a light without shadows; without any shadow it was None
    itself and the README's frame.shadow_stats[0] raised TypeError (found by an outside check)."""
    import wgpu_csm as wc

    r = renderers(64, 48)
    s, cam = wc.demo_scene(), wc.Camera(position=(0, 2, 8), aspect=4 / 3)
    off = wc.DirectionalLight(cast_shadows=False)
    assert r.render(s, cam, [off], shadow_stats=True).shadow_stats == [None]
    assert r.render(s, cam, [wc.DirectionalLight(), off], shadows=None, shadow_stats=True).shadow_stats == [None, None]
    both = r.render(s, cam, [wc.DirectionalLight(), off], shadow_stats=True).shadow_stats
    assert len(both) == 2 and both[0] is not None and both[1] is None
    assert r.render(s, cam, [off]).shadow_stats is None  # not asked for
