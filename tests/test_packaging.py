"""The built wheel ships the WGSL sources, and an installed (non-editable) copy renders with them."""

from __future__ import annotations

import os
import subprocess
import sys
import zipfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def test_wheel_contains_wgsl_and_renders_from_an_install(tmp_path):
    wheel_dir = tmp_path / "wheel"
    build = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(wheel_dir), ROOT],
        capture_output=True, text=True, timeout=600,
    )
    assert build.returncode == 0, build.stderr
    (wheel,) = wheel_dir.glob("wgpu_csm-*.whl")
    names = zipfile.ZipFile(wheel).namelist()
    shaders = sorted(os.listdir(os.path.join(ROOT, "wgsl")))
    for name in shaders:
        assert f"wgpu_csm/wgsl/{name}" in names, f"{name} missing from the wheel"
    target = tmp_path / "site"
    inst = subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "-q", "--target", str(target),
                           str(wheel)], capture_output=True, text=True, timeout=600)
    assert inst.returncode == 0, inst.stderr
    code = (
        "import wgpu_csm as wc, wgpu_csm.gpu.shaders as s; "
        f"assert s.shader_dir().is_relative_to(r'{target}'), s.shader_dir(); "
        "f = wc.Renderer(32, 24).render(wc.demo_scene(), wc.Camera(position=(0, 3, 9), pitch=-0.3), "
        "[wc.DirectionalLight()]); print(f.color.shape)"
    )
    env = dict(os.environ, PYTHONPATH=str(target))
    run = subprocess.run([sys.executable, "-c", code], cwd=str(tmp_path), env=env, capture_output=True, text=True,
                         timeout=300)
    assert run.returncode == 0, run.stderr
    assert "(24, 32, 4)" in run.stdout
