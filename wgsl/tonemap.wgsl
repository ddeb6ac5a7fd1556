// Tone maps and the output dither (docs/design.md, "Output"). Included by forward.wgsl, environment.wgsl and
// accumulate.wgsl; the mode is ImagingParams.tonemap / AccumParams.tonemap (imaging.TONEMAPS).
//!include brdf.wgsl

const TONEMAP_ACES: u32 = 0u;
const TONEMAP_AGX: u32 = 1u;
const TONEMAP_LINEAR: u32 = 2u;

// The frame's tone map and dither as pipeline constants of the forward and background pipelines (lavapipe runs
// every side of a branch, uniform or not, so a uniform switch between three tone maps costs all three at every
// pixel; a constant compiles the others out). The accumulation's resolve, a compute pass run once per image,
// passes its uniform instead.
override TONEMAP: u32 = 0u;  // TONEMAP_ACES
override DITHER: bool = false;

// AgX (Troy Sobotka's, as in Blender 4 and Filament): inset matrix, log2 encoding over [-12.47, 4.03] EV around
// mid grey, the default-contrast sigmoid, outset and a 2.2 display power. This is the widely used fit for
// linear sRGB input (Benjamin Wrensch's "minimal AgX": a 6th-order polynomial of the sigmoid).
fn agx_contrast(x: vec3f) -> vec3f {
    let x2 = x * x;
    let x4 = x2 * x2;
    return 15.5 * x4 * x2 - 40.14 * x4 * x + 31.96 * x4 - 6.868 * x2 * x + 0.4298 * x2 + 0.1191 * x - 0.00232;
}

fn agx(c: vec3f) -> vec3f {
    let inset = mat3x3f(0.842479062253094, 0.0423282422610123, 0.0423756549057051,
                        0.0784335999999992, 0.878468636469772, 0.0784336,
                        0.0792237451477643, 0.0791661274605434, 0.879142973793104);
    let outset = mat3x3f(1.19687900512017, -0.0528968517574562, -0.0529716355144438,
                         -0.0980208811401368, 1.15190312990417, -0.0980434501171241,
                         -0.0990297440797205, -0.0989611768448433, 1.15107367264116);
    let min_ev = -12.47393;
    let max_ev = 4.026069;
    var v = inset * max(c, vec3f(0.0));
    v = clamp(log2(max(v, vec3f(1e-10))), vec3f(min_ev), vec3f(max_ev));
    v = agx_contrast((v - min_ev) / (max_ev - min_ev));
    v = outset * v;
    return clamp(pow(max(v, vec3f(0.0)), vec3f(2.2)), vec3f(0.0), vec3f(1.0));
}

// Exposed radiance -> display-linear [0, 1] (written to an sRGB target, or encoded by the caller).
fn tone_map(x: vec3f, mode: u32) -> vec3f {
    if (mode == TONEMAP_AGX) {
        return agx(x);
    }
    if (mode == TONEMAP_LINEAR) {
        return clamp(x, vec3f(0.0), vec3f(1.0));
    }
    return aces(x);
}

fn srgb_encode(c: vec3f) -> vec3f {
    let hi = 1.055 * pow(c, vec3f(1.0 / 2.4)) - 0.055;
    return select(hi, c * 12.92, c <= vec3f(0.0031308));
}

fn srgb_decode(c: vec3f) -> vec3f {
    let hi = pow((c + 0.055) / 1.055, vec3f(2.4));
    return select(hi, c / 12.92, c <= vec3f(0.04045));
}

// Interleaved gradient noise (Jimenez 2014) in [0, 1), moved each frame (the frame index mod 64).
fn dither_noise(pixel: vec2f, frame_index: u32) -> f32 {
    let p = floor(pixel) + 5.588238 * f32(frame_index % 64u);
    return fract(52.9829189 * fract(dot(p, vec2f(0.06711056, 0.00583715))));
}

// Offset of the 8-bit code, +-0.5 LSB, for this pixel and frame.
fn dither_offset(pixel: vec2f, frame_index: u32) -> f32 {
    return (dither_noise(pixel, frame_index) - 0.5) / 255.0;
}

// A display-linear colour moved by +-0.5 LSB of its 8-bit sRGB code, for a target whose hardware sRGB encode
// then rounds: the quantisation error becomes noise instead of bands.
fn dither_linear(c: vec3f, pixel: vec2f, frame_index: u32) -> vec3f {
    let s = clamp(srgb_encode(clamp(c, vec3f(0.0), vec3f(1.0))) + dither_offset(pixel, frame_index),
                  vec3f(0.0), vec3f(1.0));
    return srgb_decode(s);
}
