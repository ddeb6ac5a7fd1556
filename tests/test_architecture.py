"""The shape the architecture promises (docs/design.md): small units, and math that never touches the GPU."""

from __future__ import annotations

import ast
import pathlib
import subprocess
import sys

PACKAGE = pathlib.Path(__file__).resolve().parents[1] / "wgpu_csm"
PURE = ["camera", "light", "shadow", "shadow_fit", "shadow_epochs", "bounds", "drawlist", "layouts", "outputs", "plan",
        "frame", "conventions", "framing", "imaging", "render_settings", "_validate", "poisson", "cameras",
        "controller", "key_timeline", "adaptive", "ground", "scene"]


def test_no_class_over_300_lines_and_the_renderer_file_well_under_400():
    long = []
    for path in PACKAGE.rglob("*.py"):
        for node in ast.parse(path.read_text()).body:
            if isinstance(node, ast.ClassDef) and node.end_lineno - node.lineno + 1 > 300:
                long.append(f"{path.relative_to(PACKAGE)}:{node.name} ({node.end_lineno - node.lineno + 1} lines)")
    assert not long, long
    assert len((PACKAGE / "renderer.py").read_text().splitlines()) < 380


def test_the_math_modules_import_without_wgpu():
    code = ("import sys\n" + "".join(f"import wgpu_csm.{m}\n" for m in PURE)
            + "assert 'wgpu' not in sys.modules, sorted(m for m in sys.modules if m.startswith('wgpu'))\n")
    subprocess.run([sys.executable, "-c", code], cwd=PACKAGE.parent, check=True)
