// Once per environment (passes/environment_pass.py): equirectangular map -> radiance cube and its mips ->
// GGX-prefiltered cube (one perceptual roughness per mip, filtered importance sampling) and 9 spherical-harmonic
// irradiance coefficients; once per device: the split-sum DFG table. Each entry point has its own bindings.
//!include structs.wgsl
//!include brdf.wgsl

@group(0) @binding(0) var<uniform> params: EnvPrecomputeParams;
@group(0) @binding(1) var equirect: texture_2d<f32>;
@group(0) @binding(2) var linear_sampler: sampler;
@group(0) @binding(3) var dst_cube: texture_storage_2d_array<rgba16float, write>;
@group(0) @binding(4) var src_faces: texture_2d_array<f32>;
@group(0) @binding(5) var src_cube: texture_cube<f32>;
@group(0) @binding(6) var<storage, read_write> sh_out: array<vec4f, 9>;
@group(0) @binding(7) var dst_dfg: texture_storage_2d<rgba16float, write>;

// Direction through (u, v) in [0, 1]^2 (v down) of a cube face, as the hardware's cube sampling maps it.
fn cube_dir(face: u32, uv: vec2f) -> vec3f {
    let sc = uv.x * 2.0 - 1.0;
    let tc = uv.y * 2.0 - 1.0;
    var d: vec3f;
    switch face {
        case 0u: { d = vec3f(1.0, -tc, -sc); }
        case 1u: { d = vec3f(-1.0, -tc, sc); }
        case 2u: { d = vec3f(sc, 1.0, tc); }
        case 3u: { d = vec3f(sc, -1.0, -tc); }
        case 4u: { d = vec3f(sc, -tc, 1.0); }
        default: { d = vec3f(-sc, -tc, -1.0); }
    }
    return normalize(d);
}

fn equirect_uv(d: vec3f) -> vec2f {
    return vec2f(atan2(d.x, -d.z) / (2.0 * PI) + 0.5, acos(clamp(d.y, -1.0, 1.0)) / PI);
}

// Cube mip 0 from the map: 2x2 samples per texel.
@compute @workgroup_size(8, 8, 1)
fn to_cube(@builtin(global_invocation_id) id: vec3u) {
    let n = params.size;
    if (id.x >= n || id.y >= n) {
        return;
    }
    var sum = vec3f(0.0);
    for (var k = 0u; k < 4u; k++) {
        let o = vec2f(f32(k & 1u), f32(k >> 1u)) * 0.5 + 0.25;
        let d = cube_dir(id.z, (vec2f(id.xy) + o) / f32(n));
        sum += textureSampleLevel(equirect, linear_sampler, equirect_uv(d), 0.0).rgb;
    }
    textureStore(dst_cube, vec2i(id.xy), i32(id.z), vec4f(sum * 0.25, 1.0));
}

// Mip k from mip k - 1 (a 2x2 box).
@compute @workgroup_size(8, 8, 1)
fn downsample(@builtin(global_invocation_id) id: vec3u) {
    let n = params.size;
    if (id.x >= n || id.y >= n) {
        return;
    }
    let p = vec2i(id.xy) * 2;
    let f = i32(id.z);
    let s = textureLoad(src_faces, p, f, 0) + textureLoad(src_faces, p + vec2i(1, 0), f, 0)
        + textureLoad(src_faces, p + vec2i(0, 1), f, 0) + textureLoad(src_faces, p + vec2i(1, 1), f, 0);
    textureStore(dst_cube, vec2i(id.xy), f, vec4f(s.rgb * 0.25, 1.0));
}

fn hammersley(i: u32, n: u32) -> vec2f {
    return vec2f((f32(i) + 0.5) / f32(n), f32(reverseBits(i)) * 2.3283064365386963e-10);
}

// A GGX-distributed half vector around n (alpha a).
fn sample_ggx(xi: vec2f, a: f32, n: vec3f) -> vec3f {
    let phi = 2.0 * PI * xi.x;
    let cos_t = sqrt((1.0 - xi.y) / (1.0 + (a * a - 1.0) * xi.y));
    let sin_t = sqrt(max(1.0 - cos_t * cos_t, 0.0));
    let up = select(vec3f(1.0, 0.0, 0.0), vec3f(0.0, 0.0, 1.0), abs(n.z) < 0.999);
    let tx = normalize(cross(up, n));
    let ty = cross(n, tx);
    return normalize(tx * (cos(phi) * sin_t) + ty * (sin(phi) * sin_t) + n * cos_t);
}

// Radiance prefiltered with the GGX lobe of this mip's roughness (N = V = R, the split-sum assumption), with
// filtered importance sampling (Krivanek and Colbert 2008): each sample reads the mip whose texel matches its
// solid angle, so 64 samples give a smooth result.
@compute @workgroup_size(8, 8, 1)
fn prefilter(@builtin(global_invocation_id) id: vec3u) {
    let n_px = params.size;
    if (id.x >= n_px || id.y >= n_px) {
        return;
    }
    let n = cube_dir(id.z, (vec2f(id.xy) + 0.5) / f32(n_px));
    let r = max(params.roughness, MIN_ROUGHNESS);
    let a = r * r;
    let texel_solid_angle = 4.0 * PI / (6.0 * params.src_size * params.src_size);
    var sum = vec3f(0.0);
    var weight = 0.0;
    for (var i = 0u; i < params.samples; i++) {
        let h = sample_ggx(hammersley(i, params.samples), a, n);
        let n_dot_h = max(dot(n, h), 0.0);
        let l = 2.0 * n_dot_h * h - n;
        let n_dot_l = dot(n, l);
        if (n_dot_l > 0.0) {
            let pdf = d_ggx(n_dot_h, a) * 0.25;  // D * NoH / (4 VoH) with V = N
            let sample_solid_angle = 1.0 / (f32(params.samples) * pdf + 1e-6);
            let lod = clamp(0.5 * log2(sample_solid_angle / texel_solid_angle) + 1.0, 0.0, params.src_lods);
            sum += textureSampleLevel(src_cube, linear_sampler, l, lod).rgb * n_dot_l;
            weight += n_dot_l;
        }
    }
    textureStore(dst_cube, vec2i(id.xy), i32(id.z), vec4f(sum / max(weight, 1e-6), 1.0));
}

// Mip 0 of the prefiltered cube (roughness 0): the radiance itself.
@compute @workgroup_size(8, 8, 1)
fn copy_mip(@builtin(global_invocation_id) id: vec3u) {
    let n = params.size;
    if (id.x >= n || id.y >= n) {
        return;
    }
    textureStore(dst_cube, vec2i(id.xy), i32(id.z), textureLoad(src_faces, vec2i(id.xy), i32(id.z), 0));
}

const SH_THREADS: u32 = 64u;
var<workgroup> sh_partial: array<array<vec4f, 10>, 64>;

fn sh_basis(d: vec3f) -> array<f32, 9> {
    return array<f32, 9>(
        0.282095,
        0.488603 * d.y, 0.488603 * d.z, 0.488603 * d.x,
        1.092548 * d.x * d.y, 1.092548 * d.y * d.z, 0.315392 * (3.0 * d.z * d.z - 1.0),
        1.092548 * d.x * d.z, 0.546274 * (d.x * d.x - d.y * d.y));
}

// Projection of one cube mip (params.size per side) on bands 0-2, texels weighted by their solid angle, then
// convolved with the clamped cosine (Ramamoorthi and Hanrahan 2001) and divided by pi: sh_irradiance(n) is the
// radiance a white Lambertian surface of normal n reflects. One workgroup, a fixed order of additions.
@compute @workgroup_size(64, 1, 1)
fn sh_project(@builtin(local_invocation_index) t: u32) {
    let n = params.size;
    let count = 6u * n * n;
    var acc: array<vec4f, 10>;
    for (var k = 0u; k < 10u; k++) {
        acc[k] = vec4f(0.0);
    }
    for (var i = t; i < count; i += SH_THREADS) {
        let face = i / (n * n);
        let x = i % n;
        let y = (i / n) % n;
        let uv = (vec2f(f32(x), f32(y)) + 0.5) / f32(n);
        let st = uv * 2.0 - 1.0;
        let solid_angle = 4.0 / (f32(n * n) * pow(1.0 + dot(st, st), 1.5));
        let radiance = textureLoad(src_faces, vec2i(i32(x), i32(y)), i32(face), 0).rgb;
        let basis = sh_basis(cube_dir(face, uv));
        for (var k = 0u; k < 9u; k++) {
            acc[k] += vec4f(radiance * (basis[k] * solid_angle), 0.0);
        }
        acc[9].x += solid_angle;
    }
    sh_partial[t] = acc;
    workgroupBarrier();
    if (t == 0u) {
        var total: array<vec4f, 10>;
        for (var k = 0u; k < 10u; k++) {
            total[k] = vec4f(0.0);
        }
        for (var j = 0u; j < SH_THREADS; j++) {
            for (var k = 0u; k < 10u; k++) {
                total[k] += sh_partial[j][k];
            }
        }
        let norm = 4.0 * PI / total[9].x;  // the texels' solid angles sum to exactly 4 pi
        let band = array<f32, 9>(1.0, 2.0 / 3.0, 2.0 / 3.0, 2.0 / 3.0, 0.25, 0.25, 0.25, 0.25, 0.25);
        for (var k = 0u; k < 9u; k++) {
            sh_out[k] = vec4f(total[k].rgb * (norm * band[k]), 0.0);
        }
    }
}

// The split-sum DFG table (Karis 2013), with the height-correlated Smith term the direct light uses:
// x = NoV, y = perceptual roughness; r = scale and g = bias of F0 (A, B), texel centres at (i + 0.5) / size.
@compute @workgroup_size(8, 8, 1)
fn dfg(@builtin(global_invocation_id) id: vec3u) {
    let n_px = params.size;
    if (id.x >= n_px || id.y >= n_px) {
        return;
    }
    let n_dot_v = (f32(id.x) + 0.5) / f32(n_px);
    let r = (f32(id.y) + 0.5) / f32(n_px);
    let a = r * r;
    let v = vec3f(sqrt(1.0 - n_dot_v * n_dot_v), 0.0, n_dot_v);
    let n = vec3f(0.0, 0.0, 1.0);
    var sum = vec2f(0.0);
    for (var i = 0u; i < params.samples; i++) {
        let h = sample_ggx(hammersley(i, params.samples), a, n);
        let l = 2.0 * dot(v, h) * h - v;
        let n_dot_l = l.z;
        let n_dot_h = max(h.z, 0.0);
        let v_dot_h = max(dot(v, h), 0.0);
        if (n_dot_l > 0.0) {
            let vis = v_smith_ggx_correlated(n_dot_v, n_dot_l, a) * 4.0 * n_dot_l * v_dot_h / max(n_dot_h, 1e-6);
            let fc = pow(1.0 - v_dot_h, 5.0);
            sum += vec2f((1.0 - fc) * vis, fc * vis);
        }
    }
    textureStore(dst_dfg, vec2i(id.xy), vec4f(sum / f32(params.samples), 0.0, 1.0));
}
