// Screen-space contact shadows for the primary shadow-casting light (spec "Integration with Forward
// Rendering"): from each pixel of the depth prepass, march toward the light over a short world
// distance in clip space; a sample that lands just behind the depth buffer (within the thickness tolerance)
// is an occluder. Writes a mask, 1 = lit, that the forward pass multiplies into light 0's radiance.
//!include structs.wgsl

// The self-shadow bias fades out over this fraction of the ray: it guards the first samples against the
// receiver's own depth, and must be gone before the ray reaches a nearby occluder.
const BIAS_FADE: f32 = 0.1;

@group(0) @binding(0) var<uniform> frame: FrameUniforms;
@group(0) @binding(1) var<uniform> params: ContactParams;
@group(0) @binding(2) var depth_tex: texture_depth_2d;
@group(0) @binding(3) var mask: texture_storage_2d<r32float, write>;

fn ign_temporal(pixel: vec2f, frame_index: u32) -> f32 {
    let p = pixel + f32(frame_index % 64u) * 5.588238;
    return fract(52.9829189 * fract(dot(p, vec2f(0.06711056, 0.00583715))));
}

fn linear_depth(d: f32) -> f32 {
    // Reverse-Z finite far: P[2][3] / (d + P[2][2]) (spec "Reverse-Z Projection"); WGSL matrices are column-major.
    return frame.proj[3][2] / (d + frame.proj[2][2]);
}

fn world_at(pixel: vec2i, size: vec2f) -> vec4f {
    let d = textureLoad(depth_tex, pixel, 0);
    let uv = (vec2f(pixel) + 0.5) / size;
    let ndc = vec4f(uv.x * 2.0 - 1.0, 1.0 - uv.y * 2.0, d, 1.0);
    let w = frame.inv_view_proj * ndc;
    return vec4f(w.xyz / w.w, d);
}

@compute @workgroup_size(8, 8)
fn main(@builtin(global_invocation_id) id: vec3u) {
    let size_u = textureDimensions(depth_tex);
    if (id.x >= size_u.x || id.y >= size_u.y) {
        return;
    }
    let size = vec2f(size_u);
    let pixel = vec2i(id.xy);
    let here = world_at(pixel, size);
    if (here.w <= 0.0) {
        textureStore(mask, pixel, vec4f(1.0));  // sky
        return;
    }
    // Surface normal from the depth buffer: the neighbour on the closer side in x and in y.
    let px = select(pixel + vec2i(1, 0), pixel - vec2i(1, 0), pixel.x + 1 >= i32(size_u.x));
    let py = select(pixel + vec2i(0, 1), pixel - vec2i(0, 1), pixel.y + 1 >= i32(size_u.y));
    let qx = select(pixel - vec2i(1, 0), px, pixel.x == 0);
    let qy = select(pixel - vec2i(0, 1), py, pixel.y == 0);
    let ax = world_at(px, size).xyz - here.xyz;
    let bx = here.xyz - world_at(qx, size).xyz;
    let ay = world_at(py, size).xyz - here.xyz;
    let by = here.xyz - world_at(qy, size).xyz;
    let dx = select(bx, ax, length(ax) < length(bx));
    let dy = select(by, ay, length(ay) < length(by));
    var n = normalize(cross(dy, dx));
    let to_camera = frame.camera_pos_exposure.xyz - here.xyz;
    n = select(n, -n, dot(n, to_camera) < 0.0);
    let l = -normalize(params.light_dir.xyz);
    let n_dot_l = dot(n, l);
    if (n_dot_l <= 0.0) {
        textureStore(mask, pixel, vec4f(1.0));  // facing away: the light term is zero anyway
        return;
    }
    let start_clip = frame.view_proj * vec4f(here.xyz, 1.0);
    var end_world = here.xyz + l * params.max_distance;
    var end_clip = frame.view_proj * vec4f(end_world, 1.0);
    if (end_clip.w <= frame.near) {
        // The ray leaves through the near plane: stop it just before.
        let t = clamp((start_clip.w - frame.near) / max(start_clip.w - end_clip.w, 1e-6) * 0.99, 0.01, 1.0);
        end_world = here.xyz + l * params.max_distance * t;
        end_clip = frame.view_proj * vec4f(end_world, 1.0);
    }
    let start_uv = vec2f(start_clip.x / start_clip.w * 0.5 + 0.5, 0.5 - start_clip.y / start_clip.w * 0.5);
    let end_uv = vec2f(end_clip.x / end_clip.w * 0.5 + 0.5, 0.5 - end_clip.y / end_clip.w * 0.5);
    let length_px = length((end_uv - start_uv) * size);
    let t_bias = clamp(2.0 / max(length_px, 1.0), 0.0, 0.1);  // skip the first ~2 pixels (the surface itself)
    let steps = clamp(params.steps, 2u, max(2u, u32(length_px)));
    let tolerance = max(2.0 * abs(end_clip.w - start_clip.w) / f32(steps), params.thickness);
    // Self-shadow bias: start the ray a tolerance (more at grazing angles) off the surface, fading along it.
    let bias = tolerance / max(n_dot_l, 0.25);
    // The receiver's own depth step across one pixel (its footprint): the depth buffer holds the surface at
    // pixel centres, a ray sample lies anywhere in its pixel, so on a surface seen at a grazing angle the sample
    // can be up to a pixel's step "behind" the stored depth of its own surface. A hit must be behind by more than
    // that step, scaled to the sample's depth (a plane's step per pixel grows as depth squared).
    let view_z = vec3f(frame.view[0][2], frame.view[1][2], frame.view[2][2]);  // the view matrix's z row
    let pixel_step = max(abs(dot(dx, view_z)), abs(dot(dy, view_z)));
    let noise = ign_temporal(vec2f(pixel), params.frame_index);
    var lit = 1.0;
    for (var i = 0u; i < steps; i++) {
        let s = (f32(i) + noise) / f32(steps);
        let t = t_bias + s * s * (1.0 - t_bias);  // denser near the origin
        let clip = mix(start_clip, end_clip, t);
        if (clip.w <= 0.0) {
            break;
        }
        let uv = vec2f(clip.x / clip.w * 0.5 + 0.5, 0.5 - clip.y / clip.w * 0.5);
        if (any(uv < vec2f(0.0)) || any(uv >= vec2f(1.0))) {
            break;
        }
        let scene_depth = linear_depth(textureLoad(depth_tex, vec2i(uv * size), 0));
        let ray_depth = clip.w - bias * (1.0 - smoothstep(0.0, BIAS_FADE, t));
        let delta = ray_depth - scene_depth;
        let footprint = pixel_step * (clip.w * clip.w) / (start_clip.w * start_clip.w);
        if (delta > footprint && delta < tolerance + footprint) {
            let edge = min(min(uv.x, 1.0 - uv.x), min(uv.y, 1.0 - uv.y));
            let edge_fade = smoothstep(0.0, 0.05, edge);
            lit = 1.0 - (1.0 - smoothstep(0.75, 1.0, t)) * edge_fade;
            break;
        }
    }
    textureStore(mask, pixel, vec4f(lit));
}
