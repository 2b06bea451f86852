"""The fixed costs of a frame (issue 11): the resolve pass, the plan, Python's share.

    python bench/frame_costs.py [--configs dir,spot,point5,all7,dir_map,tree] [--blocks 8] [--frames 10]
                                [--backend egl] [--out FILE.json]

For each configuration (the peer scene's, bench/peers/scene.py, and `tree`, the
TreeScene headline), in one process, with renderers of each variant alive side by
side and blocks of frames interleaved (A B, B A, ...) so that load hits all alike:

- `direct_ldr` off vs on: the one-pass frame with and without its resolve pass
  (direct_ldr.py), frames read back as sRGB (`render(read=("srgb",))`), and the
  per-pass wall times of both (`render(timing=True)`: each pass finished first);
- `reuse_plan` off vs on: the plan rebuilt every frame vs reused (plan_cache.py),
  with `stats["plan_ms"]`;
- Python's share of the frame as `glrender bench` measures it: the frame's wall time
  less the time inside the GL calls that do its work (instrument.GLWorkMeter), with
  `render(read=())`.

Reports medians per variant and the paired ratio (B / A per pair of blocks: median,
min, max). Per-draw savings with no switch (kept instance matrices, material uniforms
by program) show only against another checkout: run this script from each and compare.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))  # the checkout's glrender, before importing it
sys.path.insert(0, str(ROOT / "bench" / "peers"))

import scene as peer_scene  # noqa: E402  (bench/peers/scene.py)

from glrender.context import create_context  # noqa: E402
from glrender.instrument import GLWorkMeter  # noqa: E402
from glrender.options import RenderOptions  # noqa: E402
from glrender.renderer import Renderer  # noqa: E402
from glrender.scene_loader import load_scene  # noqa: E402

SWITCHES = ("direct_ldr", "reuse_plan")


def load(config: str):
    return load_scene(ROOT / "scenes" / "treescene.json") if config == "tree" else peer_scene.load(config)


def frame_ms(renderer, frames: int, read, meter=None) -> tuple:
    """(median frame ms, median Python ms or None) of `frames` frames."""
    wall, python = [], []
    for _ in range(frames):
        before = meter.seconds if meter is not None else 0.0
        start = time.perf_counter()
        renderer.render(read=read)
        wall.append(time.perf_counter() - start)
        if meter is not None:
            python.append(wall[-1] - (meter.seconds - before))
    return float(np.median(wall) * 1e3), float(np.median(python) * 1e3) if python else None


def paired(a: list, b: list) -> dict:
    ratio = np.asarray(b) / np.asarray(a)
    return {
        "a_ms": float(np.median(a)),
        "b_ms": float(np.median(b)),
        "ratio": float(np.median(ratio)),
        "ratio_min": float(ratio.min()),
        "ratio_max": float(ratio.max()),
    }


def compare(gl, scene, switch: str, blocks: int, frames: int, read=("srgb",)) -> dict:
    """`switch` off (A) vs on (B), interleaved blocks; and Python's share of each."""
    meters = [GLWorkMeter(), GLWorkMeter()]
    renderers = [
        Renderer(scene, context=gl, options=RenderOptions(**{switch: on}), gl_meter=meter)
        for on, meter in zip((False, True), meters)
    ]
    try:
        for renderer in renderers:
            renderer.render(read=read)
        times: list = [[], []]
        python: list = [[], []]
        share: list = [[], []]
        plan_ms: list = [[], []]
        for block in range(blocks):
            for k in (0, 1) if block % 2 == 0 else (1, 0):
                times[k].append(frame_ms(renderers[k], frames, read)[0])
                wall, py = frame_ms(renderers[k], frames, (), meters[k])
                python[k].append(py)
                share[k].append(py / wall)
                plan_ms[k].append(renderers[k].render(read=read).stats["plan_ms"])
        out = paired(*times)
        out.update(
            python_ms=[float(np.median(p)) for p in python],
            python_share=[float(np.median(s)) for s in share],
            plan_ms=[float(np.median(p)) for p in plan_ms],
        )
        if switch == "direct_ldr":
            out["pass_wall_ms"] = pass_walls(renderers, blocks)
        return out
    finally:
        for renderer in renderers:
            renderer.close()


def pass_walls(renderers, frames: int) -> list:
    """Per variant: median wall ms per kind of pass and in all (each pass finished first)."""
    walls: list = [{}, {}]
    for n in range(frames):
        for k in (0, 1) if n % 2 == 0 else (1, 0):
            stats = renderers[k].render(read=("srgb",), timing=True).stats
            for record in stats["pass_stats"]:
                walls[k].setdefault(record["kind"], []).append(record["wall_ms"])
            walls[k].setdefault("total", []).append(stats["wall_ms"])
    return [{kind: round(float(np.median(v)), 3) for kind, v in w.items()} for w in walls]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--configs", default="dir,spot,point5,all7,dir_map,tree")
    parser.add_argument("--blocks", type=int, default=8)
    parser.add_argument("--frames", type=int, default=10)
    parser.add_argument("--backend", default=None)
    parser.add_argument("--out", type=Path)
    args = parser.parse_args(argv)
    gl = create_context(args.backend)
    results: dict = {"renderer": gl.renderer, "configs": {}}
    for config in args.configs.split(","):
        scene = load(config)
        entry = results["configs"][config] = {}
        for switch in SWITCHES:
            entry[switch] = compare(gl, scene, switch, args.blocks, args.frames)
            r = entry[switch]
            print(
                f"{config:8s} {switch:10s} off {r['a_ms']:7.2f} on {r['b_ms']:7.2f} ms, on/off {r['ratio']:.3f} "
                f"[{r['ratio_min']:.3f}-{r['ratio_max']:.3f}]; python ms {r['python_ms'][0]:.2f} / "
                f"{r['python_ms'][1]:.2f} ({100 * r['python_share'][0]:.1f}% / {100 * r['python_share'][1]:.1f}%), "
                f"plan ms {r['plan_ms'][0]:.2f} / {r['plan_ms'][1]:.2f}",
                flush=True,
            )
    if args.out:
        args.out.write_text(json.dumps(results, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
