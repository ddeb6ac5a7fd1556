// Bind groups of the forward pass (passes/forward_pass.py builds them). Group 0: per frame. Group 1: per material.
//!include structs.wgsl

@group(0) @binding(0) var<uniform> frame: FrameUniforms;
@group(0) @binding(1) var<storage, read> lights: array<DirectionalLight>;
@group(0) @binding(2) var<storage, read> instances: array<Instance>;
@group(0) @binding(3) var<storage, read> draw_ids: array<u32>;
@group(0) @binding(5) var<uniform> shadow: ShadowData;
@group(0) @binding(6) var shadow_map: texture_depth_2d_array;
@group(0) @binding(7) var shadow_gather: sampler;  // nearest, for textureGather of raw depths
@group(0) @binding(8) var<storage, read> poisson: array<vec2f>;  // PCSS disks: 32 blocker + 49 filter points
@group(0) @binding(9) var contact_mask: texture_2d<f32>;           // r32float, 1 = lit (FRAME_FLAG_CONTACT)
@group(0) @binding(10) var shadow_max: texture_2d_array<f32>;       // PCSS: max-depth mips (passes/coarse_max.py)

@group(1) @binding(0) var base_color_tex: texture_2d<f32>;
@group(1) @binding(1) var base_color_sampler: sampler;
@group(1) @binding(2) var<uniform> material: Material;  // the draw's material (gpu/resources.py, one record each)
