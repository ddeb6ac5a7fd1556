"""Resume only what is the same job and verified on disk; temporary files of a killed job are cleaned; a full disk
is one message and leaves a consistent manifest; ``shadows=`` means what it means in Renderer.render."""

from __future__ import annotations

import errno
import hashlib
import json
import math
import os
import shutil

import numpy as np
import pytest

import wgpu_csm as wc
from wgpu_csm import batch, cli
from wgpu_csm import cameras as camsets

SIZE = (32, 24)


def job(folder, cams=None, lights=None, scene=None, **kw):
    """A 3-frame orbit of the demo scene, colour and depth at 32x24; keywords go to render_batch."""
    cams = cams if cams is not None else camsets.orbit((0, 0.5, 0), 9.0, 3, aspect=SIZE[0] / SIZE[1])
    lights = lights if lights is not None else [wc.DirectionalLight(direction=(-0.4, -1, -0.3))]
    args = dict(outputs=("color", "depth"), out_dir=str(folder), size=SIZE, progress=False)
    args.update(kw)
    return batch.render_batch(scene if scene is not None else wc.demo_scene(), cams, lights, **args)


def frame_files(folder):
    return {n: (folder / n).read_bytes() for n in sorted(os.listdir(folder)) if n[:5].isdigit()}


def verified(folder, manifest):
    """Every frame the manifest lists has files of its recorded size and SHA-256."""
    for rec in manifest["frame_records"]:
        for name, info in rec["checksums"].items():
            data = (folder / name).read_bytes()
            assert len(data) == info["bytes"] and hashlib.sha256(data).hexdigest() == info["sha256"], name
        assert sorted(rec["checksums"]) == sorted(batch._flat_files(rec["files"]))
    return True


@pytest.fixture(scope="module")
def done(tmp_path_factory):
    """One finished 3-frame job; tests copy it."""
    folder = tmp_path_factory.mktemp("done") / "out"
    manifest = job(folder)
    return folder, manifest


def copy_of(done, tmp_path):
    folder = tmp_path / "out"
    shutil.copytree(done[0], folder)
    return folder


def test_the_manifest_records_the_jobs_identity_and_checksums(done):
    folder, m = done
    assert m["version"] == batch.MANIFEST_VERSION and m["package_version"] == wc.__version__
    assert m["scene"]["sha256"] == batch.scene_digest(wc.demo_scene())
    assert len(m["frame_hashes"]["camera"]) == 3 == len(set(m["frame_hashes"]["camera"]))
    assert len(set(m["frame_hashes"]["lights"])) == 1
    assert verified(folder, m)
    assert m["last_run"] == {"rendered": 3, "kept": 0, "invalid": 0, "temporaries_removed": 0,
                           "previous_job_files_removed": 0}


def test_the_same_job_resumes_without_rendering(done, tmp_path):
    folder = copy_of(done, tmp_path)
    before = {n: os.stat(folder / n).st_mtime_ns for n in frame_files(folder)}
    m = job(folder, resume=True)
    assert m["complete"] and m["last_run"]["rendered"] == 0 and m["last_run"]["kept"] == 3
    assert before == {n: os.stat(folder / n).st_mtime_ns for n in before}


def moved_scene():
    s = wc.demo_scene()
    t = np.array(s.transforms[-1])
    t[1, 3] += 0.01
    s.set_transform(s.instance_count - 1, t)
    return s


def recoloured_scene():
    s = wc.demo_scene()
    s.materials[0].base_color = (0.1, 0.2, 0.3, 1.0)
    return s


ORBIT = dict(target=(0, 0.5, 0), radius=9.0, n=3)
OTHER_JOBS = [
    ("scene moved", dict(scene=moved_scene), "different scene"),
    ("material", dict(scene=recoloured_scene), "different scene"),
    ("fov", dict(cams=lambda: camsets.orbit(**ORBIT, fov=math.radians(30), aspect=4 / 3)),
     "the cameras of 3 frames differ, first frame 0's: fov 0.872665 -> 0.523599"),
    ("one camera", dict(cams=lambda: camsets.orbit(**ORBIT, aspect=4 / 3)[:2] + [wc.Camera(position=(0, 1, 9))]),
     "frame 2's camera differs: position"),
    ("sun", dict(lights=lambda: [wc.DirectionalLight(direction=(0.4, -1, -0.3))]),
     "the lights of 3 frames differ, first frame 0's: light 0: direction"),
    ("intensity", dict(lights=lambda: [wc.DirectionalLight(direction=(-0.4, -1, -0.3), intensity=2)]),
     "intensity 3 -> 2"),
    ("shadow field", dict(shadows=lambda: wc.ShadowConfig(cascade_count=3)),
     "shadow config differs (cascade_count 4 -> 3)"),
    ("no shadows", dict(shadows=lambda: None), "rendered with shadows, this job has none"),
    ("outputs", dict(outputs=lambda: ("color",)), "outputs was"),
    ("formats", dict(formats=lambda: {"depth": "png16"}), "formats was"),
    ("png compression", dict(png_compression=lambda: 9), "PNG compression was 3, this job has 9"),
    ("size", dict(size=lambda: (16, 12)), "size was [32, 24], this job has [16, 12]"),
    ("seed", dict(seed=lambda: 1), "seed was 0, this job has 1"),
    ("accumulate", dict(accumulate=lambda: 2), "accumulate was 1"),
    ("frames", dict(cams=lambda: camsets.orbit((0, 0.5, 0), 9.0, 4, aspect=4 / 3)),
     "frame count was 3, this job has 4"),
    ("model file", dict(scene_info=lambda: {"model": "duck.glb", "model_sha256": "ab" * 32}),
     "different model (no model file, sha256 None; this job's duck.glb has sha256 abababab"),
    # Found by an outside check: both were accepted; a multichannel EXR job resumed as separate files left the
    # separate ones of the first run beside them, and a transforms.json of the first run outlived --overwrite.
    ("exr multichannel", dict(exr_multichannel=lambda: True), "EXR multichannel was False, this job has True"),
    ("transforms json", dict(transforms_json=lambda: True), "transforms_json was False, this job has True"),
]


@pytest.mark.parametrize(("change", "message"), [c[1:] for c in OTHER_JOBS], ids=[c[0] for c in OTHER_JOBS])
def test_resume_refuses_another_jobs_folder_naming_what_differs(done, tmp_path, change, message):
    folder = copy_of(done, tmp_path)
    before = (folder / "manifest.json").read_bytes()
    kw = {k: v() for k, v in change.items()}
    with pytest.raises(batch.ResumeError) as err:
        job(folder, resume=True, **kw)
    assert message in str(err.value) and "another output folder" in str(err.value), str(err.value)
    assert (folder / "manifest.json").read_bytes() == before, "a refused resume writes nothing"


def test_another_frame_count_is_not_reported_as_an_edited_manifest(done, tmp_path):
    """A job of 2 frames over this 3-frame job's folder: the frame count differs, its frames in common are
    compared; the hashes are not called edited or truncated (they were, found by an outside check), unless they are:
    a manifest whose hash list does not match its own frame count."""
    folder = copy_of(done, tmp_path)
    two = camsets.orbit((0, 0.5, 0), 9.0, 3, aspect=SIZE[0] / SIZE[1])[:2]
    with pytest.raises(batch.ResumeError) as err:
        job(folder, cams=two, resume=True)
    assert "frame count was 3, this job has 2" in str(err.value) and "edited" not in str(err.value), str(err.value)
    manifest = json.loads((folder / "manifest.json").read_text())
    manifest["frame_hashes"]["camera"] = manifest["frame_hashes"]["camera"][:1]
    (folder / "manifest.json").write_text(json.dumps(manifest))
    with pytest.raises(batch.ResumeError, match=r"holds 1 camera hashes for its 3 frames \(edited or truncated\)"):
        job(folder, resume=True)


def test_resume_and_overwrite_together_are_refused(done, tmp_path):
    folder = copy_of(done, tmp_path)
    before = sorted(p.name for p in folder.iterdir())
    with pytest.raises(batch.BatchError, match="resume and overwrite: choose one"):
        job(folder, resume=True, overwrite=True)
    assert sorted(p.name for p in folder.iterdir()) == before


def test_resume_refuses_another_package_version(done, tmp_path, monkeypatch):
    folder = copy_of(done, tmp_path)
    monkeypatch.setattr(wc, "__version__", "9.9.9")
    with pytest.raises(batch.ResumeError, match="written by wgpu-csm 0.1.0, this is 9.9.9"):
        job(folder, resume=True)


def test_resume_renders_again_what_is_missing_resized_or_changed(done, tmp_path):
    folder = copy_of(done, tmp_path)
    original = frame_files(folder)
    (folder / "00000_color.png").unlink()                                              # missing
    (folder / "00001_depth.npy").write_bytes(original["00001_depth.npy"][:-7])          # another size
    flipped = bytearray(original["00002_color.png"])
    flipped[len(flipped) // 2] ^= 0xFF
    (folder / "00002_color.png").write_bytes(bytes(flipped))                            # same size, other bytes
    kept = os.stat(folder / "00001_color.png").st_mtime_ns
    m = job(folder, resume=True)
    assert m["complete"] and m["last_run"] == {"rendered": 3, "kept": 0, "invalid": 3, "temporaries_removed": 0,
                                              "previous_job_files_removed": 0}
    assert frame_files(folder) == original, "re-rendered frames are byte-identical"
    assert verified(folder, m)
    assert os.stat(folder / "00001_color.png").st_mtime_ns != kept, "the whole frame is rendered again"


def test_resume_keeps_the_verified_frames_and_renders_the_rest(done, tmp_path):
    folder = copy_of(done, tmp_path)
    original = frame_files(folder)
    (folder / "00001_color.png").write_bytes(b"not a png")
    m = job(folder, resume=True)
    assert m["last_run"]["kept"] == 2 and m["last_run"]["invalid"] == 1 and m["last_run"]["rendered"] == 1
    assert frame_files(folder) == original


def test_temporaries_of_a_killed_job_are_removed_on_resume_and_only_ours(done, tmp_path):
    folder = copy_of(done, tmp_path)
    ours = [f"{batch.TEMP_PREFIX}4242-0123abcd-00001_color.png", f"{batch.TEMP_PREFIX}7-deadbeef-manifest.json"]
    theirs = [".tmp-0123.png", "notes.txt", f"{batch.TEMP_PREFIX}notes.txt", "x.wgpu-csm-tmp-1-0123abcd-y"]
    for n in ours + theirs:
        (folder / n).write_bytes(b"partial")
    m = job(folder, resume=True)
    left = set(os.listdir(folder))
    assert not left & set(ours) and set(theirs) <= left
    assert m["last_run"]["temporaries_removed"] == 2 and m["last_run"]["kept"] == 3


class FullDisk:
    """Stands in for os.write: for files whose temporary name contains ``target``, writes ``partial`` bytes,
    then fails with ENOSPC (or, with ``zero``, makes no progress, which the writer also reads as a full disk)."""

    def __init__(self, target, partial=100, zero=False):
        self.target, self.partial, self.zero, self.hits = target, partial, zero, 0

    def __call__(self, fd, data):
        if self.target in os.readlink(f"/proc/self/fd/{fd}"):
            self.hits += 1
            if self.hits == 1 and self.partial:
                return os.write(fd, bytes(data[:self.partial]))  # a short write
            if self.zero:
                return 0
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return os.write(fd, data)


@pytest.mark.skipif(not os.path.isdir("/proc/self/fd"), reason="names the file being written through /proc")
@pytest.mark.parametrize("zero", [False, True], ids=["ENOSPC", "no-progress"])
def test_a_full_disk_is_one_message_and_resume_completes(done, tmp_path, monkeypatch, zero):
    folder = tmp_path / "out"
    disk = FullDisk("00001_depth", zero=zero)
    monkeypatch.setattr(batch, "_os_write", disk)
    with pytest.raises(batch.BatchWriteError) as err:
        job(folder, writers=0)
    assert err.value.errno == errno.ENOSPC and disk.hits >= 2
    assert str(err.value).startswith(f"No space left on device writing {folder}: 1 of 3 frames are complete")
    names = os.listdir(folder)
    assert not [n for n in names if n.startswith(batch.TEMP_PREFIX)], "no temporary file left"
    assert "00001_color.png" not in names and "00001_depth.npy" not in names, "no half-written frame"
    m = json.loads((folder / "manifest.json").read_text())
    assert [r["index"] for r in m["frame_records"]] == [0] and not m["complete"] and verified(folder, m)
    monkeypatch.setattr(batch, "_os_write", os.write)
    m = job(folder, resume=True)
    assert m["complete"] and m["last_run"]["kept"] == 1 and frame_files(folder) == frame_files(done[0])


@pytest.mark.skipif(not os.path.isdir("/proc/self/fd"), reason="names the file being written through /proc")
def test_a_full_disk_while_writing_the_manifest_keeps_the_previous_one(tmp_path, monkeypatch):
    folder = tmp_path / "out"
    real = batch._Manifest._write_locked
    calls = []

    def write_locked(self, complete=False):
        calls.append(complete)
        if len(calls) >= 2:  # the first write (identity, no frames) succeeds; later ones hit a full disk
            monkeypatch.setattr(batch, "_os_write", FullDisk("manifest.json", partial=0))
        real(self, complete)

    monkeypatch.setattr(batch._Manifest, "_write_locked", write_locked)
    with pytest.raises(batch.BatchWriteError, match=f"No space left on device writing {folder}"):
        job(folder, writers=1)
    m = json.loads((folder / "manifest.json").read_text())
    assert m["frame_records"] == [] and not m["complete"]
    assert not [n for n in os.listdir(folder) if n.startswith(batch.TEMP_PREFIX)]


@pytest.mark.skipif(not os.path.isdir("/proc/self/fd"), reason="names the file being written through /proc")
def test_the_cli_says_no_space_left_on_device(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(batch, "_os_write", FullDisk("00000_color"))
    rc = cli.main(["render", "--orbit", "2", "--size", "32x24", "--out", str(tmp_path / "o"), "--no-progress"])
    err = capsys.readouterr().err
    assert rc == 1 and f"error: No space left on device writing {tmp_path / 'o'}" in err and "requested" not in err


def test_the_cli_refuses_to_resume_another_model(tmp_path, capsys):
    import trimesh

    box, ball = tmp_path / "box.ply", tmp_path / "ball.ply"
    trimesh.creation.box((1, 1, 1)).export(box)
    trimesh.creation.icosphere(1).export(ball)
    out = str(tmp_path / "o")
    base = ["render", "--orbit", "2", "--size", "32x24", "--out", out, "--no-progress"]
    assert cli.main([*base, str(box)]) == 0
    m = json.loads((tmp_path / "o" / "manifest.json").read_text())
    assert m["scene"]["model"] == "box.ply" and m["scene"]["model_sha256"] == batch._file_sha256(str(box))
    capsys.readouterr()
    for extra, message in ((["--resume", str(ball)], "different model (box.ply, sha256"),
                           (["--resume", str(box), "--no-ground"], "scene ground was True, this job has False"),
                           (["--resume", str(box), "--sun", "100", "30"], "lights of 2 frames differ"),
                           (["--resume", str(box), "--elevation", "40"], "cameras of 2 frames differ"),
                           (["--resume", str(box), "--fov", "30"], "fov 0.872665 -> 0.523599"),
                           (["--resume", str(box), "--shadow", "pcf_radius=2"], "pcf_radius 1 -> 2"),
                           (["--resume", str(box), "--seed", "4"], "seed was 0, this job has 4")):
        assert cli.main([*base, *extra]) == 2
        err = capsys.readouterr().err
        assert "cannot resume" in err and message in err, err
    assert cli.main([*base, "--resume", str(box)]) == 0
    assert "wrote 0 frames (kept 2 verified" in capsys.readouterr().out


def test_scene_digest_sees_geometry_materials_textures_and_transforms_not_names():
    def scene(**kw):
        s = wc.Scene()
        mesh = wc.box(1.0)
        if kw.get("vertex"):
            positions = mesh.positions.copy()
            positions[0, 0] += 1e-6
            mesh = wc.Mesh(positions, mesh.indices, mesh.normals, mesh.uvs)
        tex = np.zeros((2, 2, 4), np.uint8)
        if kw.get("texel"):
            tex[1, 1, 0] = 1
        mat = wc.Material(base_color=(0.5, 0.5, 0.5, 1.0), base_color_texture=tex, name=kw.get("name", "m"),
                          roughness=kw.get("roughness", 0.6))
        t = np.eye(4)
        t[0, 3] = kw.get("x", 0.0)
        s.add(mesh, mat, t)
        return s

    ref = batch.scene_digest(scene())
    assert batch.scene_digest(scene()) == ref and batch.scene_digest(scene(name="other")) == ref
    for change in ({"vertex": True}, {"texel": True}, {"roughness": 0.7}, {"x": 1e-9}):
        assert batch.scene_digest(scene(**change)) != ref, change


def test_shadows_has_the_renderers_meaning_and_config_is_deprecated(tmp_path):
    one = [wc.Camera(position=(0, 2, 8))]
    assert job(tmp_path / "a", cams=one)["shadows"]["cascade_count"] == 4, "omitted: ShadowConfig()"
    assert job(tmp_path / "b", cams=one, shadows=None)["shadows"] is None, "None: no shadows"
    assert job(tmp_path / "c", cams=one, shadows=wc.ShadowConfig(cascade_count=2))["shadows"]["cascade_count"] == 2
    with pytest.warns(DeprecationWarning, match="config=.*deprecated.*shadows="):
        assert job(tmp_path / "d", cams=one, config=None)["shadows"]["cascade_count"] == 4, "old: None = default"
    with pytest.warns(DeprecationWarning):
        assert job(tmp_path / "e", cams=one, config=False)["shadows"] is None
    with pytest.warns(DeprecationWarning), pytest.raises(batch.BatchError, match="not both"):
        job(tmp_path / "f", cams=one, config=wc.ShadowConfig(), shadows=None)
    with pytest.raises(batch.BatchError, match="shadows must be a ShadowConfig or None"):
        job(tmp_path / "g", cams=one, shadows="pcf")
    assert frame_files(tmp_path / "a") == frame_files(tmp_path / "d")
    assert frame_files(tmp_path / "b") == frame_files(tmp_path / "e")


def test_a_corrupt_manifest_of_the_same_job_is_refused(done, tmp_path):
    folder = copy_of(done, tmp_path)
    m = json.loads((folder / "manifest.json").read_text())
    m["frame_records"][1]["index"] = 7
    (folder / "manifest.json").write_text(json.dumps(m))
    with pytest.raises(batch.ResumeError, match=r"frame_records\[1\] has index 7, outside \[0, 2\]"):
        job(folder, resume=True)
    del m["frame_records"][1]["index"]
    (folder / "manifest.json").write_text(json.dumps(m))
    with pytest.raises(batch.ResumeError, match=r"frame_records\[1\] has no integer 'index'"):
        job(folder, resume=True)


def test_render_batch_cameras_and_lights_of_the_wrong_type_are_named(tmp_path):
    """lights=None raised a bare "'NoneType' object is not iterable" (Renderer.render names it)."""
    for cams, lights, message in ((None, [], "cameras must be a list of wgpu_csm.Camera, got NoneType"),
                                  ([wc.Camera()], None, r"lights must be a list of wgpu_csm.DirectionalLight \(\[\] "
                                                        r"for none, or one list a frame\), got NoneType"),
                                  ([wc.Camera()], "sun", "lights must be a list .* got str")):
        with pytest.raises(batch.BatchError, match=message):
            batch.render_batch(wc.demo_scene(), cams, lights, out_dir=str(tmp_path / "o"), size=SIZE, progress=False)
    assert not (tmp_path / "o").exists()
    m = batch.render_batch(wc.demo_scene(), wc.Camera(), wc.DirectionalLight(), out_dir=str(tmp_path / "one"),
                           size=SIZE, progress=False)  # a single camera and a single light are taken as lists
    assert m["complete"] and m["frames"] == 1


@pytest.mark.parametrize(("kw", "message"), [
    (dict(size=(0, 24)), r"size: width must be an integer in \[1, 8192\], got 0"),
    (dict(size=640), r"size must be \(width, height\)"),
    (dict(outputs=("color", "color")), "'color' more than once"),
    (dict(formats=["png16"]), "formats must be a dict"),
    (dict(accumulate=0), r"accumulate must be an integer in \[1, 1024\]"),
    (dict(seed=-1), "seed must be an integer >= 0"),
    (dict(seed=2**32 - 2), r"seed must be an integer in \[0, 4294967295\] with accumulate=1 .*got 4294967296 "
                           r"\(frame 2's seed, 4294967294 \+ 2\)"),
    (dict(seed=np.int32(2**31 - 1)), None),  # numpy's int32: seed + 2 must not wrap
    (dict(depth_png_scale=float("nan")), "depth_png_scale must be a finite number > 0"),
    (dict(writers=-1), r"writers must be an integer in \[0, 64\]"),
    (dict(png_compression=10), r"png_compression must be an integer in \[0, 9\] \(zlib level\), got 10"),
    (dict(png_compression=True), r"png_compression must be an integer in \[0, 9\]"),
    (dict(chunk_size=0), "chunk_size must be an integer >= 1"),
    (dict(scene_info={"sha256": "x"}), "scene_info must be a dict"),
    (dict(scene_info={"model": object()}), "scene_info must be JSON-serialisable"),
    (dict(shadows="pcss"), "shadows must be a ShadowConfig or None"),
], ids=lambda v: next(iter(v)) if isinstance(v, dict) else "")
def test_render_batch_argument_errors_name_the_argument(tmp_path, kw, message):
    if message is None:  # valid after all
        assert job(tmp_path / "out", **kw)["complete"]
        return
    with pytest.raises(batch.BatchError, match=message):
        job(tmp_path / "out", **kw)
    assert not (tmp_path / "out").exists(), "nothing is created for bad arguments"


@pytest.mark.parametrize("array", [np.zeros((48, 64), np.float32), np.arange(24, dtype=np.int8).reshape(2, 3, 4),
                                   np.ones((1, 5, 7), np.float32)[:, :, ::2]], ids=["f32", "i8", "strided"])
def test_npy_files_hold_exactly_what_np_save_writes(tmp_path, array):
    import io

    buf = io.BytesIO()
    np.save(buf, array)
    info = batch._atomic_write(str(tmp_path / "a.npy"), batch._npy_chunks(array))
    assert (tmp_path / "a.npy").read_bytes() == buf.getvalue()
    assert info == {"bytes": len(buf.getvalue()), "sha256": hashlib.sha256(buf.getvalue()).hexdigest()}


def test_resume_refuses_frames_of_another_adapter(done, tmp_path):
    """Another GPU or driver renders other bytes, so a folder rendered on one is not resumed on another: the error
    names both adapters, and nothing is written. The same adapter (the recorded summary) resumes."""
    folder = copy_of(done, tmp_path)
    path = folder / "manifest.json"
    m = json.loads(path.read_text())
    assert m["adapter"] and m["adapter"] != batch.DASK_ADAPTER
    ours = m["adapter"]
    m["adapter"] = "Some GPU / Vulkan / driver 1.0"
    path.write_text(json.dumps(m))
    before = path.read_bytes()
    with pytest.raises(batch.ResumeError, match="rendered on 'Some GPU / Vulkan / driver 1.0', this renderer") as err:
        job(folder, resume=True)
    assert ours in str(err.value)
    assert path.read_bytes() == before, "a refused resume writes nothing"
    m["adapter"] = ours
    path.write_text(json.dumps(m))
    assert job(folder, resume=True)["last_run"]["kept"] == m["frames"]


@pytest.mark.parametrize("kind", ["camera", "lights"])
def test_resume_refuses_a_manifest_whose_frame_hashes_were_cut(done, tmp_path, kind):
    """Identity is per frame: a manifest whose hash list was emptied or cut must not pass for any job's (before,
    only the frames both lists held were compared, so an emptied list let another camera set's frames be kept)."""
    folder = copy_of(done, tmp_path)
    path = folder / "manifest.json"
    m = json.loads(path.read_text())
    for cut in ([], m["frame_hashes"][kind][:2]):
        m["frame_hashes"][kind] = cut
        path.write_text(json.dumps(m))
        with pytest.raises(batch.ResumeError, match=f"holds {len(cut)} {kind} hashes for its 3 frames"):
            job(folder, resume=True)


@pytest.mark.parametrize(("field", "value"), [("camera", {"position": [99, 99, 99]}), ("lights", []),
                                              ("camera_conventions", None)])
def test_resume_renders_again_a_frame_whose_record_was_edited(done, tmp_path, field, value):
    """A frame is kept only with the record this job writes for it: an edited camera or light record (whose
    files still match their checksums) is rendered again and its record rewritten, not trusted and written back."""
    folder = copy_of(done, tmp_path)
    original = frame_files(folder)
    path = folder / "manifest.json"
    m = json.loads(path.read_text())
    good = next(r for r in m["frame_records"] if r["index"] == 1)[field]
    next(r for r in m["frame_records"] if r["index"] == 1)[field] = value
    path.write_text(json.dumps(m))
    m = job(folder, resume=True)
    assert m["complete"] and m["last_run"]["kept"] == 2 and m["last_run"]["invalid"] == 1
    assert next(r for r in m["frame_records"] if r["index"] == 1)[field] == good
    assert frame_files(folder) == original


def test_a_second_job_on_a_folder_in_use_is_refused(tmp_path):
    """Two jobs writing one folder overwrote each other's frames and both reported success (found by an outside
    robustness check): a job holds an exclusive lock on its folder (flock on the folder itself, released when its
    process ends however it ends), and a second job is refused before it writes anything."""
    folder = tmp_path / "out"
    folder.mkdir()
    held = batch._lock_folder(str(folder))
    try:
        with pytest.raises(batch.BatchError, match="being written by another wgpu-csm job"):
            job(folder)
        assert not list(folder.iterdir()), "the refused job wrote nothing (and the lock is no file)"
    finally:
        held.close()
    m = job(folder)  # the lock is free again
    assert m["complete"]


def test_a_job_started_over_a_folder_removes_the_previous_jobs_files(tmp_path):
    """Without resume, a folder holding another job is refused unless overwrite=True (a quick run into the CLI's
    default folder would otherwise lose an earlier job), and the same job starts over. Starting over removes the
    previous job's frames and its transforms.json: its frames beyond the new count, its outputs the new job does not
    write and its transforms.json were left beside the new frames (found by an outside check: a transforms.json of 4
    frames at fov 50 pointing at 2 new fov-30 images). Only regular files the old manifest lists, of our names,
    and a transforms.json that job wrote are removed: a file of the user's stays, and so does a frame-named file
    the manifest does not list, a link, and a folder."""
    folder = tmp_path / "out"
    cams4 = camsets.orbit((0, 0.5, 0), 9.0, 4, aspect=SIZE[0] / SIZE[1])
    job(folder, cams=cams4, transforms_json=True)
    assert (folder / "transforms.json").is_file() and (folder / "00003_depth.npy").is_file()
    (folder / "notes.txt").write_text("mine")
    (folder / "00009_color.png").write_bytes(b"not listed")
    before = sorted(os.listdir(folder))
    cams2 = camsets.orbit((0, 0.5, 0), 9.0, 2, aspect=SIZE[0] / SIZE[1])
    with pytest.raises(batch.BatchError, match=r"holds the frames of another wgpu-csm job \(frame count was 4, this "
                                               r"job has 2.*overwrite=True \(--overwrite\) removes them"):
        job(folder, cams=cams2, outputs=("color",))
    assert sorted(os.listdir(folder)) == before, "a refused job changes nothing"
    manifest = job(folder, cams=cams2, outputs=("color",), overwrite=True)
    assert manifest["last_run"]["previous_job_files_removed"] == 4 * 2 + 1
    assert sorted(os.listdir(folder)) == ["00000_color.png", "00001_color.png", "00009_color.png", "manifest.json",
                                          "notes.txt"]
    assert verified(folder, manifest)
    # The same job started again (no resume) starts over without overwrite; a transforms.json it did not write,
    # names outside the folder or of other patterns, a link and a folder of a listed name are left alone.
    (folder / "transforms.json").write_text("{}")
    outside = tmp_path / "precious.png"
    outside.write_bytes(b"keep")
    doc = json.loads((folder / "manifest.json").read_text())
    doc["frame_records"][0]["files"]["color"] = "../precious.png"
    doc["frame_records"][1]["files"]["color"] = "notes.txt"
    doc["frame_records"][1]["files"]["depth"] = "00001_color.png\n"
    (folder / "manifest.json").write_text(json.dumps(doc))
    os.symlink(outside, folder / "00007_color.png")
    (folder / "00008_color.png").mkdir()
    doc["frame_records"][0]["files"]["depth"] = ["00007_color.png", "00008_color.png"]
    (folder / "manifest.json").write_text(json.dumps(doc))
    manifest = job(folder, cams=cams2, outputs=("color",))
    assert manifest["last_run"]["previous_job_files_removed"] == 0
    assert outside.read_bytes() == b"keep" and (folder / "notes.txt").read_text() == "mine"
    assert (folder / "transforms.json").read_text() == "{}" and (folder / "00008_color.png").is_dir()
    assert os.path.islink(folder / "00007_color.png")


def test_the_cli_refuses_another_jobs_folder_without_overwrite(tmp_path, capsys):
    out = str(tmp_path / "renders")
    base = ["render", "--size", "32x24", "--out", out, "--no-progress"]
    assert cli.main([*base, "--orbit", "3"]) == 0
    assert cli.main([*base, "--orbit", "1"]) == 2
    err = capsys.readouterr().err
    assert "holds the frames of another wgpu-csm job" in err and "--overwrite" in err, err
    assert sorted(os.listdir(out)) == ["00000_color.png", "00001_color.png", "00002_color.png", "manifest.json"]
    assert cli.main([*base, "--orbit", "1", "--overwrite"]) == 0
    assert "removed 3 file(s) of the folder's previous job" in capsys.readouterr().out
    assert sorted(os.listdir(out)) == ["00000_color.png", "manifest.json"]


def test_a_hand_edited_shadow_record_is_named_on_resume(done, tmp_path):
    """A manifest whose shadows record was replaced by a string was refused as 'shadow config differs ()', naming
    nothing (found by an outside check)."""
    folder = copy_of(done, tmp_path)
    doc = json.loads((folder / "manifest.json").read_text())
    doc["shadows"] = "junk"
    (folder / "manifest.json").write_text(json.dumps(doc))
    with pytest.raises(batch.ResumeError, match=r"shadow config differs \(its record is 'junk'\)"):
        job(folder, resume=True)


@pytest.mark.parametrize("manifest", [
    b'{"app": "someone else\'s", "files": []}',  # another program's manifest.json
    b'{"version": 1, "frames": 3}',  # an older wgpu-csm manifest, which cannot be verified
    None,  # this job's own, cut short
], ids=["foreign", "old version", "truncated"])
def test_a_manifest_that_is_not_a_current_one_of_ours_is_refused_without_overwrite(done, tmp_path, manifest):
    # Found by an outside check: each was replaced in silence by a new job (exit 0), and the truncated one's frames
    # 2-4 stayed beside the new job's two.
    folder = copy_of(done, tmp_path)
    path = folder / "manifest.json"
    path.write_bytes(manifest if manifest is not None else path.read_bytes()[:200])
    (folder / "notes.txt").write_text("mine")
    before = sorted(os.listdir(folder))
    two = camsets.orbit((0, 0.5, 0), 9.0, 2, aspect=SIZE[0] / SIZE[1])
    with pytest.raises(batch.BatchError, match=r"holds a manifest this job cannot read as its own.*--overwrite"):
        job(folder, cams=two, outputs=("color",))
    assert sorted(os.listdir(folder)) == before, "a refused job changes nothing"
    m = job(folder, cams=two, outputs=("color",), overwrite=True)
    assert m["last_run"]["previous_job_files_removed"] == 3 * 2  # the frame-named files that were there
    assert sorted(os.listdir(folder)) == ["00000_color.png", "00001_color.png", "manifest.json", "notes.txt"]
    assert verified(folder, m)


def test_exr_files_are_encoded_beside_the_job_and_a_failed_exr_write_is_a_disk_error(tmp_path, monkeypatch):
    # Found by an outside check: the EXR encoder's temporaries went to $TMPDIR, where a killed job left them (the
    # resume cleans only its folder), and a full disk there raised OpenEXR's own error: exit 3, 'no adapter'.
    import tempfile

    from wgpu_csm import exr

    elsewhere = tmp_path / "tmpdir"
    elsewhere.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(elsewhere))
    folder = tmp_path / "out"
    m = job(folder, outputs=("color", "depth"), formats={"depth": "exr"})
    assert verified(folder, m) and os.listdir(elsewhere) == []
    z = exr.read_exr(str(folder / "00001_depth.exr"))["Z"]
    assert z.shape == (SIZE[1], SIZE[0]) and np.isfinite(z).any()
    real_write = exr.write_exr

    def full(path, channels):
        real_write(path, channels)  # a partial file, then the bindings' own error
        raise RuntimeError(f'Failed to write pixel data to image file "{path}". No space left on device.')

    monkeypatch.setattr(exr, "write_exr", full)
    shutil.rmtree(folder)
    with pytest.raises(batch.BatchWriteError, match="No space left on device writing") as err:
        job(folder, outputs=("color", "depth"), formats={"depth": "exr"})
    assert err.value.errno == errno.ENOSPC
    assert not [n for n in os.listdir(folder) if n.startswith(batch.TEMP_PREFIX)], "no temporary left behind"
    monkeypatch.setattr(exr, "write_exr", real_write)
    m = job(folder, outputs=("color", "depth"), formats={"depth": "exr"}, resume=True)
    assert verified(folder, m) and m["last_run"]["rendered"] == 3
