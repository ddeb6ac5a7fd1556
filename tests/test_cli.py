"""Command line: demo renders a PNG, info prints the adapter, bad input exits non-zero with one message."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
from PIL import Image

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def run(*args, cwd=ROOT):
    return subprocess.run([sys.executable, "-m", "wgpu_csm", *args], cwd=cwd, capture_output=True, text=True,
                          timeout=300)


def test_demo_writes_a_png_and_says_where(tmp_path):
    out = tmp_path / "demo.png"
    p = run("demo", "--out", str(out), "--size", "96x64")
    assert p.returncode == 0, p.stderr
    assert str(out) in p.stdout
    img = np.asarray(Image.open(out))
    assert img.shape == (64, 96, 4)
    assert img[..., :3].std() > 10, "the demo image is not blank"


def test_demo_with_a_model(tmp_path):
    import trimesh

    model = tmp_path / "box.ply"
    trimesh.creation.box((1, 1, 1)).export(model)
    out = tmp_path / "m.png"
    p = run("demo", str(model), "--out", str(out), "--size", "64x48")
    assert p.returncode == 0, p.stderr
    assert out.is_file()


def test_info_prints_the_adapter():
    p = run("info")
    assert p.returncode == 0, p.stderr
    assert "adapter:" in p.stdout and "XDG_RUNTIME_DIR" not in p.stderr


def test_bad_input_is_one_clear_message(tmp_path):
    p = run("demo", str(tmp_path / "nope.glb"), "--out", str(tmp_path / "x.png"))
    assert p.returncode != 0 and "not found" in p.stderr and "Traceback" not in p.stderr
    p = run("demo", "--size", "0x10")
    assert p.returncode != 0 and "size" in p.stderr


def test_render_frames_the_demo_scenes_objects_not_its_ground(tmp_path):
    """`render` without a model orbits the demo scene's objects as `demo` frames them (it framed the whole 24 m
    ground before, 40 m away: the objects filled 0.3 % of each frame, found by an outside check)."""
    from wgpu_csm import cli
    from wgpu_csm.ground import find_ground
    from wgpu_csm.scene import demo_scene

    out = tmp_path / "r"
    assert cli.main(["render", "--orbit", "2", "--size", "80x60", "--outputs", "instance_id", "--no-progress",
                     "--out", str(out)]) == 0
    ground = find_ground(demo_scene()) + 1  # instance_id holds instance + 1, 0 where empty
    for k in range(2):
        ids = np.load(out / f"{k:05d}_instance_id.npy")
        objects = np.mean((ids != 0) & (ids != ground))
        # Measured 4.4-5.0 % (demo's own view of the spread-out objects: 4.7 %); 0.3 % before.
        assert objects > 0.03, f"frame {k}: the objects cover {objects:.1%} of it"
