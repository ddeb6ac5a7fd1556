"""Where a frame's CPU time goes on lavapipe, sampled rather than cut (issue 10): bench_matched.py's scene and
configurations, one child process each under ``perf record``.

The child renders warm-up frames, then ``--frames`` timed frames, and at the end copies llvmpipe's JIT code (the
compiled shaders: anonymous executable mappings of its own memory, ``/proc/self/mem``) to files. Samples inside the
timed window (``perf record -k CLOCK_MONOTONIC``: the child's ``time.monotonic`` bounds are perf's timestamps) are
attributed to

- threads: ``python`` (the Python thread; lavapipe runs the vertex stage, primitive setup and binning on the thread
  that submits) and ``llvmpipe-N`` (the rasterizer's workers: fragment shaders, depth tests, tile work);
- libraries (``[JIT]`` for shader code, ``libvulkan_lvp.so`` for lavapipe's C code, libpython, libc, ...);
- within the JIT code, each mapping of code (llvmpipe puts each compiled function, or a few, in its own pages), with
  its size and the gather instructions (``vpgatherdd``) and calls it holds, which tell the forward fragment shader
  (the largest hot mapping, with calls to its texture functions) and the texture functions (a few gathers each)
  apart. ``--annotate DIR`` writes each hot mapping's disassembly (``objdump``) with samples per instruction.

Figures are CPU milliseconds per frame (samples x sampling period), so they add up over both cores; the wall time
per frame is printed beside them. Needs ``perf`` (Debian: linux-perf) and ``objdump`` (binutils); the machine is
shared, so compare configurations from the same run.

Run: ``.venv/bin/python benchmarks/perf_profile.py [--configs off,pcf_redrawn] [--frames 150] [--n 100]
[--annotate /tmp/asm]``.
"""

from __future__ import annotations

import argparse
import collections
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)

CONFIGS = {  # short name -> bench_matched.ours_configs row
    "off": "ours shadows off",
    "hard": "ours hard, 4 cascades",
    "hard_redrawn": "ours hard, 4 cascades, maps redrawn",
    "pcf": "ours PCF r=1, 4 cascades",
    "pcf_redrawn": "ours PCF r=1, 4 cascades, maps redrawn",
    "still": "ours PCF r=1, 4 cascades, still camera",
    "pcss": "ours PCSS medium, 4 cascades",
}
FREQUENCY = 2000  # samples a second per thread (perf -F)


def compiled_code() -> list[tuple[int, bytes]]:
    """This process's anonymous executable mappings (llvmpipe's compiled shaders), as (start address, bytes)."""
    regions = []
    with open("/proc/self/maps") as maps, open("/proc/self/mem", "rb") as mem:
        for line in maps:
            fields = line.split()
            if not fields[1].startswith("r-x") or len(fields) > 5:  # executable and anonymous (no backing file)
                continue
            lo, hi = (int(x, 16) for x in fields[0].split("-"))
            if hi - lo > 64 << 20:
                continue
            try:
                mem.seek(lo)
                regions.append((lo, mem.read(hi - lo)))
            except OSError:
                continue
    return regions


def child(config: str, n: int, frames: int, prefix: str) -> None:
    """Render ``frames`` frames of ``config`` after warm-up; write the timed window and the JIT code by ``prefix``."""
    sys.path.insert(0, HERE)
    sys.path.insert(0, ROOT)
    import bench_matched as bm

    import wgpu_csm as wc

    scene = bm.ours_scene(bm.scene_arrays(n))
    rows = {name: (cfg, motion) for name, cfg, motion in bm.ours_configs()}
    cfg, motion = rows[CONFIGS[config]]
    frame = bm.ours_runner(scene, wc.Renderer(**bm.MATCHED), cfg, motion, 1280, 720)
    for _ in range(6):
        frame()
    t0, c0 = time.monotonic(), time.process_time()
    for _ in range(frames):
        frame()
    t1, c1 = time.monotonic(), time.process_time()
    regions = []
    for lo, code in compiled_code():
        path = f"{prefix}.{lo:x}.bin"
        with open(path, "wb") as f:
            f.write(code)
        regions.append((lo, lo + len(code), path))
    with open(prefix + ".json", "w") as f:
        json.dump({"window": [t0, t1], "cpu_s": c1 - c0, "frames": frames, "regions": regions, "pid": os.getpid()},
                  f)


SAMPLE = re.compile(r"^\s*(\S+)\s+(\d+)\s+(\d+\.\d+):\s+([0-9a-f]+)\s+\((.*)\)\s*$")


def library(dso: str) -> str:
    name = os.path.basename(dso)
    if dso.startswith("[JIT]") or dso == "[unknown]" or (name.startswith("perf-") and name.endswith(".map")):
        return "[JIT]"  # perf names code without a file after the JIT map it looked for
    return name


def disassemble(lo: int, path: str) -> list[tuple[int, str]]:
    out = subprocess.run(["objdump", "-D", "-b", "binary", "-mi386:x86-64", f"--adjust-vma={lo}", path],
                         capture_output=True, text=True, check=True).stdout
    rows = []
    for line in out.splitlines():
        head, _, rest = line.strip().partition(":")
        try:
            rows.append((int(head, 16), rest))
        except ValueError:
            continue
    return rows


def profile(config: str, n: int, frames: int, workdir: str, annotate: str | None) -> None:
    prefix = os.path.join(workdir, config)
    data = prefix + ".perf"
    subprocess.run(["perf", "record", "-q", "-F", str(FREQUENCY), "-k", "CLOCK_MONOTONIC", "-o", data,
                    sys.executable, os.path.abspath(__file__), "--child", config, str(n), str(frames), prefix],
                   check=True)
    meta = json.load(open(prefix + ".json"))
    t0, t1 = meta["window"]
    script = subprocess.run(["perf", "script", "-i", data, "-F", "comm,tid,time,ip,dso"], capture_output=True,
                            text=True, check=True).stdout
    by_thread, by_library = collections.Counter(), collections.Counter()
    jit_ips = collections.Counter()
    total = 0
    for line in script.splitlines():
        m = SAMPLE.match(line)
        if not m or not t0 <= float(m.group(3)) <= t1:
            continue
        comm, tid, ip, dso = m.group(1), int(m.group(2)), int(m.group(4), 16), library(m.group(5))
        if comm.startswith("llvmpipe"):
            thread = "llvmpipe workers"
        else:
            thread = "main thread" if tid == meta["pid"] else f"{comm} (other threads)"
        total += 1
        by_thread[thread] += 1
        by_library[(thread, dso)] += 1
        if dso == "[JIT]":
            jit_ips[ip] += 1
    ms = 1e3 / FREQUENCY / frames  # CPU ms per frame of one sample
    wall = (t1 - t0) / frames * 1e3
    print(f"\n## {config} (N={n}): {frames} frames, wall {wall:.1f} ms a frame, "
          f"{meta['cpu_s'] / frames * 1e3:.1f} CPU ms a frame (process_time), {total * ms:.1f} sampled")
    print("| thread | CPU ms / frame |\n|---|---|")
    for thread, count in by_thread.most_common():
        print(f"| {thread} | {count * ms:.1f} |")
    print("| thread | library | CPU ms / frame |\n|---|---|---|")
    for (thread, dso), count in by_library.most_common(10):
        print(f"| {thread} | {dso} | {count * ms:.1f} |")
    per_region = collections.Counter()
    regions = meta["regions"]
    for ip, count in jit_ips.items():
        for lo, hi, path in regions:
            if lo <= ip < hi:
                per_region[(lo, hi, path)] += count
                break
    print("| JIT mapping | KiB | gathers | calls | CPU ms / frame |\n|---|---|---|---|---|")
    for (lo, hi, path), count in per_region.most_common(6):
        rows = disassemble(lo, path)
        gathers = sum("vpgatherdd" in r or "vgatherdps" in r for _, r in rows)
        calls = sum("\tcall " in r or " call " in r for _, r in rows)
        print(f"| {lo:#x} | {(hi - lo) // 1024} | {gathers} | {calls} | {count * ms:.1f} |")
        if annotate:
            os.makedirs(annotate, exist_ok=True)
            with open(os.path.join(annotate, f"{config}.{lo:x}.asm"), "w") as f:
                for addr, text in rows:
                    f.write(f"{jit_ips.get(addr, 0):6d} {addr:x}:{text}\n")


def main(argv=None) -> int:
    if argv is None and len(sys.argv) > 1 and sys.argv[1] == "--child":
        _, _, config, n, frames, prefix = sys.argv
        child(config, int(n), int(frames), prefix)
        return 0
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--configs", default="off,pcf_redrawn", help=f"comma-separated, of {', '.join(CONFIGS)}")
    ap.add_argument("--frames", type=int, default=150)
    ap.add_argument("--n", type=int, default=100)
    ap.add_argument("--annotate", default=None, help="folder for the hot mappings' annotated disassembly")
    args = ap.parse_args(argv)
    configs = args.configs.split(",")
    unknown = [c for c in configs if c not in CONFIGS]
    if unknown:
        ap.error(f"--configs: unknown {unknown}; valid: {', '.join(CONFIGS)}")
    if args.frames < 1 or args.n < 1:
        ap.error("--frames and --n must be at least 1")
    for tool in ("perf", "objdump"):
        if shutil.which(tool) is None:
            ap.error(f"needs {tool!r} on PATH (Debian: linux-perf, binutils)")
    with tempfile.TemporaryDirectory() as workdir:
        for config in configs:
            profile(config, args.n, args.frames, workdir, args.annotate)
    return 0


if __name__ == "__main__":
    sys.exit(main())
