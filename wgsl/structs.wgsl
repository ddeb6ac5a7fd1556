// GPU structs shared by every pass. Their byte layouts are mirrored by numpy dtypes in
// wgpu_csm/layouts.py (checked by tests/test_layouts.py). Matrices are column-major.
//
// Positions on the GPU are relative to the render origin (a point near the camera, see docs/design.md): every
// matrix here maps origin-relative positions, so large world coordinates keep float32 precision near the camera.

struct FrameUniforms {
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
    debug_mode: u32,               // 328  DEBUG_* in forward.wgsl
    shadow_light_count: u32,       // 332  shadow-casting lights with a shadow slot (<= 4)
    near: f32,                     // 336
    far: f32,                      // 340
    flags: u32,                    // 344  bit 0: contact shadows on (FRAME_FLAG_CONTACT)
    _pad0: u32,                    // 348
}

const FRAME_FLAG_CONTACT: u32 = 1u;

// GPUDirectionalLight, std430, 32 bytes (spec "GPU Light Representation").
struct DirectionalLight {
    direction_and_intensity: vec4f,  //  0  xyz toward the scene, w intensity
    color_and_shadow: vec4f,         // 16  xyz linear colour, w 1.0 = casts shadows
}

// Cascade data for up to 4 shadow-casting lights ("slots") x 4 cascades. view_proj is indexed by shadow-map
// layer, slot * cascade_count + cascade (cascade_layer() in shadow.wgsl), and so are cascade_params, cascade_xy
// and cascade_offset.
struct ShadowData {
    view_proj: array<mat4x4f, 16>,          //    0  [layer], texel-snapped, reverse-Z
    cascade_params: array<vec4f, 16>,       // 1024  [layer] x texel world size, y PCSS scale, z uv aspect, w slope
                                            //       scale (layouts.CASCADE_PARAM_*, shadow.wgsl)
    // The light-space form of view_proj (layouts.cascade_light_space), which the forward pass projects with:
    // q = light_rotation[slot] * p, then ndc.xy = (dot(cascade_xy[layer].xy, q.xy), dot(cascade_xy[layer].zw, q.xy))
    // + cascade_offset[layer].xy and ndc.z = cascade_offset[layer].z * q.z + cascade_offset[layer].w.
    cascade_xy: array<vec4f, 16>,           // 1280  [layer] the 2 x 2 block of the x and y rows over q.xy
    cascade_offset: array<vec4f, 16>,       // 1536  [layer] x, y translation; z depth scale, w depth offset
    light_rotation: array<mat3x3f, 4>,      // 1792  [slot] rows: the light's right, up, toward the light
    splits: vec4f,                          // 1984  far boundary of each cascade (planar view depth)
    cascade_count: u32,                     // 2000
    pcf_radius: u32,                        // 2004
    resolution: u32,                        // 2008
    texel_size: f32,                        // 2012  1 / resolution
    normal_offset: f32,                     // 2016  in texels
    blend_width: f32,                       // 2020
    fade_width: f32,                        // 2024
    max_distance: f32,                      // 2028
    blocker_samples: u32,                   // 2032
    pcf_samples: u32,                       // 2036
    flags: u32,                             // 2040  SHADOW_FLAG_* in shadow.wgsl
    // [layer].x: the depth epoch the layer was drawn in, as d = stored * scale - 1 (shadow_epochs.py); .y its
    // inverse 1 / scale, which takes a receiver's depth into stored values (shadow.wgsl, stored_depth). Per layer:
    // the shadow pass draws again only the layers whose matrix or casters changed. (A uniform array's stride is 16
    // bytes; a pixel reads the lanes it uses.)
    layer_depth_scale: array<vec4f, 16>,    // 2048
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

// Which matrix a caster draw projects with (shadow_depth.wgsl): a shadow-map layer or the camera.
struct CasterView {
    layer: u32,                // 0  layer of ShadowData.view_proj, or CAMERA_VIEW
}

const CAMERA_VIEW: u32 = 0xFFFFFFFFu;

// Screen-space contact shadows (contact_shadows.wgsl).
struct ContactParams {
    light_dir: vec4f,          //  0  xyz: direction of travel of the primary shadow-casting light
    steps: u32,                // 16
    max_distance: f32,         // 20  metres
    thickness: f32,            // 24  metres of linear depth
    frame_index: u32,          // 28
}

// Accumulation of sub-frames (accumulate.wgsl).
struct AccumParams {
    size: vec2u,               //  0  image width, height
    weight: f32,               //  8  1 / N
    first: u32,                // 12  1: overwrite the sums instead of adding
    background: vec4f,         // 16  linear RGBA where nothing was drawn
    exposure: f32,             // 32
    tonemap: u32,              // 36  TONEMAP_* (tonemap.wgsl)
    dither: u32,               // 40  1: dither the 8-bit colour
    frame_index: u32,          // 44  seeds the dither
}

// Image quality (imaging.py, passes/environment_pass.py): group 2 of the forward pass and the background.
struct ImagingParams {
    jitter: vec4f,             //  0  xy: clip-space offset of the colour pass (accumulation's sub-pixel jitter)
    env_intensity: vec4f,      // 16  rgb: environment multiplier, w: lod of the prefiltered cube at roughness 1
    sun_dir: vec4f,            // 32  xyz: toward the sky's sun (its background disc), w: cos of the disc's radius
    sun_radiance: vec4f,       // 48  rgb: radiance of that disc (0: none)
    rotation: vec2f,           // 64  cos, sin of the environment's turn about +Y
    mode: u32,                 // 72  0: hemisphere ambient, 1: environment (ENV_MODE_*)
    background: u32,           // 76  1: the background shows the environment
    tonemap: u32,              // 80  TONEMAP_* (tonemap.wgsl)
    dither: u32,               // 84  1: dither before 8-bit quantisation
    background_scale: f32,     // 88  the background map's multiplier over env_intensity
    _pad0: u32,                // 92
}

// One dispatch of the environment's precompute (environment_precompute.wgsl), at a 256-byte offset each.
struct EnvPrecomputeParams {
    size: u32,                 //  0  texels per side of the written mip (or of the read cube, for SH)
    samples: u32,              //  4  GGX samples per texel (prefilter, DFG)
    roughness: f32,            //  8  perceptual roughness of the written mip
    src_size: f32,             // 12  texels per side of the radiance cube's mip 0
    src_lods: f32,             // 16  mips of the radiance cube - 1
    _pad0: u32,                // 20
    _pad1: u32,                // 24
    _pad2: u32,                // 28
}

const ALPHA_MASK: u32 = 1u;
const ALPHA_BLEND: u32 = 2u;
