"""Where PCF's per-pixel lookup goes, cut at points (``ab_variants.py benchmarks/variants/lookup_breakdown.py
--configs still``): the lookup gone (visibility 1), its setup alone (cascade selection, fade, projection, receiver
plane and lift, no texel read), one gather (the hard filter's), one gather at a fixed UV (the same instructions,
every pixel reading the same texels) and the full four-gather kernel. Measured (Mesa 22.3.6, 2 cores, still camera,
4 rounds x 8 frames, CPU ms): no lookup 59, setup 74-76, one gather 85-86, PCF 91 (wall 35 / 43-44 / 48-50 / 52);
the fixed UV took the gather back to the setup's cost (76 against 86): the first gather's cost is its memory
traffic (every pixel reads its own texels at 1-4 texels per pixel), not its instructions. A later run with the maps
redrawn (``--configs off,pcf_redrawn,hard_redrawn``, 5 rounds x 8 frames, wall ms): the shadow-free frame 24; PCF
with the maps redrawn 43, no lookup 32 (the maps and the shadows' planning: 1.33x the shadow-free frame), setup
only 36 (1.50x), one gather 41, one gather at a fixed UV 38. Again on 357f7b2 (materials as uniforms, the heap kept;
``--configs off,pcf_redrawn,still --rounds 5 --frames 8``, wall ms, medians; CPU in brackets): shadows off 23 (40);
PCF with the maps redrawn 37 (64), no lookup 29 (45: 1.26x the shadow-free frame), setup only 34 (54: 1.48x), one
gather 36 (62), one gather at a fixed UV 34 (56); still camera 31 (52), no lookup 22 (34: a still view also keeps
its depth prepass), setup only 25 (42), one gather 31 (51). So with every map drawn each frame, the setup alone
(the light-space normal, fade, cascade selection, projection, receiver plane) already takes the frame to the
1.5x of the issue's goal, before any texel is read."""

S = "wgsl/shadow.wgsl"
F = "wgsl/forward.wgsl"
CALL = "            vis[0] = blend_cascade_shadow(0u, in.light_pos, n_light, in.view_depth, rot, dither, in.clip.xy);"
SAMPLE = "    return mix(1.0, sample_projected(p), fade);"
HARD = ("    let stored = textureGather(shadow_map, shadow_gather, (texel + 1.0) * shadow.texel_size, "
        "p.layer).w;")
ONE_GATHER = (S, SAMPLE, "    return mix(1.0, sample_shadow_hard(p), fade);")

VARIANTS = {
    "current": [],
    "no lookup": [(F, CALL, "            vis[0] = 1.0;")],
    "setup only": [(S, SAMPLE, "    return mix(1.0, clamp(p.depth + p.dz_duv.x + p.dz_duv.y + p.uv.x + p.uv.y"
                               " + p.stored_depth + f32(p.layer), 0.0, 1.0), fade);")],
    "one gather": [ONE_GATHER],
    "one gather, fixed uv": [ONE_GATHER, (S, HARD, "    let stored = textureGather(shadow_map, shadow_gather, "
                                                   "vec2f(0.5) + 1e-9 * texel, p.layer).w;")],
}
