"""The frame's edges: views with nothing in them, one renderer shared by threads, a released renderer, bad
render arguments, and scenes far from the world origin."""

from __future__ import annotations

import math
import threading

import numpy as np
import pytest
from reference_renders import _demo_view

import wgpu_csm as wc
from wgpu_csm.outputs import OUTPUTS

W, H = 96, 64


def offset_demo(offset):
    """The demo scene and its view, everything moved by ``offset`` metres."""
    scene = wc.demo_scene()
    t = np.eye(4)
    t[:3, 3] = offset
    for i in range(scene.instance_count):
        scene.set_transform(i, t @ scene.transforms[i])
    cam, sun = _demo_view(W / H)
    cam.position = cam.position + np.asarray(offset, np.float64)
    return scene, cam, sun


@pytest.mark.parametrize("shadows", [wc.ShadowConfig(contact_shadows=True), None])
def test_a_view_with_nothing_in_it_renders_the_background(renderers, shadows):
    r = renderers(W, H)
    scene, cam, sun = offset_demo((0, 0, 0))
    for look in ("sky", "away", "far"):
        view = cam.copy()
        if look == "sky":
            view.pitch = math.radians(80)
        elif look == "away":
            view.look_at(view.position - (np.array([0.0, 0.6, -0.5]) - view.position))
            view.pitch = math.radians(30)
        else:
            view.position = (5000.0, 10.0, 5000.0)
        f = r.render(scene, view, [sun], shadows=shadows, outputs=tuple(OUTPUTS))
        bg = np.round(np.array(r.background[:3]) ** (1 / 2.2) * 255)  # sRGB-ish: only "uniform" is asserted
        assert np.all(f.color == f.color[0, 0]) and np.allclose(f.color[0, 0, :3], bg, atol=20), look
        assert np.all(np.isinf(f.depth)) and np.all(f.visibility == 1) and np.all(f.cascade == -1), look
        assert np.all(f.contact == 1) and np.all(f.normal == 0) and f.timings["camera_draws"] == 0, look


def test_one_renderer_shared_by_threads_gives_each_caller_its_own_frame(renderers):
    r = renderers(W, H)
    scene, cam, _ = offset_demo((0, 0, 0))
    suns = [wc.DirectionalLight(direction=wc.sun_direction(math.radians(a), math.radians(35)))
            for a in (0, 90, 180, 270)]
    expected = [r.render(scene, cam, [s], outputs=("visibility",), frame_index=0).visibility for s in suns]
    results: dict[int, np.ndarray] = {}
    errors: list[BaseException] = []

    def work(k):
        try:
            for _ in range(3):
                results[k] = r.render(scene, cam, [suns[k]], outputs=("visibility",), frame_index=0).visibility
                np.testing.assert_array_equal(results[k], expected[k])
        except BaseException as e:  # reported below, with the thread's own message
            errors.append(e)

    threads = [threading.Thread(target=work, args=(k,)) for k in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors, errors
    assert len(results) == 4


def test_a_released_renderer_says_so():
    r = wc.Renderer(16, 16)
    scene, cam, sun = offset_demo((0, 0, 0))
    r.render(scene, cam, [sun])
    r.release()
    r.release()  # twice is harmless
    with pytest.raises(RuntimeError, match="released"):
        r.render(scene, cam, [sun], outputs=("color", "contact"))
    with pytest.raises(RuntimeError, match="released"):
        r.resize(32, 32)


@pytest.mark.parametrize("fit", ["tight", "depth"])
def test_a_frame_that_failed_before_submit_leaves_nothing_behind(fit):
    # Found by an outside check: a first frame that failed after the environment pass had recorded its one-off
    # prefilter (into an encoder never submitted) left every later frame without sky light. Every pass that keeps
    # work across frames (environment, depth prepass, depth fit, shadow maps) must forget what the failed frame
    # recorded. The failure is raised in our own forward pass's record, after all of those have recorded.
    scene, cam, sun = offset_demo((0, 0, 0))
    cfg = wc.ShadowConfig(fit=fit, contact_shadows=True)
    outputs = ("color", "visibility", "cascade")
    fresh = wc.Renderer(W, H).render(scene, cam, [sun], shadows=cfg, outputs=outputs, frame_index=0)
    r = wc.Renderer(W, H)
    record = r.forward_pass.record

    def failing(*args, **kwargs):
        raise RuntimeError("injected failure")

    r.forward_pass.record = failing
    with pytest.raises(RuntimeError, match="injected"):
        r.render(scene, cam, [sun], shadows=cfg, outputs=outputs, frame_index=0)
    r.forward_pass.record = record
    for _ in range(2):  # and the frame after, which may reuse what the first one kept
        f = r.render(scene, cam, [sun], shadows=cfg, outputs=outputs, frame_index=0)
        for name in outputs:
            np.testing.assert_array_equal(getattr(f, name), getattr(fresh, name), err_msg=name)


@pytest.mark.parametrize("kwargs, match", [
    ({"frame_index": "abc"}, "frame_index"),
    ({"frame_index": -1}, "frame_index"),
    ({"frame_index": 1.5}, "frame_index"),
    ({"outputs": ("color", "specular")}, "outputs"),
    ({"outputs": ()}, "outputs"),
    ({"outputs": [["color"]]}, "outputs"),
    ({"debug_view": "depth"}, "debug_view"),
    ({"debug_view": ["cascades"]}, "debug_view"),
    ({"shadows": "pcf"}, "shadows"),
    ({"accumulate": 0}, "accumulate"),
    ({"seed": -3}, "seed"),
    ({"jitter_light": "yes"}, "jitter_light"),
    ({"readback": 0}, "readback"),
])
def test_bad_render_arguments_name_themselves(renderers, kwargs, match):
    r = renderers(W, H)
    scene, cam, sun = offset_demo((0, 0, 0))
    with pytest.raises((ValueError, TypeError), match=match):
        r.render(scene, cam, [sun], **kwargs)
    with pytest.raises(TypeError, match="lights"):
        r.render(scene, cam, 3)


def test_far_from_the_origin_the_image_is_the_same():
    # Positions reach the GPU relative to a render origin near the camera (float64 on the CPU), so a scene at
    # 1e7 m (UTM-like) renders like the one at the origin. Bound: 0.5 % of pixels may differ by more than 8/255
    # in colour, and 0.5 % flip in visibility: float32 steps of the origin-relative positions (the camera is up to
    # ~180 m from the snapped origin, 1.5e-5 m steps) move silhouettes and shadow edges by far less than a pixel
    # but can tip a few edge pixels. Measured: 0.08 % colour, 0 % visibility.
    r = wc.Renderer(320, 180)
    scene, cam, sun = offset_demo((0, 0, 0))
    ref = r.render(scene, cam, [sun], outputs=("color", "visibility", "depth"), frame_index=0)
    for offset in [(1e6 + 12.345, 0.0, -3.21e5), (1e7 + 12.345, 3.0, 1e7 - 7.7)]:
        scene, cam, sun = offset_demo(offset)
        f = r.render(scene, cam, [sun], outputs=("color", "visibility", "depth"), frame_index=0)
        colour_off = (np.abs(f.color.astype(int) - ref.color.astype(int)).max(axis=-1) > 8).mean()
        vis_off = (np.abs(f.visibility - ref.visibility) > 0.5).mean()
        assert colour_off < 0.005 and vis_off < 0.005, (offset, colour_off, vis_off)
        hit = np.isfinite(ref.depth)
        assert np.array_equal(hit, np.isfinite(f.depth)) or (hit != np.isfinite(f.depth)).mean() < 0.005
        assert np.max(np.abs(f.depth[hit & np.isfinite(f.depth)] - ref.depth[hit & np.isfinite(f.depth)])) < 1e-3
    r.release()


def test_save_replaces_a_file_whole_or_leaves_it(tmp_path, monkeypatch):
    """Frame.save writes beside the file and renames: a failure mid-write (a full disk) leaves the old image and no
    temporary behind, and a good save replaces it."""
    from PIL import Image

    from wgpu_csm.frame import Frame

    path = tmp_path / "out.png"
    old = np.zeros((4, 6, 4), np.uint8)
    Frame(6, 4, {"color": old}).save(str(path))
    before = path.read_bytes()
    new = np.full((4, 6, 4), 200, np.uint8)

    def full_disk(self, fp, *a, **k):
        with open(fp, "wb") as fh:
            fh.write(b"\x89PNG partial")
        raise OSError(28, "No space left on device")

    with monkeypatch.context() as m:
        m.setattr(Image.Image, "save", full_disk)
        with pytest.raises(OSError, match="No space") as failed:
            Frame(6, 4, {"color": new}).save(str(path))
    # It names the file asked for, not the temporary one beside it (which `demo --out /proc/x.png` reported).
    assert str(failed.value) == f"[Errno 28] cannot write {path}: No space left on device"
    assert failed.value.errno == 28
    assert path.read_bytes() == before and sorted(p.name for p in tmp_path.iterdir()) == ["out.png"]
    Frame(6, 4, {"color": new}).save(str(path))
    assert np.array_equal(np.asarray(Image.open(path)), new)


@pytest.mark.parametrize(("name", "error", "message"), [
    ("out.bmp", ValueError, "ending in .png"), ("noext", ValueError, "ending in .png"),
    ("missing/out.png", FileNotFoundError, "does not exist"), (".", ValueError, "is a folder"),
])
def test_save_names_a_bad_path_before_writing(tmp_path, name, error, message):
    from wgpu_csm.frame import Frame

    with pytest.raises(error, match=message):
        Frame(2, 2, {"color": np.zeros((2, 2, 4), np.uint8)}).save(str(tmp_path / name))
    assert sorted(p.name for p in tmp_path.iterdir()) == []


def test_demo_refuses_an_out_that_is_not_a_png_before_rendering(tmp_path, capsys):
    from wgpu_csm import cli

    assert cli.main(["demo", "--out", str(tmp_path / "demo.jpg"), "--size", "32x24"]) == 2
    assert "ending in .png" in capsys.readouterr().err and not list(tmp_path.iterdir())
    # Found by an outside check: the folders it made for the PNG stayed when it failed (as render's do not), and a
    # file in the way was "[Errno 17] File exists".
    assert cli.main(["demo", "--out", str(tmp_path / "a" / "b" / "demo.jpg"), "--size", "32x24"]) == 2
    (tmp_path / "garbage.glb").write_bytes(b"garbage")
    assert cli.main(["demo", str(tmp_path / "garbage.glb"), "--out", str(tmp_path / "c" / "d.png"),
                     "--size", "32x24"]) == 2
    assert sorted(p.name for p in tmp_path.iterdir()) == ["garbage.glb"]
    capsys.readouterr()
    assert cli.main(["demo", "--out", str(tmp_path / "garbage.glb" / "x.png"), "--size", "32x24"]) == 2
    assert "garbage.glb is a file, not a folder" in capsys.readouterr().err


def test_save_keeps_long_names_symlinks_and_the_umask(tmp_path):
    """The temporary name is short (a 250-byte file name still saves), a symlink is written through to its file,
    and the file gets the umask's mode (a second read of the change found the first two broken)."""
    import os

    from wgpu_csm.frame import Frame

    f = Frame(2, 2, {"color": np.zeros((2, 2, 4), np.uint8)})
    long_name = tmp_path / ("a" * 250 + ".png")
    f.save(str(long_name))
    real, link = tmp_path / "real.png", tmp_path / "link.png"
    f.save(str(real))
    link.symlink_to(real)
    f.save(str(link))
    assert link.is_symlink() and real.is_file()
    mask = os.umask(0)
    os.umask(mask)
    assert (real.stat().st_mode & 0o777) == (0o666 & ~mask)
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([long_name.name, "real.png", "link.png"])
