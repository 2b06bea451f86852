"""Where a deferred light pass's time goes (issue 11): the pass taken apart.

    python bench/deferred_pass_costs.py [--lights 4] [--texturing bump] [--blocks 6]
                                        [--frames 6] [--backend egl] [--out FILE.json]

Throw-away variants of shaders/deferred_light.frag (text edits of this checkout's
files, checked to apply), each in a temporary shader tree, rendered side by side in
one process (one renderer per variant, `ShaderLibrary(ctx, tree)`) on the TreeScene
at 640x480 under `shading="deferred"` (culling off, a pass per light, as Table 2),
blocks of frames interleaved in a rotating order so that load hits all alike. Each
frame runs in the renderer's timing mode (glFinish after every pass), and a variant's
figure is its deferred light passes' wall time per pass:

- `full`: the pass as it is; `full_copy`: the same shaders again, the harness's spread;
- `loop`: the one light by `for (int i = 0; i < LIGHT_COUNT; ++i)`, as before light_steps.glsl;
- `screen_only`: a constant colour: the full-screen triangle, far-plane depth test,
  blending into the RGBA32F target, nothing read;
- `one_layer`, `three_layers`: texel fetches of the position layer, of all three
  compact layers, summed into the colour (no G-buffer decoding, no slot test);
- `gbuffer_load`: gbuffer_load() (fetches, surface table, slot test and discard), no light;
- `no_slot_test`: the full pass without the slot test's discard (valid only where
  every surface is of one slot, as on the TreeScene).

Reports each variant's median per-pass time and its paired ratio to `full` (median of
the per-block ratios), and its largest HDR difference from `full`. The cost variants
change the image: they measure cost, they are not renderers.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))  # the checkout's glrender, before importing it

from glrender.bench.configs import build_scene  # noqa: E402
from glrender.bench.shader_edits import interleaved_times, ratios_to, shader_tree  # noqa: E402
from glrender.context import create_context  # noqa: E402
from glrender.options import RenderOptions  # noqa: E402
from glrender.renderer import Renderer  # noqa: E402
from glrender.shader_library import ShaderLibrary  # noqa: E402

PASS = "deferred_light.frag"
GBUFFER = "include/gbuffer.glsl"
MAIN = "void main() {\n"
ONE_LIGHT = "    add_light(0, g, V, ng, height, color);   // by a constant index (include/light_steps.glsl)\n"
LOOP = """    for (int i = 0; i < LIGHT_COUNT; ++i)
        add_light(i, g, V, ng, height, color);
"""
SLOT_TEST = "    if ((code >> 6) != int(u_gbuffer_slot))\n        return false;\n"
PX = "    ivec2 px = ivec2(gl_FragCoord.xy);\n"
FETCH = "texelFetch(u_gbuffer_{}, px, 0)"
BODIES = {
    "screen_only": "    frag_color = vec4(1e-6, 0.0, 0.0, 1.0);\n",
    "one_layer": PX + f"    frag_color = vec4({FETCH.format('position')}.xyz * 1e-9, 1.0);\n",
    "three_layers": PX
    + f"    vec4 sum = {FETCH.format('position')} + {FETCH.format('normal')} + {FETCH.format('albedo')}.xyxy;\n"
    + "    frag_color = vec4(sum.xyz * 1e-9, 1.0);\n",
    "gbuffer_load": PX
    + "    GSample g;\n    if (!gbuffer_load(px, g))\n        discard;\n"
    + "    frag_color = vec4((g.P + g.N + g.s.albedo + g.s.specular) * 1e-9, 1.0);\n",
}
EDITS: dict = {
    "full": [],
    "full_copy": [],
    "loop": [(PASS, ONE_LIGHT, LOOP)],
    **{name: [(PASS, MAIN, MAIN + body + "}\nvoid unused() {\n")] for name, body in BODIES.items()},
    "no_slot_test": [(GBUFFER, SLOT_TEST, "")],
}


def pass_ms(renderer: Renderer, frames: int) -> float:
    """Median over frames of the deferred light passes' wall time per pass (timing mode)."""
    per_pass = []
    for _ in range(frames):
        stats = renderer.render(read=("srgb",), timing=True).stats["pass_stats"]
        walls = [p["wall_ms"] for p in stats if p["kind"] == "deferred_lighting"]
        per_pass.append(sum(walls) / len(walls))
    return float(np.median(per_pass))


def measure(gl, params: dict, trees: dict, blocks: int, frames: int) -> dict:
    scene_path = ROOT / "scenes" / "treescene.json"
    base = json.loads(scene_path.read_text())
    options = RenderOptions(shading="deferred")
    renderers = {
        name: Renderer(
            build_scene(base, scene_path, params, (640, 480)),
            context=gl,
            options=options,
            shaders=ShaderLibrary(gl.ctx, tree),
        )
        for name, tree in trees.items()
    }
    try:
        images = {}
        for name, renderer in renderers.items():
            for _ in range(2):
                images[name] = renderer.render(read=("hdr",)).hdr.copy()
        times = interleaved_times(renderers, pass_ms, blocks, frames)
    finally:
        for renderer in renderers.values():
            renderer.close()
    ratios = ratios_to(times, "full")
    return {
        name: {
            "pass_ms": round(float(np.median(t)), 2),
            "ratio_to_full": ratios[name][0],
            "ratios": ratios[name][1],
            "max_hdr_diff": float(np.abs(images[name] - images["full"]).max()),
        }
        for name, t in times.items()
    }


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--lights", type=int, default=4)
    parser.add_argument("--texturing", default="bump", choices=("bump", "texture", "none"))
    parser.add_argument("--blocks", type=int, default=6)
    parser.add_argument("--frames", type=int, default=6)
    parser.add_argument("--backend", default="egl")
    parser.add_argument("--out", type=Path)
    args = parser.parse_args(argv)
    params = {"texturing": args.texturing, "lights": args.lights, "shadows": "none", "culling": False, "light_batch": 1}
    gl = create_context(args.backend)
    with tempfile.TemporaryDirectory() as base:
        trees = {name: shader_tree(ROOT / "shaders", Path(base), name, edits) for name, edits in EDITS.items()}
        row = measure(gl, params, trees, args.blocks, args.frames)
    for name, v in row.items():
        print(f"{name:14s} {v['pass_ms']:7.2f} ms/pass  x{v['ratio_to_full']:.3f}  HDR diff {v['max_hdr_diff']:.3g}")
    if args.out:
        results = {"params": params, "blocks": args.blocks, "frames": args.frames, "variants": row}
        args.out.write_text(json.dumps(results, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
