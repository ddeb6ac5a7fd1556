// Environment lighting and the background (docs/design.md, "Lighting"). Group 2 of the forward pass and of the
// background pipeline (passes/environment_pass.py builds it): the ImagingParams, the environment's irradiance
// as 9 spherical-harmonic coefficients, its GGX-prefiltered cube (one roughness per mip), the split-sum DFG
// table, and the equirectangular map the background shows.
//!include forward_bindings.wgsl
//!include tonemap.wgsl

@group(2) @binding(0) var<uniform> imaging: ImagingParams;
@group(2) @binding(1) var<storage, read> env_sh: array<vec4f, 9>;  // E(n) / pi, basis of sh_basis()
@group(2) @binding(2) var env_specular: texture_cube<f32>;
@group(2) @binding(3) var env_dfg: texture_2d<f32>;                // rg: split-sum scale and bias (NoV, roughness)
@group(2) @binding(4) var env_background: texture_2d<f32>;         // equirectangular radiance
@group(2) @binding(5) var env_sampler: sampler;                    // linear, clamp to edge
@group(2) @binding(6) var env_equirect_sampler: sampler;           // linear, repeat across

const ENV_MODE_HEMISPHERE: u32 = 0u;
const ENV_MODE_ENVIRONMENT: u32 = 1u;
const ENV_PI: f32 = 3.14159265358979;
// ImagingParams.mode as a pipeline constant of the forward pipelines: lavapipe runs both sides of a uniform
// branch, so the hemisphere ambient would pay for the environment's two filtered fetches and its SH.
override ENV_MODE: u32 = 0u;  // ENV_MODE_HEMISPHERE

// Sub-pixel jitter of the colour pass inside an accumulation (a pipeline constant: the data pass and single
// frames compile it out, so their positions are exactly the unjittered ones).
override JITTER: bool = false;

fn jitter_clip(clip: vec4f) -> vec4f {
    if (!JITTER) {
        return clip;
    }
    return vec4f(clip.xy + imaging.jitter.xy * clip.w, clip.zw);
}

// World direction -> the environment map's own frame (the inverse of its turn about +Y).
fn env_to_map(d: vec3f) -> vec3f {
    let c = imaging.rotation.x;
    let s = imaging.rotation.y;
    return vec3f(c * d.x + s * d.z, d.y, -s * d.x + c * d.z);
}

// Real spherical harmonics, bands 0-2 (the same order as environment_precompute.wgsl's projection).
fn sh_irradiance(n: vec3f) -> vec3f {
    let d = env_to_map(n);
    var e = env_sh[0].rgb * 0.282095;
    e += env_sh[1].rgb * (0.488603 * d.y);
    e += env_sh[2].rgb * (0.488603 * d.z);
    e += env_sh[3].rgb * (0.488603 * d.x);
    e += env_sh[4].rgb * (1.092548 * d.x * d.y);
    e += env_sh[5].rgb * (1.092548 * d.y * d.z);
    e += env_sh[6].rgb * (0.315392 * (3.0 * d.z * d.z - 1.0));
    e += env_sh[7].rgb * (1.092548 * d.x * d.z);
    e += env_sh[8].rgb * (0.546274 * (d.x * d.x - d.y * d.y));
    return max(e, vec3f(0.0));
}

// Light from the surroundings: the hemisphere ambient, or the environment with the split-sum approximation
// (prefiltered radiance x DFG) and Fdez-Aguera's multiple-scattering energy compensation, so a white rough
// dielectric in a white furnace reflects exactly 1. No shadows or occlusion (documented).
fn ambient_light(n: vec3f, v: vec3f, diffuse_color: vec3f, f0: vec3f, roughness: f32, hemi: vec3f) -> vec3f {
    if (ENV_MODE == ENV_MODE_HEMISPHERE) {
        return hemi * (diffuse_color + f0 * 0.25);
    }
    let n_dot_v = clamp(dot(n, v), 1e-4, 1.0);
    let r = reflect(-v, n);
    let dfg = textureSampleLevel(env_dfg, env_sampler, vec2f(n_dot_v, roughness), 0.0).rg;
    let radiance = textureSampleLevel(env_specular, env_sampler, env_to_map(r), roughness * imaging.env_intensity.w).rgb;
    let irradiance = sh_irradiance(n);  // E / pi: the radiance a white Lambertian surface reflects
    let fss_ess = f0 * dfg.x + dfg.y;
    let ess = dfg.x + dfg.y;
    let ems = 1.0 - ess;
    let f_avg = f0 + (vec3f(1.0) - f0) / 21.0;
    let fms_ems = ems * fss_ess * f_avg / (vec3f(1.0) - ems * f_avg);
    let kd = diffuse_color * (vec3f(1.0) - fss_ess - fms_ems);
    return (fss_ess * radiance + (fms_ems + kd) * irradiance) * imaging.env_intensity.rgb;
}

fn equirect_uv(d: vec3f) -> vec2f {
    return vec2f(atan2(d.x, -d.z) / (2.0 * ENV_PI) + 0.5, acos(clamp(d.y, -1.0, 1.0)) / ENV_PI);
}

// Radiance the background shows toward world direction `dir`: the map, plus the sky's sun disc.
fn background_radiance(dir: vec3f) -> vec3f {
    var radiance = textureSampleLevel(env_background, env_equirect_sampler, equirect_uv(env_to_map(dir)), 0.0).rgb
        * (imaging.env_intensity.rgb * imaging.background_scale);
    if (dot(dir, imaging.sun_dir.xyz) >= imaging.sun_dir.w) {
        radiance += imaging.sun_radiance.rgb;
    }
    return radiance;
}

// The view ray through a pixel (framebuffer coordinates).
fn pixel_direction(pixel: vec2f) -> vec3f {
    let ndc = vec2f(pixel.x * frame.screen.z * 2.0 - 1.0, 1.0 - pixel.y * frame.screen.w * 2.0);
    let far = frame.inv_view_proj * vec4f(ndc, 0.0, 1.0);  // reverse-Z: depth 0 is the far plane
    let near = frame.inv_view_proj * vec4f(ndc, 1.0, 1.0);
    return normalize(far.xyz / far.w - near.xyz / near.w);
}

struct BackgroundVsOut {
    @builtin(position) @invariant clip: vec4f,
}

// One triangle over the screen at depth 0 (the cleared far plane): with depth compare `equal` it shades only
// the pixels (samples, under MSAA) that no surface covered.
@vertex
fn vs_background(@builtin(vertex_index) i: u32) -> BackgroundVsOut {
    let p = vec2f(f32((i << 1u) & 2u), f32(i & 2u));
    var out: BackgroundVsOut;
    out.clip = vec4f(p * 2.0 - 1.0, 0.0, 1.0);
    return out;
}

struct BackgroundShaded {
    color: vec4f,
    hdr: vec4f,
}

fn shade_background(pixel: vec2f) -> BackgroundShaded {
    let radiance = background_radiance(pixel_direction(pixel));
    var mapped = tone_map(radiance * frame.camera_pos_exposure.w, TONEMAP);
    if (DITHER) {
        mapped = dither_linear(mapped, pixel, frame.frame_index);
    }
    var out: BackgroundShaded;
    out.color = vec4f(mapped, 1.0);
    out.hdr = vec4f(radiance * frame.camera_pos_exposure.w, 1.0);  // times the exposure, as forward.wgsl's
    return out;
}
