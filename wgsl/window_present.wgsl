// The desktop viewer's present pass: the renderer's colour target (bilinear, so a frame rendered at a lower
// resolution while the camera moves fills the window) or one shadow-map layer as grey, its depths normalised
// to the range the scene covers in that cascade, onto the window's texture before the settings panel.

struct PresentParams {
    mode: u32,          // 0: colour image, 1: shadow-map layer
    layer: u32,
    encode_srgb: u32,   // 1 when the window's format is not an sRGB one
    _pad: u32,
    depth_lo: f32,      // shadow layer: the depth shown black (farthest from the light)...
    depth_hi: f32,      // ...and the one shown white (nearest)
    depth_scale: f32,   // the layer's stored values * depth_scale - 1 are its depths (shadow_epochs.py; 0: none)
    _pad2: f32,
}

@group(0) @binding(0) var<uniform> params: PresentParams;
@group(0) @binding(1) var image: texture_2d<f32>;
@group(0) @binding(2) var shadow_layers: texture_depth_2d_array;
@group(0) @binding(3) var image_sampler: sampler;

struct VsOut {
    @builtin(position) clip: vec4f,
    @location(0) uv: vec2f,
}

@vertex
fn vs_main(@builtin(vertex_index) i: u32) -> VsOut {
    let p = vec2f(f32((i << 1u) & 2u), f32(i & 2u));
    var out: VsOut;
    out.clip = vec4f(p * 2.0 - 1.0, 0.0, 1.0);
    out.uv = vec2f(p.x, 1.0 - p.y);
    return out;
}

fn encode(c: vec3f) -> vec3f {
    let hi = 1.055 * pow(c, vec3f(1.0 / 2.4)) - 0.055;
    return select(hi, c * 12.92, c <= vec3f(0.0031308));
}

@fragment
fn fs_main(in: VsOut) -> @location(0) vec4f {
    let colour = textureSampleLevel(image, image_sampler, in.uv, 0.0).rgb;  // linear (the target is sRGB)
    var rgb = colour;
    if (params.mode == 1u) {
        let size = vec2f(textureDimensions(shadow_layers));
        let texel = min(vec2i(in.uv * size), vec2i(size) - vec2i(1));
        // Stored in the layer's depth epoch; what earlier epochs left, or a clear, comes out below 0.
        let d = max(textureLoad(shadow_layers, texel, i32(params.layer), 0) * params.depth_scale - 1.0, 0.0);
        // Reverse-Z: 0 is the far end (nothing drawn there: black); nearer the light is brighter.
        let t = clamp((d - params.depth_lo) / max(params.depth_hi - params.depth_lo, 1e-6), 0.0, 1.0);
        let g = select(0.05 + 0.95 * t, 0.0, d <= 0.0);
        rgb = vec3f(g * g);  // linear, so the sRGB encoding spreads it evenly
    }
    if (params.encode_srgb == 1u) {
        rgb = encode(rgb);
    }
    return vec4f(rgb, 1.0);
}
