"""Throw-away shader variants for the bench's cost breakdowns (bench/*_costs.py): a copy
of the shader tree with text edits, and the interleaved order the variants are timed in."""

from __future__ import annotations

import shutil
from pathlib import Path


def shader_tree(source: Path, base: Path, name: str, edits) -> Path:
    """A copy of the shader tree `source` under `base`/`name` with `edits` ((file, old, new)
    each) applied; each `old` must occur exactly once, or the variant no longer says what it
    claims (the shader changed) and the script stops."""
    tree = base / name
    shutil.copytree(source, tree)
    for file, old, new in edits:
        path = tree / file
        text = path.read_text()
        if text.count(old) != 1:
            raise SystemExit(f"{path}: variant {name!r}: the text to replace is not found once: {old[:60]!r}")
        path.write_text(text.replace(old, new))
    return tree


def block_orders(names: list, blocks: int):
    """The names' order in each block: rotated by one per block and reversed every other
    block, so that load and warm-up hit every variant alike."""
    for block in range(blocks):
        order = names[block % len(names) :] + names[: block % len(names)]
        yield order if block % 2 == 0 else order[::-1]
