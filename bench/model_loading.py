"""Time to first frame and peak memory of a large textured glTF model (built here, no download).

    python bench/model_loading.py [--texture 2048] [--subdivisions 6] [--rounds 3] [--trees A B]

Builds a GLB like a scanned asset (DamagedHelmet-sized: four 2048^2 textures:
base colour, metallic-roughness + occlusion, normal, emissive; an icosphere
of 20 * 4^s triangles with UVs), then, in fresh processes (interleaved when
comparing), loads it with glrender.load_scene and renders one 640x480 frame.
Prints the wall time from the start of the load to the first frame's pixels
and the peak RSS of the process (ru_maxrss) per round, and their medians.
`--trees A B`: source trees (PYTHONPATH) compared in interleaved rounds.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path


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


def first_frame(path: str) -> dict:
    start = time.perf_counter()
    import glrender

    scene = glrender.load_scene(path)
    loaded = time.perf_counter()
    with glrender.Renderer(scene) as renderer:
        renderer.render()
    done = time.perf_counter()
    peak_kb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return {"load_s": loaded - start, "first_frame_s": done - start, "peak_rss_mb": peak_kb / 1024.0}


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--texture", type=int, default=2048)
    parser.add_argument("--subdivisions", type=int, default=6)
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--trees", nargs="*", default=[""], help="source trees to compare (interleaved)")
    parser.add_argument("--child", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.child:
        print(json.dumps(first_frame(args.child)))
        return
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "model.glb"
        build(path, args.texture, args.subdivisions)
        size = path.stat().st_size / 1e6
        print(f"model: {size:.1f} MB, 20 * 4^{args.subdivisions} triangles, 5 x {args.texture}^2 textures")
        runs: dict = {tree: [] for tree in args.trees}
        for _ in range(args.rounds):
            for tree in args.trees:
                env = {**os.environ, **({"PYTHONPATH": tree} if tree else {})}
                command = [sys.executable, __file__, "--child", str(path)]
                out = subprocess.run(command, capture_output=True, text=True, check=True, env=env)
                runs[tree].append(json.loads(out.stdout.strip().splitlines()[-1]))
                print(tree or "(installed)", runs[tree][-1])
        for tree, records in runs.items():
            medians = {k: round(statistics.median(r[k] for r in records), 2) for k in records[0]}
            print(f"median {tree or '(installed)'}: {medians}")


if __name__ == "__main__":
    main()
