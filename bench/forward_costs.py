"""Where a one-pass forward frame's per-pixel time goes, and what specialisation saves (issue 11).

    python bench/forward_costs.py [--configs dir,spot,point5,all7] [--blocks 8] [--frames 8]
                                  [--backend egl] [--out FILE.json]

On the peer scene (bench/peers/scene.py; one lighting pass straight into sRGB8), side by
side in one process, blocks of frames interleaved in a rotating order so that load hits
all alike (one renderer per variant):

- `specialized`: the frame as it renders (RenderOptions.specialize, the default);
- `generic`: RenderOptions(specialize=False), the generic lighting code (the same image);
- `constant`: lighting.frag writing the material's diffuse colour, nothing computed per
  pixel: what the frame costs without its shading (rasterisation, depth test, sRGB
  store, vertex work, Python, read-back);
- `panda_maths` (one directional light only): the maths of Panda3D 1.10's generated
  shader for the same light (normalize(N), Blinn-Phong with the half vector of an
  infinitely distant viewer, no guards, no tone map), a different image: the per-pixel
  work the peer does.

The cost variants are text edits of this checkout's shaders in a temporary tree
(`ShaderLibrary(ctx, tree)`), checked to apply. Reports each variant's median frame (wall
and process CPU: llvmpipe's raster threads included) and its paired ratio to
`specialized`, and its largest sRGB difference from it (levels of 255).
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))  # the checkout's glrender, before importing it
sys.path.insert(0, str(ROOT / "bench" / "peers"))

import scene as peer_scene  # noqa: E402  (bench/peers/scene.py)

from glrender.bench.shader_edits import block_orders, shader_tree  # noqa: E402
from glrender.context import create_context  # noqa: E402
from glrender.options import RenderOptions  # noqa: E402
from glrender.renderer import Renderer  # noqa: E402
from glrender.shader_library import ShaderLibrary  # noqa: E402

OUTPUT = "    frag_color = vec4(color, 1.0);\n#endif\n}"
CONSTANT = [("lighting.frag", OUTPUT, "    frag_color = vec4(u_diffuse, 1.0);\n#endif\n}")]
SURFACE = "    Surface s = material_constants();\n    s.albedo = surface_albedo(uv);"
PANDA = """    vec3 Np = normalize(v_normal);
    vec3 Lp = u_light_position_render[0].xyz;
    vec3 diffuse = u_light_color[0] * clamp(dot(Np, Lp), 0.0, 1.0);
    vec3 Hp = normalize(Lp + vec3(0.0, 0.0, 1.0));
    vec3 specular = u_light_color[0] * pow(clamp(dot(Np, Hp), 0.0, 1.0), u_shininess);
    frag_color = vec4(clamp((u_ambient + diffuse) * u_diffuse, 0.0, 1.0) + specular * u_specular, 1.0);
    return;
"""
PANDA_MATHS = [("lighting.frag", SURFACE, PANDA + SURFACE)]


def block(renderer: Renderer, frames: int) -> tuple:
    renderer.render(read=("srgb",))
    walls, cpu0 = [], time.process_time()
    for _ in range(frames):
        t0 = time.perf_counter()
        renderer.render(read=("srgb",))
        walls.append(time.perf_counter() - t0)
    return float(np.median(walls)) * 1e3, (time.process_time() - cpu0) / frames * 1e3


def measure(gl, config: str, variants: dict, blocks: int, frames: int) -> dict:
    scene = peer_scene.load(config)
    renderers = {
        name: Renderer(scene, context=gl, shaders=ShaderLibrary(gl.ctx, tree), options=options)
        for name, (tree, options) in variants.items()
    }
    try:
        images = {name: r.render(read=("srgb",)).srgb.astype(int) for name, r in renderers.items()}
        names, wall, cpu = list(renderers), {n: [] for n in renderers}, {n: [] for n in renderers}
        for order in block_orders(names, blocks):
            for name in order:
                w, c = block(renderers[name], frames)
                wall[name].append(w)
                cpu[name].append(c)
    finally:
        for r in renderers.values():
            r.close()
    ref = "specialized"
    return {
        name: {
            "wall_ms": float(np.median(wall[name])),
            "cpu_ms": float(np.median(cpu[name])),
            "wall_ratio": float(np.median(np.array(wall[name]) / wall[ref])),
            "cpu_ratio": float(np.median(np.array(cpu[name]) / cpu[ref])),
            "max_srgb_diff": int(np.abs(images[name] - images[ref]).max()),
        }
        for name in names
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--configs", default="dir,spot,point5,all7")
    ap.add_argument("--blocks", type=int, default=8)
    ap.add_argument("--frames", type=int, default=8)
    ap.add_argument("--backend", default="egl")
    ap.add_argument("--out", type=Path)
    args = ap.parse_args(argv)
    gl = create_context(args.backend)
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        base = Path(tmp)
        plain = ROOT / "shaders"
        constant, panda = (
            shader_tree(ROOT / "shaders", base, name, edits)
            for name, edits in (("constant", CONSTANT), ("panda", PANDA_MATHS))
        )
        for config in args.configs.split(","):
            variants = {
                "specialized": (plain, RenderOptions()),
                "generic": (plain, RenderOptions(specialize=False)),
                "constant": (constant, RenderOptions()),
            }
            if config == "dir":
                variants["panda_maths"] = (panda, RenderOptions())
            results[config] = measure(gl, config, variants, args.blocks, args.frames)
            print(f"[{config}]")
            for name, r in results[config].items():
                print(
                    f"  {name:12s} {r['wall_ms']:6.2f} ms wall ({r['wall_ratio']:.3f}x)  "
                    f"{r['cpu_ms']:6.2f} ms CPU ({r['cpu_ratio']:.3f}x)  max sRGB diff {r['max_srgb_diff']}"
                )
    if args.out:
        args.out.write_text(json.dumps(results, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
