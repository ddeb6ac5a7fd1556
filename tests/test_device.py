"""Adapter choice: a missing driver is one clear error that says how to install one; choices by name work. On a CPU
adapter the renderer keeps freed heap memory instead of faulting it in again every frame."""

import os
import subprocess
import sys

import pytest

from wgpu_csm.gpu import device

# A child renders 10 moving frames of 400 instances (after 3 to warm up) and prints the median of their minor page
# faults (a frame that draws a map again may build a pipeline, whose compile faults in memory of its own) and whether
# the context kept freed memory (gpu/allocator.py). Seen from 3 m up, where lavapipe's per-frame buffers are large:
# from 8 m up, with the depth prepass now left out of so sparse a view, glibc's trimming faulted only ~65 pages a frame.
FAULTS_CHILD = """
import resource
import numpy as np
import wgpu_csm as wc
s = wc.Scene()
s.add(wc.plane(40.0), wc.Material())
sphere, box, mat = wc.sphere(0.5), wc.box((0.8, 0.8, 0.8)), wc.Material()
for i in range(400):
    t = np.eye(4)
    t[:3, 3] = ((i % 20) * 2.0 - 19.0, 0.5, (i // 20) * 2.0 - 19.0)
    s.add(sphere if i % 2 else box, mat, t)
r = wc.Renderer(320, 240, msaa=1, environment=None)
cam = wc.Camera(position=(0, 3, 12), aspect=4 / 3)
cam.look_at((0, 0, 0))
sun = wc.DirectionalLight(direction=(-0.4, -1, -0.3))
for _ in range(3):
    r.render(s, cam, [sun])
faults = []
for k in range(10):
    cam.position = (0.001 * k, 3, 12)
    before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    r.render(s, cam, [sun])
    faults.append(resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before)
print(float(np.median(faults)), r.context.retains_freed_memory)
"""


def test_no_adapter_says_how_to_install_a_driver():
    with pytest.raises(device.NoAdapterError, match="mesa-vulkan-drivers"):
        device._choose([], None)


def test_unknown_adapter_choice_lists_what_is_there():
    with pytest.raises(device.NoAdapterError, match="Available"):
        device._choose(device._adapters(), "no-such-gpu-anywhere")


def test_cpu_choice_and_default_context():
    ctx = device.get_context()
    assert ctx.device is device.get_context().device, "one device per process, shared"
    adapters = device._adapters()
    if any(a.info.get("adapter_type") == "CPU" for a in adapters):
        assert device._choose(adapters, "cpu").info["adapter_type"] == "CPU"
    assert "Vulkan" in ctx.summary()


def test_bad_backend_setting(monkeypatch):
    monkeypatch.setenv("WGPU_CSM_BACKEND", "Glide")
    with pytest.raises(ValueError, match="WGPU_CSM_BACKEND"):
        device._configure_instance()


def _faults_per_frame(env: dict) -> tuple[float, bool]:
    out = subprocess.run([sys.executable, "-c", FAULTS_CHILD], env=env, capture_output=True, text=True, check=True)
    faults, kept = out.stdout.split()
    return float(faults), kept == "True"


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's allocator (gpu/allocator.py) is Linux's")
def test_a_cpu_adapter_keeps_freed_memory_instead_of_faulting_it_in_every_frame():
    """Against the same frames with glibc's own trimming (MALLOC_TRIM_THRESHOLD_ set to its default, which the
    renderer leaves alone): measured on lavapipe a median of 0 minor page faults a frame against ~11,500 (single
    frames that build a pipeline: up to ~9,000). The bound, 20x fewer, leaves room for other drivers' patterns."""
    if not device.get_context().is_cpu:
        pytest.skip("the adapter in use is a GPU: its memory is not this process's heap, nothing is changed")
    env = {k: v for k, v in os.environ.items() if k != "MALLOC_TRIM_THRESHOLD_"}
    ours, kept = _faults_per_frame(env)
    glibc, glibc_kept = _faults_per_frame({**env, "MALLOC_TRIM_THRESHOLD_": "131072"})
    assert kept and not glibc_kept, "the user's MALLOC_TRIM_THRESHOLD_ wins over the renderer's setting"
    assert glibc > 1000 and ours * 20 < glibc, (ours, glibc)  # medians of the frames' minor page faults


def test_opengl_backend_is_refused_with_its_reason(monkeypatch):
    monkeypatch.setenv("WGPU_CSM_BACKEND", "GL")
    with pytest.raises(ValueError, match="WGPU_CSM_BACKEND=GL is not supported: wgpu's OpenGL backend is a downlevel"):
        device._configure_instance()


OPENGL_CHILD = """
import wgpu_csm.gpu.device as device
adapters = device._adapters()
gl = [a for a in adapters if a.info.get("backend_type") == "OpenGL"]
print(len(gl), device.get_context().adapter.info.get("backend_type"))
try:
    device._choose(gl, None)
    print("chosen")
except device.NoAdapterError as e:
    print(e)
"""


def test_all_backends_never_picks_an_opengl_adapter():
    """With WGPU_CSM_BACKEND=All, this machine's Mesa offers llvmpipe on OpenGL beside lavapipe on Vulkan (an OpenGL
    context failed at its first float32 render target before); a fresh process, since the backend is set once."""
    env = {**os.environ, "WGPU_CSM_BACKEND": "All"}
    out = subprocess.run([sys.executable, "-c", OPENGL_CHILD], env=env, capture_output=True, text=True, check=True)
    first, message = out.stdout.splitlines()[:2]
    count, chosen = first.split()
    if count == "0":
        pytest.skip("this machine offers no OpenGL adapter to leave out")
    assert chosen != "OpenGL"
    assert message.startswith("only OpenGL adapters were found, and wgpu's OpenGL backend is a downlevel one"), message
