"""GLSL sources, `#include` resolution and `#define` variants, compiled once.

A program is identified by its two stage files, the sorted defines and any
extra includes (e.g. the BRDF file of a lighting model). The first request
compiles it; later requests return the cached program.
"""
from __future__ import annotations

import os
import re
from pathlib import Path

GLSL_VERSION = "#version 410 core"
VARIANT_INCLUDES = "// @variant-includes"
_INCLUDE = re.compile(r'^\s*#include\s+"([^"]+)"\s*$', re.MULTILINE)


def shader_root() -> Path:
    """Where the GLSL files are: $GLRENDER_SHADERS, the source tree, or the installed package."""
    override = os.environ.get("GLRENDER_SHADERS")
    if override:
        return Path(override)
    package = Path(__file__).resolve().parent
    for candidate in (package / "shaders", package.parent / "shaders"):
        if (candidate / "include" / "common.glsl").is_file():
            return candidate
    raise FileNotFoundError(f"GLSL files not found next to {package}")


class ShaderSourceError(Exception):
    pass


class ShaderLibrary:
    def __init__(self, ctx, root: Path | None = None):
        self.ctx = ctx
        self.root = Path(root) if root else shader_root()
        self._files: dict[str, str] = {}
        self._programs: dict[tuple, object] = {}

    def _read(self, name: str) -> str:
        if name not in self._files:
            path = self.root / name
            if not path.is_file():
                raise ShaderSourceError(f"shader file not found: {path}")
            self._files[name] = path.read_text()
        return self._files[name]

    def source(self, name: str, defines: dict, includes=()) -> str:
        """Full text of one stage: version, defines, extra includes, then the file."""
        seen: set[str] = set()

        def expand(text: str) -> str:
            def include(match):
                target = match.group(1)
                if target in seen:
                    return ""
                seen.add(target)
                return expand(self._read(target))
            return _INCLUDE.sub(include, text)

        header = [GLSL_VERSION]
        header += [f"#define {k} {v}" for k, v in sorted(defines.items())]
        # Extra includes (a BRDF, a shadow filter) go where the file asks for them.
        body = self._read(name).replace(
            VARIANT_INCLUDES, "".join(f'#include "{inc}"\n' for inc in includes))
        return "\n".join(header) + "\n" + expand(body)

    def program(self, vertex: str, fragment: str, defines: dict | None = None, includes=()):
        defines = {k: v for k, v in (defines or {}).items() if v is not None and v is not False}
        defines = {k: (1 if v is True else v) for k, v in defines.items()}
        key = (vertex, fragment, tuple(sorted(defines.items())), tuple(includes))
        program = self._programs.get(key)
        if program is None:
            vs = self.source(vertex, defines, includes)
            fs = self.source(fragment, defines, includes)
            try:
                program = self.ctx.program(vertex_shader=vs, fragment_shader=fs)
            except Exception as exc:
                raise ShaderSourceError(
                    f"compiling {vertex}+{fragment} with {dict(defines)}: {exc}") from None
            self._programs[key] = program
        return program

    @property
    def compiled_count(self) -> int:
        return len(self._programs)

    def release(self):
        for program in self._programs.values():
            program.release()
        self._programs.clear()
