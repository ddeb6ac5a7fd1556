"""Batch rendering: camera sets, files and manifest, determinism, interruption and resume, CLI, Dask."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import threading

import numpy as np
import pytest
from PIL import Image

import wgpu_csm as wc
from wgpu_csm import batch
from wgpu_csm import cameras as camsets

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SIZE = (64, 48)


def project(cam, p):
    c = cam.view_projection @ np.append(p, 1.0)
    return c[:3] / c[3]


def test_orbit_and_turntable():
    cams = camsets.orbit((1, 0, 2), 5.0, 8, elevation=math.radians(30))
    assert len(cams) == 8
    for c in cams:
        assert np.linalg.norm(c.position - (1, 0, 2)) == pytest.approx(5.0)
        np.testing.assert_allclose(project(c, np.array([1.0, 0, 2]))[:2], 0, atol=1e-9)
    assert len({tuple(np.round(c.position, 6)) for c in cams}) == 8, "no repeated view on a full circle"
    box = wc.AABB(np.array([-1.0, 0, -2]), np.array([3.0, 2, 1]))
    for c in camsets.turntable(box, 5, aspect=16 / 9):
        for corner in box.corners():
            assert np.all(np.abs(project(c, corner)[:2]) <= 1.0)


def test_look_at_path_passes_through_key_points_smoothly():
    keys = [(0, 1, 5), (3, 2, 0), (0, 3, -5)]
    cams = camsets.look_at_path(keys, 21, target=(0, 0, 0))
    np.testing.assert_allclose(cams[0].position, keys[0], atol=1e-9)
    np.testing.assert_allclose(cams[10].position, keys[1], atol=1e-9)
    np.testing.assert_allclose(cams[-1].position, keys[2], atol=1e-9)
    steps = np.diff([c.position for c in cams], axis=0)
    turn = np.einsum("ij,ij->i", steps[1:], steps[:-1]) / (np.linalg.norm(steps[1:], axis=1)
                                                          * np.linalg.norm(steps[:-1], axis=1))
    assert turn.min() > 0.9, "no kinks between consecutive steps"
    along = camsets.look_at_path(keys, 5)
    assert np.dot(along[0].forward(), np.subtract(keys[1], keys[0])) > 0, "without a target, look along the path"


def test_random_views_are_seeded_and_in_the_band():
    a = camsets.random_views((0, 0, 0), 10.0, 20, seed=5)
    b = camsets.random_views((0, 0, 0), 10.0, 20, seed=5)
    c = camsets.random_views((0, 0, 0), 10.0, 20, seed=6)
    assert all(np.array_equal(x.position, y.position) for x, y in zip(a, b, strict=True))
    assert not all(np.array_equal(x.position, y.position) for x, y in zip(a, c, strict=True))
    elev = [math.asin(x.position[1] / 10.0) for x in a]
    assert min(elev) >= math.radians(5) - 1e-9 and max(elev) <= math.radians(80) + 1e-9


def test_sun_sweeps():
    day = camsets.time_of_day(9)
    elevations = [math.degrees(math.asin(-lt.direction[1])) for lt in day]
    assert elevations[4] == pytest.approx(60.0, abs=0.5) and elevations[0] < 20 and elevations[-1] < 20
    sweep = camsets.sun_sweep(3, elevation=(math.radians(10), math.radians(50)))
    np.testing.assert_allclose([math.degrees(math.asin(-lt.direction[1])) for lt in sweep], [10, 30, 50])


def small_job(tmp_path, name="out", **kw):
    scene = wc.demo_scene()
    cams = camsets.orbit((0, 0.5, 0), 9.0, 4, aspect=SIZE[0] / SIZE[1])
    sun = wc.DirectionalLight(direction=(-0.4, -1, -0.3))
    args = dict(outputs=("color", "depth", "visibility", "cascade"), out_dir=str(tmp_path / name), size=SIZE,
                progress=False)
    args.update(kw)
    return batch.render_batch(scene, cams, [sun], **args)


def _files(folder):
    return {n: open(os.path.join(folder, n), "rb").read() for n in sorted(os.listdir(folder)) if n != "manifest.json"}


def _strip(manifest):
    """A manifest without what legitimately differs between runs (timings, the adapter of the workers)."""
    m = {k: v for k, v in manifest.items() if k != "adapter"}
    m["frame_records"] = [{k: v for k, v in r.items() if k != "timings"} for r in manifest["frame_records"]]
    return m


def test_render_batch_writes_frames_and_manifest(tmp_path):
    m = small_job(tmp_path)
    folder = tmp_path / "out"
    assert m["complete"] and m["completed_frames"] == 4
    on_disk = json.loads((folder / "manifest.json").read_text())
    assert _strip(on_disk) == _strip(m)
    rec = m["frame_records"][2]
    assert rec["index"] == 2 and set(rec["files"]) == {"color", "depth", "visibility", "cascade"}
    assert {"render_s", "write_s", "gpu_and_readback_s"} <= set(rec["timings"])
    img = np.asarray(Image.open(folder / rec["files"]["color"]))
    assert img.shape == (SIZE[1], SIZE[0], 4)
    depth = np.load(folder / rec["files"]["depth"])
    vis = np.load(folder / rec["files"]["visibility"])
    casc = np.load(folder / rec["files"]["cascade"])
    assert depth.shape == SIZE[::-1] and vis.shape == (1, *SIZE[::-1]) and casc.dtype == np.int8
    assert m["shadows"]["cascade_count"] == 4 and rec["camera"]["fov"] > 0
    assert not [n for n in os.listdir(folder) if n.startswith(batch.TEMP_PREFIX)], "no temporary files left behind"


def test_batch_is_deterministic(tmp_path):
    a = small_job(tmp_path, "a", shadows=wc.ShadowConfig(shadow_mode="pcss"), accumulate=2, seed=3)
    b = small_job(tmp_path, "b", shadows=wc.ShadowConfig(shadow_mode="pcss"), accumulate=2, seed=3)
    assert _files(tmp_path / "a") == _files(tmp_path / "b")
    assert _strip(a) == _strip(b)


def test_png_compression_changes_the_bytes_not_the_pixels(tmp_path):
    """The PNG files' zlib level (render_batch(png_compression=...)): the manifest records it; every level decodes
    to the same pixels (Pillow's decoder against the frame as rendered by a separate Renderer.render), a higher
    level gives smaller files; outputs written as npy only record no level."""
    runs = {level: small_job(tmp_path, f"l{level}", outputs=("color", "depth"), png_compression=level)
            for level in (0, 3, 9)}
    cam = camsets.orbit((0, 0.5, 0), 9.0, 4, aspect=SIZE[0] / SIZE[1])[1]
    sun = wc.DirectionalLight(direction=(-0.4, -1, -0.3))
    want = wc.Renderer(*SIZE).render(wc.demo_scene(), cam, [sun], frame_index=1).color
    sizes = {}
    for level, m in runs.items():
        assert m["png_compression"] == level
        rec = m["frame_records"][1]
        path = tmp_path / f"l{level}" / rec["files"]["color"]
        np.testing.assert_array_equal(np.asarray(Image.open(path)), want)
        sizes[level] = rec["checksums"][rec["files"]["color"]]["bytes"]
        depth = rec["files"]["depth"]  # npy: the level is the PNGs' alone
        assert rec["checksums"][depth] == runs[0]["frame_records"][1]["checksums"][depth]
    assert sizes[0] > sizes[3] > sizes[9], sizes
    assert small_job(tmp_path, "npy", outputs=("depth",))["png_compression"] is None


def test_depth_png16_format_records_its_scale(tmp_path):
    m = small_job(tmp_path, outputs=("depth",), formats={"depth": "png16"}, depth_png_scale=0.001)
    assert m["depth_png_scale_m"] == 0.001
    folder = tmp_path / "out"
    png = np.asarray(Image.open(folder / m["frame_records"][0]["files"]["depth"]))
    assert png.dtype == np.uint16 and png.max() > 1000  # millimetres: the scene is metres away


def test_interrupted_batch_keeps_finished_frames_and_resumes(tmp_path, monkeypatch):
    original = batch._Job.write

    def failing_write(self, index, frame, names):
        if index == 2:
            raise OSError("disk full (simulated)")
        return original(self, index, frame, names)

    monkeypatch.setattr(batch._Job, "write", failing_write)
    with pytest.raises(OSError, match="disk full"):
        small_job(tmp_path, writers=1)
    folder = tmp_path / "out"
    partial = json.loads((folder / "manifest.json").read_text())
    assert not partial["complete"]
    done = {r["index"] for r in partial["frame_records"]}
    assert 2 not in done and 0 in done
    for r in partial["frame_records"]:
        np.asarray(Image.open(folder / r["files"]["color"])).sum()  # every listed frame is complete on disk
    before = {n: os.stat(folder / n).st_mtime_ns for n in os.listdir(folder) if n.startswith("00000_")}
    monkeypatch.setattr(batch._Job, "write", original)
    m = small_job(tmp_path, resume=True)
    assert m["complete"] and m["completed_frames"] == 4
    after = {n: os.stat(folder / n).st_mtime_ns for n in before}
    assert before == after, "resume must not re-render finished frames"
    with pytest.raises(batch.BatchError, match="another output folder"):
        small_job(tmp_path, resume=True, size=(32, 24))



class _StopAfter(threading.Event):
    """A stop event that reads as set from its (n + 1)-th check on: render_batch checks it before each frame."""

    def __init__(self, n):
        super().__init__()
        self.left = n

    def is_set(self):
        self.left -= 1
        return self.left < 0


def test_a_stop_event_ends_the_job_between_frames_and_resume_finishes_it(tmp_path):
    """``stop`` (what the CLI's signal handler sets) stops the job before its next frame as Ctrl-C does: a
    BatchInterrupted, the frames before it complete and listed, and resume renders the same bytes as a run that
    was never stopped (tests/test_batch_signals.py drives the same through a real SIGINT)."""
    with pytest.raises(batch.BatchInterrupted) as stopped:
        small_job(tmp_path, stop=_StopAfter(2), writers=1)
    assert stopped.value.completed == 2
    folder = tmp_path / "out"
    partial = json.loads((folder / "manifest.json").read_text())
    assert not partial["complete"] and sorted(r["index"] for r in partial["frame_records"]) == [0, 1]
    assert small_job(tmp_path, resume=True)["complete"]
    resumed = {n: (folder / n).read_bytes() for n in sorted(os.listdir(folder)) if n[:5].isdigit()}
    small_job(tmp_path, name="whole")
    assert resumed == {n: (tmp_path / "whole" / n).read_bytes() for n in resumed}
    with pytest.raises(batch.BatchError, match="stop must be a threading.Event"):
        small_job(tmp_path / "bad", stop=True)

def test_batch_argument_errors(tmp_path):
    scene, cam = wc.demo_scene(), wc.Camera()
    with pytest.raises(batch.BatchError, match="outputs"):
        batch.render_batch(scene, [cam], [], outputs=("color", "specular"), out_dir=str(tmp_path), progress=False)
    with pytest.raises(batch.BatchError, match="formats"):
        batch.render_batch(scene, [cam], [], formats={"color": "jpg"}, out_dir=str(tmp_path), progress=False)
    with pytest.raises(batch.BatchError, match="cameras"):
        batch.render_batch(scene, [], [], out_dir=str(tmp_path), progress=False)
    with pytest.raises(batch.BatchError, match="light sets"):
        batch.render_batch(scene, [cam, cam], [[wc.DirectionalLight()]] * 3, out_dir=str(tmp_path), progress=False)
    with pytest.raises(batch.BatchError, match="writable"):
        batch.render_batch(scene, [cam], [], out_dir="/proc/wgpu-csm-cannot-write", progress=False)
    assert not os.listdir(tmp_path), "nothing written when the arguments are bad"


def run_cli(*args):
    return subprocess.run([sys.executable, "-m", "wgpu_csm", *args], cwd=ROOT, capture_output=True, text=True,
                          timeout=600)


def test_cli_render(tmp_path):
    out = tmp_path / "renders"
    p = run_cli("render", "--orbit", "3", "--size", "64x48", "--outputs", "color,depth,visibility", "--out", str(out),
                "--shadow", "shadow_mode=pcss", "--shadow", "cascade_count=3", "--no-progress")
    assert p.returncode == 0, p.stderr
    m = json.loads((out / "manifest.json").read_text())
    assert m["completed_frames"] == 3 and m["shadows"]["shadow_mode"] == "pcss" and m["shadows"]["cascade_count"] == 3
    p = run_cli("render", "--orbit", "3", "--size", "64x48", "--outputs", "color,depth,visibility", "--out", str(out),
                "--shadow", "shadow_mode=pcss", "--shadow", "cascade_count=3", "--no-progress", "--resume")
    assert p.returncode == 0 and "3 of 3" in p.stdout


def test_cli_camera_file(tmp_path):
    spec = {"cameras": [{"position": [0, 3, 8], "look_at": [0, 0.5, 0]}, {"position": [6, 2, 2], "yaw": 1.2}],
            "lights": [{"direction": [0.3, -1, 0.2], "intensity": 2.0}]}
    f = tmp_path / "cams.json"
    f.write_text(json.dumps(spec))
    p = run_cli("render", "--cameras", str(f), "--size", "48x32", "--out", str(tmp_path / "o"), "--no-progress")
    assert p.returncode == 0, p.stderr
    m = json.loads((tmp_path / "o" / "manifest.json").read_text())
    assert m["frames"] == 2 and m["frame_records"][0]["lights"][0]["intensity"] == 2.0


def test_cli_yaml_camera_file_with_per_frame_lights(tmp_path):
    pytest.importorskip("yaml", reason="PyYAML comes with the test extra")
    f = tmp_path / "cams.yaml"
    f.write_text("cameras:\n  - {position: [0, 3, 8], look_at: [0, 0.5, 0]}\n"
                 "lights:\n  - [{direction: [0.3, -1, 0.2]}]\n  - [{direction: [-0.3, -1, 0.2], intensity: 1.5}]\n")
    p = run_cli("render", "--cameras", str(f), "--size", "48x32", "--out", str(tmp_path / "o"), "--no-progress")
    assert p.returncode == 0, p.stderr
    m = json.loads((tmp_path / "o" / "manifest.json").read_text())
    assert m["frames"] == 2 and m["frame_records"][1]["lights"][0]["intensity"] == 1.5


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["missing.glb"], "not found"),
        (["--outputs", "color,specular"], "outputs"),
        (["--shadow", "cascade_count=9"], "cascade_count"),
        (["--shadow", "nonsense=1"], "unknown field"),
        (["--out", "/proc/wgpu-csm-cannot-write"], "writable"),
        (["--orbit", "2", "--random", "2"], "one camera set"),
        (["--png-compression", "10"], "--png-compression: must be an integer in [0, 9], got '10'"),
    ],
)
def test_cli_bad_input_is_one_clear_message(tmp_path, args, message):
    p = run_cli("render", "--size", "32x24", "--no-progress", *(["--out", str(tmp_path / "x")] if "--out" not in args
                                                               else []), *args)
    assert p.returncode != 0
    assert message in p.stderr and "Traceback" not in p.stderr, p.stderr


def test_cli_help_documents_render():
    p = run_cli("render", "--help")
    assert p.returncode == 0 and "--orbit" in p.stdout and "--resume" in p.stdout and "FIELD=VALUE" in p.stdout


def test_dask_local_cluster_matches_a_local_run(tmp_path):
    distributed = pytest.importorskip("distributed", reason="dask.distributed is part of the test extra")
    local = small_job(tmp_path, "local")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0",
                                  silence_logs=40) as cluster, distributed.Client(cluster) as client:
        remote = small_job(tmp_path, "dask", client=client, chunk_size=1)
    assert _files(tmp_path / "local") == _files(tmp_path / "dask")
    assert _strip(local) == _strip(remote)


def test_image_settings_reach_every_frame_and_the_manifest(tmp_path):
    # Judge: a Renderer made with the same settings renders frame 1 (frame_index 1) to the same bytes.
    image = {"msaa": 1, "environment": "hemisphere", "dither": False, "tonemap": "agx", "exposure_ev": 0.5}
    m = small_job(tmp_path, outputs=("color",), image=image)
    assert m["image"] == {**batch.image_record({}), **image}  # every setting recorded, the defaults filled in
    assert batch.image_record({})["msaa"] == 4 and batch.image_record({})["environment"] == "sky"
    scene, sun = wc.demo_scene(), wc.DirectionalLight(direction=(-0.4, -1.0, -0.3))
    cam = camsets.orbit((0, 0.5, 0), 9.0, 4, aspect=SIZE[0] / SIZE[1])[1]  # small_job's frame 1
    r = wc.Renderer(*SIZE, msaa=1, environment=None, dither=False, tonemap="agx", exposure_ev=0.5)
    want = r.render(scene, cam, [sun], shadows=wc.ShadowConfig(), frame_index=1).color
    got = np.asarray(Image.open(tmp_path / "out" / m["frame_records"][1]["files"]["color"]))
    np.testing.assert_array_equal(got, want)
    r.release()
    with pytest.raises(batch.BatchError, match="image settings"):
        small_job(tmp_path, outputs=("color",), image={**image, "msaa": 4}, resume=True)


@pytest.mark.parametrize("image, message", [
    ({"msaa": 2}, "msaa must be 1"),
    ({"environment": "studio"}, "environment must be 'sky', 'hemisphere' or None"),
    ({"environment": wc.Environment.uniform((1, 1, 1))}, "records it by name"),
    ({"tonemap": "filmic"}, "tonemap must be one of"),
    ({"exposure": 1.0, "exposure_ev": 1.0}, "not both"),
    ({"exposure_ev": 99}, "exposure_ev"),
    ({"gamma": 2.2}, "unknown setting"),
    ([("msaa", 1)], "must be a dict"),
])
def test_bad_image_settings_are_refused_before_any_file(tmp_path, image, message):
    with pytest.raises(batch.BatchError, match=message):
        small_job(tmp_path, image=image)
    assert not (tmp_path / "out").exists() or not os.listdir(tmp_path / "out")


def test_cli_image_flags(tmp_path):
    out = tmp_path / "renders"
    p = run_cli("render", "--orbit", "2", "--size", "64x48", "--out", str(out), "--msaa", "1",
                "--environment", "hemisphere", "--no-progress")
    assert p.returncode == 0, p.stderr
    m = json.loads((out / "manifest.json").read_text())
    assert m["image"]["msaa"] == 1 and m["image"]["environment"] == "hemisphere" and m["image"]["tonemap"] == "aces"
