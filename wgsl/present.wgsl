// Presents the renderer's colour target (or one shadow-map layer as grey) on a window's swap-chain texture,
// before the settings panel is drawn over it. One fullscreen triangle.

struct PresentParams {
    mode: u32,          // 0: colour image, 1: shadow-map layer
    layer: u32,
    encode_srgb: u32,   // 1 when the window's format is not an sRGB one
    _pad: u32,
}

@group(0) @binding(0) var<uniform> params: PresentParams;
@group(0) @binding(1) var image: texture_2d<f32>;
@group(0) @binding(2) var shadow_layers: texture_depth_2d_array;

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
    var rgb: vec3f;
    if (params.mode == 1u) {
        let size = vec2f(textureDimensions(shadow_layers));
        let d = textureLoad(shadow_layers, vec2i(in.uv * size), i32(params.layer), 0);
        rgb = vec3f(pow(d, 4.0));  // reverse-Z: near the light is bright; the power spreads the usual range
    } else {
        let size = vec2f(textureDimensions(image));
        rgb = textureLoad(image, vec2i(in.uv * size), 0).rgb;  // linear (the target is sRGB)
    }
    if (params.encode_srgb == 1u) {
        rgb = encode(rgb);
    }
    return vec4f(rgb, 1.0);
}
