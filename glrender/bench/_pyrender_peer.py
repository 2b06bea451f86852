"""pyrender side of the benchmark's side-by-side run (glrender.bench.peers.run_pyrender).

Run by path with the python of a separate venv holding pyrender 0.1.45
(numpy < 2, PyOpenGL >= 3.1.7 for EGL); it does not import glrender:

    PYOPENGL_PLATFORM=egl /tmp/pyrender-venv/bin/python _pyrender_peer.py BASE

BASE.npz holds the meshes in world space (pos<k>, nrm<k>, idx<k>), BASE.json
the camera, the directional light, colours and the timing settings. Prints one
JSON line: the frame times and their summary.
"""

from __future__ import annotations

import json
import math
import os
import sys
import time

os.environ.setdefault("PYOPENGL_PLATFORM", "egl")


def look_at_pose(position, target, up):
    import numpy as np

    eye = np.asarray(position, dtype=np.float64)
    f = np.asarray(target, dtype=np.float64) - eye
    f /= np.linalg.norm(f)
    s = np.cross(f, np.asarray(up, dtype=np.float64))
    s /= np.linalg.norm(s)
    u = np.cross(s, f)
    pose = np.identity(4)
    pose[:3, 0], pose[:3, 1], pose[:3, 2], pose[:3, 3] = s, u, -f, eye
    return pose


def main(base: str) -> int:
    import numpy as np
    import pyrender

    with open(base + ".json", encoding="utf-8") as fh:
        meta = json.load(fh)
    arrays = np.load(base + ".npz")
    w, h = meta["size"]
    scene = pyrender.Scene(
        ambient_light=np.array(meta["ambient"] + [1.0]) * 1.0, bg_color=np.array(meta["background"] + [1.0])
    )
    for k, m in enumerate(meta["meshes"]):
        material = pyrender.MetallicRoughnessMaterial(
            baseColorFactor=m["diffuse"] + [1.0], metallicFactor=0.0, roughnessFactor=m["roughness"]
        )
        prim = pyrender.Primitive(
            positions=arrays[f"pos{k}"], normals=arrays[f"nrm{k}"], indices=arrays[f"idx{k}"], material=material
        )
        scene.add(pyrender.Mesh([prim], name=m["name"]))
    cam = meta["camera"]
    camera = pyrender.PerspectiveCamera(
        yfov=math.radians(cam["fov_y"]), aspectRatio=w / h, znear=cam["near"], zfar=cam["far"]
    )
    scene.add(camera, pose=look_at_pose(cam["position"], cam["target"], cam["up"]))
    light = meta["light"]
    d = np.asarray(light["direction"], dtype=np.float64)
    d /= np.linalg.norm(d)
    up = [0, 0, 1] if abs(d[1]) > 0.9 else [0, 1, 0]
    pose = look_at_pose([0, 0, 0], d, up)  # the light shines along its -Z
    scene.add(pyrender.DirectionalLight(color=light["color"], intensity=light["intensity"]), pose=pose)
    renderer = pyrender.OffscreenRenderer(w, h)
    flags = pyrender.RenderFlags.SHADOWS_DIRECTIONAL
    renderer.render(scene, flags=flags)
    t_end = time.perf_counter() + meta["warmup_s"]
    while time.perf_counter() < t_end:
        renderer.render(scene, flags=flags)
    samples = []
    start = time.perf_counter()
    while True:
        t0 = time.perf_counter()
        color, _depth = renderer.render(scene, flags=flags)
        samples.append((time.perf_counter() - t0) * 1e3)
        if time.perf_counter() - start >= meta["measure_s"] and len(samples) >= meta["min_frames"]:
            break
    np.save(base + "_color.npy", np.ascontiguousarray(color[..., :3], dtype=np.uint8))  # the last frame, to show
    from OpenGL import GL

    gl_renderer = GL.glGetString(GL.GL_RENDERER)
    renderer.delete()
    a = np.asarray(samples)
    print(
        json.dumps(
            {
                "pyrender_version": getattr(pyrender, "__version__", "?"),
                "numpy": np.__version__,
                "gl_renderer": gl_renderer.decode() if isinstance(gl_renderer, bytes) else str(gl_renderer),
                "samples_ms": samples,
                "frames": len(samples),
                "fps_avg": len(a) / (a.sum() / 1e3),
                "fps_min": 1e3 / a.max(),
                "fps_max": 1e3 / a.min(),
                "fps_median": 1e3 / float(np.median(a)),
                "ms_median": float(np.median(a)),
                "shadow_map_size": 2048,
                "msaa": 4,
            }
        )
    )
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1]))
