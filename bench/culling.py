"""What culling saves (frame_plan): frustum + light culling, the AABB test, the light scissor, spot cones.

    python bench/culling.py [--size 640x480] [--frames 9] [--backend egl]

A "field" scene (a floor with a 12 x 12 grid of poles and balls, lying and
standing poles, local point and spot lights spread over it, the camera looking
at one corner) and the tree scene (scenes/treescene.json, shadows off) from a
few views. For each: median ms/frame (render(read=()), ending in glFinish)
with culling off, on without the AABB test, on with it; the plan's CPU time;
draws and objects culled per reason; with and without the light scissor; and
the objects the spot lights light with the cone test vs their whole sphere.
The tree scene runs with shadows off and as declared (shadow volumes: caster
culling).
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

from glrender import frame_plan
from glrender.context import create_context
from glrender.culling import LightVolume, light_reaches, volume_reaches
from glrender.options import RenderOptions
from glrender.renderer import Renderer
from glrender.scene import Camera
from glrender.scene_loader import load_scene

ROOT = Path(__file__).resolve().parent.parent


def field_scene(size) -> dict:
    data = {
        "format": "glrender-scene/1",
        "settings": {
            "width": size[0],
            "height": size[1],
            "ambient": [0.03, 0.03, 0.03],
            "features": {"shadows": False},
        },
        "camera": {"position": [-14, 5, -14], "target": [-6, 0, -6], "fov_y": 50, "near": 0.1, "far": 200},
        "materials": {
            "floor": {"model": "lambert", "diffuse": [0.6, 0.6, 0.6]},
            "obj": {"model": "blinn-phong", "diffuse": [0.7, 0.5, 0.3], "shininess": 32},
        },
        "meshes": {
            "floor": {"primitive": "plane", "size": [40, 40]},
            "pole": {"primitive": "cylinder", "radius": 0.15, "height": 5.0, "segments": 24},
            "ball": {"primitive": "sphere", "radius": 0.6, "subdivisions": 4},
        },
        "nodes": [{"name": "floor", "mesh": "floor", "material": "floor"}],
    }
    for gx in range(12):
        for gz in range(12):
            x, z = -16 + gx * 3.0, -16 + gz * 3.0
            kind = (gx * 7 + gz * 3) % 3
            if kind == 0:
                node = {"mesh": "ball", "translation": [x, 0.6, z]}
            elif kind == 1:
                node = {"mesh": "pole", "translation": [x, 2.5, z]}
            else:  # lying along x or z
                node = {"mesh": "pole", "translation": [x, 0.15, z], "rotation": [0, 0, 90] if gx % 2 else [90, 0, 0]}
            data["nodes"].append({"name": f"o{gx}_{gz}", "material": "obj", **node})
    for i in range(8):
        x, z = -15 + (i % 4) * 10.0, -15 + (i // 4) * 18.0
        light = {"type": "point", "intensity": 3.0, "radius": 7.0, "attenuation": [1, 0.1, 0.05]}
        if i % 2:
            light = {
                "type": "spot",
                "intensity": 6.0,
                "radius": 12.0,
                "attenuation": [1, 0.1, 0.02],
                "direction": [0.3, -1, 0.2],
                "inner_angle": 15,
                "outer_angle": 25,
            }
        data["nodes"].append({"name": f"l{i}", "translation": [x, 4.0, z], "light": light})
    return data


VIEWS = {  # (position, target)
    "corner": ((-14, 5, -14), (-6, 0, -6)),
    "overview": ((0, 30, 25), (0, 0, 0)),
    "low": ((-18, 1.0, 0), (0, 1.0, 0)),
}
TREE_VIEWS = {
    "default": None,
    "close": ((3.0, 2.0, 3.0), (0.0, 1.5, -0.8)),
    "side": ((-10.0, 3.0, 2.0), (0.0, 2.0, 0.0)),
}


def plan_ms(scene, camera, options, repeat=20):
    start = time.perf_counter()
    for _ in range(repeat):
        frame_plan.build_plan(scene, camera, options=options)
    return (time.perf_counter() - start) * 1e3 / repeat


# (label, settings.features.culling, RenderOptions.aabb_culling, RenderOptions.light_scissor)
CONFIGS = [
    ("culling off", False, True, True),
    ("sphere only", True, False, True),
    ("sphere+AABB", True, True, True),
    ("no scissor", True, True, False),
]


def options_of(config) -> RenderOptions:
    _, _culling, aabb, scissor = config
    return RenderOptions(aabb_culling=aabb, light_scissor=scissor)


def run_case(label, scene, camera, context, frames):
    """Configs interleaved frame by frame, one renderer per set of RenderOptions, all
    alive together (fair when the machine is shared); culling is the scene's setting."""
    times = {c[0]: [] for c in CONFIGS}
    last = {}
    with contextlib.ExitStack() as stack:
        renderers = {}
        for config in CONFIGS:
            options = options_of(config)
            if options not in renderers:
                renderers[options] = stack.enter_context(Renderer(scene, context=context, options=options))
        for round_ in range(frames + 2):
            for config in CONFIGS:
                scene.settings.features.culling = config[1]
                start = time.perf_counter()
                frame = renderers[options_of(config)].render(camera, read=())
                if round_ >= 2:
                    times[config[0]].append((time.perf_counter() - start) * 1e3)
                last[config[0]] = frame.stats
    rows = []
    for config in CONFIGS:
        scene.settings.features.culling = config[1]
        s = last[config[0]]
        rows.append(
            (
                config[0],
                statistics.median(times[config[0]]),
                plan_ms(scene, camera, options_of(config)),
                s["draw_calls"],
                s["triangles"],
                s["culled"],
            )
        )
    scene.settings.features.culling = CONFIGS[2][1]
    print(f"\n{label}")
    print(f"  {'config':<12} {'ms/frame':>9} {'plan ms':>8} {'draws':>6} {'triangles':>10}  culled")
    for name, ms, pms, draws, tris, culled in rows:
        print(
            f"  {name:<12} {ms:>9.2f} {pms:>8.3f} {draws:>6} {tris:>10,}  "
            + ", ".join(f"{k} {v}" for k, v in culled.items())
        )
    spots = [l for l in scene.lights if l.type == "spot"]
    if spots:
        visible = frame_plan.build_plan(scene, camera).passes_of("prepass")[0].draws
        idx = [d.instance for d in visible]
        cone = sphere = 0
        for light in spots:
            for i in idx:
                inst = scene.instances[i]
                cone += light_reaches(light, inst.sphere_center, inst.sphere_radius)
                sphere += volume_reaches(
                    LightVolume("sphere", light.position, light.radius), inst.sphere_center[None], [inst.sphere_radius]
                )[0]
        print(f"  spot lights: visible objects lit with the cone test {cone}, with the whole sphere {sphere}")


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--size", default="640x480")
    parser.add_argument("--frames", type=int, default=9)
    parser.add_argument("--backend", default=None)
    args = parser.parse_args(argv)
    size = tuple(int(v) for v in args.size.lower().split("x"))
    context = create_context(args.backend)
    print(f"{context.renderer}, {size[0]}x{size[1]}, median of {args.frames} frames")
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "field.json"
        path.write_text(json.dumps(field_scene(size)))
        scene = load_scene(path)
        for view, (pos, target) in VIEWS.items():
            camera = Camera(position=pos, target=target, fov_y=50, near=0.1, far=200)
            run_case(
                f"field ({len(scene.instances)} objects, {len(scene.lights)} lights), view {view}",
                scene,
                camera,
                context,
                args.frames,
            )
    tree = ROOT / "scenes" / "treescene.json"
    if tree.exists():
        for shadows in (False, True):
            extra = [] if shadows else ["settings.features.shadows=false"]
            scene = load_scene(tree, overrides=extra + [f"settings.width={size[0]}", f"settings.height={size[1]}"])
            for view, spec in TREE_VIEWS.items():
                camera = (
                    scene.camera
                    if spec is None
                    else Camera(position=spec[0], target=spec[1], fov_y=50, near=0.1, far=80)
                )
                run_case(
                    f"treescene (shadows {'as declared' if shadows else 'off'}), view {view}",
                    scene,
                    camera,
                    context,
                    args.frames,
                )
    context.release()


if __name__ == "__main__":
    main()
