"""PCF skipping its four gathers where the coarse max-depth bounds (passes/coarse_max.py, built for PCSS) prove the
4 x 4 texel footprint lit: exact (the same image bit for bit), and the test passes for ~29 % of the matched
scene's pixels, but it was slower: ``ab_variants.py benchmarks/variants/pcf_coarse_skip.py --configs still``
measured early return 1.05-1.12x and gathers behind an `if` 1.08-1.20x the current frame (medians), the bounds
alone 0.96-1.01x: the test's four loads and arithmetic cost more than the masked gathers save on lavapipe.
Measured on 17d4c1d's code, whose PCF loop it patches: 'gathers behind an if' quotes ``map_depth``, which 56a5d55
removed (the filters compare stored values), so that variant no longer applies (ab_variants says which); run it on
17d4c1d to repeat the measurement."""

S = "wgsl/shadow.wgsl"
BOUNDS_FOR_PCF = [
    ("wgpu_csm/passes/shadow_pass.py", 'shadow.shadow_mode == "pcss"  #', 'shadow.shadow_mode in ("pcss", "pcf")  #'),
    ("wgpu_csm/passes/coarse_max.py", 'shadow.shadow_mode == "pcss"', 'shadow.shadow_mode in ("pcss", "pcf")'),
]
REGION_TEST = (S, '// PCSS (spec "Shadow', '''fn region_unblocked_texels(p: ShadowProj, half: vec2f) -> bool {
    let n = i32(textureDimensions(shadow_max).x);
    let res = f32(shadow.resolution);
    let last = vec2i(max(n - 1, 0));
    let b0 = clamp(vec2i(floor((p.uv * res - half) / COARSE_BLOCK)), vec2i(0), last);
    let b1 = clamp(vec2i(floor((p.uv * res + half) / COARSE_BLOCK)), vec2i(0), last);
    let layer = p.layer * COARSE_LEVELS;
    let m = max(max(textureLoad(shadow_max, b0, layer, 0).r, textureLoad(shadow_max, vec2i(b1.x, b0.y), layer, 0).r),
                max(textureLoad(shadow_max, vec2i(b0.x, b1.y), layer, 0).r, textureLoad(shadow_max, b1, layer, 0).r));
    return n > 1 && m <= p.depth - dot(abs(p.dz_duv), half / res) - 1e-6;
}

// PCSS (spec "Shadow''')
LOOP_HEAD = """    var sum = 0.0;
    for (var by = 0; by <= r; by++) {"""
EARLY_RETURN = (S, LOOP_HEAD, """    var sum = 0.0;
    if (region_unblocked_texels(p, vec2f(f32(r) + 1.5))) { return 1.0; }
    for (var by = 0; by <= r; by++) {""")
GATHER_IF = [
    (S, LOOP_HEAD, """    var sum = 0.0;
    let unblocked = region_unblocked_texels(p, vec2f(f32(r) + 1.5));
    for (var by = 0; by <= r; by++) {"""),
    (S, "            let stored = map_depth(textureGather(shadow_map, shadow_gather, uv, p.layer));",
     """            var stored = vec4f(-3.0e38);
            if (!unblocked) {
                stored = map_depth(textureGather(shadow_map, shadow_gather, uv, p.layer));
            }"""),
]

VARIANTS = {
    "current": [],
    "bounds only (no test)": BOUNDS_FOR_PCF,
    "early return": [*BOUNDS_FOR_PCF, REGION_TEST, EARLY_RETURN],
    "gathers behind an if": [*BOUNDS_FOR_PCF, REGION_TEST, *GATHER_IF],
}
