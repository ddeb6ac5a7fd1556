"""EnvironmentPass: the frame's ImagingParams (jitter, environment, tone map, dither) and, once per environment,
its GPU form (docs/design.md, "Lighting").

For each environment (and, for a sky that follows the light, each sun direction) the pass records, once, into
the frame's encoder: the equirectangular map -> a radiance cube with all mips -> a GGX-prefiltered cube (mip k
holds perceptual roughness k / (mips - 1), filtered importance sampling, 64 samples) and 9 spherical-harmonic
irradiance coefficients. The split-sum DFG table is made once per pass. The last few environments are kept
(``CACHE_SIZE``), so a still or repeating sun costs nothing after its first frame.

Group 2 of the forward pass and the background pipeline is this pass's ``bind_group`` (``layout``).
"""

from __future__ import annotations

import math
from collections import OrderedDict

import numpy as np
import wgpu

from ..environment import SUN_ANGULAR_DIAMETER, Environment
from ..gpu.bind_groups import BindGroupCache
from ..gpu.resources import create_buffer
from ..gpu.shaders import create_shader_module
from ..imaging import NO_IMAGING, TONEMAPS
from ..layouts import ENV_PRECOMPUTE_PARAMS, IMAGING_PARAMS
from .common import SS

__all__ = ["EnvironmentPass", "GpuEnvironment", "CACHE_SIZE", "DFG_SIZE"]

TU = wgpu.TextureUsage
BU = wgpu.BufferUsage
CUBE_FORMAT = wgpu.TextureFormat.rgba16float
CACHE_SIZE = 4
DFG_SIZE = 64
DFG_SAMPLES = 512
PREFILTER_SAMPLES = 64
SH_SIZE = 16  # the radiance-cube mip projected on spherical harmonics (6 x 16 x 16 texels)
F16_HEADROOM = 16384.0  # maps are stored divided by max(1, peak / this) (float16 tops out at 65504)
PARAM_STRIDE = 256


class GpuEnvironment:
    """One environment on the GPU: prefiltered cube, SH buffer, background map, their multipliers."""

    def __init__(self, specular_view, sh_buffer, background_view, lod_max: float, scale: float,
                 background_scale: float, textures) -> None:
        self.specular_view = specular_view
        self.sh_buffer = sh_buffer
        self.background_view = background_view
        self.lod_max = lod_max
        self.scale = scale  # multiplier of the stored radiance (float16 headroom)
        self.background_scale = background_scale  # of the background map, relative to ``scale``
        self._textures = textures  # kept alive with the views


def _f16_map(m: np.ndarray) -> tuple[np.ndarray, float]:
    peak = float(np.max(m)) if m.size else 0.0
    scale = max(1.0, peak / F16_HEADROOM)
    rgba = np.ones((*m.shape[:2], 4), np.float16)
    rgba[..., :3] = (m / scale).astype(np.float16)
    return rgba, scale


class EnvironmentPass:
    def __init__(self, device, frame_data) -> None:
        self.device = device
        self.frame_data = frame_data
        self.params_buffer = create_buffer(device, "imaging.params", IMAGING_PARAMS.itemsize, BU.UNIFORM | BU.COPY_DST)
        self._params = np.zeros(1, IMAGING_PARAMS)
        tex2d = {"sample_type": wgpu.TextureSampleType.float, "view_dimension": "2d"}
        self.layout = device.create_bind_group_layout(
            label="imaging.group2",
            entries=[
                {"binding": 0, "visibility": SS.VERTEX | SS.FRAGMENT,
                 "buffer": {"type": wgpu.BufferBindingType.uniform}},
                {"binding": 1, "visibility": SS.FRAGMENT,
                 "buffer": {"type": wgpu.BufferBindingType.read_only_storage}},
                {"binding": 2, "visibility": SS.FRAGMENT,
                 "texture": {"sample_type": wgpu.TextureSampleType.float, "view_dimension": "cube"}},
                {"binding": 3, "visibility": SS.FRAGMENT, "texture": tex2d},
                {"binding": 4, "visibility": SS.FRAGMENT, "texture": tex2d},
                {"binding": 5, "visibility": SS.FRAGMENT, "sampler": {"type": wgpu.SamplerBindingType.filtering}},
                {"binding": 6, "visibility": SS.FRAGMENT, "sampler": {"type": wgpu.SamplerBindingType.filtering}},
            ],
        )
        self.clamp_sampler = device.create_sampler(mag_filter="linear", min_filter="linear", mipmap_filter="linear")
        self.equirect_sampler = device.create_sampler(address_mode_u="repeat", mag_filter="linear",
                                                      min_filter="linear")
        self._cache: OrderedDict[tuple, GpuEnvironment] = OrderedDict()
        self._bind_groups = BindGroupCache()
        self._pipelines: dict[str, wgpu.GPUComputePipeline] | None = None
        self._dfg_view = None
        self._placeholder = self._make_placeholder()
        self.bind_group = None
        self.environments_built = 0  # how many environments were prefiltered (for tests and timings)

    # ---- resources ----

    def _make_placeholder(self) -> GpuEnvironment:
        dev = self.device
        cube = dev.create_texture(label="env.none", size=(1, 1, 6), format=CUBE_FORMAT, usage=TU.TEXTURE_BINDING)
        flat = dev.create_texture(label="env.none2d", size=(1, 1, 1), format=CUBE_FORMAT, usage=TU.TEXTURE_BINDING)
        sh = create_buffer(dev, "env.none.sh", 9 * 16, BU.STORAGE)
        self._dfg_placeholder = flat.create_view()
        return GpuEnvironment(cube.create_view(dimension="cube"), sh, flat.create_view(), 0.0, 1.0, 1.0,
                              (cube, flat))

    def _build_pipelines(self) -> None:
        module = create_shader_module(self.device, "environment_precompute.wgsl")
        self._pipelines = {
            name: self.device.create_compute_pipeline(label=f"env.{name}", layout="auto",
                                                      compute={"module": module, "entry_point": name})
            for name in ("to_cube", "downsample", "prefilter", "copy_mip", "sh_project", "dfg")
        }

    def _dispatch(self, encoder, name: str, entries: list, groups: tuple[int, int, int]) -> None:
        pipe = self._pipelines[name]
        bind_group = self.device.create_bind_group(layout=pipe.get_bind_group_layout(0), entries=entries)
        cp = encoder.begin_compute_pass(label=f"environment {name}")
        cp.set_pipeline(pipe)
        cp.set_bind_group(0, bind_group)
        cp.dispatch_workgroups(*groups)
        cp.end()

    def _params_entry(self, buffer, index: int) -> dict:
        return {"binding": 0, "resource": {"buffer": buffer, "offset": index * PARAM_STRIDE,
                                           "size": ENV_PRECOMPUTE_PARAMS.itemsize}}

    def _ensure_dfg(self, encoder) -> None:
        if self._dfg_view is not None:
            return
        tex = self.device.create_texture(label="env.dfg", size=(DFG_SIZE, DFG_SIZE, 1), format=CUBE_FORMAT,
                                         usage=TU.STORAGE_BINDING | TU.TEXTURE_BINDING)
        params = np.zeros(1, ENV_PRECOMPUTE_PARAMS)
        params["size"], params["samples"] = DFG_SIZE, DFG_SAMPLES
        buf = self.device.create_buffer_with_data(data=params.tobytes(), usage=BU.UNIFORM)
        groups = (-(-DFG_SIZE // 8), -(-DFG_SIZE // 8), 1)
        self._dispatch(encoder, "dfg", [self._params_entry(buf, 0), {"binding": 7, "resource": tex.create_view()}],
                       groups)
        self._dfg_view = tex.create_view()
        self._dfg_texture = tex

    def _build(self, encoder, lighting: np.ndarray, background: np.ndarray | None, size: int) -> GpuEnvironment:
        """Record the precompute of one environment map (``background`` None: the same map)."""
        dev = self.device
        if self._pipelines is None:
            self._build_pipelines()
        self._ensure_dfg(encoder)

        def upload(m: np.ndarray, label: str):
            rgba, scale = _f16_map(m)
            h, w = rgba.shape[:2]
            tex = dev.create_texture(label=label, size=(w, h, 1), format=CUBE_FORMAT,
                                     usage=TU.TEXTURE_BINDING | TU.COPY_DST)
            dev.queue.write_texture({"texture": tex}, rgba, {"bytes_per_row": w * 8, "rows_per_image": h}, (w, h, 1))
            return tex, scale

        light_tex, scale = upload(lighting, "env.map")
        if background is None:
            back_tex, back_scale = light_tex, scale
        else:
            back_tex, back_scale = upload(background, "env.background")
        radiance_mips = int(math.log2(size)) + 1
        spec_mips = max(int(math.log2(size)) - 1, 1)  # down to 4 x 4
        usage = TU.STORAGE_BINDING | TU.TEXTURE_BINDING
        radiance = dev.create_texture(label="env.radiance", size=(size, size, 6), format=CUBE_FORMAT, usage=usage,
                                      mip_level_count=radiance_mips)
        specular = dev.create_texture(label="env.specular", size=(size, size, 6), format=CUBE_FORMAT, usage=usage,
                                      mip_level_count=spec_mips)
        sh = create_buffer(dev, "env.sh", 9 * 16, BU.STORAGE)

        def mip_view(tex, mip):
            return tex.create_view(dimension="2d-array", base_mip_level=mip, mip_level_count=1)

        # One parameter record per dispatch, each at its own 256-byte offset.
        jobs = []  # (pipeline, params index, size, extra entries)
        records = []

        def record_params(n, samples=0, roughness=0.0):
            p = np.zeros(1, ENV_PRECOMPUTE_PARAMS)
            p["size"], p["samples"], p["roughness"] = n, samples, roughness
            p["src_size"], p["src_lods"] = size, radiance_mips - 1
            records.append(p)
            return len(records) - 1

        jobs.append(("to_cube", record_params(size), size, [
            {"binding": 1, "resource": light_tex.create_view()},
            {"binding": 2, "resource": self.equirect_sampler},
            {"binding": 3, "resource": mip_view(radiance, 0)}]))
        for mip in range(1, radiance_mips):
            n = size >> mip
            jobs.append(("downsample", record_params(n), n, [
                {"binding": 3, "resource": mip_view(radiance, mip)},
                {"binding": 4, "resource": mip_view(radiance, mip - 1)}]))
        jobs.append(("copy_mip", record_params(size), size, [
            {"binding": 3, "resource": mip_view(specular, 0)},
            {"binding": 4, "resource": mip_view(radiance, 0)}]))
        cube_view = radiance.create_view(dimension="cube")
        for mip in range(1, spec_mips):
            n = size >> mip
            jobs.append(("prefilter", record_params(n, PREFILTER_SAMPLES, mip / (spec_mips - 1)), n, [
                {"binding": 2, "resource": self.clamp_sampler},
                {"binding": 3, "resource": mip_view(specular, mip)},
                {"binding": 5, "resource": cube_view}]))
        sh_mip = int(math.log2(size // SH_SIZE))
        jobs.append(("sh_project", record_params(size >> sh_mip), 0, [
            {"binding": 4, "resource": mip_view(radiance, sh_mip)},
            {"binding": 6, "resource": {"buffer": sh}}]))

        blob = np.zeros(len(records) * PARAM_STRIDE, np.uint8)
        for i, p in enumerate(records):
            blob[i * PARAM_STRIDE: i * PARAM_STRIDE + p.itemsize] = p.view(np.uint8)
        params = dev.create_buffer_with_data(data=blob, usage=BU.UNIFORM)
        for name, index, n, entries in jobs:
            groups = (1, 1, 1) if name == "sh_project" else (-(-n // 8), -(-n // 8), 6)
            self._dispatch(encoder, name, [self._params_entry(params, index), *entries], groups)
        self.environments_built += 1
        return GpuEnvironment(specular.create_view(dimension="cube"), sh, back_tex.create_view(),
                              float(spec_mips - 1), scale, back_scale / scale,
                              (light_tex, back_tex, radiance, specular, params))

    def gpu_environment(self, encoder, env: Environment, sun: tuple | None) -> GpuEnvironment:
        key = (env, sun)
        gpu = self._cache.get(key)
        if gpu is not None:
            self._cache.move_to_end(key)
            return gpu
        if env.kind == "sky":
            lighting = env.lighting_map(np.asarray(sun, np.float64))
            background = None
        else:
            lighting = env.lighting_map()
            background = env.background_map()
            background = None if background is lighting else background
        gpu = self._build(encoder, lighting, background, env.specular_size)
        self._cache[key] = gpu
        while len(self._cache) > CACHE_SIZE:
            self._cache.popitem(last=False)
        return gpu

    # ---- the frame ----

    def invalidate(self) -> None:
        """Forget the prefiltered environments and the DFG table (a frame failed between record and submit: the
        last one built may have been recorded into its encoder, never run); the next frame builds them again."""
        self._cache.clear()
        self._dfg_view = self._dfg_texture = None

    def record(self, encoder, plan, _scene_gpu) -> None:
        imaging = getattr(plan, "imaging", None) or NO_IMAGING
        env = imaging.environment
        if env is None:
            gpu = self._placeholder
            dfg = self._dfg_view if self._dfg_view is not None else self._dfg_placeholder
        else:
            gpu = self.gpu_environment(encoder, env, imaging.sun_direction if env.kind == "sky" else None)
            dfg = self._dfg_view
        p = self._params[0]
        w, h = plan.size
        jx, jy = imaging.jitter
        p["jitter"] = (2.0 * jx / w, -2.0 * jy / h, 0.0, 0.0)
        scale = 0.0 if env is None else env.intensity * gpu.scale
        if env is not None and env.kind == "sky":
            scale *= imaging.sun_intensity
        p["env_intensity"] = (scale, scale, scale, gpu.lod_max)
        p["background_scale"] = gpu.background_scale
        p["sun_dir"] = (0.0, 0.0, 0.0, 2.0)  # cos > 1: no disc
        p["sun_radiance"] = 0.0
        if env is not None and env.kind == "sky" and env.sun_disc:
            radius = SUN_ANGULAR_DIAMETER / 2.0
            solid_angle = 2.0 * math.pi * (1.0 - math.cos(radius))
            to_sun = -np.asarray(imaging.sun_direction, np.float64)
            p["sun_dir"] = (*to_sun, math.cos(radius))
            p["sun_radiance"][:3] = np.asarray(imaging.sun_color) * imaging.sun_intensity / solid_angle
        rot = env.rotation if env is not None else 0.0
        p["rotation"] = (math.cos(rot), math.sin(rot))
        p["mode"] = 0 if env is None else 1
        p["background"] = 1 if (env is not None and imaging.show_environment) else 0
        p["tonemap"] = TONEMAPS[imaging.tonemap]
        p["dither"] = 1 if imaging.dither else 0
        self.device.queue.write_buffer(self.params_buffer, 0, self._params)
        self.bind_group = self._bind_groups.get(
            (self.params_buffer, gpu.sh_buffer, gpu.specular_view, dfg, gpu.background_view),
            lambda: self.device.create_bind_group(layout=self.layout, entries=[
                {"binding": 0, "resource": {"buffer": self.params_buffer}},
                {"binding": 1, "resource": {"buffer": gpu.sh_buffer}},
                {"binding": 2, "resource": gpu.specular_view},
                {"binding": 3, "resource": dfg},
                {"binding": 4, "resource": gpu.background_view},
                {"binding": 5, "resource": self.clamp_sampler},
                {"binding": 6, "resource": self.equirect_sampler},
            ]))
