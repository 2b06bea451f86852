"""GLSL sources, `#include` resolution and `#define` variants, compiled once.

A program is identified by its two stage files, the sorted defines and any
extra includes (e.g. the BRDF file of a lighting model). The first request
compiles it; later requests return the cached program.

Error locations. Each stage's files are numbered (0 = the stage's file, then
the includes in order of first inclusion) and the expanded text carries
`#line LINE NUMBER` directives: after the header, at the start of each
included file, back in the including file after each include, and after every
`#else`/`#elif`/`#endif` (an include inside a skipped group takes its `#line`s
with it). Mesa drops the source-string number of most compiler errors (its
parser's YYLLOC_DEFAULT resets it to 0), so the file is also encoded in the
line: line n of file k is `k * LINE_STRIDE + n`. A rejected program's log is
rewritten from Mesa's `0:20012(5): error: ...` to `include/x.glsl:12:5: error: ...`.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

from .interrupts import interrupts_deferred

GLSL_VERSION = "#version 410 core"
VARIANT_INCLUDES = "// @variant-includes"
LINE_STRIDE = 10000  # line n of file k is compiled as line k * LINE_STRIDE + n
_INCLUDE = re.compile(r'^\s*#include\s+"([^"]+)"\s*$')
_GROUP_END = re.compile(r"^\s*#\s*(else|elif|endif)\b")
_LOCATION = re.compile(r"^(\d+):(\d+)\((\d+)\)", re.MULTILINE)  # Mesa: source:line(column)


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


def _line(file_number: int, line: int) -> str:
    return f"#line {file_number * LINE_STRIDE + line} {file_number}"


def rewrite_log(log: str, stages: dict[str, list[str]]) -> str:
    """`log` with each Mesa location turned into `file:line:column`.

    `stages` maps moderngl's section titles ("vertex_shader", ...) to that
    stage's file table; a location outside any section or table is kept.
    """
    files: list[str] = []

    def locate(match):
        file_number, line = divmod(int(match.group(2)), LINE_STRIDE)
        if file_number >= len(files):
            return match.group(0)
        return f"{files[file_number]}:{line}:{match.group(3)}"

    out = []
    for text in log.split("\n"):
        if text.strip() in stages:
            files = stages[text.strip()]
        out.append(_LOCATION.sub(locate, text))
    return "\n".join(out)


class ShaderLibrary:
    def __init__(self, ctx, root: Path | None = None):
        self.ctx = ctx
        self.root = Path(root) if root else shader_root()
        self._files: dict[str, str] = {}
        self._names: dict[int, frozenset] = {}
        self._programs: dict[tuple, object] = {}

    def _read(self, name: str) -> str:
        if name not in self._files:
            path = self.root / name
            if not path.is_file():
                raise ShaderSourceError(f"shader file not found: {path}")
            self._files[name] = path.read_text()
        return self._files[name]

    def expand(self, name: str, defines: dict, includes=()) -> tuple[str, list[str]]:
        """(full text of one stage, its file table: #line source number -> file name)."""
        files = [name]
        out = [GLSL_VERSION] + [f"#define {k} {v}" for k, v in sorted(defines.items())]

        def emit(number: int):
            lines = self._read(files[number]).splitlines()
            if len(lines) >= LINE_STRIDE:
                raise ShaderSourceError(f"{files[number]}: {LINE_STRIDE} lines or more")
            out.append(_line(number, 1))
            for line_number, text in enumerate(lines, 1):
                include = _INCLUDE.match(text)
                if number == 0 and text.strip() == VARIANT_INCLUDES:
                    # Extra includes (a BRDF, a shadow filter) go where the file asks for them.
                    targets = list(includes)
                elif include:
                    targets = [include.group(1)]
                else:
                    out.append(text)
                    if _GROUP_END.match(text):
                        out.append(_line(number, line_number + 1))
                    continue
                new = [t for t in dict.fromkeys(targets) if t not in files]
                for target in new:
                    files.append(target)
                    emit(len(files) - 1)
                # Back to the next line of this file (an empty line keeps the count).
                out.append(_line(number, line_number + 1) if new else "")

        emit(0)
        return "\n".join(out) + "\n", files

    def source(self, name: str, defines: dict, includes=()) -> str:
        """Full text of one stage: version, defines, then the file with its includes expanded."""
        return self.expand(name, defines, includes)[0]

    def program(self, vertex: str, fragment: str, defines: dict | None = None, includes=()):
        defines = {k: v for k, v in (defines or {}).items() if v is not None and v is not False}
        defines = {k: (1 if v is True else v) for k, v in defines.items()}
        key = (vertex, fragment, tuple(sorted(defines.items())), tuple(includes))
        program = self._programs.get(key)
        if program is None:
            vs, vs_files = self.expand(vertex, defines, includes)
            fs, fs_files = self.expand(fragment, defines, includes)
            with interrupts_deferred():  # moderngl calls Python helpers from C here (interrupts.py)
                try:
                    program = self.ctx.program(vertex_shader=vs, fragment_shader=fs)
                except Exception as exc:
                    log = rewrite_log(str(exc), {"vertex_shader": vs_files, "fragment_shader": fs_files})
                    raise ShaderSourceError(f"compiling {vertex}+{fragment} with {dict(defines)}: {log}") from None
                self._programs[key] = program  # kept (and released with the library) if a signal came
                self._names[program.glo] = frozenset(program)
        return program

    def names(self, program) -> frozenset:
        """The program's uniform and attribute names. (`name in program` walks every member
        in moderngl; this is a set, made once per program.)"""
        return self._names[program.glo]

    @property
    def compiled_count(self) -> int:
        return len(self._programs)

    def release(self):
        self._names.clear()
        for program in self._programs.values():
            program.release()
        self._programs.clear()
