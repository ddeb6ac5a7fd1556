// Forward pass: Cook-Torrance direct light from every light in the storage buffer, cascaded shadows per
// shadow-casting light (blend_cascade_shadow), hemisphere ambient or the environment (environment.wgsl),
// exposure + tone map (+ dither) into an sRGB target.
//!include forward_bindings.wgsl
//!include brdf.wgsl
//!include shadow.wgsl
//!include environment.wgsl

struct VsIn {
    @location(0) position: vec3f,
    @location(1) normal: vec3f,
    @location(2) uv: vec2f,
}

struct VsOut {
    @builtin(position) @invariant clip: vec4f,  // invariant: bit-equal to the depth prepass's (early z)
    @location(0) world_pos: vec3f,
    @location(1) normal: vec3f,
    @location(2) uv: vec2f,
    @location(3) @interpolate(flat) material: u32,
    @location(4) view_depth: f32,
    @location(5) @interpolate(flat) instance: u32,
    @location(6) light_pos: vec3f,  // shadow slot 0's light space (light_rotation[0] * world_pos)
}

@vertex
fn vs_main(v: VsIn, @builtin(instance_index) draw: u32) -> VsOut {
    let inst = instances[draw_ids[draw]];
    let world = inst.model * vec4f(v.position, 1.0);
    var out: VsOut;
    out.clip = jitter_clip(frame.view_proj * world);
    out.world_pos = world.xyz;
    out.normal = inst.normal_matrix * v.normal;
    out.uv = v.uv;
    out.material = inst.material;
    out.view_depth = -(frame.view * world).z;
    out.instance = draw_ids[draw];
    out.light_pos = shadow.light_rotation[0] * world.xyz;  // zeros without shadows: unused then
    return out;
}

// Everything the fragment stage can output. The entry point `fs_main` and its output struct are generated per
// set of render targets by passes/forward_pass.py (WGSL outputs need one attachment each).
struct Shaded {
    color: vec4f,          // tone-mapped, written to an sRGB target
    normal: vec4f,         // xyz world shading normal (w 0)
    depth: f32,            // linear (planar) view depth
    visibility: vec4f,     // one lane per shadow slot: 1 lit, 0 shadowed
    cascade: i32,          // cascade of shadow slot 0, -1 beyond max_distance
    hdr: vec4f,            // linear radiance times the exposure (outputs.py divides it back), before the tone map
    ids: vec2u,            // instance + 1, material + 1 (0 = background)
    albedo: vec4f,         // linear base colour after textures
    texel_density: f32,    // shadow-map texels per pixel of slot 0's cascade (texel_density_at), 0 where none
}

// The debug view (layouts.DEBUG_MODE_CODES; FrameUniforms.debug_mode mirrors it) and whether contact shadows are
// on (FrameUniforms.flags & FRAME_FLAG_CONTACT) are pipeline constants: lavapipe runs both sides of every branch,
// so the debug colours, the texel density and the contact mask's fetch would otherwise cost every frame.
override DEBUG_MODE: u32 = 0u;
// Whether the pipeline draws alpha-masked materials: only those pipelines contain the `discard`, since a shader
// that may discard keeps lavapipe from testing depth before shading (hidden fragments would run the shading).
override ALPHA_TESTED: bool = true;
override CONTACT: bool = false;
// More than one shadow-casting light (forward_pass.filter_constants): the shadows loop over the slots, rotating
// each pixel into each light's space; off, slot 0 alone, rotated per vertex.
override SHADOW_SLOT_LOOP: bool = false;
// A face within this N.L of the light's rays (0.006 degrees) is edge-on to the light: its visibility output is 0,
// as for a face turned away. Exactly parallel faces (a wall under a sun straight overhead) have N.L = 0, but the
// derivative normal's float32 noise puts them a little to either side (measured up to 2e-5 on a box 100 m from the
// camera; it grows with the distance over the pixel's footprint) and the map's silhouette texel decided the rest:
// such walls were a speckle of 0, 1 and between that changed with the scene's scale. Their direct light is N.L
// times the radiance, 1e-4 at most. (1e-3 also turned a few terminator pixels of the scanned duck in
// shadow_accuracy.py dark: IoU 0.9967 -> 0.9956 there; 1e-4 keeps 5x the noise measured.)
const EDGE_ON_N_DOT_L: f32 = 1e-4;
const DEBUG_CASCADES: u32 = 1u;
const DEBUG_VISIBILITY: u32 = 2u;
const DEBUG_NORMALS: u32 = 3u;
const DEBUG_TEXEL_DENSITY: u32 = 4u;

// The false colours of shadow_fit.density_colors: red at 1/4 texel per pixel and below (under-sampled), yellow,
// green at 1, cyan, blue at 4 and above, on a log scale; dark grey where no cascade serves the pixel. Returned
// linear (the colour target encodes sRGB), so the picture matches density_image's.
fn texel_density_debug_color(density: f32) -> vec3f {
    if (!(density > 0.0)) {
        return vec3f(0.2 * 0.2);
    }
    let t = clamp((log2(density) + 2.0) / 4.0, 0.0, 1.0) * 4.0;
    var c = vec3f(1.0, t, 0.0);                                  // red -> yellow
    if (t > 1.0) { c = vec3f(2.0 - t, 1.0, 0.0); }               // yellow -> green
    if (t > 2.0) { c = vec3f(0.0, 1.0, t - 2.0); }               // green -> cyan
    if (t > 3.0) { c = vec3f(0.0, 4.0 - t, 1.0); }               // cyan -> blue
    return pow(c, vec3f(2.2));
}

fn cascade_debug_color(c: i32) -> vec3f {
    switch c {
        case 0: { return vec3f(1.0, 0.2, 0.2); }
        case 1: { return vec3f(0.2, 1.0, 0.2); }
        case 2: { return vec3f(0.2, 0.2, 1.0); }
        case 3: { return vec3f(1.0, 1.0, 0.2); }
        default: { return vec3f(0.5); }
    }
}

// Shadow-map texels per pixel (the 'texel_density' output): the pixel's world footprint (dpx, dpy) mapped into
// cascade c of shadow slot 0 in texels; the square root of its area. Below 1 a shadow texel covers several pixels.
fn texel_density_at(c: u32, dpx: vec3f, dpy: vec3f) -> f32 {
    let m = shadow.view_proj[cascade_layer(0u, c)];
    let half_res = 0.5 * f32(shadow.resolution);
    let r0 = vec3f(m[0][0], m[1][0], m[2][0]);
    let r1 = vec3f(m[0][1], m[1][1], m[2][1]);
    let ax = vec2f(dot(r0, dpx), dot(r1, dpx)) * half_res;
    let ay = vec2f(dot(r0, dpy), dot(r1, dpy)) * half_res;
    return sqrt(abs(ax.x * ay.y - ax.y * ay.x));
}

fn max_abs(v: vec3f) -> f32 {
    return max(max(abs(v.x), abs(v.y)), abs(v.z));
}

// The unit normal of the face whose light-space position derivatives are dlx, dly, turned toward the camera
// (toward_camera = +-1); +z (facing the light) where they span no area. The cross product is scaled by its
// largest component before normalising: its squared length underflows float32 in a nanometre scene.
fn light_space_normal(dlx: vec3f, dly: vec3f, toward_camera: f32) -> vec3f {
    let c = cross(dly, dlx);
    let m = max_abs(c);
    return select(vec3f(0.0, 0.0, 1.0), normalize(c / m) * toward_camera, m > 0.0);
}

fn shade(in: VsOut) -> Shaded {
    // Everything that needs implicit LOD comes first; every derivative (here, the light-space normal's below and
    // PCSS's quad_sum in shadow.wgsl) is taken in uniform control flow, before the alpha mask's discard.
    let tex = textureSample(base_color_tex, base_color_sampler, in.uv);
    let dpx = dpdx(in.world_pos);
    let dpy = dpdy(in.world_pos);

    let mat = material;  // uniform for the draw: one material per draw group
    let base = tex * mat.base_color;
    // Alpha-masked pixels are discarded at the end (cut_out): naga writes `discard` as SPIR-V's OpKill, after which
    // a GPU leaves its quad's derivatives undefined, and PCSS shares its blocker search over each 2 x 2 quad
    // through derivatives (quad_sum in shadow.wgsl).
    let cut_out = ALPHA_TESTED && mat.alpha_mode == ALPHA_MASK && base.a < mat.alpha_cutoff;

    let to_camera = frame.camera_pos_exposure.xyz - in.world_pos;
    let v = normalize(to_camera);
    // Geometric normal of the visible face, oriented toward the camera.
    let face_cross = cross(dpy, dpx);
    let gn_len = length(face_cross);
    var gn = select(normalize(in.normal), face_cross / max(gn_len, 1e-30), gn_len > 1e-12);
    gn = select(gn, -gn, dot(gn, to_camera) < 0.0);
    var n = normalize(in.normal);
    n = select(n, -n, dot(n, gn) < 0.0);  // back faces of double-sided surfaces, flipped normals

    // Shadows for every shadow slot, before the light loop, each in its light's space (blend_cascade_shadow).
    // With one shadow-casting light (SHADOW_SLOT_LOOP off) the receiver's light-space position comes rotated
    // from the vertex stage and its light-space normal from the derivatives of that position, so the pixel reads
    // no rotation (on lavapipe every uniform component a shader reads costs). With more lights a loop rotates each
    // pixel into each light's space (lavapipe runs every branch, even on a uniform, so the two cases are two
    // pipelines rather than one with an `if`). The loop is a do-while: lavapipe runs a loop's body at least once,
    // masked, even when it runs zero times. Frames without shadows use a pipeline with SHADOW_FILTER ==
    // SHADOW_MODE_NONE, which compiles the lookup out altogether.
    var vis = vec4f(1.0);
    let rot = pcss_rotation(in.clip.xy, frame.frame_index);
    let dither = cascade_dither(in.clip.xy);
    // The shadows take the face's geometric normal in light space, turned toward the camera, at every scale (gn,
    // for shading, falls back to the interpolated normal below 1e-12 m^2 of face per pixel).
    let toward_camera = select(1.0, -1.0, dot(face_cross / max_abs(face_cross), to_camera) < 0.0);
    let dlx = dpdx(in.light_pos);  // light_rotation[0] * dpx
    let dly = dpdy(in.light_pos);
    let n_light = light_space_normal(dlx, dly, toward_camera);
    if (SHADOW_FILTER != SHADOW_MODE_NONE && frame.shadow_light_count > 0u) {
        if (SHADOW_SLOT_LOOP) {
            var s = 0u;
            loop {
                // Slot 0 as without the loop, so another light's shadows leave its lookup unchanged bit for bit.
                let r = shadow.light_rotation[s];
                let q = select(r * in.world_pos, in.light_pos, s == 0u);
                let n_s = select(light_space_normal(r * dpx, r * dpy, toward_camera), n_light, s == 0u);
                vis[s] = blend_cascade_shadow(s, q, n_s, in.view_depth, rot, dither, in.clip.xy);
                continuing {
                    s++;
                    break if s >= frame.shadow_light_count;
                }
            }
        } else {
            vis[0] = blend_cascade_shadow(0u, in.light_pos, n_light, in.view_depth, rot, dither, in.clip.xy);
        }
    }

    let roughness = clamp(mat.roughness, MIN_ROUGHNESS, 1.0);
    let metallic = clamp(mat.metallic, 0.0, 1.0);
    let f0 = mix(vec3f(0.04), base.rgb, metallic);
    let diffuse_color = base.rgb * (1.0 - metallic);

    var direct = vec3f(0.0);
    var vis_out = vec4f(1.0);
    var slot = 0u;
    var i = 0u;
    if (frame.light_count > 0u) {
        loop {  // do-while over the lights behind a uniform `if`, as the slot loop above
            let light = lights[i];
            let l = -light.direction_and_intensity.xyz;
            var shadow_factor = 1.0;
            if (light.color_and_shadow.w > 0.5 && slot < frame.shadow_light_count) {
                shadow_factor = vis[slot];
                if (CONTACT && slot == 0u) {
                    shadow_factor *= textureLoad(contact_mask, vec2i(in.clip.xy), 0).r;
                }
                // A face turned away from the light cannot see it, whatever the map says; nor one along its rays.
                vis_out[slot] = select(vis[slot], 0.0, dot(gn, l) <= EDGE_ON_N_DOT_L);
                slot++;
            }
            let radiance = light.color_and_shadow.rgb * light.direction_and_intensity.w * shadow_factor;
            direct += cook_torrance(n, v, l, diffuse_color, f0, roughness) * radiance;
            continuing {
                i++;
                break if i >= frame.light_count;
            }
        }
    }

    let hemi = mix(frame.ambient_ground.rgb, frame.ambient_sky.rgb, n.y * 0.5 + 0.5);
    let ambient = ambient_light(n, v, diffuse_color, f0, roughness, hemi);
    let hdr = direct + ambient + mat.emissive;

    var cascade = -1;
    if (frame.shadow_light_count > 0u && in.view_depth < shadow.max_distance) {
        cascade = i32(select_cascade(in.view_depth).index);
    }

    var density = 0.0;
    if (cascade >= 0) {
        density = texel_density_at(u32(cascade), dpx, dpy);
    }

    var mapped = tone_map(hdr * frame.camera_pos_exposure.w, TONEMAP);
    if (DEBUG_MODE == DEBUG_CASCADES) {
        mapped = mix(mapped, cascade_debug_color(cascade), 0.5);
    } else if (DEBUG_MODE == DEBUG_VISIBILITY) {
        mapped = vec3f(vis_out.x);
    } else if (DEBUG_MODE == DEBUG_NORMALS) {
        mapped = n * 0.5 + 0.5;
    } else if (DEBUG_MODE == DEBUG_TEXEL_DENSITY) {
        mapped = texel_density_debug_color(density);
    }
    if (DITHER) {
        mapped = dither_linear(mapped, in.clip.xy, frame.frame_index);
    }
    let alpha = select(1.0, base.a, mat.alpha_mode == ALPHA_BLEND);

    if (cut_out) {
        discard;
    }
    var out: Shaded;
    out.color = vec4f(mapped, alpha);
    out.normal = vec4f(n, 0.0);
    out.depth = in.view_depth;
    out.visibility = vis_out;
    out.cascade = cascade;
    // Stored times the exposure (the target is half float, max 65504): its range follows what the image shows, and
    // a physical sun (1e5 lux) does not saturate it; outputs.py and accumulate.wgsl divide it back out.
    out.hdr = vec4f(hdr * frame.camera_pos_exposure.w, alpha);
    out.ids = vec2u(in.instance + 1u, in.material + 1u);
    out.albedo = vec4f(base.rgb, alpha);
    out.texel_density = density;
    return out;
}
