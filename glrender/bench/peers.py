"""Side by side with pyrender: the TreeScene exported for pyrender, run in pyrender's own venv.

pyrender 0.1.45 needs numpy < 2, so it cannot share this interpreter: the
harness writes the scene (world-space meshes, camera, sun) to BASE.npz and
BASE.json and runs `_pyrender_peer.py` (next to this file) by path with the
python of $GLRENDER_PYRENDER_PYTHON; glrender is timed on the same geometry.
"""

from __future__ import annotations

import json
import os
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

from ..scene_loader import load_scene
from .configs import Config, scene_data, shininess_to_roughness
from .measure import Bench, load_average, summarize
from .pictures import side_by_side
from .records import jsonable, short_error
from .spread import load_fields, spread_fields

PEER_SCRIPT = Path(__file__).with_name("_pyrender_peer.py")


def export_for_peer(bench: Bench, path: Path) -> dict:
    """The TreeScene's geometry (world space), materials' colours, camera and the sun, for pyrender."""
    size = bench.opts.size
    scene = load_scene(bench.scene_path, data=scene_data(bench.base, {"light_kind": "sun"}, size), assets=bench.assets)
    arrays, meta_meshes = {}, []
    for k, inst in enumerate(scene.instances):
        m = scene.meshes[inst.mesh]
        w = inst.world
        arrays[f"pos{k}"] = (m.positions.astype(np.float64) @ w[:3, :3].T + w[:3, 3]).astype(np.float32)
        arrays[f"nrm{k}"] = (m.normals.astype(np.float64) @ inst.normal_matrix.T).astype(np.float32)
        arrays[f"idx{k}"] = m.indices.astype(np.uint32)
        mat = scene.materials[inst.material]
        meta_meshes.append(
            {
                "name": inst.name,
                "diffuse": list(map(float, mat.diffuse)),
                "roughness": shininess_to_roughness(float(mat.shininess)),
            }
        )
    np.savez(path.with_suffix(".npz"), **arrays)
    cam = scene.camera
    light = scene.lights[0]
    meta = {
        "meshes": meta_meshes,
        "size": list(size),
        "camera": {
            "position": list(cam.position),
            "target": list(cam.target),
            "up": list(cam.up),
            "fov_y": cam.fov_y,
            "near": cam.near,
            "far": cam.far,
        },
        "light": {
            "direction": list(map(float, light.direction)),
            "color": list(map(float, light.color)),
            "intensity": float(light.intensity),
        },
        "ambient": list(scene.settings.ambient),
        "background": list(scene.settings.background),
        "warmup_s": bench.opts.warmup_s,
        "measure_s": bench.opts.measure_s,
        "min_frames": bench.opts.min_frames,
        "triangles": int(sum(scene.meshes[i.mesh].triangle_count for i in scene.instances)),
    }
    path.with_suffix(".json").write_text(json.dumps(meta))
    return meta


def run_pyrender(bench: Bench) -> dict:
    """pyrender (its own venv) and glrender on the same geometry, camera, size and one
    shadow-mapped directional light; FPS side by side and the ratio."""
    opts = bench.opts
    python = opts.pyrender_python if opts.pyrender_python is not None else os.environ.get("GLRENDER_PYRENDER_PYTHON")
    out: dict = {"status": "skipped"}
    if not python:
        out["reason"] = (
            "not configured: set GLRENDER_PYRENDER_PYTHON to the python of a venv with "
            "pyrender 0.1.45 (see bench/README.md)"
        )
        return out
    if not Path(python).exists():
        out["reason"] = f"GLRENDER_PYRENDER_PYTHON={python} does not exist"
        return out
    with tempfile.TemporaryDirectory() as tmp:
        base = Path(tmp) / "treescene_peer"
        meta = export_for_peer(bench, base)
        env = dict(os.environ)
        env.setdefault("PYOPENGL_PLATFORM", "egl")
        env.pop("PYTHONPATH", None)
        try:
            proc = subprocess.run(
                [python, str(PEER_SCRIPT), str(base)], capture_output=True, text=True, timeout=300, env=env, check=False
            )
        except (OSError, subprocess.SubprocessError) as exc:
            out["reason"] = f"pyrender subprocess failed: {short_error(exc)}"
            return out
        if proc.returncode != 0:
            tail = (proc.stderr or proc.stdout).strip().splitlines()[-3:]
            out["reason"] = "pyrender subprocess failed: " + " | ".join(tail)
            return out
        try:
            peer = json.loads(proc.stdout.strip().splitlines()[-1])
        except (ValueError, IndexError):
            out["reason"] = "pyrender subprocess printed no result"
            return out
        peer_frame = _load_frame(Path(str(base) + "_color.npy"))
    if peer.get("samples_ms"):
        peer.update(spread_fields(peer["samples_ms"]))
    out = {"status": "ok", "peer": peer, "triangles": meta["triangles"], "size": meta["size"]}
    variants = [
        ("glrender, no readback", {}, ()),
        ("glrender, with readback (as pyrender)", {}, ("srgb", "depth")),
        ("glrender, 4x MSAA with readback (pyrender renders 4x MSAA)", {"samples": 4}, ("srgb", "depth")),
    ]
    if opts.quick:
        variants = variants[1:2]
    # glrender on the same: the sun, a 2048 shadow map (pyrender's size), no textures,
    # a microfacet model (pyrender's is metallic-roughness GGX).
    sm = {"size": 2048, "filter": "pcf3"}
    mine = {}
    for label, extra, read in variants:
        p = dict(
            {
                "light_kind": "sun",
                "shadows": "map",
                "shadow_map": sm,
                "texturing": "none",
                "model": "cook-torrance",
                "culling": True,
            },
            **extra,
        )
        cfg = Config("pyrender", label, p, label)
        rec = _time_with_read(bench, cfg, read)
        mine[label] = rec
    out["glrender"] = mine
    ref = mine["glrender, with readback (as pyrender)"]
    frame = ref.get("_srgb")
    for rec in mine.values():
        rec.pop("_srgb", None)  # frames are shown, not stored
    if peer_frame is not None and frame is not None:
        bench.pictures.image(
            "pyrender",
            side_by_side(
                [frame, peer_frame],
                ["glrender (GGX, 2048 map, PCF 3x3)", f"pyrender {peer.get('pyrender_version')} (4x MSAA)"],
            ),
        )
    if ref.get("status") == "ok" and peer.get("fps_avg"):
        out["ratio_fps"] = ref["fps_median"] / peer["fps_median"]
    return out


def _load_frame(path: Path):
    """The peer's last frame (H, W, 3 uint8), or None when it wrote none."""
    try:
        return np.load(path)
    except (OSError, ValueError):
        return None


def _time_with_read(bench: Bench, cfg: Config, read) -> dict:
    opts = bench.opts
    rec = {
        "study": "pyrender",
        "name": cfg.name,
        "label": cfg.label,
        "params": jsonable(cfg.params),
        "size": list(opts.size),
        "status": "ok",
    }
    renderer = None
    try:
        _scene, renderer = bench.config_renderer(cfg.params, opts.size)
        renderer.render(read=read)
        t_end = time.perf_counter() + opts.warmup_s
        while time.perf_counter() < t_end:
            renderer.render(read=read)
        samples = []
        load_before = load_average()
        t_start = time.perf_counter()
        while True:
            t0 = time.perf_counter()
            frame = renderer.render(read=read)
            samples.append((time.perf_counter() - t0) * 1e3)
            if time.perf_counter() - t_start >= opts.measure_s and len(samples) >= opts.min_frames:
                break
        rec["samples_ms"] = samples
        rec["load_blocks"] = [[load_before, load_average()]]
        rec.update(summarize(samples), **load_fields(rec["load_blocks"]))
        rec["triangles"] = int(frame.stats.get("triangles", 0))
        if frame.srgb is not None:
            rec["_srgb"] = frame.srgb
    except Exception as exc:  # noqa: BLE001
        rec.update(status="skipped", reason=short_error(exc))
    finally:
        if renderer is not None:
            renderer.close()
    return rec
