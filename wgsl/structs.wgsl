// GPU structs shared by every pass. Their byte layouts are mirrored by numpy dtypes in
// wgpu_csm/layouts.py (checked by tests/test_layouts.py). Matrices are column-major.

struct Frame {
    view: mat4x4f,                 //   0
    proj: mat4x4f,                 //  64  reverse-Z, finite far
    view_proj: mat4x4f,            // 128
    inv_view_proj: mat4x4f,        // 192
    camera_pos_exposure: vec4f,    // 256  xyz = position, w = exposure (linear multiplier)
    ambient_sky: vec4f,            // 272  rgb = sky ambient radiance
    ambient_ground: vec4f,         // 288  rgb = ground ambient radiance
    screen: vec4f,                 // 304  width, height, 1/width, 1/height
    light_count: u32,              // 320
    frame_index: u32,              // 324
    debug_mode: u32,               // 328  0 none, 1 cascades, 3 visibility, 4 normals
    shadow_light_count: u32,       // 332  shadow-casting lights with a shadow slot (<= 4)
    near: f32,                     // 336
    far: f32,                      // 340
    debug_layer: u32,              // 344  (reserved)
    flags: u32,                    // 348  bit 0: contact shadows on (FRAME_FLAG_CONTACT)
}

const FRAME_FLAG_CONTACT: u32 = 1u;

// GPUDirectionalLight, std430, 32 bytes (spec "GPU Light Representation").
struct DirectionalLight {
    direction_and_intensity: vec4f,  //  0  xyz toward the scene, w intensity
    color_and_shadow: vec4f,         // 16  xyz linear colour, w 1.0 = casts shadows
}

// Cascade data for up to 4 shadow-casting lights ("slots") x 4 cascades. Per-slot vec4 lanes = cascades.
struct ShadowData {
    view_proj: array<mat4x4f, 16>,          //    0  [slot * 4 + cascade], texel-snapped, reverse-Z
    texel_world_size: array<vec4f, 4>,      // 1024  metres per shadow texel
    light_size_uv: array<vec4f, 4>,         // 1088  PCSS: 2 tan(theta/2) / width_x
    pcss_scale: array<vec4f, 4>,            // 1152  PCSS: depth_range * 2 tan(theta/2) / width_x
    uv_scale_y: array<vec4f, 4>,            // 1216  width_x / width_y
    slope_scale: array<vec4f, 4>,           // 1280  width_x / depth_range (metres of u per metre of depth)
    light_dir: array<vec4f, 4>,             // 1344  xyz = direction of travel of the slot's light
    splits: vec4f,                          // 1408  far boundary of each cascade (planar view depth)
    cascade_count: u32,                     // 1424
    mode: u32,                              // 1428  0 hard, 1 pcf, 2 pcss
    pcf_radius: u32,                        // 1432
    resolution: u32,                        // 1436
    texel_size: f32,                        // 1440  1 / resolution
    normal_offset: f32,                     // 1444  in texels
    blend_width: f32,                       // 1448
    fade_width: f32,                        // 1452
    max_distance: f32,                      // 1456
    blocker_samples: u32,                   // 1460
    pcf_samples: u32,                       // 1464
    flags: u32,                             // 1468
}

struct Instance {
    model: mat4x4f,            //   0
    normal_matrix: mat3x3f,    //  64
    material: u32,             // 112
}

struct Material {
    base_color: vec4f,         //  0  linear RGBA factor
    emissive: vec3f,           // 16
    alpha_cutoff: f32,         // 28
    metallic: f32,             // 32
    roughness: f32,            // 36
    alpha_mode: u32,           // 40  0 opaque, 1 mask, 2 blend
    double_sided: u32,         // 44
}

struct CascadeSlot {
    view_proj: mat4x4f,
}

const ALPHA_MASK: u32 = 1u;
const ALPHA_BLEND: u32 = 2u;
