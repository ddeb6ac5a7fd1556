"""PCF r=1 from 16 textureLoads of the (2r+2)^2 texels (integer coordinates clamped to the map, as the gathers'
clamp-to-edge) instead of 4 textureGathers: no sampler arithmetic per tap, rows of 4 texels compared with the
receiver plane at once. Slower: ``ab_variants.py benchmarks/variants/pcf_texel_loads.py --configs still,pcf --rounds 4
--frames 8`` measured 1.14-1.31x (still camera) and 1.24-1.40x (camera moving 1 mm, maps kept) the current wall
time: on lavapipe one gather of four texels costs less than four loads."""

S = "wgsl/shadow.wgsl"
OLD_HEAD = "fn sample_shadow_pcf(p: ShadowProj) -> f32 {"
NEW_FN = '''fn sample_shadow_pcf(p: ShadowProj) -> f32 {
    let r = PCF_RADIUS;
    let res = f32(shadow.resolution);
    let st = p.uv * res - 0.5;
    let base = floor(st);
    let f = st - base;
    let r00 = p.depth + dot(p.dz_duv, (base + 0.5) / res - p.uv);  // receiver plane at texel `base`
    let du = p.dz_duv.x * shadow.texel_size;
    let dv = p.dz_duv.y * shadow.texel_size;
    let last = i32(shadow.resolution) - 1;
    let b = vec2i(base);
    var sum = 0.0;
    for (var j = -r; j <= r + 1; j++) {
        let y = clamp(b.y + j, 0, last);
        let wy = select(select(1.0, f.y, j == r + 1), 1.0 - f.y, j == -r);
        let row = r00 + dv * f32(j);
        var acc = 0.0;
        for (var i = -r; i <= r + 1; i++) {
            let stored = textureLoad(shadow_map, vec2i(clamp(b.x + i, 0, last), y), p.layer, 0);
            let d = max(stored * p.depth_scale - 1.0, 0.0);
            let wx = select(select(1.0, f.x, i == r + 1), 1.0 - f.x, i == -r);
            acc += select(0.0, wx, row + du * f32(i) >= d);
        }
        sum += wy * acc;
    }
    return sum / f32((2 * r + 1) * (2 * r + 1));
}

fn sample_shadow_pcf_gathers(p: ShadowProj) -> f32 {'''

VARIANTS = {"current": [], "texel loads": [(S, OLD_HEAD, NEW_FN)]}
