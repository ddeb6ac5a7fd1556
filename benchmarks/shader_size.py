"""How much machine code lavapipe compiles for each variant of this checkout (issue 10): a count that does not
drift with the machine's load, to try shader rewrites with before timing them.

On lavapipe a fragment shader's cost follows its length: it runs every instruction of both sides of a branch at every
pixel (docs/design.md, "Pipeline specialisation"), so what a rewrite adds to or takes from the forward shader shows in
the x86 code llvmpipe compiles for it. For each variant of a VARIANTS file (the format of ``ab_variants.py``) and each
configuration, a fresh process imports the patched package, renders bench_matched.py's scene for ``--frames`` frames
(18 by default: a whole cycle of the depth epochs, so that every caster pipeline is made) and counts the instructions
in llvmpipe's compiled code (the process's anonymous executable mappings, disassembled with ``objdump``; the zero
padding of the mappings left out). It prints the total and its difference from the first variant: everything but the
patched shaders compiles the same in every variant, so the difference is the patch's. Several shaders can share one
mapping, so the total, not any one mapping, is what compares.

What a count leaves out: memory traffic (PCF's first gather costs ~5 ms a frame for the texels it reads, not for its
few instructions: ``variants/lookup_breakdown.py``), and loops that run a number of times set per pixel (PCSS's
filter). Time what a count shows promising with ``ab_variants.py``.

Measured on b0674d4 (Mesa 22.3.6, LLVM 15; all compiled code after 18 frames, of which the forward shader is about
3,400 instructions with PCF and 2,200 without shadows; the rows whose maps are redrawn also compile every depth
epoch's caster pipelines):

- PCF with the maps redrawn 28,565, hard with the maps redrawn 28,447, PCSS (maps kept) 9,696, shadows off 3,635.
- ``variants/lookup_breakdown.py``: the lookup gone -1,229; its setup alone -306; one gather -118 (whatever texels
  it reads: the fixed UV -126).
- ``variants/lookup_setup_parts.py``, from the setup alone: the cascade made a constant -261, no distance fade
  -114, a constant light-space normal -105, no receiver plane -173, no receiver offset -77, all five -656. So the
  setup's ~950 instructions are spread over its parts; none is most of it.
- ``variants/lookup_constants.py`` (a layer's numbers worked out once per frame on the CPU): PCF +72, PCSS +221,
  hard +63; timed 0.94-1.00x (maps redrawn), 0.93-1.04x (still camera), 0.96-1.00x (PCSS). The arithmetic it saves
  is cheap; reading more components at the pixel's own layer (llvmpipe loads each lane's value on its own, about 20
  instructions a component) costs as much.
- ``variants/lookup_forms.py``: the layer's numbers read at the four constant layers and chosen with ``select``
  +1,074; every cascade's coordinates as vertex-stage varyings with the receiver plane from their derivatives +378
  (the forward shader 128 shorter, the vertex shader 506 longer: the shadow-free frame's +506 is the vertex shader
  alone).

Run: ``.venv/bin/python benchmarks/shader_size.py benchmarks/variants/lookup_breakdown.py [--configs pcf_redrawn]
[--frames 18] [--n 100]``. Needs ``objdump`` (Debian: binutils).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

from perf_profile import compiled_code  # noqa: E402

PADDING = "add    %al,(%rax)"  # how objdump reads the zero bytes after a mapping's code


def instruction_count(code: bytes) -> int:
    """x86-64 instructions in ``code``, without the zero padding."""
    with tempfile.NamedTemporaryFile(suffix=".bin") as f:
        f.write(code)
        f.flush()
        text = subprocess.run(["objdump", "-D", "-b", "binary", "-mi386:x86-64", f.name], capture_output=True,
                              text=True, check=True).stdout
    count = 0
    for line in text.splitlines():
        parts = line.split("\t")
        # "  addr:\tbytes\tmnemonic operands"; a line of bytes alone continues the instruction before it
        if len(parts) >= 3 and parts[0].strip().endswith(":") and parts[2].strip() and PADDING not in parts[2]:
            count += 1
    return count


def child(variants_file: str, name: str, config: str, n: int, frames: int, w: int, h: int) -> None:
    """Render ``frames`` frames of ``config`` with variant ``name``; print the instruction total as JSON."""
    import ab_variants
    import bench_matched as bm
    from ab_versions import CONFIGS

    patches = ab_variants.load_variants(variants_file)[name]
    tmp = tempfile.mkdtemp(prefix="wgpu_csm_size_")
    try:
        lib = ab_variants.import_variant(0, patches, tmp)
        rows = {row: (cfg, motion) for row, cfg, motion in bm.ours_configs(lib)}
        cfg, motion = rows[CONFIGS[config]]
        scene = bm.ours_scene(bm.scene_arrays(n), lib)
        frame = bm.ours_runner(scene, lib.Renderer(w, h, **bm.MATCHED), cfg, motion, w, h, lib)
        for _ in range(frames):
            frame()
        total = sum(instruction_count(code) for _, code in compiled_code())
        if total == 0:
            raise SystemExit("no compiled shader code in this process: the count is of the code lavapipe compiles, "
                             "and this adapter is not lavapipe")
        print(json.dumps(total))
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def main(argv=None) -> int:
    if argv is None and len(sys.argv) > 1 and sys.argv[1] == "--child":
        _, _, variants_file, name, config, n, frames, w, h = sys.argv
        child(variants_file, name, config, int(n), int(frames), int(w), int(h))
        return 0
    from ab_variants import load_variants
    from ab_versions import CONFIGS

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("variants", help="a Python file defining VARIANTS (as ab_variants.py reads)")
    ap.add_argument("--configs", default="pcf_redrawn", help=f"comma-separated, of {', '.join(CONFIGS)}")
    ap.add_argument("--frames", type=int, default=18, help="frames rendered before counting (default 18)")
    ap.add_argument("--n", type=int, default=100)
    ap.add_argument("--size", default="1280x720")
    args = ap.parse_args(argv)
    configs = [c.strip() for c in args.configs.split(",") if c.strip()]
    unknown = [c for c in configs if c not in CONFIGS]
    if unknown:
        ap.error(f"--configs: unknown {unknown}; valid: {', '.join(CONFIGS)}")
    if args.frames < 1 or args.n < 1:
        ap.error("--frames and --n must be at least 1")
    if shutil.which("objdump") is None:
        ap.error("needs 'objdump' on PATH (Debian: binutils)")
    if not os.path.exists("/proc/self/mem"):
        ap.error("reads the process's code from /proc/self/mem (Linux only)")
    try:
        w, h = (int(v) for v in args.size.lower().split("x"))
    except ValueError:
        ap.error(f"--size: expected WIDTHxHEIGHT, got {args.size!r}")
    if w < 1 or h < 1:
        ap.error(f"--size: width and height must be at least 1, got {args.size!r}")
    variants = load_variants(args.variants)
    base: dict[str, int] = {}
    print(f"instructions in lavapipe's compiled code, {args.variants}, N={args.n}, {args.frames} frames")
    print("| variant | " + " | ".join(configs) + " |\n|---|" + "---|" * len(configs))
    for name in variants:
        cells = []
        for config in configs:
            run = subprocess.run([sys.executable, os.path.abspath(__file__), "--child", args.variants, name, config,
                                  str(args.n), str(args.frames), str(w), str(h)], capture_output=True, text=True)
            if run.returncode != 0:
                raise SystemExit(f"variant {name!r}, {config}: the child failed:\n{run.stderr[-2000:]}")
            total = json.loads(run.stdout.strip().splitlines()[-1])
            base.setdefault(config, total)
            cells.append(f"{total:,} ({total - base[config]:+,})")
        print(f"| {name} | " + " | ".join(cells) + " |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
