"""The numpy dtypes that fill GPU buffers match the WGSL structs: sizes and every field offset, computed from the
WGSL source with WGSL's layout rules, then checked on the GPU by a compute shader that reads every field back."""

from __future__ import annotations

import re

import numpy as np
import pytest

from wgpu_csm import layouts
from wgpu_csm.gpu.shaders import shader_dir

SCALARS = {"f32": (4, 4), "u32": (4, 4), "i32": (4, 4)}
VECS = {"vec2f": (8, 8, 2), "vec2u": (8, 8, 2), "vec3f": (12, 16, 3), "vec4f": (16, 16, 4)}
MATS = {"mat3x3f": (48, 16, 3, 3), "mat4x4f": (64, 16, 4, 4)}

DTYPES = {
    "FrameUniforms": layouts.FRAME_UNIFORMS,
    "DirectionalLight": layouts.GPU_DIRECTIONAL_LIGHT,
    "ShadowData": layouts.SHADOW_UNIFORMS,
    "Instance": layouts.INSTANCE,
    "Material": layouts.MATERIAL,
    "CasterView": layouts.CASTER_VIEW,
    "ContactParams": layouts.CONTACT_PARAMS,
    "AccumParams": layouts.ACCUM_PARAMS,
    "ImagingParams": layouts.IMAGING_PARAMS,
    "EnvPrecomputeParams": layouts.ENV_PRECOMPUTE_PARAMS,
}
UNIFORM = {"FrameUniforms", "ShadowData", "CasterView", "ContactParams", "AccumParams", "ImagingParams",
           "EnvPrecomputeParams"}


def parse_structs() -> dict[str, list[tuple[str, str]]]:
    text = (shader_dir() / "structs.wgsl").read_text()
    structs = {}
    for name, body in re.findall(r"struct\s+(\w+)\s*\{(.*?)\}", text, re.S):
        fields = []
        for line in body.splitlines():
            line = line.split("//")[0].strip()
            if line:
                fname, ftype = (part.strip() for part in line.rstrip(",").split(":", 1))
                fields.append((fname, ftype))
        structs[name] = fields
    return structs


def size_align(t: str) -> tuple[int, int]:
    if t in SCALARS:
        return SCALARS[t]
    if t in VECS:
        return VECS[t][:2]
    if t in MATS:
        return MATS[t][:2]
    m = re.fullmatch(r"array<(\w+),\s*(\d+)>", t)
    if m:
        size, align = size_align(m.group(1))
        stride = -(-size // align) * align
        return stride * int(m.group(2)), align
    raise AssertionError(f"unhandled WGSL type {t}")


def wgsl_layout(fields, uniform: bool) -> tuple[dict[str, int], int]:
    offsets, offset, struct_align = {}, 0, 1
    for name, t in fields:
        size, align = size_align(t)
        if uniform and t.startswith("array<"):
            assert size_align(re.match(r"array<(\w+)", t).group(1))[1] >= 16, "uniform array stride must be 16n"
        offset = -(-offset // align) * align
        offsets[name] = offset
        offset += size
        struct_align = max(struct_align, align)
    if uniform:
        struct_align = max(struct_align, 16)
    return offsets, -(-offset // struct_align) * struct_align


@pytest.mark.parametrize("name", sorted(DTYPES))
def test_dtype_matches_wgsl_layout(name):
    fields = parse_structs()[name]
    offsets, size = wgsl_layout(fields, name in UNIFORM)
    dt = DTYPES[name]
    assert dt.itemsize == size, f"{name}: numpy {dt.itemsize} B vs WGSL {size} B"
    assert list(dt.names) == [f for f, _ in fields], f"{name}: field order differs"
    for fname, _ in fields:
        assert dt.fields[fname][1] == offsets[fname], f"{name}.{fname}: numpy {dt.fields[fname][1]} vs {offsets[fname]}"


def test_light_struct_is_32_bytes_as_the_spec_says():
    assert layouts.GPU_DIRECTIONAL_LIGHT.itemsize == 32


def _reads(fields) -> list[str]:
    """WGSL expressions reading every scalar of a struct value ``v``, in memory order."""
    out = []
    for fname, t in fields:
        elems = [f"v.{fname}"]
        inner = t
        m = re.fullmatch(r"array<(\w+),\s*(\d+)>", t)
        if m:
            inner = m.group(1)
            elems = [f"v.{fname}[{i}]" for i in range(int(m.group(2)))]
        for e in elems:
            if inner in SCALARS:
                out.append(e)
            elif inner in VECS:
                out += [f"{e}[{k}]" for k in range(VECS[inner][2])]
            else:
                cols, rows = MATS[inner][2:]
                out += [f"{e}[{c}][{r}]" for c in range(cols) for r in range(rows)]
    return out


def _expected(record: np.ndarray, fields) -> np.ndarray:
    vals = []
    for fname, t in fields:
        a = np.ascontiguousarray(record[fname])
        if "mat3x3f" in t:
            a = a[..., :3]  # the padding lane of each column is not a field
        vals.append(a.reshape(-1).view(np.uint32) if a.dtype.itemsize == 4 else a.astype("<u4").reshape(-1))
    return np.concatenate(vals)


@pytest.mark.parametrize("name", sorted(DTYPES))
def test_gpu_reads_every_field_where_numpy_wrote_it(name):
    import wgpu

    from wgpu_csm.gpu.device import get_context

    device = get_context().device
    structs = parse_structs()
    fields = structs[name]
    dt = DTYPES[name]
    record = np.zeros(1, dt)
    raw = record.view(np.uint8)
    # Distinct bit patterns everywhere (small integers stay exact whether read as f32 or u32).
    words = np.arange(1, dt.itemsize // 4 + 1, dtype=np.uint32) * 7 + 3
    raw[:] = words.view(np.uint8)
    reads = _reads(fields)
    space = "uniform" if name in UNIFORM else "storage, read"
    struct_src = (shader_dir() / "structs.wgsl").read_text()
    body = "\n".join(f"    out[{i}] = bitcast<u32>({e});" for i, e in enumerate(reads))
    code = (
        f"{struct_src}\n@group(0) @binding(0) var<{space}> src: {name};\n"
        "@group(0) @binding(1) var<storage, read_write> out: array<u32>;\n"
        f"@compute @workgroup_size(1) fn main() {{\n    let v = src;\n{body}\n}}\n"
    )
    module = device.create_shader_module(code=code)
    pipe = device.create_compute_pipeline(layout="auto", compute={"module": module, "entry_point": "main"})
    usage = wgpu.BufferUsage.UNIFORM if name in UNIFORM else wgpu.BufferUsage.STORAGE
    src = device.create_buffer_with_data(data=record.tobytes(), usage=usage)
    n = len(reads)
    out = device.create_buffer(size=n * 4, usage=wgpu.BufferUsage.STORAGE | wgpu.BufferUsage.COPY_SRC)
    bg = device.create_bind_group(
        layout=pipe.get_bind_group_layout(0),
        entries=[{"binding": 0, "resource": {"buffer": src}}, {"binding": 1, "resource": {"buffer": out}}],
    )
    enc = device.create_command_encoder()
    cp = enc.begin_compute_pass()
    cp.set_pipeline(pipe)
    cp.set_bind_group(0, bg)
    cp.dispatch_workgroups(1)
    cp.end()
    device.queue.submit([enc.finish()])
    got = np.frombuffer(device.queue.read_buffer(out), np.uint32)
    np.testing.assert_array_equal(got, _expected(record, fields))


def test_cascade_params_are_packed_per_layer_like_the_matrices():
    """ShadowData.cascade_params[layer] (layer = slot * cascade_count + cascade, as view_proj) holds that cascade's
    numbers in the lanes layouts.CASCADE_PARAM_* name, for every slot; the layers past the last stay zero."""
    import wgpu_csm as wc
    from wgpu_csm.shadow import plan_shadows

    cam = wc.Camera(position=(0, 3, 8), pitch=-0.3)
    lights = [wc.DirectionalLight(direction=(0.3, -1, 0.2)), wc.DirectionalLight(direction=(-0.6, -0.5, 0.4))]
    box = wc.AABB(np.array([-10.0, 0.0, -10.0]), np.array([10.0, 3.0, 10.0]))
    shadow = plan_shadows(cam, lights, wc.ShadowConfig(cascade_count=3, max_distance=30.0), box)
    record = np.zeros(1, layouts.SHADOW_UNIFORMS)
    layouts.pack_shadow_data(record, shadow, np.zeros(3))
    params = record[0]["cascade_params"]
    for slot, sc in enumerate(shadow.cascades):
        rows = params[slot * 3:(slot + 1) * 3]
        np.testing.assert_array_equal(rows[:, layouts.CASCADE_PARAM_TEXEL_WORLD_SIZE],
                                      sc.texel_world_size.astype(np.float32))
        np.testing.assert_array_equal(rows[:, layouts.CASCADE_PARAM_PCSS_SCALE], sc.pcss_scale.astype(np.float32))
        np.testing.assert_array_equal(rows[:, layouts.CASCADE_PARAM_UV_SCALE_Y], sc.uv_scale_y.astype(np.float32))
        np.testing.assert_array_equal(rows[:, layouts.CASCADE_PARAM_SLOPE_SCALE],
                                      (sc.width_x / sc.depth_range).astype(np.float32))
    assert not params[6:].any()
    assert len({sc.texel_world_size[0] for sc in shadow.cascades}) == 2, "the two slots must differ to test the order"


def test_pcss_finds_each_cascades_width_in_metres_from_two_lanes():
    """shadow.wgsl's PCSS adds a quad's penumbrae in metres (its pixels may read different cascades) and takes a
    cascade's U extent from lanes the lookup already reads: width_x = texel_world_size * resolution * min(uv_scale_y,
    1), since texel_world_size is max(width_x, width_y) / resolution. Checked against the cascades' own width_x, on
    a view whose cascades are wider than tall and taller than wide."""
    import wgpu_csm as wc
    from wgpu_csm.shadow import plan_shadows

    cam = wc.Camera(position=(0, 3, 8), pitch=-0.3)
    box = wc.AABB(np.array([-50.0, 0.0, -50.0]), np.array([50.0, 3.0, 50.0]))
    config = wc.ShadowConfig(cascade_count=4, max_distance=60.0, resolution=2048)
    lights = [wc.DirectionalLight(direction=(1.0, -0.5, 0.0)), wc.DirectionalLight(direction=(0.0, -0.5, 1.0))]
    shadow = plan_shadows(cam, lights, config, box)
    record = np.zeros(1, layouts.SHADOW_UNIFORMS)
    layouts.pack_shadow_data(record, shadow, np.zeros(3))
    params = record[0]["cascade_params"][:8].astype(np.float64)
    width = params[:, layouts.CASCADE_PARAM_TEXEL_WORLD_SIZE] * 2048 * np.minimum(
        params[:, layouts.CASCADE_PARAM_UV_SCALE_Y], 1.0)
    width_x = np.concatenate([sc.width_x for sc in shadow.cascades])
    width_y = np.concatenate([sc.width_y for sc in shadow.cascades])
    np.testing.assert_allclose(width, width_x, rtol=1e-6)  # float32 lanes
    assert (width_y > width_x).any() and (width_y < width_x).any(), (width_x, width_y)


def test_layer_depth_scale_holds_each_epoch_factor_and_its_exact_inverse():
    """layer_depth_scale[layer]: x the factor a layer's stored values are taken back with (its depth epoch), y its
    inverse, exact (the forward pass compares raw texels with (d + STORED_ONE) * y: shadow.wgsl, stored_depth); 1
    and 1 for layers without a factor; a factor that is not positive and finite is refused (an inverse would be inf)."""
    import wgpu_csm as wc
    from wgpu_csm.shadow import plan_shadows
    from wgpu_csm.shadow_epochs import EPOCHS, depth_scale, viewport_depth_range

    cam = wc.Camera(position=(0, 3, 8), pitch=-0.3)
    box = wc.AABB(np.array([-10.0, 0.0, -10.0]), np.array([10.0, 3.0, 10.0]))
    shadow = plan_shadows(cam, [wc.DirectionalLight(direction=(0.3, -1, 0.2))], wc.ShadowConfig(), box)
    scales = [depth_scale(e) for e in (0, 7, EPOCHS - 1)]
    record = np.zeros(1, layouts.SHADOW_UNIFORMS)
    layouts.pack_shadow_data(record, shadow, np.zeros(3), scales)
    lanes = record[0]["layer_depth_scale"]
    np.testing.assert_array_equal(lanes[:3, 0], np.float32(scales))
    np.testing.assert_array_equal(lanes[:3, 1], np.float32([viewport_depth_range(e)[0] for e in (0, 7, EPOCHS - 1)]))
    assert (lanes[:3, 0].astype(np.float64) * lanes[:3, 1] == 1.0).all()
    assert (lanes[3:, :2] == 1.0).all()
    for bad in (0.0, -2.0, float("inf"), float("nan")):
        with pytest.raises(ValueError, match="layer_depth_scales"):
            layouts.pack_shadow_data(record, shadow, np.zeros(3), [1.0, bad])


def assert_light_space_form(sd, slot: int, layer: int, pts: np.ndarray) -> None:
    """A ShadowData record's light_rotation[slot] (columns, as WGSL's mat3x3f) and cascade_xy / cascade_offset[layer]
    give the NDC of its view_proj[layer] (column-major) at ``pts`` (render-origin relative), within 1e-5 of the NDC
    range: float32 values on both sides."""
    rot = sd["light_rotation"][slot, :, :3].T.astype(np.float64)
    q = pts @ rot.T
    m = sd["view_proj"][layer].T.astype(np.float64)
    want = (np.c_[pts, np.ones(len(pts))] @ m.T)[:, :3]
    xy, off = sd["cascade_xy"][layer].astype(np.float64), sd["cascade_offset"][layer].astype(np.float64)
    got = np.c_[q[:, :2] @ xy[:2] + off[0], q[:, :2] @ xy[2:] + off[1], off[2] * q[:, 2] + off[3]]
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-5 * np.abs(want).max(), err_msg=f"layer {layer}")


def test_light_space_fields_project_as_the_packed_matrices():
    """For each slot of two lights, the packed light_rotation (columns, as WGSL's mat3x3f) and each layer's
    cascade_xy / cascade_offset give the NDC of the packed view_proj for the same layer (float32 values as the
    GPU reads them), with a render origin far from the world's; layers past the last stay zero."""
    import wgpu_csm as wc
    from wgpu_csm.shadow import plan_shadows

    cam = wc.Camera(position=(1000, 3, 8), pitch=-0.3)
    lights = [wc.DirectionalLight(direction=(0.3, -1, 0.2)), wc.DirectionalLight(direction=(-0.6, -0.5, 0.4))]
    box = wc.AABB(np.array([990.0, 0.0, -10.0]), np.array([1010.0, 3.0, 10.0]))
    shadow = plan_shadows(cam, lights, wc.ShadowConfig(cascade_count=3, max_distance=30.0), box)
    origin = np.array([1000.0, 0.0, 0.0])
    record = np.zeros(1, layouts.SHADOW_UNIFORMS)
    layouts.pack_shadow_data(record, shadow, origin)
    sd = record[0]
    pts = np.random.default_rng(1).uniform(box.min, box.max, (100, 3)) - origin
    for layer in range(6):
        assert_light_space_form(sd, layer // 3, layer, pts)
    assert not sd["cascade_xy"][6:].any() and not sd["cascade_offset"][6:].any() and not sd["light_rotation"][2:].any()
    # The same record packed again for one light (FrameData reuses it): nothing of the second light stays behind.
    layouts.pack_shadow_data(record, plan_shadows(cam, lights[:1], wc.ShadowConfig(cascade_count=3,
                                                                                  max_distance=30.0), box), origin)
    assert record[0]["light_rotation"][0].any() and not record[0]["light_rotation"][1:].any()
    for field in ("view_proj", "cascade_params", "cascade_xy", "cascade_offset"):
        assert record[0][field][:3].any() and not record[0][field][3:].any(), field
