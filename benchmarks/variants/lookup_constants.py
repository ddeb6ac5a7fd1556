"""The numbers PCF's lookup needs per layer worked out once per frame on the CPU instead of at every pixel
(``layouts.cascade_lookup`` in this patch): four vec4s a layer in ShadowData (texel coordinates as two rows over
light space, the stored depth with the epoch's scale and the receiver offset folded in, the receiver plane's steps
per texel as a 2 x 2 block, the slope limits), so the lookup does no division and no scaling. The tight fit only:
the depth fit does not write them in this patch, so its frames are wrong (``fit="depth"``).

Measured (``shader_size.py``, ``ab_variants.py --configs pcf_redrawn,still,pcss --rounds 5 --frames 8``): PCF +73
instructions, PCSS +221; wall 0.94-1.00x with the maps redrawn, 0.93-1.04x still camera, 0.96-1.00x PCSS. No gain:
the arithmetic it saves is cheap on lavapipe, and the extra per-pixel-indexed components of a layer's numbers cost
what it saves. Not adopted."""

PATCHES = [
    ('wgpu_csm/layouts.py',
     """\
        ("pcf_samples", U4, 2036),
        ("flags", U4, 2040),
        ("layer_depth_scale", (F4, (MAX_LAYERS, 4)), 2048),
    ],
    2304,
)

# struct Instance (storage): model, normal matrix (mat3x3f = 3 padded columns), material index.
""",
     """\
        ("pcf_samples", U4, 2036),
        ("flags", U4, 2040),
        ("layer_depth_scale", (F4, (MAX_LAYERS, 4)), 2048),
        ("lookup_st_x", (F4, (MAX_LAYERS, 4)), 2304),
        ("lookup_st_y", (F4, (MAX_LAYERS, 4)), 2560),
        ("lookup_stored", (F4, (MAX_LAYERS, 4)), 2816),
        ("lookup_plane", (F4, (MAX_LAYERS, 4)), 3072),
    ],
    3328,
)

# struct Instance (storage): model, normal matrix (mat3x3f = 3 padded columns), material index.
"""),
    ('wgpu_csm/layouts.py',
     '''\
    fr["flags"] = FRAME_FLAG_CONTACT if contact else 0


def pack_shadow_data(out: np.ndarray, shadow, origin: np.ndarray, layer_depth_scales=()) -> None:
    """Fill one SHADOW_UNIFORMS record from a ``ShadowFrame`` (or None: no shadows). Layer matrices map
    positions relative to ``origin``, like the frame's. ``layer_depth_scales``: per layer, the factor its stored
''',
     '''\
    fr["flags"] = FRAME_FLAG_CONTACT if contact else 0


# shadow.wgsl's receiver limits (MAX_RECEIVER_SLOPE, MIN_OFFSET_N_DOT_L there), which cascade_lookup folds in.
MAX_RECEIVER_SLOPE = 100.0
MIN_OFFSET_N_DOT_L = 0.2


def cascade_lookup(xy, offset, params, stored_scale, resolution: int, normal_offset: float,
                   receiver_plane: bool = True) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """What the forward pass's lookup reads per layer (ShadowData.lookup_st_x, lookup_st_y, lookup_stored,
    lookup_plane; each (L, 4) float64), from the layers' light-space form (``xy``, ``offset``: cascade_light_space),
    ``cascade_params`` rows and the factor ``stored_scale`` (layer_depth_scale's y) that takes a depth d into stored
    values (d + 1) * stored_scale.

    With q the receiver in light space and n its face's light-space normal, the lookup (shadow.wgsl,
    project_to_cascade) forms st = (dot(st_x.xy, q.xy) + st_x.z, dot(st_y.xy, q.xy) + st_y.z), the texel coordinates
    minus 1/2 (st = uv * resolution - 1/2); the receiver's stored depth stored.x q.z + stored.y + stored.z / max(n.z,
    MIN_OFFSET_N_DOT_L), which is the receiver offset (normal_offset texels of the layer's texel_world_size along the
    light); and the receiver plane's step in stored depth per texel along u and v, (dot(plane.xy, g), dot(plane.zw,
    g)) for g = n.xy / n.z, clamped to +-(st_x.w, st_y.w) (MAX_RECEIVER_SLOPE light-depth metres per lateral metre).
    stored.w is depth 1 (the top of the layer's box) in stored values. ``receiver_plane`` False: no plane (steps 0).
    """
    xy = np.asarray(xy, np.float64).reshape(-1, 4)
    o = np.asarray(offset, np.float64).reshape(-1, 4)
    params = np.asarray(params, np.float64).reshape(-1, 4)
    s = np.asarray(stored_scale, np.float64).reshape(-1)
    res = float(resolution)
    half = 0.5 * res
    a, b, c, d = xy.T
    z_scale = s * o[:, 2]  # stored value per metre of light-space z
    limit_u = MAX_RECEIVER_SLOPE * params[:, CASCADE_PARAM_SLOPE_SCALE] * s / res
    limit_v = limit_u / params[:, CASCADE_PARAM_UV_SCALE_Y]
    st_x = np.stack([half * a, half * b, half * o[:, 0] + half - 0.5, limit_u], axis=1)
    st_y = np.stack([-half * c, -half * d, half - half * o[:, 1] - 0.5, limit_v], axis=1)
    stored = np.stack([z_scale, s * (o[:, 3] + 1.0),
                       z_scale * params[:, CASCADE_PARAM_TEXEL_WORLD_SIZE] * normal_offset, 2.0 * s], axis=1)
    # u = x/2 + 1/2 and v = 1/2 - y/2 of NDC x = dot((a, b), q.xy) + ..., y = dot((c, d), q.xy) + ...: along the plane
    # q.z changes by -g . dq.xy, and (the rows being orthogonal) dq.xy = (a, b) dx / |(a, b)|^2
    # + (c, d) dy / |(c, d)|^2.
    u_row = -2.0 * z_scale / (res * (a * a + b * b))
    v_row = 2.0 * z_scale / (res * (c * c + d * d))
    plane = np.stack([u_row * a, u_row * b, v_row * c, v_row * d], axis=1)
    if not receiver_plane:
        plane[:] = 0.0
    return st_x, st_y, stored, plane


def pack_shadow_data(out: np.ndarray, shadow, origin: np.ndarray, layer_depth_scales=()) -> None:
    """Fill one SHADOW_UNIFORMS record from a ``ShadowFrame`` (or None: no shadows). Layer matrices map
    positions relative to ``origin``, like the frame's. ``layer_depth_scales``: per layer, the factor its stored
'''),
    ('wgpu_csm/layouts.py',
     """\
    sd["layer_depth_scale"][:len(scales), 1] = 1.0 / scales  # powers of two: exact (shadow.wgsl, stored_depth)
    sd["flags"] = (SHADOW_FLAG_BLOCKER_EARLY_OUT if config.pcss_blocker_early_out else 0) | (
        0 if config.receiver_plane_bias else SHADOW_FLAG_RECEIVER_PLANE_OFF)
""",
     """\
    sd["layer_depth_scale"][:len(scales), 1] = 1.0 / scales  # powers of two: exact (shadow.wgsl, stored_depth)
    sd["flags"] = (SHADOW_FLAG_BLOCKER_EARLY_OUT if config.pcss_blocker_early_out else 0) | (
        0 if config.receiver_plane_bias else SHADOW_FLAG_RECEIVER_PLANE_OFF)
    layers = shadow.layers
    lookup = cascade_lookup(sd["cascade_xy"][:layers], sd["cascade_offset"][:layers], sd["cascade_params"][:layers],
                            sd["layer_depth_scale"][:layers, 1], config.resolution, config.normal_offset,
                            config.receiver_plane_bias)
    for name, rows in zip(("lookup_st_x", "lookup_st_y", "lookup_stored", "lookup_plane"), lookup, strict=True):
        sd[name][:layers] = rows
"""),
    ('wgsl/shadow.wgsl',
     """\
const POISSON_FILTER_BASE: u32 = 32u;

struct ShadowProj {
    uv: vec2f,          // shadow-map UV, v down (row 0 = NDC y +1)
    depth: f32,         // receiver's reverse-Z light depth (1 nearest the light)
    dz_duv: vec2f,      // receiver-plane depth gradient per unit UV
""",
     """\
const POISSON_FILTER_BASE: u32 = 32u;

struct ShadowProj {
    st: vec2f,          // texel coordinates - 1/2 (uv * resolution - 1/2)
    steps: vec2f,       // the receiver plane's stored depth per texel along u and v (stored_dz_duv * texel_size)
    uv: vec2f,          // shadow-map UV, v down (row 0 = NDC y +1)
    depth: f32,         // receiver's reverse-Z light depth (1 nearest the light)
    dz_duv: vec2f,      // receiver-plane depth gradient per unit UV
"""),
    ('wgsl/shadow.wgsl',
     """\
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
""",
     """\
// lifting a point by d along its normal gains d / (N.L) of light depth, which is what keeps grazing receivers
// free of acne; the lateral part of a normal offset would only move the shadow edge, by d / (N.L) on the
// receiver (centimetres on a grazing wall). So we keep the depth part alone. This is the lift toward the light
// (+z of light space) per metre of normal_offset * a cascade's texel size, for a receiver of light-space normal n_ls:
// ShadowData.lookup_stored[layer].z holds the rest (layouts.cascade_lookup).
fn receiver_lift(n_ls: vec3f) -> f32 {
    return 1.0 / max(n_ls.z, MIN_OFFSET_N_DOT_L);
}

// The receiver in cascade c of a slot, from its light-space position q and normal n_ls (light_rotation[slot]
// applied to the world ones) and its receiver_lift. Every cascade of a slot shares the light's rotation, so a
// cascade is a few numbers over light space; the vertex stage rotates slot 0's positions once, and a pixel reads its
// own cascade's numbers in the form the filters use (ShadowData.lookup_*, layouts.cascade_lookup: texel coordinates,
// stored depths, the receiver plane's steps per texel), worked out once per frame rather than at every pixel.
fn project_to_cascade(slot: u32, c: u32, q: vec3f, n_ls: vec3f, lift: f32) -> ShadowProj {
    let layer = cascade_layer(slot, c);
    let sx = shadow.lookup_st_x[layer];
    let sy = shadow.lookup_st_y[layer];
    let sz = shadow.lookup_stored[layer];
    let plane = shadow.lookup_plane[layer];
    var out: ShadowProj;
    out.st = vec2f(dot(sx.xy, q.xy) + sx.z, dot(sy.xy, q.xy) + sy.z);
    out.stored_depth = sz.x * q.z + sz.y + sz.z * lift;
    out.layer = layer;
    // Inside the map (uv in [0, 1]) and not above the box's top (depth <= 1).
    let last = f32(shadow.resolution) - 0.5;
    out.inside = all(out.st >= vec2f(-0.5)) && all(out.st <= vec2f(last)) && out.stored_depth <= sz.w;
    // Receiver plane: along the face, light-space z changes by -(n.x dx + n.y dy) / n.z. A receiver along the light's
    // rays (n_ls.z ~ 0) keeps a tiny n_ls.z of its sign, tested on the unit normal so that the test does not depend on
    // the scene's size.
    let n_z = select(n_ls.z, select(-1e-7, 1e-7, n_ls.z >= 0.0), abs(n_ls.z) < 1e-7);
    let g = n_ls.xy / n_z;
    let limit = vec2f(sx.w, sy.w);
    out.steps = clamp(vec2f(dot(plane.xy, g), dot(plane.zw, g)), -limit, limit);
    // The same receiver in UV and depth, for PCSS's penumbra estimate (compiled out of the other filters).
    out.stored_scale = shadow.layer_depth_scale[layer].y;  // one lane: each costs (cascade_layer)
    out.uv = (out.st + 0.5) * shadow.texel_size;
    out.depth = out.stored_depth / out.stored_scale - 1.0;
    out.stored_dz_duv = out.steps * f32(shadow.resolution);
    out.dz_duv = out.stored_dz_duv / out.stored_scale;
    return out;
}

// Stored shadow-map values and reverse-Z light depth. The maps of epoch e hold 2^(e - EPOCHS) * (1 + d)
// (shadow_epochs.py), and ShadowData.layer_depth_scale[layer] is x = 2^(EPOCHS - e), y = its inverse: a texel's
// depth is max(stored * x - 1, 0) (what a texel holds from an earlier epoch, or a clear, comes out below 0 and reads
"""),
    ('wgsl/shadow.wgsl',
     """
fn tap_frame(p: ShadowProj) -> TapFrame {
    var f: TapFrame;
    f.st = p.uv * f32(shadow.resolution) - 0.5;
    f.g = p.stored_dz_duv * shadow.texel_size;
    f.k = p.stored_depth - dot(f.g, f.st);
    f.steps = vec4f(f.g.y, f.g.x + f.g.y, f.g.x, 0.0);
    return f;
""",
     """
fn tap_frame(p: ShadowProj) -> TapFrame {
    var f: TapFrame;
    f.st = p.st;
    f.g = p.steps;
    f.k = p.stored_depth - dot(f.g, f.st);
    f.steps = vec4f(f.g.y, f.g.x + f.g.y, f.g.x, 0.0);
    return f;
"""),
    ('wgsl/shadow.wgsl',
     """
fn sample_shadow_hard(p: ShadowProj) -> f32 {
    // The nearest texel, compared with the receiver plane at that texel's centre.
    let res = f32(shadow.resolution);
    let texel = floor(p.uv * res);
    let centre = (texel + 0.5) * shadow.texel_size;
    let stored = textureGather(shadow_map, shadow_gather, (texel + 1.0) * shadow.texel_size, p.layer).w;
    return select(0.0, 1.0, p.stored_depth + dot(p.stored_dz_duv, centre - p.uv) >= stored);
}

// (2r+1)^2 grid of bilinear 2x2 comparison taps with box weights, receiver plane per texel.
""",
     """
fn sample_shadow_hard(p: ShadowProj) -> f32 {
    // The nearest texel, compared with the receiver plane at that texel's centre.
    let texel = floor(p.st + 0.5);
    let stored = textureGather(shadow_map, shadow_gather, (texel + 1.0) * shadow.texel_size, p.layer).w;
    return select(0.0, 1.0, p.stored_depth + dot(p.steps, texel - p.st) >= stored);
}

// (2r+1)^2 grid of bilinear 2x2 comparison taps with box weights, receiver plane per texel.
"""),
    ('wgsl/shadow.wgsl',
     """\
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

""",
     """\
}

fn pcf_footprint(p: ShadowProj) -> PcfFootprint {
    var fp: PcfFootprint;
    fp.base = floor(p.st);
    fp.f = p.st - fp.base;
    fp.r00 = p.stored_depth + dot(p.steps, fp.base - p.st);
    fp.du = p.steps.x;
    fp.dv = p.steps.y;
    return fp;
}

"""),
    ('wgsl/shadow.wgsl',
     """\
fn blend_cascade_shadow(slot: u32, light_pos: vec3f, n_ls: vec3f, view_depth: f32, rot: vec2f, dither: f32,
                        pixel: vec2f) -> f32 {
    let fade = shadow_distance_fade(view_depth);
    let sel = select_cascade(view_depth);
    // Every fit covers the blend band before a slice with the next cascade (compute_shadow_cascades, the depth
    // fit), so a pixel of the band takes the next map without testing it (select_cascade never blends the last).
    let c = select(sel.index, sel.index + 1u, sel.blend > dither);
    if (SHADOW_FILTER == SHADOW_MODE_PCSS) {
        // No return before PCSS's quad-shared blocker search (derivatives: uniform control flow).
""",
     """\
fn blend_cascade_shadow(slot: u32, light_pos: vec3f, n_ls: vec3f, view_depth: f32, rot: vec2f, dither: f32,
                        pixel: vec2f) -> f32 {
    let fade = shadow_distance_fade(view_depth);
    // Every fit covers the blend band before a slice with the next cascade (compute_shadow_cascades, the depth
    // fit), so a pixel of the band takes the next map without testing it (select_cascade never blends the last).
    let sel = select_cascade(view_depth);
    let c = select(sel.index, sel.index + 1u, sel.blend > dither);
    if (SHADOW_FILTER == SHADOW_MODE_PCSS) {
        // No return before PCSS's quad-shared blocker search (derivatives: uniform control flow).
"""),
    ('wgsl/structs.wgsl',
     """\
    // the shadow pass draws again only the layers whose matrix or casters changed. (A uniform array's stride is 16
    // bytes; a pixel reads the lanes it uses.)
    layer_depth_scale: array<vec4f, 16>,    // 2048
}

struct Instance {
""",
     """\
    // the shadow pass draws again only the layers whose matrix or casters changed. (A uniform array's stride is 16
    // bytes; a pixel reads the lanes it uses.)
    layer_depth_scale: array<vec4f, 16>,    // 2048
    // What the lookup reads per pixel, from the numbers above (layouts.cascade_lookup), [layer]:
    lookup_st_x: array<vec4f, 16>,          // 2304  st.x = dot(.xy, q.xy) + .z; .w the u step's limit
    lookup_st_y: array<vec4f, 16>,          // 2560  texel y, the same; .w the limit of the v step
    lookup_stored: array<vec4f, 16>,        // 2816  .x q.z + .y + .z / max(n.z, MIN); .w depth 1
    lookup_plane: array<vec4f, 16>,         // 3072  steps (dot(.xy, g), dot(.zw, g)), g = n.xy / n.z
}

struct Instance {
"""),
]

VARIANTS = {"current": [], "lookup constants": PATCHES}
