// Cascaded shadow sampling library (spec "Shadow Sampling and Filtering").
// Reads `shadow` (ShadowData), `shadow_map`, `shadow_gather` (a nearest sampler) and `poisson` from the
// forward pass's bindings.
//!include forward_bindings.wgsl
//
// Receiver-plane depth bias: the reference solves screen-space derivatives of the shadow UV and depth. Because
// every cascade projection is orthographic, the receiver plane in shadow space follows exactly from the face's
// geometric normal (n_q = M^-T n, here in the light's space, project_to_cascade), so we get the same gradients
// without derivatives of the shadow coordinates: no garbage band where a pixel quad straddles two cascades.

const SHADOW_MODE_HARD: u32 = 0u;
const SHADOW_MODE_PCF: u32 = 1u;
const SHADOW_MODE_PCSS: u32 = 2u;
const SHADOW_MODE_NONE: u32 = 3u;  // pipelines of frames without shadows: no shadow code at all
// The filter is a pipeline constant, so each pipeline compiles only the filter it uses (the driver's shader
// compile is a large part of the time to the first image on lavapipe). The renderer keeps one pipeline per
// filter, made on first use.
override SHADOW_FILTER: u32 = SHADOW_MODE_PCF;
// Loop counts of the filters, also pipeline constants (forward_pass.filter_constants): lavapipe unrolls a small loop
// of constant count (PCF's), and a loop of uniform count runs ~1.5x slower. The ShadowData fields they mirror
// (pcf_radius, blocker_samples, pcf_samples) stay filled for other readers.
override PCF_RADIUS: i32 = 1;
override PCSS_BLOCKER_SAMPLES: u32 = 16u;
override PCSS_FILTER_SAMPLES: u32 = 25u;
// Whether PCSS tests the frame's coarse bounds before its blocker search (pcss_region_unblocked): on where the
// frame binds bounds (passes/coarse_max.py), which it does on GPUs; compiled out otherwise. A GPU skips the search
// for a group of pixels that all pass; lavapipe runs every instruction at every pixel whatever the branches, so there
// the test only costs (measured: the PCSS frame 0.88-0.96x without it, the same pixels).
override PCSS_COARSE_TEST: bool = true;
// Whether PCSS shares its blocker search over each 2 x 2 pixel quad (pcss_blocker_share, quad_sum): on where the
// backend's dpdxFine / dpdyFine are fine derivatives (Vulkan, D3D12: GpuContext.fine_derivatives); off, each pixel
// takes every quad place's share of the points itself (the whole disk, as a search per pixel would).
override PCSS_QUAD_SHARED: bool = true;
// Whether PCSS filters a small penumbra with the disk's first SMALL_FILTER_TAPS points alone (sample_shadow_pcss): on
// by default; off (ForwardPass.small_filter), every pixel takes the preset's whole filter disk.
override PCSS_SMALL_FILTER: bool = true;
// The filter radius (texels, the larger axis) up to which the small filter serves, and its tap count (the leading
// points of the filter disk, ordered so by poisson.py).
const SMALL_FILTER_MAX_TEXELS: f32 = 1.5;
const SMALL_FILTER_TAPS: u32 = 8u;
// Largest receiver slope (light-depth metres per lateral metre) trusted by the receiver plane: surfaces within
// ~0.6 degrees of the light rays clamp (their N.L is ~0.01, so they are all but unlit anyway).
const MAX_RECEIVER_SLOPE: f32 = 100.0;
// The receiver offset grows as 1 / N.L; capping it here bounds the light leak at contacts (5 texels).
const MIN_OFFSET_N_DOT_L: f32 = 0.2;
// The receiver is compared 4 float32 ulps of the stored 1 + d nearer the light than it is: the caster pass's
// depths and project_to_cascade's each round to about an ulp, which over a cascade's depth range of R metres is
// R x 1.2e-7 (0.12 m at R = 1e6: a ground kept in the maps by a mesh reaching 1e6 m below it shadowed itself, an
// outside check). 1 + 2^-21 exactly; at R = 100 m the margin is 0.05 mm.
const STORED_ONE: f32 = 1.000000476837158203125;
// PCSS: the largest penumbra radius and blocker-search radius, in texels (the reference's kMaxPenumbraTexels).
const MAX_PENUMBRA_TEXELS: f32 = 64.0;
// ShadowData.flags (layouts.SHADOW_FLAG_*).
const SHADOW_FLAG_BLOCKER_EARLY_OUT: u32 = 1u;
const SHADOW_FLAG_RECEIVER_PLANE_OFF: u32 = 2u;

// Poisson disks (wgpu_csm/poisson.py, seeds 42 and 43 as the reference's script) live in the `poisson`
// storage buffer: the 32 blocker-search points, then the 49 filter points. (A WGSL const array indexed at
// run time is copied into every invocation's registers, which cost 30-80 % of the frame on lavapipe.)
const POISSON_FILTER_BASE: u32 = 32u;

struct ShadowProj {
    uv: vec2f,          // shadow-map UV, v down (row 0 = NDC y +1)
    depth: f32,         // receiver's reverse-Z light depth (1 nearest the light)
    dz_duv: vec2f,      // receiver-plane depth gradient per unit UV
    layer: i32,
    stored_scale: f32,  // the layer's depth epoch: its stored values / stored_scale - 1 are depths
    stored_depth: f32,  // `depth` and `dz_duv` in the layer's stored values, (depth + STORED_ONE) * stored_scale: the
    stored_dz_duv: vec2f,  // values the filters compare the raw texels with
    inside: bool,       // the receiver projects inside this cascade's map
}

struct CascadeSelection {
    index: u32,
    blend: f32,         // 0 -> this cascade only, 1 -> fully the next one
}

// ShadowData.cascade_params[layer], lanes as layouts.CASCADE_PARAM_*: x metres per shadow texel, y the PCSS scale
// (depth_range * 2 tan(theta/2) / width_x), z width_x / width_y, w width_x / depth_range (metres of u per metre of
// depth). One vec4 per layer: each uniform component a shader reads costs on lavapipe (a dynamically indexed one
// is loaded lane by lane), so a lookup reads only the lanes it uses, for its own cascade.
fn cascade_layer(slot: u32, c: u32) -> i32 {
    return i32(slot * shadow.cascade_count + c);
}

fn cascade_lane(v: vec4f, c: u32) -> f32 {
    // Lane c of a vec4 by selects: a dynamically indexed local copy costs memory traffic on lavapipe.
    return select(select(v.x, v.y, c == 1u), select(v.z, v.w, c == 3u), c >= 2u);
}

// Receiver offset (the reference's normal offset, in cascade texels), applied along the light direction:
// lifting a point by d along its normal gains d / (N.L) of light depth, which is what keeps grazing receivers
// free of acne; the lateral part of a normal offset would only move the shadow edge, by d / (N.L) on the
// receiver (centimetres on a grazing wall). So we keep the depth part alone. This is the lift toward the light
// (+z of light space) per metre of a cascade's texel size, for a receiver of light-space normal n_ls.
fn receiver_lift(n_ls: vec3f) -> f32 {
    return shadow.normal_offset / max(n_ls.z, MIN_OFFSET_N_DOT_L);
}

// The receiver in cascade c of a slot, from its light-space position q and normal n_ls (light_rotation[slot]
// applied to the world ones) and its receiver_lift. Every cascade of a slot shares the light's rotation, so a
// cascade is 8 numbers over light space (structs.wgsl; layouts.cascade_light_space); the vertex stage rotates
// slot 0's positions once and a pixel reads only its own cascade's numbers, not a whole matrix.
fn project_to_cascade(slot: u32, c: u32, q: vec3f, n_ls: vec3f, lift: f32) -> ShadowProj {
    let layer = cascade_layer(slot, c);
    let xy = shadow.cascade_xy[layer];
    let o = shadow.cascade_offset[layer];
    let params = shadow.cascade_params[layer];
    let z = q.z + lift * params.x;
    let ndc = vec3f(dot(xy.xy, q.xy) + o.x, dot(xy.zw, q.xy) + o.y, o.z * z + o.w);
    var out: ShadowProj;
    out.uv = vec2f(ndc.x * 0.5 + 0.5, 0.5 - ndc.y * 0.5);
    out.depth = ndc.z;
    out.layer = layer;
    out.inside = ndc_inside(ndc);
    // Receiver plane in shadow NDC: n_q_i = dot(row_i, n) / |row_i|^2 (rows are orthogonal); in light space the rows
    // are (xy.xy, 0), (xy.zw, 0) and (0, 0, o.z). A receiver along the light's rays (n_ls.z ~ 0) keeps a tiny n_ls.z
    // of its sign, tested on the unit normal so that the test does not depend on the scene's size.
    let n_z = select(n_ls.z, select(-1e-7, 1e-7, n_ls.z >= 0.0), abs(n_ls.z) < 1e-7);
    let nq = vec3f(dot(xy.xy, n_ls.xy) / dot(xy.xy, xy.xy), dot(xy.zw, n_ls.xy) / dot(xy.zw, xy.zw), n_z / o.z);
    // u = x/2 + 1/2 and v = 1/2 - y/2, so dz/du = -2 nq.x / nq.z and dz/dv = 2 nq.y / nq.z.
    let limit_u = MAX_RECEIVER_SLOPE * params.w;
    let limit_v = limit_u / params.z;
    out.dz_duv = clamp(vec2f(-2.0 * nq.x / nq.z, 2.0 * nq.y / nq.z), -vec2f(limit_u, limit_v),
                       vec2f(limit_u, limit_v));
    if ((shadow.flags & SHADOW_FLAG_RECEIVER_PLANE_OFF) != 0u) {
        out.dz_duv = vec2f(0.0);
    }
    out.stored_scale = shadow.layer_depth_scale[layer].y;  // one lane: each costs (cascade_layer)
    out.stored_depth = (out.depth + STORED_ONE) * out.stored_scale;
    out.stored_dz_duv = out.dz_duv * out.stored_scale;
    return out;
}

fn ndc_inside(ndc: vec3f) -> bool {
    return all(abs(ndc.xy) <= vec2f(1.0)) && ndc.z <= 1.0;
}

// Stored shadow-map values and reverse-Z light depth. The maps of epoch e hold 2^(e - EPOCHS) * (1 + d)
// (shadow_epochs.py), and ShadowData.layer_depth_scale[layer] is x = 2^(EPOCHS - e), y = its inverse: a texel's
// depth is max(stored * x - 1, 0) (what a texel holds from an earlier epoch, or a clear, comes out below 0 and reads
// 0, nothing drawn, as in a cleared map). The filters compare the raw texels with the receiver taken the other way,
// into stored values (ShadowProj.stored_depth = (d + STORED_ONE) * y, STORED_ONE = 1 + 4 ulps, y a power of two), which
// spares a multiply and a max at every texel. For every receiver at or above the bottom of the cascade's depth
// range (d >= 0; the range reaches the bottom of the scene) the outcome is the same: an earlier epoch's texel or a
// cleared one holds at most y, below (d + STORED_ONE) * y, so it reads as nothing drawn.

// The four texels around a UV (textureGather) and the receiver plane's depth at each texel's centre.
// Gather order: x = (0, 1), y = (1, 1), z = (1, 0), w = (0, 0) texel offsets from base (u right, v down).
struct TexelQuad {
    stored: vec4f,      // shadow-map texels as stored
    receiver: vec4f,    // receiver-plane depths at the same texel centres, in stored values
    frac: vec2f,        // bilinear weights of the UV inside the quad
}

// What every tap of a PCSS pixel shares, in texel units (st: texel coordinates minus 1/2, so that floor(st) is the
// quad's first texel): the receiver's st, and the receiver plane in stored values as k + dot(g, texel) at a texel's
// centre, with the steps to the quad's other texels in gather order. The 41 taps of PCSS medium then need no
// division and no per-tap plane arithmetic beyond one dot product (on lavapipe every instruction runs at every pixel).
struct TapFrame {
    st: vec2f,
    k: f32,
    g: vec2f,
    steps: vec4f,
}

fn tap_frame(p: ShadowProj) -> TapFrame {
    var f: TapFrame;
    f.st = p.uv * f32(shadow.resolution) - 0.5;
    f.g = p.stored_dz_duv * shadow.texel_size;
    f.k = p.stored_depth - dot(f.g, f.st);
    f.steps = vec4f(f.g.y, f.g.x + f.g.y, f.g.x, 0.0);
    return f;
}

// The 2 x 2 texels around st + offset (offset in texels) and the receiver plane at their centres.
fn texel_quad(p: ShadowProj, f: TapFrame, offset: vec2f) -> TexelQuad {
    let st = f.st + offset;
    let base = floor(st);
    var q: TexelQuad;
    q.frac = st - base;
    q.stored = textureGather(shadow_map, shadow_gather, (base + 1.0) * shadow.texel_size, p.layer);
    q.receiver = vec4f(f.k + dot(f.g, base)) + f.steps;
    return q;
}

// A point s of a Poisson disk rotated by the pixel's rotation (cos, sin) and scaled by a radius (rx, ry) in texels,
// with `axes` = (cos rx, sin rx, sin ry, cos ry) made once per pixel (disk_axes).
fn disk_axes(rot: vec2f, radius: vec2f) -> vec4f {
    return vec4f(rot.x * radius.x, rot.y * radius.x, rot.y * radius.y, rot.x * radius.y);
}

fn disk_offset(s: vec2f, axes: vec4f) -> vec2f {
    return vec2f(s.x * axes.x - s.y * axes.y, s.x * axes.z + s.y * axes.w);
}

// Bilinear 2x2 comparison where each of the four texels is compared with the receiver plane at that
// texel's own centre (textureGather + ALU compares): a planar receiver never shadows itself, whatever its
// slope, so no slope-proportional bias (and none of its light leaking) is needed.
fn shadow_tap(p: ShadowProj, f: TapFrame, offset: vec2f) -> f32 {
    let q = texel_quad(p, f, offset);
    let lit = select(vec4f(0.0), vec4f(1.0), q.receiver >= q.stored);
    return mix(mix(lit.w, lit.z, q.frac.x), mix(lit.x, lit.y, q.frac.x), q.frac.y);
}

fn sample_shadow_hard(p: ShadowProj) -> f32 {
    // The nearest texel, compared with the receiver plane at that texel's centre.
    let res = f32(shadow.resolution);
    let texel = floor(p.uv * res);
    let centre = (texel + 0.5) * shadow.texel_size;
    let stored = textureGather(shadow_map, shadow_gather, (texel + 1.0) * shadow.texel_size, p.layer).w;
    return select(0.0, 1.0, p.stored_depth + dot(p.stored_dz_duv, centre - p.uv) >= stored);
}

// (2r+1)^2 grid of bilinear 2x2 comparison taps with box weights, receiver plane per texel.
// The taps overlap: together they read the (2r+2)^2 texels around the UV, each with a separable weight
// (1 - f at the first texel of a row, f at the last, 1 between). So the kernel gathers those texels once,
// 2x2 at a time, (r+1)^2 gathers instead of (2r+1)^2 (r = 1: 4 instead of 9), with the same sum.
fn sample_shadow_pcf(p: ShadowProj) -> f32 {
    if (PCF_RADIUS == 1) {
        return sample_shadow_pcf_r1(p);  // the default radius: a pipeline constant, so only one path compiles
    }
    return sample_shadow_pcf_loop(p);
}

// Where the PCF kernel sits: the texel `base` whose 2 x 2 quad (base, base + 1) holds the UV, the UV's bilinear
// fraction in it, and the receiver plane's depth at base's centre (r00) with its steps per texel along u and v.
struct PcfFootprint {
    base: vec2f,
    f: vec2f,
    r00: f32,
    du: f32,
    dv: f32,
}

fn pcf_footprint(p: ShadowProj) -> PcfFootprint {
    let res = f32(shadow.resolution);
    let st = p.uv * res - 0.5;
    var fp: PcfFootprint;
    fp.base = floor(st);
    fp.f = st - fp.base;
    fp.r00 = p.stored_depth + dot(p.stored_dz_duv, (fp.base + 0.5) * shadow.texel_size - p.uv);
    fp.du = p.stored_dz_duv.x * shadow.texel_size;
    fp.dv = p.stored_dz_duv.y * shadow.texel_size;
    return fp;
}

// One 2 x 2 quad of the PCF kernel: texels gathered around a texel whose receiver-plane depth is rk, weighted by w
// (gather order, as in sample_shadow_pcf_loop).
fn pcf_quad(stored: vec4f, rk: f32, du: f32, dv: f32, w: vec4f) -> f32 {
    let lit = select(vec4f(0.0), vec4f(1.0), vec4f(rk + dv, rk + du + dv, rk + du, rk) >= stored);
    return dot(lit, w);
}

// sample_shadow_pcf_loop at r = 1, the same arithmetic in the same order (the same image bit for bit), with the four
// gathers at one UV and constant texel offsets: the sampler's coordinate arithmetic is shared between them (a
// gather's offset must be a constant expression, which the loop's is not). Measured on the matched benchmark: a few
// per cent of the frame's CPU time at most, within the noise of each run (benchmarks/variants/pcf_gather_offsets.py).
fn sample_shadow_pcf_r1(p: ShadowProj) -> f32 {
    let fp = pcf_footprint(p);
    let f = fp.f;
    let r00 = fp.r00;
    let du = fp.du;
    let dv = fp.dv;
    let uv = (fp.base + 1.0) * shadow.texel_size;
    let g00 = textureGather(shadow_map, shadow_gather, uv, p.layer, vec2i(-1, -1));
    let g10 = textureGather(shadow_map, shadow_gather, uv, p.layer, vec2i(1, -1));
    let g01 = textureGather(shadow_map, shadow_gather, uv, p.layer, vec2i(-1, 1));
    let g11 = textureGather(shadow_map, shadow_gather, uv, p.layer, vec2i(1, 1));
    let ax = 1.0 - f.x;
    let ay = 1.0 - f.y;
    var sum = pcf_quad(g00, r00 - du - dv, du, dv, vec4f(ax, 1.0, ay, ax * ay));
    sum += pcf_quad(g10, r00 + du - dv, du, dv, vec4f(1.0, f.x, f.x * ay, ay));
    sum += pcf_quad(g01, r00 - du + dv, du, dv, vec4f(ax * f.y, f.y, 1.0, ax));
    sum += pcf_quad(g11, r00 + du + dv, du, dv, vec4f(f.y, f.x * f.y, f.x, 1.0));
    return sum / 9.0;
}

fn sample_shadow_pcf_loop(p: ShadowProj) -> f32 {
    let r = PCF_RADIUS;
    let fp = pcf_footprint(p);
    let base = fp.base;
    let f = fp.f;
    let r00 = fp.r00;
    let du = fp.du;
    let dv = fp.dv;
    var sum = 0.0;
    for (var by = 0; by <= r; by++) {
        for (var bx = 0; bx <= r; bx++) {
            // Texels base + (k, l) + {0, 1}^2; gather order x = (0, 1), y = (1, 1), z = (1, 0), w = (0, 0).
            let k = f32(2 * bx - r);
            let l = f32(2 * by - r);
            let uv = (base + vec2f(k, l) + 1.0) * shadow.texel_size;
            let stored = textureGather(shadow_map, shadow_gather, uv, p.layer);
            let rk = r00 + du * k + dv * l;
            let lit = select(vec4f(0.0), vec4f(1.0), vec4f(rk + dv, rk + du + dv, rk + du, rk) >= stored);
            let wx0 = select(1.0, 1.0 - f.x, bx == 0);
            let wx1 = select(1.0, f.x, bx == r);
            let wy0 = select(1.0, 1.0 - f.y, by == 0);
            let wy1 = select(1.0, f.y, by == r);
            sum += dot(lit, vec4f(wx0 * wy1, wx1 * wy1, wx1 * wy0, wx0 * wy0));
        }
    }
    return sum / f32((2 * r + 1) * (2 * r + 1));
}

// Interleaved gradient noise (Jimenez 2014).
fn interleaved_gradient_noise(pixel: vec2f) -> f32 {
    return fract(52.9829189 * fract(dot(pixel, vec2f(0.06711056, 0.00583715))));
}

// Per-pixel Poisson rotation (cos, sin): IGN plus a golden-ratio step per frame.
fn pcss_rotation(pixel: vec2f, frame_index: u32) -> vec2f {
    let angle = 6.28318530718 * fract(interleaved_gradient_noise(pixel) + f32(frame_index % 64u) * 0.6180339887);
    return vec2f(cos(angle), sin(angle));
}

// Step 1: blockers are texels closer to the light (larger reverse-Z depth) than the receiver plane there,
// searched over an ellipse that covers the widest penumbra this receiver can have.
// One tap: (sum of the blockers' stored values, count of blockers) accumulated over the 2x2 texels around uv.
fn blocker_tap(acc: vec2f, p: ShadowProj, f: TapFrame, offset: vec2f) -> vec2f {
    let q = texel_quad(p, f, offset);
    let is_blocker = q.stored > q.receiver;
    return acc + vec2f(dot(select(vec4f(0.0), q.stored, is_blocker), vec4f(1.0)),
                       dot(select(vec4f(0.0), vec4f(1.0), is_blocker), vec4f(1.0)));
}

// The search is shared by the pixels of a 2 x 2 quad: each takes the disk's two points nearest the centre and a
// quarter of its outer rings (`q`: its place in the quad, odd column, odd row), and quad_sum adds up the four
// results. So the quad searches the disk at 5 (or 9) taps a pixel instead of 16 (or 32). The average blocker depth
// it estimates is smooth across a quad (a pixel's taps spread over tens of texels). A quad never mixes two surfaces:
// its pixels outside the triangle being shaded run as helper invocations on that triangle's own plane (so at a
// silhouette the quad shares the search of the surface's own extension), and each pixel judges its taps against its
// own receiver plane.
fn quad_disk_offset(q: vec2<bool>, axes: vec4f, a: vec2f, b: vec2f, c: vec2f, d: vec2f) -> vec2f {
    return disk_offset(select(select(a, b, q.x), select(c, d, q.x), q.y), axes);
}

// The taps are written out with the disk's points as literals (poisson.BLOCKER_SAMPLES as float32, in the order of
// poisson.BLOCKER_QUAD_TAPS; tests/test_soft_shadows.py compares them bit for bit): on lavapipe the loop of taps
// reading poisson[i] ran slower than literal taps (PCSS frame 0.88-0.97x on the matched benchmark), and the same taps
// unrolled but still reading poisson[k] gained nothing: buffer reads cost even at a constant index, literals do not.
// `axes` from disk_axes (the search radius in texels). Each returns (sum of the blockers' stored values, count of
// blocker texels).
//
// The two points nearest the centre (of the innermost ring, BLOCKER_QUAD_TAPS[0]) are taken by every pixel itself:
// a pixel in a thin caster's shadow has its blockers at the centre of its search, and where a pixel covers several
// texels (far away, grazing) its neighbours' centres lie off the caster. (With every point dealt out, one a pixel, a
// 10 cm pole's shadow 15-25 m away missed its blockers: 1.6x the error of the search per pixel against the
// ray-traced area light; with these two at every pixel, 0.67x.) The ring's other two points only without the
// sharing: the quad's pixels already hold four searches of the disk's centre.
fn pcss_blocker_core(p: ShadowProj, f: TapFrame, axes: vec4f) -> vec2f {
    var acc = vec2f(0.0);
    acc = blocker_tap(acc, p, f, disk_offset(vec2f(0.029407904, -0.07505954), axes));
    acc = blocker_tap(acc, p, f, disk_offset(vec2f(-0.10124547, -0.121491194), axes));
    if (!PCSS_QUAD_SHARED) {
        acc = blocker_tap(acc, p, f, disk_offset(vec2f(-0.15226005, 0.08132711), axes));
        acc = blocker_tap(acc, p, f, disk_offset(vec2f(0.22974133, -0.18481816), axes));
    }
    return acc;
}

// The outer rings, dealt out to the quad's pixels (BLOCKER_QUAD_TAPS[1:4], and [4:8] for PCSS_BLOCKER_SAMPLES 32,
// a pipeline constant, so the second half is compiled only where it is used): 3 (or 7) taps a pixel, the quad
// taking each point once.
fn pcss_blocker_share(p: ShadowProj, f: TapFrame, axes: vec4f, q: vec2<bool>) -> vec2f {
    var acc = vec2f(0.0);
    acc = blocker_tap(acc, p, f, quad_disk_offset(q, axes,
        vec2f(-0.07399371, 0.46662155), vec2f(0.25966582, 0.17114332),
        vec2f(0.43972853, 0.07400314), vec2f(-0.21180505, 0.33259302)));
    acc = blocker_tap(acc, p, f, quad_disk_offset(q, axes,
        vec2f(0.1391772, 0.6971262), vec2f(-0.4343375, -0.5969024),
        vec2f(0.55932814, -0.15409924), vec2f(-0.536913, 0.5135807)));
    acc = blocker_tap(acc, p, f, quad_disk_offset(q, axes,
        vec2f(-0.06984149, -0.81964725), vec2f(0.44675547, -0.63571656),
        vec2f(0.28707454, -0.7846831), vec2f(-0.9610199, -0.22261305)));
    if (PCSS_BLOCKER_SAMPLES > 16u) {
        acc = blocker_tap(acc, p, f, quad_disk_offset(q, axes,
            vec2f(0.023518136, 0.17761515), vec2f(-0.37783682, 0.27669495),
            vec2f(0.42310748, 0.23188566), vec2f(-0.47494823, -0.19278432)));
        acc = blocker_tap(acc, p, f, quad_disk_offset(q, axes,
            vec2f(0.40005356, -0.3932366), vec2f(-0.39748907, -0.45479074),
            vec2f(-0.2068499, 0.47429314), vec2f(0.07446454, 0.5327692)));
        acc = blocker_tap(acc, p, f, quad_disk_offset(q, axes,
            vec2f(-0.77500623, -0.28979236), vec2f(0.3188754, 0.5270426),
            vec2f(0.58207214, -0.34647354), vec2f(0.7982672, -0.05262335)));
        acc = blocker_tap(acc, p, f, quad_disk_offset(q, axes,
            vec2f(-0.10304516, 0.9623078), vec2f(0.4060004, 0.7511927),
            vec2f(-0.8168353, -0.48021144), vec2f(0.23567398, 0.9420019)));
    }
    return acc;
}

// The value of v at the first pixel of this pixel's 2 x 2 quad (even column and row), from fine derivatives as
// quad_sum. Derivatives: called in uniform control flow.
fn quad_first(v: vec2f, q: vec2<bool>) -> vec2f {
    let row = v - select(vec2f(0.0), dpdxFine(v), q.x);
    return row - select(vec2f(0.0), dpdyFine(row), q.y);
}

// The sum of v over the pixel's 2 x 2 quad, from fine derivatives: dpdxFine(v) is v(right) - v(left) at both pixels
// of a row's pair, so the other pixel holds v + d (this one on the left) or v - d (on the right); then the same down
// the quad's columns. Derivatives: called in uniform control flow.
fn quad_sum(v: vec3f, q: vec2<bool>) -> vec3f {
    let row = 2.0 * v + select(1.0, -1.0, q.x) * dpdxFine(v);
    return 2.0 * row + select(1.0, -1.0, q.y) * dpdyFine(row);
}

// The coarse max-depth bounds (passes/coarse_max.py): level L of layer l is array layer l * COARSE_LEVELS + L of
// `shadow_max`, its blocks COARSE_BLOCK << L texels wide, in the top-left (n >> L)^2 texels (n: the width of the
// texture). Levels are layers rather than mips: lavapipe's textureLoad read mip 0 whatever level it was given.
const COARSE_BLOCK: f32 = 16.0;
const COARSE_LEVELS: i32 = 4;

// Whether no texel the blocker search can read is a blocker, from the coarse bounds: the 2 x 2 blocks of the finest
// level whose blocks are at least as wide as the search region (the taps' reach plus the 2 x 2 texels each
// gathers) hold every texel it reads; if their bound lies below the lowest point of the receiver's plane over the
// region, `stored > receiver` holds nowhere and the search would find no blocker. Conservative: false when the
// region is wider than the coarsest blocks, by a margin of 1e-6 of depth for rounding, and always with the 1 x 1
// placeholder bound when the frame has none.
fn pcss_region_unblocked(p: ShadowProj, radius_uv: vec2f) -> bool {
    let n = i32(textureDimensions(shadow_max).x);
    let res = f32(shadow.resolution);
    let half = radius_uv * res + 1.5;  // texels around p.uv that the search reads
    let lo = p.uv * res - half;
    let hi = p.uv * res + half;
    let width = max(hi.x - lo.x, hi.y - lo.y);
    let level = clamp(i32(ceil(log2(max(width / COARSE_BLOCK, 1.0)))), 0, COARSE_LEVELS - 1);
    let block = COARSE_BLOCK * exp2(f32(level));
    let last = vec2i(max((n >> u32(level)) - 1, 0));
    let b0 = clamp(vec2i(floor(lo / block)), vec2i(0), last);
    let b1 = clamp(vec2i(floor(hi / block)), vec2i(0), last);
    let layer = p.layer * COARSE_LEVELS + level;
    let m = max(max(textureLoad(shadow_max, b0, layer, 0).r, textureLoad(shadow_max, vec2i(b1.x, b0.y), layer, 0).r),
                max(textureLoad(shadow_max, vec2i(b0.x, b1.y), layer, 0).r, textureLoad(shadow_max, b1, layer, 0).r));
    let lowest = p.depth - dot(abs(p.dz_duv), half / res) - 1e-6;
    return n > 1 && width <= block && m <= lowest;
}

// PCSS (spec "Shadow Sampling and Filtering"): blocker search, penumbra from the blocker-receiver separation, variable-width PCF.
// `valid`: the pixel has a lookup (inside the cascade's box, short of max_distance). The blocker search is shared
// over the pixel's 2 x 2 quad (pcss_blocker_share), so everything up to quad_sum runs at every pixel in uniform
// control flow; a pixel without a lookup adds nothing to its quad's sums.
fn sample_shadow_pcss(p: ShadowProj, rot: vec2f, q: vec2<bool>, valid: bool) -> f32 {
    let texel = shadow.texel_size;
    let params = shadow.cascade_params[p.layer];
    let scale = params.y;
    let aniso = vec2f(1.0, params.z);
    // Widest possible penumbra: a blocker at the top of the depth range (depth 1).
    let search = clamp(0.5 * (1.0 - p.depth) * scale, 2.0 * texel, MAX_PENUMBRA_TEXELS * texel);
    let frame = tap_frame(p);
    let radius_texels = search * aniso * f32(shadow.resolution);
    // The quad's pixels turn their shares of the outer rings by one rotation (its first pixel's), so that together
    // they take the Poisson disk's outer rings themselves; each turns its own centre points by its own rotation.
    let own_axes = disk_axes(rot, radius_texels);
    var share_axes = own_axes;
    if (PCSS_QUAD_SHARED) {
        share_axes = disk_axes(quad_first(rot, q), radius_texels);
    }
    var acc = vec2f(0.0);
    // A region the coarse bounds prove free of blockers would find none: its pixel adds nothing (the same sums).
    if (!(PCSS_COARSE_TEST && pcss_region_unblocked(p, search * aniso))) {
        acc = pcss_blocker_core(p, frame, own_axes);
        if (PCSS_QUAD_SHARED) {
            acc += pcss_blocker_share(p, frame, share_axes, q);
        } else {
            acc += pcss_blocker_share(p, frame, share_axes, vec2<bool>(false, false))
                + pcss_blocker_share(p, frame, share_axes, vec2<bool>(true, false))
                + pcss_blocker_share(p, frame, share_axes, vec2<bool>(false, true))
                + pcss_blocker_share(p, frame, share_axes, vec2<bool>(true, true));
        }
    }
    // Step 2: a directional light's penumbra is d * 2 tan(theta / 2) wide for a blocker d metres above the
    // receiver; pcss_scale maps the NDC depth separation to that width in U, and U spans `width` metres (lane x is
    // max(width_x, width_y) / resolution and lane z width_x / width_y). The quad adds up the penumbrae of its
    // blockers in metres (its pixels may read different cascades: the blend band's dither), their count and the
    // texels its pixels' taps cover.
    let width = params.x * f32(shadow.resolution) * min(params.z, 1.0);
    let above = acc.x / p.stored_scale - acc.y * (1.0 + p.depth);  // the blockers' depths above the receiver, summed
    // Taps of 2 x 2 texels a pixel: the centre's 2 and a share of the outer rings' 12 (or 28) with the sharing;
    // the whole disk, 16 (or 32), without.
    let outer = select(12.0, 28.0, PCSS_BLOCKER_SAMPLES > 16u);
    let texels = 4.0 * select(4.0 + outer, 2.0 + 0.25 * outer, PCSS_QUAD_SHARED);
    let mine = select(vec3f(0.0), vec3f(above * scale * width, acc.y, texels), valid);
    var quad = mine;
    if (PCSS_QUAD_SHARED) {
        quad = quad_sum(mine, q);
    }
    if (!valid || quad.y < 0.5) {
        return 1.0;
    }
    if ((shadow.flags & SHADOW_FLAG_BLOCKER_EARLY_OUT) != 0u && quad.y >= quad.z) {
        return 0.0;
    }
    // The filter radius is half the average penumbra.
    let radius = clamp(0.5 * max(quad.x / quad.y, 0.0) / width, texel, MAX_PENUMBRA_TEXELS * texel);
    // Step 3: variable-width PCF over the Poisson disk; a radius of at most SMALL_FILTER_MAX_TEXELS takes the
    // disk's first SMALL_FILTER_TAPS points only (an even set of their own, poisson.SMALL_FILTER_POINTS): 8 bilinear
    // taps cover a disk 3 texels wide as well as the preset's 25 or 49 there. The loop's count is the pixel's:
    // lavapipe leaves the loop as soon as no pixel of its group of lanes goes on, so where every penumbra is small
    // (a sun of the default size) the filter costs 8 taps. (A constant count of 8 and a second loop for the rest
    // cost more than the whole disk: NIR unrolls the constant loop, and every pixel then runs its 8 taps.)
    let filter_texels = radius * aniso * f32(shadow.resolution);
    let small = PCSS_SMALL_FILTER && max(filter_texels.x, filter_texels.y) <= SMALL_FILTER_MAX_TEXELS;
    let n = select(min(PCSS_FILTER_SAMPLES, 49u), SMALL_FILTER_TAPS, small);
    let axes = disk_axes(rot, filter_texels);
    var sum = 0.0;
    for (var i = 0u; i < n; i++) {
        sum += shadow_tap(p, frame, disk_offset(poisson[POISSON_FILTER_BASE + i], axes));
    }
    return sum / f32(n);
}

fn sample_projected(p: ShadowProj) -> f32 {
    if (SHADOW_FILTER == SHADOW_MODE_HARD) {
        return sample_shadow_hard(p);
    }
    return sample_shadow_pcf(p);
}

// First cascade whose far split lies beyond view_depth; blend ramps over split * (1 - blend_width) .. split.
// Branch-free: the splits increase, so the first one beyond view_depth is the count of active splits (all but
// the last cascade's) at or below it. (lavapipe runs a loop body at least once and every side of a branch.)
fn select_cascade(view_depth: f32) -> CascadeSelection {
    var sel: CascadeSelection;
    let count = shadow.cascade_count;
    let in_use = vec4<u32>(0u, 1u, 2u, 3u) + vec4<u32>(1u) < vec4<u32>(count);  // lanes i < count - 1
    let below = in_use & (vec4f(view_depth) >= shadow.splits);
    sel.index = dot(select(vec4<u32>(0u), vec4<u32>(1u), below), vec4<u32>(1u));
    let split = cascade_lane(shadow.splits, sel.index);
    let start = split * (1.0 - shadow.blend_width);
    let ramp = clamp((view_depth - start) / max(split - start, 1e-12), 0.0, 1.0);
    let blends = sel.index + 1u < count && shadow.blend_width > 0.0 && view_depth > start;
    sel.blend = select(0.0, ramp, blends);
    return sel;
}

// 1 = full shadow strength, 0 beyond max_distance (smoothstep over the last fade_width of the range).
fn shadow_distance_fade(view_depth: f32) -> f32 {
    let end = shadow.max_distance;
    let start = end * (1.0 - shadow.fade_width);
    if (view_depth >= end) {
        return 0.0;
    }
    if (view_depth <= start) {
        return 1.0;
    }
    return 1.0 - smoothstep(start, end, view_depth);
}

// The forward pass's entry point, once per shadow slot: 1 = lit, 0 = shadowed. `light_pos` and `n_ls` are the
// receiver's position and geometric normal in the slot's light space (light_rotation[slot]).
// `rot` is the per-pixel Poisson rotation (pcss_rotation), used by PCSS; `dither` a per-pixel threshold in
// [0, 1) (cascade_dither); `pixel` the fragment's framebuffer position, which places it in its 2 x 2 quad (PCSS).
//
// One filter evaluation per pixel: lavapipe runs both sides of a per-pixel branch, so blending two filtered
// lookups in the band before a split cost two lookups at every pixel. Instead a pixel of the band takes the
// next cascade when its blend factor exceeds the pixel's dither threshold: over the band the share of pixels
// on the next map follows the blend ramp.
fn blend_cascade_shadow(slot: u32, light_pos: vec3f, n_ls: vec3f, view_depth: f32, rot: vec2f, dither: f32,
                        pixel: vec2f) -> f32 {
    let fade = shadow_distance_fade(view_depth);
    let sel = select_cascade(view_depth);
    // Every fit covers the blend band before a slice with the next cascade (compute_shadow_cascades, the depth
    // fit), so a pixel of the band takes the next map without testing it (select_cascade never blends the last).
    let c = select(sel.index, sel.index + 1u, sel.blend > dither);
    if (SHADOW_FILTER == SHADOW_MODE_PCSS) {
        // No return before PCSS's quad-shared blocker search (derivatives: uniform control flow).
        let p = project_to_cascade(slot, c, light_pos, n_ls, receiver_lift(n_ls));
        let q = (vec2u(pixel) & vec2u(1u)) == vec2u(1u);
        let pcss = sample_shadow_pcss(p, rot, q, fade > 0.0 && p.inside);
        return select(1.0, mix(1.0, pcss, fade), fade > 0.0);
    }
    if (fade <= 0.0) {
        return 1.0;
    }
    let p = project_to_cascade(slot, c, light_pos, n_ls, receiver_lift(n_ls));
    if (!p.inside) {
        return 1.0;  // outside this cascade's box there are no casters (clip_to_scene) or no map
    }
    return mix(1.0, sample_projected(p), fade);
}

// Per-pixel threshold for the cascade blend: interleaved gradient noise, the same every frame (hard and PCF
// shadows do not depend on the frame index; a still view does not shimmer in the band).
fn cascade_dither(pixel: vec2f) -> f32 {
    return interleaved_gradient_noise(pixel + vec2f(5.588238));  // offset: decorrelated from the PCSS rotation
}
