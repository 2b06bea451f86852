"""The deferred G-buffer's layouts, compact against full (RenderOptions.gbuffer).

    python bench/gbuffer_layout.py [--frames 20] [--configs headline maps ...] [--backend egl]

Renders scenes/treescene.json deferred with both layouts in one process, frame
by frame interleaved (the order alternating), and prints per configuration the
median frame time (wall, and process CPU: llvmpipe's raster threads included,
which shared load inflates less), the per-pass wall times (render(timing=True):
each pass finished before the next) and the median of the per-frame ratios
compact / full, and the largest HDR difference between the two images (0: the
layouts are bit-identical).
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from glrender.context import create_context
from glrender.options import RenderOptions
from glrender.renderer import Renderer
from glrender.scene_loader import load_scene

SCENE = Path(__file__).resolve().parent.parent / "scenes" / "treescene.json"
LAYOUTS = ("full", "compact")


def configs() -> dict:
    data = json.loads(SCENE.read_text())
    lights = [i for i, node in enumerate(data["nodes"]) if "light" in node]
    return {
        "headline": [],  # 5 point lights, stencil volumes
        "maps": [f'nodes[{i}].light.shadows="map"' for i in lights],  # + the face-normal layer
        "unshadowed-batched": ["settings.features.shadows=false"],
        "unshadowed-per-light": ["settings.features.shadows=false", "settings.light_batch=1"],
    }


def pass_groups(frame) -> dict:
    """Wall ms per kind of pass ("deferred lighting: key" and the rest summed by prefix)."""
    groups: dict = {}
    for record in frame.stats["pass_stats"]:
        group = record["name"].split(":")[0]
        groups[group] = groups.get(group, 0.0) + record["wall_ms"]
    return groups


def measure(gl, overrides: list, frames: int) -> dict:
    scene = load_scene(SCENE, overrides=overrides)
    renderers = {k: Renderer(scene, context=gl, options=RenderOptions(shading="deferred", gbuffer=k)) for k in LAYOUTS}
    samples: dict = {k: {"frame wall": [], "frame cpu": []} for k in LAYOUTS}
    images = {}
    try:
        for i in range(frames + 2):
            for layout in LAYOUTS if i % 2 == 0 else LAYOUTS[::-1]:
                wall, cpu = time.perf_counter(), time.process_time()
                frame = renderers[layout].render(read=("hdr",), timing=True)
                wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
                images[layout] = frame.hdr
                if i < 2:
                    continue  # warm-up: programs, textures, shadow geometry
                samples[layout]["frame wall"].append(wall * 1e3)
                samples[layout]["frame cpu"].append(cpu * 1e3)
                for group, ms in pass_groups(frame).items():
                    samples[layout].setdefault(group, []).append(ms)
    finally:
        for renderer in renderers.values():
            renderer.close()
    rows = {}
    for key, full in samples["full"].items():
        compact = samples["compact"][key]
        ratio = statistics.median(c / f for c, f in zip(compact, full))
        rows[key] = (statistics.median(full), statistics.median(compact), ratio)
    rows["max |hdr difference|"] = float(np.max(np.abs(images["full"] - images["compact"])))
    return rows


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--frames", type=int, default=20)
    parser.add_argument("--configs", nargs="+", choices=sorted(configs()), default=list(configs()))
    parser.add_argument("--backend", default=None)
    args = parser.parse_args(argv)
    gl = create_context(args.backend)
    for name in args.configs:
        rows = measure(gl, configs()[name], args.frames)
        print(f"{name}  (max |hdr difference| {rows.pop('max |hdr difference|'):.3g})")
        print(f"  {'':22} {'full ms':>9} {'compact ms':>11} {'ratio':>7}")
        for key, (full, compact, ratio) in rows.items():
            print(f"  {key:22} {full:9.2f} {compact:11.2f} {ratio:7.3f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
