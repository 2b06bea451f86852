"""A seeded, bounded fuzz of the example scenes (issue 14).

Hostile values are swapped into every key of the example scenes in turn, and
some cases get a structural mutation (a key deleted, a node copied many times,
children nested deep, a section of the wrong type). Every case must end in
exit 0 or exit 2 with located messages (each line starts with the scene's path),
never a traceback, within CASE_SECONDS and with the child's peak RSS under
2 GiB. Most cases run validate's checks (loader, limits, budget); a sample of
the valid ones is rendered at 32x24 through the CLI and must give a decodable
PNG of that size.

GLRENDER_FUZZ_CASES sets the number of cases (default 300); GLRENDER_FUZZ_SEED the seed.
"""

from __future__ import annotations

import contextlib
import copy
import json
import os
import random
import shutil
import zlib
from pathlib import Path

from PIL import Image

from tests.hostile import CASE_SECONDS, PEAK_RSS_LIMIT, run_batch
from tests.hostile_files import fifo, gzip_bomb, png

SCENES = Path(__file__).resolve().parent.parent / "scenes"


CASES = int(os.environ.get("GLRENDER_FUZZ_CASES", "300"))
SEED = int(os.environ.get("GLRENDER_FUZZ_SEED", "14"))
RENDERED = max(3, CASES // 60)
BASES = ("simple", "showcase", "materials", "treescene")


def _deep(depth):
    value: list = []
    for _ in range(depth):
        value = [value]
    return value


HOSTILE = [
    None,
    True,
    False,
    0,
    -1,
    1,
    3,
    2**31,
    -(2**63),
    2**64,
    10**400,
    -(10**400),
    1e308,
    -1e308,
    5e-324,
    1e-7,
    0.5,
    1e13,
    float("nan"),
    float("inf"),
    "",
    "x",
    "a\nb\x1b[31m",
    "\u202eevil",
    "../../../etc/passwd",
    "/dev/zero",
    "fifo.obj",
    "treescene/../../outside.obj",
    [],
    {},
    [0, 0, 0],
    [1e308, 1, 0],
    [1, 2],
    [[[[]]]],
    {"a": 1},
    [10**400] * 3,
    "8192",
    "a\u0000b.obj",
    "x" * 5000,
    "loop.obj",
    "y" * 100_000,
    "garbage.obj",
    "garbage.png",
    "huge-header.png",
    "bomb.obj.gz",
    _deep(300),
]


def _paths(value, prefix=()):
    """Every key path in a JSON value (objects and arrays), parents before children."""
    out = []
    if isinstance(value, dict):
        items = value.items()
    elif isinstance(value, list):
        items = enumerate(value)
    else:
        return out
    for key, child in items:
        out.append((*prefix, key))
        out.extend(_paths(child, (*prefix, key)))
    return out


def _parent(data, path):
    for key in path[:-1]:
        data = data[key]
    return data


def _structural(data, rng):
    """One structural mutation of a scene (in place)."""
    nodes = data.get("nodes") if isinstance(data.get("nodes"), list) else []
    choice = rng.randrange(7)
    if choice == 0 and nodes:
        data["nodes"] = nodes + [copy.deepcopy(rng.choice(nodes)) for _ in range(rng.randint(2, 300))]
    elif choice == 1 and nodes:
        node = copy.deepcopy(rng.choice(nodes))
        node.pop("name", None)
        for _ in range(rng.randint(10, 90)):
            node = {"children": [node], "scale": [2, 2, 2]}
        nodes.append(node)
    elif choice == 2:
        data[rng.choice(["settings", "camera", "textures", "materials", "meshes", "nodes"])] = rng.choice(HOSTILE)
    elif choice == 3:
        meshes = data["meshes"] if isinstance(data.get("meshes"), dict) else {}
        data["meshes"] = {**meshes, "extra": {"file": rng.choice(["fifo.obj", "/dev/zero", "treescene/"])}}
    elif choice == 4 and _paths(data):
        path = rng.choice(_paths(data))
        del _parent(data, path)[path[-1]]
    elif choice == 5:
        data.setdefault("settings", {})["samples"] = rng.choice([2, 4, 8, 16])
    else:
        data["unknown\nkey"] = rng.choice(HOSTILE)


def _cases(rng):
    bases = {name: json.loads((SCENES / f"{name}.json").read_text()) for name in BASES}
    paths = {name: _paths(data) for name, data in bases.items()}
    for i in range(CASES):
        name = BASES[i % len(BASES)]
        data = copy.deepcopy(bases[name])
        options = paths[name]
        path = options[(i // len(BASES) * 7919) % len(options)]  # a stride through every key
        _parent(data, path)[path[-1]] = copy.deepcopy(rng.choice(HOSTILE))
        if rng.random() < 0.3:
            with contextlib.suppress(TypeError, AttributeError, KeyError, IndexError):  # the swap broke the path
                _structural(data, rng)
        yield f"{i:04d}-{name}", data


def test_fuzzed_example_scenes_end_in_exit_0_or_located_exit_2(tmp_path):
    rng = random.Random(SEED)
    shutil.copytree(SCENES / "treescene", tmp_path / "treescene")
    fifo(tmp_path / "fifo.obj")
    os.symlink("loop.obj", tmp_path / "loop.obj")
    noise = random.Random(SEED).randbytes(4096)
    (tmp_path / "garbage.obj").write_bytes(noise)
    (tmp_path / "garbage.png").write_bytes(b"\x89PNG\r\n\x1a\n" + noise)
    png(tmp_path / "huge-header.png", 100_000, 100_000, 8, 2, zlib.compress(b"\0" * 301))
    gzip_bomb(tmp_path / "bomb.obj.gz")
    files = []
    for label, data in _cases(rng):
        path = tmp_path / f"{label}.json"
        path.write_text(json.dumps(data))
        files.append(path)
    checks, peak = run_batch([["check", str(p)] for p in files])
    valid = [p for p, o in zip(files, checks) if o.rc == 0]
    sample = rng.sample(valid, min(RENDERED, len(valid)))
    argvs = [
        ["render", str(p), "--size", "32x24", "-o", str(p.with_suffix(".png")), "--backend", "egl", "--quiet"]
        for p in sample
    ]
    renders, render_peak = run_batch(argvs)
    failures = []
    for path, outcome in [*zip(files, checks), *zip(sample, renders)]:
        lines = [line for line in outcome.stderr.splitlines() if line]
        located = all(line.startswith(f"{path}: ") and len(line) > len(f"{path}: ") for line in lines)
        if outcome.rc == 0:
            ok = not lines
        else:
            ok = outcome.rc == 2 and bool(lines) and located
        if not ok or "Traceback" in outcome.stderr or outcome.seconds > CASE_SECONDS:
            failures.append(f"{path.name}: rc={outcome.rc} {outcome.seconds:.1f}s {outcome.stderr[-600:]}")
    for path, outcome in zip(sample, renders):
        if outcome.rc == 0:
            with Image.open(path.with_suffix(".png")) as image:
                image.load()
                assert image.size == (32, 24)
    assert not failures, "\n".join(failures[:10])
    assert peak < PEAK_RSS_LIMIT and render_peak < PEAK_RSS_LIMIT
    # The fuzz reaches both outcomes, and refuses most hostile values.
    assert 0 < len(valid) < len(files)
