"""Shadow volumes: CPU silhouettes vs extruding every edge quad on the GPU (shadow_volumes.py).

    python bench/shadow_volume_paths.py [--size 640x480] [--rounds 12] [--backend egl]

A 16k-triangle scene (a floor and four tori of 4096 triangles each, one point
light with volume shadows) at 640x480. For each path and each stencil method
(z-pass, z-fail forced), in interleaved rounds: median and minimum ms per
frame (render(read=()), ending in glFinish), and the stencil pass alone
(renderer timing: glFinish after each pass); the triangles the volumes send; the shadow geometry's size against the
meshes'; and how many of the GPU path's extruded quad triangles have zero area
(the edges that are not silhouettes this frame), which the rasteriser drops.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # the checkout's glrender, before importing it

from glrender import shadow_volumes as sv
from glrender.context import create_context
from glrender.options import RenderOptions
from glrender.renderer import Renderer
from glrender.scene_loader import load_scene


def scene_dict(size) -> dict:
    nodes = [{"name": "floor", "mesh": "floor", "material": "m"}]
    for k, (x, z) in enumerate([(-1.6, -1.2), (1.6, -1.2), (-1.6, 1.6), (1.6, 1.6)]):
        nodes.append(
            {
                "name": f"torus{k}",
                "mesh": "torus",
                "material": "m",
                "translation": [x, 0.9, z],
                "rotation": [60 + 10 * k, 25 * k, 0],
            }
        )
    nodes.append(
        {
            "name": "lamp",
            "translation": [0.5, 5.0, 1.0],
            "light": {"type": "point", "intensity": 6.0, "radius": 30.0, "shadows": "volume"},
        }
    )
    return {
        "format": "glrender-scene/1",
        "settings": {"width": size[0], "height": size[1], "ambient": [0.05, 0.05, 0.05]},
        "camera": {"position": [0, 6, 8], "target": [0, 0.5, 0], "fov_y": 50, "near": 0.1, "far": 100},
        "materials": {"m": {"model": "blinn-phong", "diffuse": [0.7, 0.6, 0.5]}},
        "meshes": {
            "floor": {"primitive": "plane", "size": [14, 14]},
            "torus": {"primitive": "torus", "major_radius": 0.9, "minor_radius": 0.3, "segments": 64, "sides": 32},
        },
        "nodes": nodes,
    }


# (stencil method: "none" = no shadows, or RenderOptions.volume_method; RenderOptions.volume_path)
CONFIGS = [("none", "cpu"), ("zpass", "cpu"), ("zpass", "gpu"), ("zfail", "cpu"), ("zfail", "gpu")]


def options_of(method, path) -> RenderOptions:
    return RenderOptions(volume_method=None if method == "none" else method, volume_path=path)


def configure(scene, method):
    """The light's shadows (a scene setting): off for "none", else volumes."""
    scene.lights[0].shadows = "none" if method == "none" else "volume"


def measure(renderers, rounds, frames=3):
    """Interleaved rounds (the machine may be shared), one renderer per config: per config,
    the frame times (ms), the stencil passes' wall times (ms, glFinish after each pass)
    and the last stats."""
    times = {c: [] for c in CONFIGS}
    stencil = {c: [] for c in CONFIGS}
    stats = {}
    for c in CONFIGS:  # warm: programs, buffers
        renderer = renderers[c]
        configure(renderer.scene, c[0])
        renderer.render(read=())
    for _ in range(rounds):
        for c in CONFIGS:
            renderer = renderers[c]
            configure(renderer.scene, c[0])
            for _ in range(frames):
                start = time.perf_counter()
                renderer.render(read=())
                times[c].append((time.perf_counter() - start) * 1e3)
            frame = renderer.render(read=(), timing=True)
            stencil[c].append(sum(p["wall_ms"] for p in frame.stats["pass_stats"] if p["kind"] == "stencil_volumes"))
            stats[c] = frame.stats
    return times, stencil, stats


def zero_area(scene) -> dict:
    """GPU path: of the quad triangles sent, those of edges that are not silhouettes."""
    light, sent, silhouette = scene.lights[0], 0, 0
    for inst in scene.instances:
        mesh = scene.meshes[inst.mesh]
        geometry = sv.build_geometry(mesh)
        lit = sv.facing(geometry, *sv.light_in_object(light, inst.world, mesh))
        edges = lit[geometry.quad_faces[:, 0]] != lit[geometry.quad_faces[:, 1]]
        sent += 2 * len(edges)
        silhouette += 2 * int(edges.sum())
    return {
        "quad_triangles": sent,
        "zero_area": sent - silhouette,
        "zero_area_fraction": round((sent - silhouette) / sent, 4),
    }


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", default="640x480")
    parser.add_argument("--rounds", type=int, default=12)
    parser.add_argument("--backend", default=None)
    args = parser.parse_args()
    size = tuple(int(v) for v in args.size.split("x"))
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "scene.json"
        path.write_text(json.dumps(scene_dict(size)))
        scene = load_scene(path)
    meshes = {name: sv.build_geometry(mesh).size() for name, mesh in scene.meshes.items()}
    print("scene triangles:", sum(scene.meshes[i.mesh].triangle_count for i in scene.instances))
    for name, info in meshes.items():
        print(f"  {name}: {info}")
    print("  zero-area (GPU path, this light):", zero_area(scene))
    context = create_context(args.backend)
    with contextlib.ExitStack() as stack:
        renderers = {c: stack.enter_context(Renderer(scene, context=context, options=options_of(*c))) for c in CONFIGS}
        print("renderer:", renderers[CONFIGS[0]].renderer_string)
        times, stencil, stats = measure(renderers, args.rounds)
    context.release()
    print(f"{'method':<7} {'path':<5} {'median ms':>10} {'min ms':>8} {'stencil pass ms':>16} {'volume tris':>12}")
    for c in CONFIGS:
        tris = stats[c]["lights"]["lamp"].get("shadow_triangles", 0)
        print(
            f"{c[0]:<7} {c[1] if c[0] != 'none' else '-':<5} {statistics.median(times[c]):>10.2f} "
            f"{min(times[c]):>8.2f} {statistics.median(stencil[c]):>16.2f} {tris:>12,}"
        )
    for method in ("zpass", "zfail"):
        cpu, gpu = (statistics.median(times[(method, p)]) for p in ("cpu", "gpu"))
        print(f"{method}: {'cpu' if cpu < gpu else 'gpu'} path faster ({cpu:.2f} vs {gpu:.2f} ms/frame median)")


if __name__ == "__main__":
    main()
