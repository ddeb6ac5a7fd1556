// Accumulation of sub-frames in linear space (render(..., accumulate=N)): `accumulate` adds one sub-frame's
// HDR radiance and shadow visibility, weighted 1/N, into per-pixel sums; `resolve` tone-maps the mean
// radiance into sRGB 8-bit colour. Fixed order of additions per pixel, so a fixed seed is bit-reproducible.
//!include structs.wgsl
//!include tonemap.wgsl

@group(0) @binding(0) var<uniform> params: AccumParams;
@group(0) @binding(1) var hdr_frame: texture_2d<f32>;
@group(0) @binding(2) var vis_frame: texture_2d<f32>;
@group(0) @binding(3) var<storage, read_write> hdr_sum: array<vec4f>;
@group(0) @binding(4) var<storage, read_write> vis_sum: array<vec4f>;
@group(0) @binding(5) var<storage, read_write> color_out: array<u32>;

@compute @workgroup_size(8, 8)
fn accumulate(@builtin(global_invocation_id) id: vec3u) {
    if (id.x >= params.size.x || id.y >= params.size.y) {
        return;
    }
    let i = id.y * params.size.x + id.x;
    // The HDR target holds radiance times the exposure (forward.wgsl); the sums hold radiance, in float32.
    let exposed = textureLoad(hdr_frame, vec2i(id.xy), 0);
    let h = vec4f(exposed.rgb / params.exposure, exposed.a) * params.weight;
    let v = textureLoad(vis_frame, vec2i(id.xy), 0) * params.weight;
    if (params.first == 1u) {
        hdr_sum[i] = h;
        vis_sum[i] = v;
    } else {
        hdr_sum[i] += h;
        vis_sum[i] += v;
    }
}

fn linear_to_srgb(c: vec3f) -> vec3f {
    let lo = c * 12.92;
    let hi = 1.055 * pow(c, vec3f(1.0 / 2.4)) - 0.055;
    return select(hi, lo, c <= vec3f(0.0031308));
}

@compute @workgroup_size(8, 8)
fn resolve(@builtin(global_invocation_id) id: vec3u) {
    if (id.x >= params.size.x || id.y >= params.size.y) {
        return;
    }
    let i = id.y * params.size.x + id.x;
    let mean = hdr_sum[i];
    let coverage = clamp(mean.a, 0.0, 1.0);
    // hdr holds alpha-weighted radiance where drawn and 0 elsewhere: composite over the background.
    let mapped = tone_map(mean.rgb / max(coverage, 1e-6) * params.exposure, params.tonemap);
    let rgb = mix(params.background.rgb, mapped, coverage);
    let a = mix(params.background.a, 1.0, coverage);
    var encoded = linear_to_srgb(clamp(rgb, vec3f(0.0), vec3f(1.0)));
    if (params.dither == 1u) {
        encoded = clamp(encoded + dither_offset(vec2f(id.xy) + 0.5, params.frame_index), vec3f(0.0), vec3f(1.0));
    }
    color_out[i] = pack4x8unorm(vec4f(encoded, a));
}
