"""Per-light vs batched lighting passes (frame_plan, settings.light_batch).

    python bench/batching.py [--size 640x480] [--frames 11] [--lights 4 8] [--backend egl]

For N unshadowed point lights over a small scene (a floor and a 5 x 5 grid of
balls and rings), renders one additive pass per light (light_batch = 1),
forced batches of 4 and 8 lights (RenderOptions(batching="always")) and the
default (light_batch 8, batching "auto": the plan's cost estimate decides), and
prints the median frame time (render(read=()), which ends with glFinish;
configs interleaved frame by frame) and the largest relative HDR difference
from the per-light image. Light sets: "wide" (every light reaches the whole
view) and "local" (radius-limited lights with scissors). Also the field scene
of bench/culling.py (8 small local lights far apart) from three views, and
scenes/treescene.json (shadows off) when present.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

# The checkout's glrender (not an installed copy) and bench/culling.py, before importing them.
sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "bench"))

import culling

from glrender.context import create_context
from glrender.options import BATCHING_MODES, RenderOptions
from glrender.renderer import Renderer
from glrender.scene import Camera
from glrender.scene_loader import load_scene

ROOT = Path(__file__).resolve().parent.parent


def bench_scene(lights: int, local: bool, size=(640, 480)) -> dict:
    data = {
        "format": "glrender-scene/1",
        "settings": {
            "width": size[0],
            "height": size[1],
            "ambient": [0.03, 0.03, 0.03],
            "features": {"shadows": False},
        },
        "camera": {"position": [0, 6, 11], "target": [0, 0, 0], "fov_y": 55, "near": 0.1, "far": 100},
        "materials": {
            "floor": {"model": "blinn-phong", "diffuse": [0.7, 0.7, 0.7], "specular": [0.2, 0.2, 0.2], "shininess": 24},
            "obj": {
                "model": "cook-torrance",
                "diffuse": [0.8, 0.4, 0.3],
                "specular": [0.04, 0.04, 0.04],
                "roughness": 0.4,
            },
        },
        "meshes": {
            "floor": {"primitive": "plane", "size": [16, 16]},
            "ball": {"primitive": "sphere", "radius": 0.7, "subdivisions": 4},
            "ring": {"primitive": "torus", "major_radius": 0.6, "minor_radius": 0.25},
        },
        "nodes": [{"name": "floor", "mesh": "floor", "material": "floor"}],
    }
    for gx in range(-2, 3):
        for gz in range(-2, 3):
            mesh = "ball" if (gx + gz) % 2 == 0 else "ring"
            data["nodes"].append(
                {"name": f"{mesh}_{gx}_{gz}", "mesh": mesh, "material": "obj", "translation": [gx * 2.5, 0.7, gz * 2.5]}
            )
    for i in range(lights):
        angle = 2 * math.pi * i / lights
        light = {"type": "point", "color": [1.0, 0.9 - 0.05 * i, 0.7 + 0.03 * i], "intensity": 2.0}
        if local:
            light.update(radius=5.0, attenuation=[1.0, 0.2, 0.1])
        else:
            light.update(attenuation=[1.0, 0.0, 0.02])
        data["nodes"].append(
            {"name": f"lamp{i}", "translation": [4.5 * math.cos(angle), 2.5, 4.5 * math.sin(angle)], "light": light}
        )
    return data


def load(data: dict, overrides, folder: Path):
    path = folder / "bench.json"
    path.write_text(json.dumps(data))
    return load_scene(path, overrides=overrides)


# (label, settings.light_batch, RenderOptions.batching)
CONFIGS = [("per-light", 1, "auto"), ("batch 4", 4, "always"), ("batch 8", 8, "always"), ("auto (8)", 8, "auto")]


def compare(label, scene, camera, context, frames):
    """Median ms/frame per config, frames interleaved round-robin (fair under load).

    One renderer per batching mode (its RenderOptions), all alive together; the
    light batch size is the scene's setting, set before each frame."""
    times = {c[0]: [] for c in CONFIGS}
    info = {}
    with contextlib.ExitStack() as stack:
        renderers = {
            mode: stack.enter_context(Renderer(scene, context=context, options=RenderOptions(batching=mode)))
            for mode in BATCHING_MODES
        }
        for round_ in range(frames + 2):
            for name, batch, mode in CONFIGS:
                scene.settings.light_batch = batch
                start = time.perf_counter()
                frame = renderers[mode].render(camera, read=())
                if round_ >= 2:
                    times[name].append((time.perf_counter() - start) * 1e3)
        for name, batch, mode in CONFIGS:
            scene.settings.light_batch = batch
            frame = renderers[mode].render(camera, read=("hdr",))
            info[name] = (frame.stats["passes_run"], frame.stats["draw_calls"], frame.hdr)
    base_ms = statistics.median(times["per-light"])
    base = info["per-light"][2]
    for name, _, _ in CONFIGS:
        ms = statistics.median(times[name])
        passes, draws, hdr = info[name]
        print(
            f"{label:<26} {len(scene.lights):>6} {name:>10} {passes:>6} {draws:>6} {ms:>9.2f} "
            f"{base_ms / ms:>5.2f}x {rel_diff(hdr, base):>9.1e}"
        )


def rel_diff(a, b):
    return float((np.abs(a - b) / np.maximum(np.abs(b), 1e-6)).max())


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--size", default="640x480")
    parser.add_argument("--frames", type=int, default=11)
    parser.add_argument("--lights", type=int, nargs="+", default=[4, 8])
    parser.add_argument("--backend", default=None)
    args = parser.parse_args(argv)
    size = tuple(int(v) for v in args.size.lower().split("x"))
    context = create_context(args.backend)
    print(f"{context.renderer}, {size[0]}x{size[1]}, median of {args.frames} frames, configs interleaved")
    print(
        f"{'scene':<26} {'lights':>6} {'config':>10} {'passes':>6} {'draws':>6} {'ms/frame':>9} "
        f"{'vs 1':>6} {'max rel':>9}"
    )
    with tempfile.TemporaryDirectory() as tmp:
        for local in (False, True):
            for n in args.lights:
                scene = load(bench_scene(n, local, size), [], Path(tmp))
                compare(f"grid {'local' if local else 'wide'}", scene, None, context, args.frames)
        scene = load(culling.field_scene(size), [], Path(tmp))
        for view, (pos, target) in culling.VIEWS.items():
            camera = Camera(position=pos, target=target, fov_y=50, near=0.1, far=200)
            compare(f"field {view}", scene, camera, context, args.frames)
    tree = ROOT / "scenes" / "treescene.json"
    if tree.exists():
        scene = load_scene(
            tree,
            overrides=["settings.features.shadows=false", f"settings.width={size[0]}", f"settings.height={size[1]}"],
        )
        compare("treescene (no shadows)", scene, None, context, args.frames)
    context.release()


if __name__ == "__main__":
    main()
