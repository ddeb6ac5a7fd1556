"""WGSL composition: WGSL has no includes, so shader files name their dependencies with a comment line

    //!include brdf.wgsl

and ``compose`` pastes each file in once, depth first, keeping a map from composed lines back to the source
file and line. ``create_shader_module`` turns a naga error into one that names the WGSL file and line.
"""

from __future__ import annotations

import re
from functools import lru_cache
from pathlib import Path

__all__ = ["shader_dir", "compose", "ComposedShader", "WgslError", "create_shader_module"]

_INCLUDE = re.compile(r"^\s*//!include\s+([\w./-]+)\s*$")


class WgslError(RuntimeError):
    """A WGSL shader failed to compile; the message names the source file and line."""


def shader_dir() -> Path:
    """The WGSL sources: inside the installed package (wheel), else the repository's top-level wgsl/."""
    here = Path(__file__).resolve().parent.parent
    for candidate in (here / "wgsl", here.parent / "wgsl"):
        if (candidate / "structs.wgsl").is_file():
            return candidate
    raise FileNotFoundError(f"WGSL sources not found next to {here} (looked in wgsl/ and ../wgsl/)")


class ComposedShader:
    """Composed WGSL text plus, for each line, the (file, line) it came from."""

    def __init__(self, name: str, extra: str = "") -> None:
        self.name = name
        self.lines: list[str] = []
        self.origin: list[tuple[str, int]] = []
        self._seen: set[str] = set()
        self._append(name)
        for number, line in enumerate(extra.splitlines(), start=1):
            self.lines.append(line)
            self.origin.append((f"<generated for {name}>", number))
        self.code = "\n".join(self.lines) + "\n"

    def _append(self, name: str) -> None:
        if name in self._seen:
            return
        self._seen.add(name)
        path = shader_dir() / name
        if not path.is_file():
            raise FileNotFoundError(f"WGSL file {name!r} not found in {shader_dir()}")
        for number, line in enumerate(path.read_text().splitlines(), start=1):
            m = _INCLUDE.match(line)
            if m:
                self._append(m.group(1))
                continue
            self.lines.append(line)
            self.origin.append((name, number))

    def locate(self, composed_line: int) -> tuple[str, int]:
        """(file, line) of a 1-based line of the composed text."""
        if 1 <= composed_line <= len(self.origin):
            return self.origin[composed_line - 1]
        return (self.name, composed_line)


@lru_cache(maxsize=64)
def compose(name: str, extra: str = "") -> ComposedShader:
    """Compose ``name`` with its includes, and ``extra`` (generated) code appended."""
    return ComposedShader(name, extra)


def _translate_error(shader: ComposedShader, message: str) -> str:
    def repl(m: re.Match) -> str:
        file, line = shader.locate(int(m.group(1)))
        return f"{file}:{line}:{m.group(2)}"

    located = re.sub(r"wgsl:(\d+):(\d+)", repl, message)
    first = re.search(r"wgsl:(\d+):(\d+)", message)
    where = ""
    if first:
        file, line = shader.locate(int(first.group(1)))
        where = f" at {file}:{line}"
    return f"WGSL error in {shader.name}{where}:\n{located}"


def create_shader_module(device, name: str, extra: str = ""):
    """Compose ``name`` and compile it; a compile error raises WgslError naming the WGSL file and line."""
    shader = compose(name, extra)
    try:
        return device.create_shader_module(label=name, code=shader.code)
    except Exception as exc:  # wgpu raises GPUValidationError; keep its text, add file and line
        raise WgslError(_translate_error(shader, str(exc))) from None
