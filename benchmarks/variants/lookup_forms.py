"""Two other forms of the PCF lookup's per-cascade numbers (``shader_size.py benchmarks/variants/lookup_forms.py``):

- 'select reads': the layer's vec4s (cascade_xy, cascade_offset, cascade_params, layer_depth_scale) read at the
  four constant layers of slot 0 and chosen with ``select`` instead of read at the pixel's own layer;
- 'cascade varyings': every cascade's texel coordinates and stored depth computed in the vertex stage (three vec4
  varyings, a lane a cascade) and the receiver plane from their screen-space derivatives, which every pixel holds
  for every cascade (so a quad that straddles two cascades still differentiates one cascade's values). A sketch
  for the count: no slope limit, slot 0 only.

Measured counts are in shader_size.py's docstring."""

S = "wgsl/shadow.wgsl"
F = "wgsl/forward.wgsl"

# select reads
OLD = """    let xy = shadow.cascade_xy[layer];
    let o = shadow.cascade_offset[layer];
    let params = shadow.cascade_params[layer];"""
NEW = """    let b = slot * shadow.cascade_count;
    let xy = pick4(shadow.cascade_xy[b], shadow.cascade_xy[b + 1u], shadow.cascade_xy[b + 2u],
                   shadow.cascade_xy[b + 3u], c);
    let o = pick4(shadow.cascade_offset[b], shadow.cascade_offset[b + 1u], shadow.cascade_offset[b + 2u],
                  shadow.cascade_offset[b + 3u], c);
    let params = pick4(shadow.cascade_params[b], shadow.cascade_params[b + 1u], shadow.cascade_params[b + 2u],
                       shadow.cascade_params[b + 3u], c);"""
PICK = """fn pick4(a: vec4f, b: vec4f, c: vec4f, d: vec4f, i: u32) -> vec4f {
    return select(select(a, b, i == 1u), select(c, d, i == 3u), i >= 2u);
}

fn ndc_inside("""
OLDS = "    out.stored_scale = shadow.layer_depth_scale[layer].y;"
NEWS = ("    out.stored_scale = pick4(shadow.layer_depth_scale[b], shadow.layer_depth_scale[b + 1u], "
        "shadow.layer_depth_scale[b + 2u], shadow.layer_depth_scale[b + 3u], c).y;")

# cascade varyings
VS_OLD = """    @location(6) light_pos: vec3f,  // shadow slot 0's light space (light_rotation[0] * world_pos)
}"""
VS_NEW = """    @location(6) light_pos: vec3f,  // shadow slot 0's light space (light_rotation[0] * world_pos)
    @location(7) st_x: vec4f,
    @location(8) st_y: vec4f,
    @location(9) stored: vec4f,
}"""
VS_BODY_OLD = "    out.light_pos = shadow.light_rotation[0] * world.xyz;  // zeros without shadows: unused then\n"
VS_BODY_NEW = VS_BODY_OLD + """    let q = out.light_pos;
    let res = f32(shadow.resolution);
    for (var k = 0u; k < 4u; k++) {
        let xy = shadow.cascade_xy[k];
        let o = shadow.cascade_offset[k];
        out.st_x[k] = (dot(xy.xy, q.xy) + o.x) * 0.5 * res + 0.5 * res - 0.5;
        out.st_y[k] = (0.5 - 0.5 * (dot(xy.zw, q.xy) + o.y)) * res - 0.5;
        out.stored[k] = (o.z * q.z + o.w + 1.0) * shadow.layer_depth_scale[k].y;
    }
"""
CALL_OLD = ("            vis[0] = blend_cascade_shadow(0u, in.light_pos, n_light, in.view_depth, rot, dither, "
            "in.clip.xy);")
CALL_NEW = """            v_st_x = in.st_x; v_st_y = in.st_y; v_stored = in.stored;
            v_dsx_dx = dpdxFine(in.st_x); v_dsx_dy = dpdyFine(in.st_x);
            v_dsy_dx = dpdxFine(in.st_y); v_dsy_dy = dpdyFine(in.st_y);
            v_dz_dx = dpdxFine(in.stored); v_dz_dy = dpdyFine(in.stored);
""" + CALL_OLD
PRIV = """var<private> v_st_x: vec4f;
var<private> v_st_y: vec4f;
var<private> v_stored: vec4f;
var<private> v_dsx_dx: vec4f;
var<private> v_dsx_dy: vec4f;
var<private> v_dsy_dx: vec4f;
var<private> v_dsy_dy: vec4f;
var<private> v_dz_dx: vec4f;
var<private> v_dz_dy: vec4f;

fn project_to_cascade("""
PROJ_START = "fn project_to_cascade(slot: u32, c: u32, q: vec3f, n_ls: vec3f, lift: f32) -> ShadowProj {"
PROJ_NEW = PROJ_START + """
    let layer = cascade_layer(slot, c);
    var out: ShadowProj;
    let st = vec2f(cascade_lane(v_st_x, c), cascade_lane(v_st_y, c));
    let a = cascade_lane(v_dsx_dx, c);
    let b = cascade_lane(v_dsx_dy, c);
    let cc = cascade_lane(v_dsy_dx, c);
    let d = cascade_lane(v_dsy_dy, c);
    let e = cascade_lane(v_dz_dx, c);
    let f = cascade_lane(v_dz_dy, c);
    let det = a * d - b * cc;
    let steps = vec2f(e * d - f * cc, f * a - e * b) / det;
    out.stored_scale = 1.0;
    out.stored_depth = cascade_lane(v_stored, c) + lift * shadow.cascade_params[layer].x;
    out.uv = (st + 0.5) * shadow.texel_size;
    out.stored_dz_duv = steps * f32(shadow.resolution);
    out.layer = layer;
    out.inside = all(st >= vec2f(-0.5)) && all(st <= vec2f(f32(shadow.resolution) - 0.5));
    return out;
}
fn project_to_cascade_old(slot: u32, c: u32, q: vec3f, n_ls: vec3f, lift: f32) -> ShadowProj {"""

VARIANTS = {
    "current": [],
    "select reads": [(S, OLD, NEW), (S, "fn ndc_inside(", PICK), (S, OLDS, NEWS)],
    "cascade varyings": [(F, VS_OLD, VS_NEW), (F, VS_BODY_OLD, VS_BODY_NEW), (F, CALL_OLD, CALL_NEW),
                         (S, "fn project_to_cascade(", PRIV), (S, PROJ_START, PROJ_NEW)],
}
