"""Where `glrender render -o OUT` writes, by explicit rules, checked before anything renders.

- no `-o`: next to each scene, the same name with `.png`;
- `-o -`: the PNG goes to stdout (one scene, the image only);
- `-o NAME.png` (any case): that file (one scene); an existing folder of that
  name is an error (write `NAME.png/` to mean the folder);
- `-o DIR/` (a trailing slash) or an existing folder: `DIR/<scene name>.png`
  for each scene; two scenes of the same file name are refused;
- anything else (`out.jpg`, `/dev/null`): an error.

Every problem is a `UsageError` (exit 2) with a message that names the path.
"""

from __future__ import annotations

import os
from pathlib import Path

STDOUT = "-"


class UsageError(Exception):
    """A bad command line: the CLI prints the message and exits 2."""


def _is_folder_spec(text: str) -> bool:
    return text.endswith(("/", os.sep)) or os.path.isdir(text)


def resolve_outputs(scenes: list, output: str | None) -> list:
    """One output per scene: a Path, or STDOUT."""
    if output is None:
        return _unique([Path(s).with_suffix(".png") for s in scenes], "scene")
    if output == STDOUT:
        if len(scenes) != 1:
            raise UsageError("-o -: writing to stdout takes exactly one scene")
        return [STDOUT]
    if output.lower().endswith(".png") and not output.endswith(("/", os.sep)):
        if os.path.isdir(output):
            raise UsageError(f"-o {output}: is a folder; name a file, or write {output}/ to render into it")
        if len(scenes) != 1:
            raise UsageError(f"-o {output}: {len(scenes)} scenes need a folder (e.g. -o renders/)")
        return [check_writable(Path(output))]
    if _is_folder_spec(output):
        folder = Path(output)
        return _unique([check_writable(folder / (Path(s).stem + ".png")) for s in scenes], "output")
    raise UsageError(f"-o {output}: expected a .png file, a folder (existing, or ending in /), or - for stdout")


def _unique(paths: list, what: str) -> list:
    seen: dict = {}
    for path in paths:
        key = os.path.abspath(path)
        if key in seen:
            raise UsageError(f"two scenes would both write {path}: give them different file names or render them apart")
        seen[key] = path
    return paths


def check_writable(path: Path) -> Path:
    """Refuse a path whose folder cannot be made or written, or whose name is too long."""
    for part in path.parts:
        if len(os.fsencode(part)) > 255:
            raise UsageError(f"{path}: a file or folder name is longer than 255 bytes")
    ancestor = path.parent
    while not ancestor.exists() and ancestor != ancestor.parent:
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise UsageError(f"{path}: {ancestor} is not a folder")
    if not os.access(ancestor, os.W_OK | os.X_OK):
        raise UsageError(f"{path}: cannot write in {ancestor} (permission denied)")
    if path.is_dir():
        raise UsageError(f"{path}: is a folder")
    return path
