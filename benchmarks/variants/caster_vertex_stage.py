"""The caster pass's vertex stage specialised: a pipeline constant picks the camera's matrix (depth prepass) or the
shadow layer's (lavapipe runs both sides of the `if` on the caster view and loads both matrices), and opaque casters
get an entry point with the clip position alone (no uv or material varyings for a pipeline without a fragment
stage). No measurable gain: ``ab_variants.py benchmarks/variants/caster_vertex_stage.py --configs
pcf_redrawn,hard_redrawn,off --rounds 4 --frames 8`` measured 0.98-1.01x (PCF, maps redrawn), 0.96-1.03x (hard),
0.98-1.00x (shadows off, whose depth prepass uses the same pipelines) of the current wall time; at N=1000 (``--n 1000
--rounds 3 --frames 5``) 0.91-1.00x wall, 0.95-1.03x CPU for PCF with the maps redrawn. Not adopted."""

W = "wgsl/shadow_depth.wgsl"
C = "wgpu_csm/passes/casters.py"
VS_OLD = '''@vertex
fn vs_main(@location(0) position: vec3f, @location(2) uv: vec2f, @builtin(instance_index) draw: u32) -> VsOut {
    let inst = instances[draw_ids[draw]];
    var out: VsOut;
    var view_proj = frame.view_proj;
    if (caster.layer != CAMERA_VIEW) {
        view_proj = shadow.view_proj[caster.layer];
    }
    out.clip = view_proj * (inst.model * vec4f(position, 1.0));
    out.uv = uv;
    out.material = inst.material;
    return out;
}'''
VS_NEW = '''override CAMERA_CASTER: bool = false;

fn caster_clip(position: vec3f, inst: Instance) -> vec4f {
    var view_proj: mat4x4f;
    if (CAMERA_CASTER) {
        view_proj = frame.view_proj;
    } else {
        view_proj = shadow.view_proj[caster.layer];
    }
    return view_proj * (inst.model * vec4f(position, 1.0));
}

struct ClipOnly {
    @builtin(position) @invariant clip: vec4f,
}

@vertex
fn vs_opaque(@location(0) position: vec3f, @builtin(instance_index) draw: u32) -> ClipOnly {
    return ClipOnly(caster_clip(position, instances[draw_ids[draw]]));
}

@vertex
fn vs_main(@location(0) position: vec3f, @location(2) uv: vec2f, @builtin(instance_index) draw: u32) -> VsOut {
    let inst = instances[draw_ids[draw]];
    var out: VsOut;
    out.clip = caster_clip(position, inst);
    out.uv = uv;
    out.material = inst.material;
    return out;
}'''
PIPE_OLD = '''vertex={"module": self.module, "entry_point": "vs_main", "buffers": [vertex_layout(False)]},'''
PIPE_NEW = '''vertex={"module": self.module, "entry_point": "vs_main" if masked else "vs_opaque",
                        "buffers": [vertex_layout(False)], "constants": {"CAMERA_CASTER": int(clamp_exp is None)}},'''

VARIANTS = {"current": [], "specialised": [(W, VS_OLD, VS_NEW), (C, PIPE_OLD, PIPE_NEW)]}
