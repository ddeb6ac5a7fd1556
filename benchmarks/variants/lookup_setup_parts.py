"""The PCF lookup's setup cut one part at a time (``shader_size.py benchmarks/variants/lookup_setup_parts.py``):
the setup alone (lookup_breakdown.py's 'setup only': the projection, receiver plane, offset, fade and cascade choice,
no texel read), then without the cascade choice (a constant cascade), the distance fade, the light-space normal (a
constant +z), the receiver plane or the receiver offset, and all five; and the whole lookup with the same cuts.
Measured counts are in shader_size.py's docstring; the images of these variants are wrong by design."""

S = "wgsl/shadow.wgsl"
F = "wgsl/forward.wgsl"
CALL = "            vis[0] = blend_cascade_shadow(0u, in.light_pos, n_light, in.view_depth, rot, dither, in.clip.xy);"
SAMPLE = "    return mix(1.0, sample_projected(p), fade);"
SETUP = (S, SAMPLE, "    return mix(1.0, clamp(p.stored_dz_duv.x + p.stored_dz_duv.y + p.uv.x + p.uv.y + p.stored_depth"
                    " + f32(p.layer), 0.0, 1.0), fade);")
C1 = (S, "    let c = select(sel.index, sel.index + 1u, sel.blend > dither);", "    let c = 1u;")
NOFADE = (S, "    let fade = shadow_distance_fade(view_depth);", "    let fade = 1.0;")
NONORMAL = (F, "    let n_light = light_space_normal(dlx, dly, toward_camera);",
            "    let n_light = vec3f(0.0, 0.0, 1.0);")
NOPLANE = (S, """    out.dz_duv = clamp(vec2f(-2.0 * nq.x / nq.z, 2.0 * nq.y / nq.z), -vec2f(limit_u, limit_v),
                       vec2f(limit_u, limit_v));""", "    out.dz_duv = vec2f(0.0);")
NOLIFT = (S, "    let z = q.z + lift * params.x;", "    let z = q.z;")
VARIANTS = {
    "full": [],
    "no lookup": [(F, CALL, "            vis[0] = 1.0;")],
    "setup only": [SETUP],
    "setup, cascade constant": [SETUP, C1],
    "setup, no fade": [SETUP, NOFADE],
    "setup, no light-space normal": [SETUP, NONORMAL],
    "setup, no receiver plane": [SETUP, NOPLANE],
    "setup, no receiver offset": [SETUP, NOLIFT],
    "setup, all five cut": [SETUP, C1, NOFADE, NONORMAL, NOPLANE, NOLIFT],
    "full, cascade constant": [C1],
    "full, all five cut": [C1, NOFADE, NONORMAL, NOPLANE, NOLIFT],
}
