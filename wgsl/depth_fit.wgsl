// Sample-distribution shadow maps (ShadowConfig.fit = "depth"; docs/design.md, "Depth fit"). Compute passes over
// the depth prepass fit every cascade to the surfaces the camera sees and write the cascade data into ShadowData
// after the CPU's upload and before the shadow pass, so no readback sits between the prepass and the shadow maps:
//
//   reduce_depth   per 8 x 8 tile and over the view: nearest and farthest sample inside the shadow range
//   plan_splits    PSSM splits over that range (one invocation); no samples: the CPU's tight fit stays
//   reduce_bounds  per shadow slot and cascade, the light-space extent (along 8 directions) of the tiles' frustum
//                  pieces within its slice and the blend band before it: a conservative bound of its samples
//   build          per layer: box axes, filter margins, scene clamp, size quantisation, texel snap -> ShadowData
//   stats          per tile: pixels each cascade serves, their depth range, the map cells they cover
//
// Mins and maxes are exact and order-independent: atomicMax on order-preserving keys of the floats (a min is the
// max of the complemented key), so every result is bit-reproducible. Only reduce_depth and stats read every pixel;
// each invocation reduces its tile in registers and does its own few global atomics (no shared memory: workgroup
// barriers are what costs most on a CPU driver).
//!include structs.wgsl

// Per shadow slot; light space is (right, up, toward the light) relative to the render origin. The fit measures
// extents along 8 directions of the light plane, e_k = cos(k pi/8) right + sin(k pi/8) up, k = 0..7, and chooses
// per cascade the box axes (e_j, e_j+4), j = 0..3, whose larger side is the smallest.
struct FitSlot {
    light_from_ndc: mat4x4f,        //   0  camera NDC (x, y, reverse-Z depth, 1) -> homogeneous light-space position
    right: vec4f,                   //  64  xyz: light-space x axis (world)
    up: vec4f,                      //  80  xyz: light-space y axis
    toward: vec4f,                  //  96  xyz: light-space z axis, toward the light
    scene_z: vec4f,                 // 112  x, y: the scene's light-space z range (padded); z: PCSS reach per metre
    scene_lo: array<vec4f, 2>,      // 128  the scene's extent along e_0..e_7: min
    scene_hi: array<vec4f, 2>,      // 160  ... max
    blend_lo: array<vec4f, 2>,      // 192  extent of the translucent receivers in view along e_0..e_7 (lo > hi: none)
    blend_hi: array<vec4f, 2>,      // 224
    phase: array<vec4f, 16>,        // 256  [2 k + class / 4][class % 4]: the render origin along e_k modulo the
                                    //      snap period of width class (q mod 8)
    caster_lo: array<vec4f, 2>,     // 512  extent of the casters drawn into this slot's maps along e_0..e_7
    caster_hi: array<vec4f, 2>,     // 544  (their world boxes; lo > hi: no caster)
}                                   // 576

struct FitParams {
    slots: array<FitSlot, 4>,  //    0
    near: f32,                 // 2304  camera near plane (planar view depth)
    shadow_far: f32,           // 2308  end of the shadow range (max_distance)
    raw_far: f32,              // 2312  reverse-Z depth at shadow_far: samples below it are out of range
    split_lambda: f32,         // 2316
    cascade_count: u32,        // 2320
    slot_count: u32,           // 2324
    resolution: f32,           // 2328
    margin_texels: f32,        // 2332  filter reach beyond a sample, in texels (the kernel, bilinear taps)
    blend_width: f32,          // 2336  ShadowConfig.blend_width
    clamp_ndc: f32,            // 2340  the caster pipelines' depth-bias clamp (NDC depth) for fitted layers
    bias_texels: f32,          // 2344  that clamp in texels of depth (SLOPE_BIAS_CLAMP_TEXELS)
    pcss_k: f32,               // 2348  2 tan(angular diameter / 2)
    blend_near: f32,           // 2352  view-depth interval of the translucent receivers (near > far: none)
    blend_far: f32,            // 2356
    tiles_x: u32,              // 2360  tiles (TILE x TILE pixels) per row
    tiles_y: u32,              // 2364
    min_width: f32,            // 2368  smallest box width: 1 mm, or 1e-3 of the scene when that is smaller
    _pad0: f32,                // 2372
    _pad1: f32,                // 2376
    _pad2: f32,                // 2380
}                              // 2384

struct FitResult {
    range: vec4f,                          //    0  fitted view-depth range (quantised), blend width, 1 = fitted
    splits: vec4f,                         //   16  far split of each cascade (the last = shadow_far)
    boxes: array<vec4f, 48>,               //   32  [3 layer]: lo x, lo y, width x, width y (origin-relative, box axes);
                                           //       [3 layer + 1]: zmin, dz, texel world size, axes j;
                                           //       [3 layer + 2]: x = 1 when the cascade had samples
    depth: array<atomic<u32>, 4>,          //  800  key(max depth), ~key(min depth), sample count
    bounds: array<atomic<u32>, 320>,       //  816  [20 layer + i]: i < 8 ~key(min along e_i), 8..15 key(max along
                                           //       e_i-8), 16 ~key(min z)
    stat_count: array<atomic<u32>, 16>,    // 2096  pixels served per layer
    stat_depth: array<atomic<u32>, 32>,    // 2160  [2 layer]: ~key(min view depth), [2 layer + 1]: key(max)
    coverage: array<atomic<u32>, 8192>,    // 2288  CELLS x CELLS bits per layer: a visible sample falls in the cell
}

@group(0) @binding(0) var<uniform> frame: FrameUniforms;
@group(0) @binding(1) var<uniform> params: FitParams;
@group(0) @binding(2) var depth_tex: texture_depth_2d;
@group(0) @binding(3) var<storage, read_write> result: FitResult;
@group(0) @binding(4) var<storage, read_write> shadow: ShadowData;
@group(0) @binding(5) var<storage, read_write> tiles: array<vec2f>;  // per tile: max, min reverse-Z depth in range
@group(0) @binding(6) var nearest: sampler;  // textureGather reads 2 x 2 depths a call (4x fewer fetches on a CPU)

const TILE: u32 = 8u;            // pixels per tile side (one invocation of reduce_depth and stats)
const BLOCK: u32 = 4u;           // tiles per block side (one invocation of reduce_bounds)
const MAX_C: u32 = 4u;
const CELLS: u32 = 128u;         // coverage grid per layer
const SIZE_STEPS: f32 = 8.0;     // box widths are powers of 2^(1/8) (the snap phases are per class q mod 8)
const DEPTH_STEPS: f32 = 8.0;    // the fitted depth range ends are powers of 2^(1/8)
const SNAP_TEXELS: f32 = 2.0;    // margin for the texel snap (<= 1 texel) and rounding
const PCSS_MAX_TEXELS: f32 = 64.0;  // MAX_PENUMBRA_TEXELS of shadow.wgsl
const BIG: f32 = 3.0e38;
// cos and sin of k pi / 8, k = 0..3 (e_k); e_(k+4) = (-sin, cos) of the same angle.
const COS4: vec4f = vec4f(1.0, 0.92387953, 0.70710678, 0.38268343);
const SIN4: vec4f = vec4f(0.0, 0.38268343, 0.70710678, 0.92387953);

// Order-preserving keys: key_of(a) < key_of(b) exactly when a < b (as unsigned integers); 0 is never a key.
fn key_of(x: f32) -> u32 {
    let b = bitcast<u32>(x);
    return select(b | 0x80000000u, ~b, (b & 0x80000000u) != 0u);
}

fn from_key(k: u32) -> f32 {
    return bitcast<f32>(select(~k, k & 0x7fffffffu, (k & 0x80000000u) != 0u));
}

fn view_depth(d: f32) -> f32 {
    // Reverse-Z finite far: P[2][3] / (d + P[2][2]); WGSL matrices are column-major.
    return frame.proj[3][2] / (d + frame.proj[2][2]);
}

fn raw_depth(v: f32) -> f32 {
    return frame.proj[3][2] / v - frame.proj[2][2];
}

// select_cascade of shadow.wgsl without the blend: the first i < n - 1 with v < splits[i], else n - 1.
fn cascade_of(v: f32, splits: vec4f, n: u32) -> u32 {
    let past = vec3<bool>(v >= splits.x && n > 1u, v >= splits.y && n > 2u, v >= splits.z && n > 3u);
    return select(0u, 1u, past.x) + select(0u, 1u, past.y) + select(0u, 1u, past.z);
}

// The 2 x 2 depths of pixels (2i, 2j) .. (2i + 1, 2j + 1) in gather order: (0, 1), (1, 1), (1, 0), (0, 0).
// Pixels beyond the image edge read the edge pixel (clamped), which lies in the same tile.
fn depth_quad(pair: vec2u, inv_size: vec2f) -> vec4f {
    return textureGather(depth_tex, nearest, (vec2f(pair * 2u) + 1.0) * inv_size);
}

const QUAD_OFFSETS: array<vec2u, 4> = array<vec2u, 4>(vec2u(0u, 1u), vec2u(1u, 1u), vec2u(1u, 0u), vec2u(0u, 0u));

// Reduction of the prepass: per tile, and over the view, the nearest and farthest sample within the shadow range.
@compute @workgroup_size(8, 8)
fn reduce_depth(@builtin(global_invocation_id) gid: vec3u) {
    if (gid.x >= params.tiles_x || gid.y >= params.tiles_y) {
        return;
    }
    let size = textureDimensions(depth_tex);
    let inv_size = 1.0 / vec2f(size);
    var hi = 0.0;
    var lo = 2.0;
    var count = 0u;
    for (var y = 0u; y < TILE / 2u; y++) {
        for (var x = 0u; x < TILE / 2u; x++) {
            let pair = gid.xy * (TILE / 2u) + vec2u(x, y);
            let d = depth_quad(pair, inv_size);
            // Drawn, no farther than the shadow range, and inside the image (not a clamped repeat of its edge).
            let px = vec4u(pair.x * 2u) + vec4u(0u, 1u, 1u, 0u);
            let py = vec4u(pair.y * 2u) + vec4u(1u, 1u, 0u, 0u);
            let ok = (d > vec4f(0.0)) & (d >= vec4f(params.raw_far)) & (px < vec4u(size.x)) & (py < vec4u(size.y));
            let dh = select(vec4f(0.0), d, ok);
            let dl = select(vec4f(2.0), d, ok);
            hi = max(hi, max(max(dh.x, dh.y), max(dh.z, dh.w)));
            lo = min(lo, min(min(dl.x, dl.y), min(dl.z, dl.w)));
            count += dot(select(vec4u(0u), vec4u(1u), ok), vec4u(1u));
        }
    }
    tiles[gid.y * params.tiles_x + gid.x] = vec2f(hi, lo);
    if (count > 0u) {
        atomicMax(&result.depth[0], bitcast<u32>(hi));  // depths are > 0: their bits order like them
        atomicMax(&result.depth[1], ~bitcast<u32>(lo));
        atomicAdd(&result.depth[2], count);
    }
}

@compute @workgroup_size(1)
fn plan_splits() {
    let n = params.cascade_count;
    if (atomicLoad(&result.depth[2]) == 0u) {
        result.range = vec4f(0.0);  // nothing in view: the uploaded tight fit stays
        return;
    }
    // Nearest and farthest visible sample, widened by the translucent receivers (not in the prepass).
    let nearest = min(view_depth(bitcast<f32>(atomicLoad(&result.depth[0]))), params.blend_near);
    let farthest = max(view_depth(bitcast<f32>(~atomicLoad(&result.depth[1]))), params.blend_far);
    // Quantised outward to powers of 2^(1/8), so the splits stand still while the range moves a little.
    var dmin = exp2(floor(log2(max(nearest, params.near)) * DEPTH_STEPS) / DEPTH_STEPS);
    var dmax = exp2(ceil(log2(max(farthest, params.near)) * DEPTH_STEPS) / DEPTH_STEPS);
    dmin = clamp(dmin, params.near, params.shadow_far);
    dmax = clamp(max(dmax, dmin * exp2(1.0 / DEPTH_STEPS)), dmin, params.shadow_far);
    var splits = vec4f(params.shadow_far);
    var blend = params.blend_width;
    var previous = dmin;
    for (var i = 0u; i + 1u < n; i++) {
        let t = f32(i + 1u) / f32(n);
        let s = params.split_lambda * dmin * pow(dmax / dmin, t) + (1.0 - params.split_lambda) * (dmin + (dmax - dmin) * t);
        splits[i] = s;
        // A blend band never takes more than half of a slice (a narrow range has narrow slices).
        blend = min(blend, 0.5 * (1.0 - previous / s));
        previous = s;
    }
    result.range = vec4f(dmin, dmax, max(blend, 0.0), 1.0);
    result.splits = splits;
}

// Per block of BLOCK x BLOCK tiles and per shadow slot (gid.z): the light-space extent of each cascade's samples.
// A tile's samples lie in the frustum piece of its pixels between its nearest and farthest depth; the part of it
// inside a cascade's view-depth interval (its slice, and the blend band before it) bounds the tile's samples there.
@compute @workgroup_size(8, 8)
fn reduce_bounds(@builtin(global_invocation_id) gid: vec3u) {
    let s = gid.z;
    let n = params.cascade_count;
    if (result.range.w == 0.0 || gid.x * BLOCK >= params.tiles_x || gid.y * BLOCK >= params.tiles_y) {
        return;
    }
    let splits = result.splits;
    var sp = splits;
    let blend = result.range.z;
    let m = params.slots[s].light_from_ndc;
    let size = vec2f(textureDimensions(depth_tex));
    var lo_a: array<vec4f, 4>;  // min along e_0..e_3, per cascade
    var lo_b: array<vec4f, 4>;  // min along e_4..e_7
    var hi_a: array<vec4f, 4>;
    var hi_b: array<vec4f, 4>;
    var lo_z = vec4f(BIG);      // lane c: min light-space z of cascade c
    for (var c = 0u; c < MAX_C; c++) {
        lo_a[c] = vec4f(BIG);
        lo_b[c] = vec4f(BIG);
        hi_a[c] = vec4f(-BIG);
        hi_b[c] = vec4f(-BIG);
    }
    for (var ty = 0u; ty < BLOCK; ty++) {
        for (var tx = 0u; tx < BLOCK; tx++) {
            let t = gid.xy * BLOCK + vec2u(tx, ty);
            if (t.x >= params.tiles_x || t.y >= params.tiles_y) {
                continue;
            }
            let depth = tiles[t.y * params.tiles_x + t.x];
            if (depth.x <= 0.0) {
                continue;  // no sample in range
            }
            let v_near = view_depth(depth.x);
            let v_far = view_depth(depth.y);
            // The tile's pixels, edge to edge, in NDC.
            let p0 = vec2f(t * TILE) / size;
            let p1 = min(vec2f((t + 1u) * TILE) / size, vec2f(1.0));
            let x0 = p0.x * 2.0 - 1.0;
            let x1 = p1.x * 2.0 - 1.0;
            let y0 = 1.0 - p0.y * 2.0;
            let y1 = 1.0 - p1.y * 2.0;
            for (var c = 0u; c < MAX_C; c++) {
                if (c >= n) {
                    break;
                }
                // Cascade c serves its slice and, blended, the band before it: [s_(c-1) (1 - blend), s_c].
                var start = 0.0;
                if (c > 0u) {
                    start = sp[c - 1u] * (1.0 - blend);
                }
                let end = select(sp[c], BIG, c + 1u == n);
                let a = max(v_near, start);
                let b = min(v_far, end);
                if (a > b) {
                    continue;
                }
                let da = raw_depth(a);
                let db = raw_depth(b);
                var clo_a = vec4f(BIG);
                var clo_b = vec4f(BIG);
                var chi_a = vec4f(-BIG);
                var chi_b = vec4f(-BIG);
                var cz = BIG;
                for (var k = 0u; k < 8u; k++) {
                    let corner = vec4f(select(x0, x1, (k & 1u) != 0u), select(y0, y1, (k & 2u) != 0u),
                                       select(da, db, (k & 4u) != 0u), 1.0);
                    let q = m * corner;
                    let l = q.xyz / q.w;
                    let pa = COS4 * l.x + SIN4 * l.y;   // along e_0..e_3
                    let pb = COS4 * l.y - SIN4 * l.x;   // along e_4..e_7
                    clo_a = min(clo_a, pa);
                    clo_b = min(clo_b, pb);
                    chi_a = max(chi_a, pa);
                    chi_b = max(chi_b, pb);
                    cz = min(cz, l.z);
                }
                lo_a[c] = min(lo_a[c], clo_a);
                lo_b[c] = min(lo_b[c], clo_b);
                hi_a[c] = max(hi_a[c], chi_a);
                hi_b[c] = max(hi_b[c], chi_b);
                var z = lo_z;
                z[c] = min(z[c], cz);
                lo_z = z;
            }
        }
    }
    for (var c = 0u; c < n; c++) {
        if (lo_a[c].x > hi_a[c].x) {
            continue;
        }
        let base = (s * n + c) * 20u;
        for (var i = 0u; i < 4u; i++) {
            atomicMax(&result.bounds[base + i], ~key_of(lo_a[c][i]));
            atomicMax(&result.bounds[base + 4u + i], ~key_of(lo_b[c][i]));
            atomicMax(&result.bounds[base + 8u + i], key_of(hi_a[c][i]));
            atomicMax(&result.bounds[base + 12u + i], key_of(hi_b[c][i]));
        }
        var z = lo_z;
        atomicMax(&result.bounds[base + 16u], ~key_of(z[c]));
    }
}

fn lane8(v: array<vec4f, 2>, k: u32) -> f32 {
    var a = v;
    return a[k / 4u][k % 4u];
}

// One invocation per shadow-map layer (slot * cascade_count + cascade).
@compute @workgroup_size(16)
fn build(@builtin(local_invocation_index) layer: u32) {
    let n = params.cascade_count;
    if (layer >= params.slot_count * n || result.range.w == 0.0) {
        return;
    }
    let s = layer / n;
    let c = layer % n;
    let slot = params.slots[s];
    let base = layer * 20u;
    var had = atomicLoad(&result.bounds[base + 8u]) != 0u;
    var lo: array<f32, 8>;
    var hi: array<f32, 8>;
    for (var k = 0u; k < 8u; k++) {
        lo[k] = from_key(~atomicLoad(&result.bounds[base + k]));
        hi[k] = from_key(atomicLoad(&result.bounds[base + 8u + k]));
    }
    var lo_z = from_key(~atomicLoad(&result.bounds[base + 16u]));
    var splits = result.splits;
    // Translucent receivers (drawn after the prepass) whose depth interval meets this cascade's: their extent.
    var start = 0.0;
    if (c > 0u) {
        start = splits[c - 1u] * (1.0 - result.range.z);
    }
    let end = select(splits[c], BIG, c + 1u == n);
    let translucent = params.blend_near <= end && params.blend_far >= start;
    if (translucent) {
        for (var k = 0u; k < 8u; k++) {
            lo[k] = select(lane8(slot.blend_lo, k), min(lo[k], lane8(slot.blend_lo, k)), had);
            hi[k] = select(lane8(slot.blend_hi, k), max(hi[k], lane8(slot.blend_hi, k)), had);
        }
        lo_z = select(slot.scene_z.x, min(lo_z, slot.scene_z.x), had);
        had = true;
    }
    // Only samples that a caster can shadow need the map. Light-space x, y is the plane across the light's rays, so
    // a caster shadows only samples within its own extent there: beyond the extent of the casters drawn into this
    // slot's maps (a ground that casts nothing is not drawn, shadow.planes_casting_nothing) the maps hold nothing
    // and read lit, as a sample outside the box does. So the samples' extent is cut to the casters' along each
    // direction; the filter's reach is added below, so the box still holds every texel a filter reads within a
    // reach of a caster. Where no caster meets the samples, they keep their box (they read only empty texels).
    if (had) {
        var cut_lo = lo;
        var cut_hi = hi;
        var meets = true;
        for (var k = 0u; k < 8u; k++) {
            cut_lo[k] = max(lo[k], lane8(slot.caster_lo, k));
            cut_hi[k] = min(hi[k], lane8(slot.caster_hi, k));
            meets = meets && cut_lo[k] <= cut_hi[k];
        }
        if (meets) {
            lo = cut_lo;
            hi = cut_hi;
        }
    }
    if (!had) {
        // No sample: a minimal box at the scene's centre (nothing reads it; the casters are still drawn).
        for (var k = 0u; k < 8u; k++) {
            lo[k] = 0.5 * (lane8(slot.scene_lo, k) + lane8(slot.scene_hi, k));
            hi[k] = lo[k];
        }
        lo_z = slot.scene_z.x;
    }
    // The box axes (e_j, e_j+4) whose larger side is the smallest: a long, thin set of samples lies along the map's
    // diagonal rather than along one side (up to sqrt 2 smaller texels).
    var j = 0u;
    var best = BIG;
    for (var r = 0u; r < 4u; r++) {
        let side = max(hi[r] - lo[r], hi[r + 4u] - lo[r + 4u]);
        if (side < best * 0.999) {  // ties keep the lower index
            best = side;
            j = r;
        }
    }
    let lo_xy = vec2f(lo[j], lo[j + 4u]);
    let hi_xy = vec2f(hi[j], hi[j + 4u]);
    let scene_lo = vec2f(lane8(slot.scene_lo, j), lane8(slot.scene_lo, j + 4u));
    let scene_hi = vec2f(lane8(slot.scene_hi, j), lane8(slot.scene_hi, j + 4u));
    // Margins: a filter tap reaches a * t beyond a sample (t = texel world size), PCSS also its search radius,
    // min(b, 64 t) for a blocker search of b metres. Widths W = span + 2 (a t + min(b, 64 t)) with t = W / res:
    // the larger axis in closed form (the smaller of the two linear solutions is the one that holds).
    // The solve uses a texel 2^(1/8) larger than W / res: quantisation may widen the box, and its texels, that much.
    let res = params.resolution / exp2(1.0 / SIZE_STEPS);
    let a = params.margin_texels + SNAP_TEXELS;
    let b = slot.scene_z.z * max(slot.scene_z.y - lo_z, 0.0);
    let span = max(hi_xy - lo_xy, vec2f(params.min_width));
    let big = max(span.x, span.y);
    let w_cap = big / max(1.0 - (2.0 * a + 2.0 * PCSS_MAX_TEXELS) / res, 0.25);
    let w_search = (big + 2.0 * b) / max(1.0 - 2.0 * a / res, 0.25);
    let t = min(w_cap, w_search) / res;
    let reach = a * t + min(b, PCSS_MAX_TEXELS * t);
    let centre = 0.5 * (lo_xy + hi_xy);
    var box_lo = centre - 0.5 * span - reach;
    var box_hi = centre + 0.5 * span + reach;
    // Clamped to the scene: no texels beyond the casters and receivers there are.
    let clamped_lo = max(box_lo, scene_lo);
    let clamped_hi = min(box_hi, scene_hi);
    if (all(clamped_hi > clamped_lo)) {
        box_lo = clamped_lo;
        box_hi = clamped_hi;
    }
    // Width quantised up to a power of 2^(1/8): a slowly moving view keeps its texel size.
    let width = max(box_hi - box_lo, vec2f(params.min_width));
    let q = vec2i(ceil(log2(width) * SIZE_STEPS));
    let wq = exp2(vec2f(q) / SIZE_STEPS);
    // Placed over the clamped box, inside the scene where it fits, then snapped: the origin of the world falls on
    // a texel corner, so moving the box moves the texel grid by whole texels.
    var place = clamp(0.5 * (box_lo + box_hi) - 0.5 * wq, scene_lo, scene_hi - wq);
    place = clamp(place, box_hi - wq, box_lo);
    let texel = wq / params.resolution;
    let size_class = vec2u(q & vec2i(7));
    var phase_x = slot.phase[2u * j + size_class.x / 4u];
    var phase_y = slot.phase[2u * (j + 4u) + size_class.y / 4u];
    let phase = vec2f(phase_x[size_class.x % 4u], phase_y[size_class.y % 4u]);
    let snapped = floor((place + phase) / texel) * texel - phase;
    // Z: from the scene's top (casters) down past its bottom, at least the scene's depth; deeper when needed so
    // that the pipelines' fixed bias clamp (clamp_ndc of NDC depth) is bias_texels texels of depth here.
    let texel_world = max(texel.x, texel.y);
    let zmax = slot.scene_z.y;
    let dz = max(slot.scene_z.y - slot.scene_z.x, params.bias_texels * texel_world / params.clamp_ndc);
    let zmin = zmax - dz;
    var cs = COS4;
    var sn = SIN4;
    let axis_x = cs[j] * slot.right.xyz + sn[j] * slot.up.xyz;
    let axis_y = cs[j] * slot.up.xyz - sn[j] * slot.right.xyz;
    let sx = 2.0 / wq.x;
    let sy = 2.0 / wq.y;
    let sz = 1.0 / dz;
    let r0 = vec4f(axis_x * sx, -snapped.x * sx - 1.0);
    let r1 = vec4f(axis_y * sy, -snapped.y * sy - 1.0);
    let r2 = vec4f(slot.toward.xyz * sz, -zmin * sz);
    shadow.view_proj[layer] = mat4x4f(vec4f(r0.x, r1.x, r2.x, 0.0), vec4f(r0.y, r1.y, r2.y, 0.0),
                                      vec4f(r0.z, r1.z, r2.z, 0.0), vec4f(r0.w, r1.w, r2.w, 1.0));
    shadow.cascade_params[layer] = vec4f(texel_world, dz * params.pcss_k / wq.x, wq.x / wq.y, wq.x / dz);
    // The same matrix in light space (structs.wgsl): axis_x = cs right + sn up, axis_y = cs up - sn right.
    shadow.cascade_xy[layer] = vec4f(cs[j] * sx, sn[j] * sx, -sn[j] * sy, cs[j] * sy);
    shadow.cascade_offset[layer] = vec4f(r0.w, r1.w, sz, r2.w);
    result.boxes[3u * layer] = vec4f(snapped, wq);
    result.boxes[3u * layer + 1u] = vec4f(zmin, dz, texel_world, f32(j));
    result.boxes[3u * layer + 2u] = vec4f(select(0.0, 1.0, had), 0.0, 0.0, 0.0);
    if (layer == 0u) {
        shadow.splits = splits;
        shadow.blend_width = result.range.z;
    }
}

// Statistics of the cascades the forward pass will use (any fit), per tile and shadow slot (gid.z): the visible
// pixels each cascade serves, their view-depth range and the coverage cells of its map they fall in.
@compute @workgroup_size(8, 8)
fn stats(@builtin(global_invocation_id) gid: vec3u) {
    if (gid.x >= params.tiles_x || gid.y >= params.tiles_y) {
        return;
    }
    let size_u = textureDimensions(depth_tex);
    let size = vec2f(size_u);
    let inv_size = 1.0 / size;
    let s = gid.z;
    let n = shadow.cascade_count;
    let splits = shadow.splits;
    // Camera NDC -> shadow NDC of each cascade of this slot.
    var to_map: array<mat4x4f, 4>;
    for (var c = 0u; c < MAX_C; c++) {
        to_map[c] = shadow.view_proj[s * n + min(c, n - 1u)] * frame.inv_view_proj;
    }
    var count = vec4f(0.0);
    var dlo = vec4f(BIG);
    var dhi = vec4f(-BIG);
    var last_cell = 0xffffffffu;
    for (var y = 0u; y < TILE / 2u; y++) {
        for (var x = 0u; x < TILE / 2u; x++) {
            let pair = gid.xy * (TILE / 2u) + vec2u(x, y);
            let quad = depth_quad(pair, inv_size);
            for (var k = 0u; k < 4u; k++) {
                let p = pair * 2u + QUAD_OFFSETS[k];
                let d = quad[k];
                let v = view_depth(d);
                if (any(p >= size_u) || d <= 0.0 || v >= shadow.max_distance) {
                    continue;
                }
                let i = cascade_of(v, splits, n);
                let one = vec4u(i) == vec4u(0u, 1u, 2u, 3u);
                count += select(vec4f(0.0), vec4f(1.0), one);
                dlo = select(dlo, min(dlo, vec4f(v)), one);
                dhi = select(dhi, max(dhi, vec4f(v)), one);
                let uv_ndc = (vec2f(p) + 0.5) * inv_size;
                let q = to_map[i] * vec4f(uv_ndc.x * 2.0 - 1.0, 1.0 - uv_ndc.y * 2.0, d, 1.0);
                let ndc = q.xy / q.w;
                let uv = vec2f(ndc.x * 0.5 + 0.5, 0.5 - ndc.y * 0.5);
                if (all(uv >= vec2f(0.0)) && all(uv < vec2f(1.0))) {
                    let cell_xy = vec2u(uv * f32(CELLS));
                    let cell = (s * n + i) * CELLS * CELLS + cell_xy.y * CELLS + cell_xy.x;
                    if (cell != last_cell) {
                        atomicOr(&result.coverage[cell / 32u], 1u << (cell % 32u));
                        last_cell = cell;
                    }
                }
            }
        }
    }
    for (var c = 0u; c < n; c++) {
        if (count[c] > 0.0) {
            let layer = s * n + c;
            atomicAdd(&result.stat_count[layer], u32(count[c]));
            atomicMax(&result.stat_depth[2u * layer], ~key_of(dlo[c]));
            atomicMax(&result.stat_depth[2u * layer + 1u], key_of(dhi[c]));
        }
    }
}
