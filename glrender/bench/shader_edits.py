"""Throw-away shader variants for the bench's cost breakdowns (bench/*_costs.py): a copy
of the shader tree with text edits, and the interleaved order the variants are timed in."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np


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


def interleaved_times(renderers: dict, timer, blocks: int, frames: int) -> dict:
    """name -> one `timer(renderer, frames)` per block, the renderers taken in `block_orders`."""
    times: dict = {name: [] for name in renderers}
    for order in block_orders(list(renderers), blocks):
        for name in order:
            times[name].append(timer(renderers[name], frames))
    return times


def ratios_to(times: dict, reference: str) -> dict:
    """name -> (median of its per-block ratios to `reference`'s block, every ratio): blocks
    seconds apart are paired, so load that slows one block slows both sides of its ratio."""
    ref = np.asarray(times[reference])
    return {
        name: (round(float(np.median(np.asarray(t) / ref)), 3), np.round(np.asarray(t) / ref, 3).tolist())
        for name, t in times.items()
    }
