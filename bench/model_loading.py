"""Time to first frame and peak memory of a large textured glTF model, glrender against pyrender.

    python bench/model_loading.py [--texture 2048] [--subdivisions 6] [--pairs 3]
                                  [--trees A B] [--pyrender-python PATH] [--out FILE]

Builds a GLB like a scanned asset (DamagedHelmet-sized: five 2048^2 textures:
base colour, metallic-roughness, occlusion, normal, emissive; an icosphere of
20 * 4^s triangles with UVs), then, in fresh processes, loads it and renders
one 640x480 frame headless:

- glrender: `glrender.load_scene(model)` (the file's PBR material, the
  default framing camera and key light with its shadow map), one
  `Renderer.render(read=("srgb", "depth"))`.
- pyrender 0.1.45 (its own venv: `--pyrender-python` or $GLRENDER_PYRENDER_PYTHON,
  bench/README.md): `trimesh.load_scene` + `pyrender.Mesh.from_trimesh` (its PBR
  material), the same camera and light as glrender's defaults (taken from
  glrender's own `model_scene.scene_data` of the file), ambient 0.2, one
  `OffscreenRenderer(640, 480).render(flags=SHADOWS_DIRECTIONAL)` (colour and depth).

Per round: the wall time from just before the process is spawned to the first
frame's pixels back in numpy (``time.monotonic``, one clock for parent and
child), and the peak RSS of the process, VmHWM from /proc/self/status (not
wait4's ru_maxrss, which on Linux includes the forking parent's resident
size). The sides run in interleaved pairs, the order alternating per pair;
medians and per-pair ratios (glrender / pyrender) are printed and written to
`--out` (bench/results/model_loading.json). The frames of the last pair are
compared (silhouette IoU, from the depth buffers) to show both drew the model
with the same framing.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

RESULTS = Path(__file__).resolve().parent / "results" / "model_loading.json"
PYRENDER = "pyrender"


def build(path: Path, size: int, subdivisions: int) -> None:
    import numpy as np
    import trimesh
    from PIL import Image
    from trimesh.visual import TextureVisuals
    from trimesh.visual.material import PBRMaterial

    rng = np.random.default_rng(7)

    def texture(channels_mean):
        base = rng.integers(0, 64, (size // 8, size // 8, 3), dtype=np.uint8)
        tiled = np.kron(base, np.ones((8, 8, 1), np.uint8)) + np.asarray(channels_mean, np.uint8)
        return Image.fromarray(tiled)

    mesh = trimesh.creation.icosphere(subdivisions=subdivisions)
    uv = np.stack(
        [
            np.arctan2(mesh.vertices[:, 0], mesh.vertices[:, 2]) / (2 * np.pi) + 0.5,
            np.arccos(np.clip(mesh.vertices[:, 1], -1, 1)) / np.pi,
        ],
        axis=1,
    )
    mesh.visual = TextureVisuals(
        uv=uv,
        material=PBRMaterial(
            baseColorTexture=texture((120, 90, 60)),
            metallicRoughnessTexture=texture((0, 120, 60)),
            occlusionTexture=texture((180, 0, 0)),
            normalTexture=texture((100, 100, 190)),
            emissiveTexture=texture((10, 10, 10)),
            emissiveFactor=[0.2, 0.2, 0.2],
        ),
    )
    path.write_bytes(trimesh.Scene(mesh).export(file_type="glb"))


def peak_rss_mb() -> float:
    """This process's peak resident set (VmHWM), MiB."""
    with open("/proc/self/status") as status:
        return next(int(line.split()[1]) for line in status if line.startswith("VmHWM:")) / 1024.0


def glrender_first_frame(path: str, spawned: float, frame_out: str | None) -> dict:
    start = time.monotonic()
    import glrender

    imported = time.monotonic()
    scene = glrender.load_scene(path)
    loaded = time.monotonic()
    with glrender.Renderer(scene) as renderer:
        frame = renderer.render(read=("srgb", "depth"))
        done = time.monotonic()
        peak = peak_rss_mb()
        gl_renderer = renderer.gl.renderer
    if frame_out:
        import numpy as np

        np.savez(frame_out, color=frame.srgb, covered=frame.depth < 1.0)
    return _record(spawned, start, imported, loaded, done, peak, gl_renderer)


def pyrender_first_frame(path: str, spawned: float, frame_out: str | None, view: dict) -> dict:
    """Run by the pyrender venv's python: imports only numpy, trimesh and pyrender."""
    start = time.monotonic()
    os.environ["PYOPENGL_PLATFORM"] = "egl"
    import numpy as np
    import pyrender
    import trimesh

    imported = time.monotonic()
    model = trimesh.load_scene(path)
    scene = pyrender.Scene(ambient_light=np.array(view["ambient"] + [1.0]), bg_color=np.array([0.0, 0.0, 0.0, 1.0]))
    for node in model.graph.nodes_geometry:
        transform, geometry = model.graph[node]
        scene.add(pyrender.Mesh.from_trimesh(model.geometry[geometry]), pose=transform)
    cam = view["camera"]
    w, h = view["size"]
    camera = pyrender.PerspectiveCamera(
        yfov=math.radians(cam["fov_y"]), aspectRatio=w / h, znear=cam["near"], zfar=cam["far"]
    )
    scene.add(camera, pose=look_at_pose(cam["position"], cam["target"], cam["up"]))
    d = np.asarray(view["light_direction"], dtype=np.float64)
    up = [0, 0, 1] if abs(d[1]) > 0.9 else [0, 1, 0]
    light = pyrender.DirectionalLight(color=[1.0, 1.0, 1.0], intensity=view["light_intensity"])
    scene.add(light, pose=look_at_pose([0, 0, 0], d, up))  # the light shines along its -Z
    loaded = time.monotonic()
    renderer = pyrender.OffscreenRenderer(w, h)
    color, depth = renderer.render(scene, flags=pyrender.RenderFlags.SHADOWS_DIRECTIONAL)
    done = time.monotonic()
    peak = peak_rss_mb()
    from OpenGL import GL

    gl_renderer = GL.glGetString(GL.GL_RENDERER)
    renderer.delete()
    if frame_out:
        np.savez(frame_out, color=color, covered=depth > 0.0)
    gl_name = gl_renderer.decode() if isinstance(gl_renderer, bytes) else str(gl_renderer)
    return _record(spawned, start, imported, loaded, done, peak, gl_name)


def look_at_pose(position, target, up):
    """The benchmark's pyrender peer's camera pose (glrender/bench/_pyrender_peer.py), loaded by
    its file path: the pyrender venv that runs this has no glrender package to import."""
    import importlib.util

    file = Path(__file__).resolve().parent.parent / "glrender" / "bench" / "_pyrender_peer.py"
    spec = importlib.util.spec_from_file_location("_pyrender_peer", file)
    assert spec is not None and spec.loader is not None
    peer = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(peer)
    return peer.look_at_pose(position, target, up)


def _record(spawned, start, imported, loaded, done, peak, gl_renderer) -> dict:
    return {
        "first_frame_s": done - spawned,  # from just before the spawn: interpreter start included
        "startup_s": start - spawned,
        "import_s": imported - start,
        "load_s": loaded - imported,
        "render_s": done - loaded,  # renderer (context, textures, programs) and the first frame
        "peak_rss_mb": peak,
        "gl_renderer": gl_renderer,
    }


# --------------------------------------------------------------------------- the driver


def glrender_view(path: Path, width: int = 640, height: int = 480) -> dict:
    """glrender's default camera, key light and ambient for the model (what pyrender is given)."""
    from glrender.model_scene import read_model, scene_data

    data = scene_data(read_model(path), width, height)
    light = next(n["light"] for n in data["nodes"] if n["light"]["type"] == "directional")
    return {
        "size": [width, height],
        "camera": data["camera"],
        "ambient": [float(a) for a in data["settings"]["ambient"]],
        "light_direction": light["direction"],
        "light_intensity": float(light.get("intensity", 1.0)),
    }


def run_side(side: str, path: Path, view: dict, pyrender_python: str | None, frame_out: str | None) -> dict:
    env = dict(os.environ)
    extra = ["--frame-out", frame_out] if frame_out else []
    if side == PYRENDER:
        env.pop("PYTHONPATH", None)
        env["PYOPENGL_PLATFORM"] = "egl"
        command = [str(pyrender_python), __file__, "--pyrender-child", str(path), "--view", json.dumps(view)]
    else:
        if side:
            env["PYTHONPATH"] = side
        command = [sys.executable, __file__, "--child", str(path)]
    spawned = time.monotonic()
    out = subprocess.run(
        command + ["--spawned", repr(spawned)] + extra, capture_output=True, text=True, env=env, timeout=600
    )
    if out.returncode != 0:
        raise RuntimeError(f"{side or 'glrender'} child failed: {(out.stderr or out.stdout).strip()[-2000:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def silhouette_iou(a_file: str, b_file: str) -> float:
    import numpy as np

    a, b = np.load(a_file)["covered"], np.load(b_file)["covered"]
    return float((a & b).sum() / max((a | b).sum(), 1))


def summarise(runs: dict, trees: list[str]) -> dict:
    keys = ("first_frame_s", "startup_s", "import_s", "load_s", "render_s", "peak_rss_mb")
    medians = {side: {k: statistics.median(r[k] for r in records) for k in keys} for side, records in runs.items()}
    ratios = {}
    if PYRENDER in runs:
        for tree in trees:
            pairs = list(zip(runs[tree], runs[PYRENDER]))
            ratios[tree or "glrender"] = {
                k: [a[k] / b[k] for a, b in pairs] for k in ("first_frame_s", "peak_rss_mb", "load_s", "render_s")
            }
            for k in list(ratios[tree or "glrender"]):
                ratios[tree or "glrender"][f"{k}_median"] = statistics.median(ratios[tree or "glrender"][k])
    return {"medians": medians, "ratios_vs_pyrender": ratios}


def load_average() -> list[float]:
    return [round(x, 2) for x in os.getloadavg()]


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--texture", type=int, default=2048)
    parser.add_argument("--subdivisions", type=int, default=6)
    parser.add_argument("--pairs", "--rounds", type=int, default=3, dest="pairs")
    parser.add_argument("--trees", nargs="*", default=[""], help="glrender source trees to compare (interleaved)")
    parser.add_argument("--pyrender-python", default=os.environ.get("GLRENDER_PYRENDER_PYTHON"))
    parser.add_argument("--out", type=Path, default=RESULTS)
    parser.add_argument("--child", help=argparse.SUPPRESS)
    parser.add_argument("--pyrender-child", help=argparse.SUPPRESS)
    parser.add_argument("--spawned", type=float, help=argparse.SUPPRESS)
    parser.add_argument("--frame-out", help=argparse.SUPPRESS)
    parser.add_argument("--view", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.child:
        print(json.dumps(glrender_first_frame(args.child, args.spawned, args.frame_out)))
        return
    if args.pyrender_child:
        view = json.loads(args.view)
        print(json.dumps(pyrender_first_frame(args.pyrender_child, args.spawned, args.frame_out, view)))
        return
    sides = list(args.trees) + ([PYRENDER] if args.pyrender_python else [])
    if not args.pyrender_python:
        print("pyrender not configured (--pyrender-python or GLRENDER_PYRENDER_PYTHON): glrender only")
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "model.glb"
        build(path, args.texture, args.subdivisions)
        view = glrender_view(path)
        model = {
            "file_mb": round(path.stat().st_size / 1e6, 2),
            "triangles": 20 * 4**args.subdivisions,
            "textures": f"5 x {args.texture}^2 RGB (base colour, metallic-roughness, occlusion, normal, emissive)",
        }
        print(f"model: {model}")
        runs: dict = {side: [] for side in sides}
        load_before = load_average()
        for pair in range(args.pairs):
            order = sides if pair % 2 == 0 else sides[::-1]
            last = pair == args.pairs - 1
            for side in order:
                frame_out = str(Path(folder) / f"frame{sides.index(side)}.npz") if last else None
                runs[side].append(run_side(side, path, view, args.pyrender_python, frame_out))
                print(f"pair {pair} {side or 'glrender'}: {runs[side][-1]}")
        frames = [str(Path(folder) / f"frame{k}.npz") for k in range(len(sides))]
        iou = silhouette_iou(frames[0], frames[-1]) if len(sides) > 1 else None
    summary = summarise(runs, list(args.trees))
    result = {
        "model": model,
        "view": view,
        "pairs": args.pairs,
        "order": "interleaved pairs, order alternating per pair",
        "machine": {
            "cpus": os.cpu_count(),
            "load_average_before": load_before,
            "load_average_after": load_average(),
            "note": "shared machine: other jobs ran at the same time; read the paired ratios, not absolute times",
        },
        "silhouette_iou_first_vs_last_side": iou,
        "runs": {side or "glrender": records for side, records in runs.items()},
        **summary,
    }
    result["medians"] = {side or "glrender": m for side, m in result["medians"].items()}
    print(json.dumps({"medians": result["medians"], "ratios": summary["ratios_vs_pyrender"], "iou": iou}, indent=1))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=1) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
