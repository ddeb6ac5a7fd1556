// Shadow caster pass (spec "Shadow Map Rendering"): depth only into one layer of the reverse-Z
// depth32float array, or the camera's depth for the depth prepass. vs_main serves the opaque pipeline (no
// fragment stage) and the masked one;
// fs_masked discards where texture alpha x factor alpha is below the material's cutoff.
//!include structs.wgsl

// The depth prepass draws the camera's depth with the same pipelines: CasterView picks the matrix.
@group(0) @binding(0) var<uniform> caster: CasterView;     // dynamic offset: one per caster view
@group(0) @binding(1) var<storage, read> instances: array<Instance>;
@group(0) @binding(2) var<storage, read> draw_ids: array<u32>;
@group(0) @binding(4) var<uniform> frame: FrameUniforms;
@group(0) @binding(5) var<uniform> shadow: ShadowData;

@group(1) @binding(0) var base_color_tex: texture_2d<f32>;
@group(1) @binding(1) var base_color_sampler: sampler;
@group(1) @binding(2) var<uniform> material: Material;  // the draw's material (one per draw group)

struct VsOut {
    @builtin(position) @invariant clip: vec4f,  // invariant: the forward pass tests equal against it
    @location(0) uv: vec2f,
}

@vertex
fn vs_main(@location(0) position: vec3f, @location(2) uv: vec2f, @builtin(instance_index) draw: u32) -> VsOut {
    let inst = instances[draw_ids[draw]];
    var out: VsOut;
    var view_proj = frame.view_proj;
    if (caster.layer != CAMERA_VIEW) {
        view_proj = shadow.view_proj[caster.layer];
    }
    out.clip = view_proj * (inst.model * vec4f(position, 1.0));
    out.uv = uv;
    return out;
}

@fragment
fn fs_masked(in: VsOut) {
    let alpha = textureSample(base_color_tex, base_color_sampler, in.uv).a * material.base_color.a;
    if (alpha < material.alpha_cutoff) {
        discard;
    }
}
