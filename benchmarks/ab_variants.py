"""A/B of source variants of this checkout in one process (issue 10): text patches of the WGSL or Python, each
variant a copy of ``wgpu_csm/`` and ``wgsl/`` imported side by side, timed on bench_matched.py's scene as
``ab_versions.py`` times two commits (configurations in turn, the variants alternating frame by frame).

A variants file is Python defining ``VARIANTS = {name: [(path, old, new), ...]}``: ``path`` relative to the
repository (``wgsl/shadow.wgsl``, ``wgpu_csm/passes/forward_pass.py``), ``old`` a text that must occur in it,
``new`` its replacement. The first variant is the base of the ratios (usually ``"current": []``). Examples, with
what they measured, in ``benchmarks/variants/``.

Run: ``.venv/bin/python benchmarks/ab_variants.py benchmarks/variants/lavapipe_skips.py [--configs off]
[--n 100] [--rounds 4] [--frames 8]``.
"""

from __future__ import annotations

import argparse
import importlib
import os
import shutil
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, HERE)

from ab_versions import measure, report  # noqa: E402


def load_variants(path: str) -> dict[str, list[tuple[str, str, str]]]:
    namespace: dict = {}
    with open(path, encoding="utf-8") as f:
        exec(compile(f.read(), path, "exec"), namespace)  # a benchmark's own input file, as a config
    variants = namespace.get("VARIANTS")
    if not isinstance(variants, dict) or not variants:
        raise SystemExit(f"{path} defines no VARIANTS dict")
    return variants


def import_variant(index: int, patches, tmp: str):
    """A copy of this checkout's package with ``patches`` applied, imported as ``wgpu_csm_variant<index>``."""
    folder = os.path.join(tmp, f"v{index}")
    package = f"wgpu_csm_variant{index}"
    shutil.copytree(os.path.join(ROOT, "wgpu_csm"), os.path.join(folder, package))
    shutil.copytree(os.path.join(ROOT, "wgsl"), os.path.join(folder, "wgsl"))
    for path, old, new in patches:
        target = os.path.join(folder, path.replace("wgpu_csm/", package + "/", 1))
        with open(target, encoding="utf-8") as f:
            text = f.read()
        if old not in text:
            raise SystemExit(f"variant {index}: {path} does not contain {old[:60]!r}")
        with open(target, "w", encoding="utf-8") as f:
            f.write(text.replace(old, new))
    sys.path.insert(0, folder)
    return importlib.import_module(package)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("variants", help="a Python file defining VARIANTS")
    ap.add_argument("--n", type=int, default=100)
    ap.add_argument("--rounds", type=int, default=4)
    ap.add_argument("--frames", type=int, default=8)
    ap.add_argument("--size", default="1280x720")
    ap.add_argument("--configs", default="still")
    args = ap.parse_args(argv)
    w, h = (int(v) for v in args.size.split("x"))
    variants = load_variants(args.variants)
    tmp = tempfile.mkdtemp(prefix="wgpu_csm_variants_")
    try:
        libs = {name: import_variant(i, patches, tmp) for i, (name, patches) in enumerate(variants.items())}
        keys = [k.strip() for k in args.configs.split(",") if k.strip()]
        wall, cpu = measure(libs, keys, args.n, args.rounds, args.frames, w, h)
        base = next(iter(libs))
        print(f"\nN={args.n}: {args.variants}; {args.rounds} rounds x {args.frames} frames; ms median (min-max); "
              f"ratio to {base!r} per round (min-max)")
        report(wall, cpu, keys, base, list(libs))
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
