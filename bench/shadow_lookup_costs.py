"""Where a shadow-mapped lighting pass's time goes (issue 11): the lookup taken apart.

    python bench/shadow_lookup_costs.py [--configs dir_map,spot_map] [--blocks 8] [--frames 8]
                                        [--backend egl] [--out FILE.json]

Throw-away variants of shaders/include/shadow_lookup.glsl, each written into a
temporary shader tree (text edits of this checkout's file, checked to apply), rendered
side by side in one process (one renderer per variant, `ShaderLibrary(ctx, tree)`),
blocks of frames interleaved in a rotating order so that load hits all alike:

- `full`: the lookup as it is (the scene's filter, pcf3 by default);
- `no_lookup`: visibility 1, the lookup compiled out (the variant otherwise the same);
- `one_tap`: the bare minimum, one hardware 2x2 compare at the receiver's own atlas
  coordinates (no bias, no receiver plane, no normal offset, no tile clamp);
- `maths_only`: all of the lookup's per-pixel maths for one tap, no texture read;
- `filter_none`: one tap with all of the maths (what filter "none" costs);
- `quad`: pcf3's 9 taps replaced by pcf2's 4;
- `no_receiver_plane`, `no_terminator`: the receiver-plane gradient (zero) or the
  shadow terminator's lift left out;
- rewrites of the same maths (images within rounding of `full`): `gradient_per_view`
  (the gradient's 2x2 inverse taken once per view, not per pixel), `to_window_constants`
  (window depth as a - b / d; cascades: one reciprocal, not a division per tap),
  `offset_taps` (pcf3 as nine textureOffset taps around one uv; valid only where the
  tile clamp never acts: one view, or cube faces with their guard bands);
- `full_copy`: the same shaders again, the harness's own spread.

Frames are read back as sRGB (`render(read=("srgb",))`). Reports each variant's median
frame and its paired ratio to `full` (median of the per-block ratios), and each
variant's largest sRGB difference from `full` (levels of 255). The cost variants change
the image: they measure cost, they are not renderers.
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

from glrender.bench.shader_edits import interleaved_times, ratios_to, shader_tree  # noqa: E402
from glrender.context import create_context  # noqa: E402
from glrender.renderer import Renderer  # noqa: E402
from glrender.shader_library import ShaderLibrary  # noqa: E402

LOOKUP = "include/shadow_lookup.glsl"
VISIBILITY = "    vec3 ng = face_normal(p);        // derivatives first, in uniform control flow\n"
PCF3 = "#elif defined(SHADOW_FILTER_PCF3)\n    return filter_grid(c, 1);"
ONE_TAP = """#ifdef SHADOW_CUBE
    vec4 s = u_shadow_from_render[cube_face(p - u_shadow_light_render)] * vec4(p, 1.0);
#else
    vec4 s = u_shadow_from_render[0] * vec4(p, 1.0);
#endif
#ifdef SHADOW_CASCADES
    return SHADOW_RESULT(texture(u_shadow_map, vec3(s.xy, s.z - 0.001)));
#else
    return SHADOW_RESULT(texture(u_shadow_map, vec3(s.xy / s.w, s.z / s.w - 0.0001)));
#endif
"""
GRADIENT = """    mat2 texels_from_step = mat2(dot(mu, e1) / step.x, dot(mv, e1) / step.y,
                                 dot(mu, e2) / step.x, dot(mv, e2) / step.y) / w;
    float nr = -dot(ng, L);
    nr = nr < 0.0 ? min(nr, -0.01) : max(nr, 0.01);   // grazing: at most 100 x the plane's tilt
    vec2 per_step = dot(L, axis) / nr * vec2(dot(ng, e1), dot(ng, e2));
    return transpose(inverse(texels_from_step)) * per_step;"""
# The same gradient with the inverse taken at w = 1 (uniform-only, no per-pixel inverse):
# w inverse(T)^T E n (L . axis) / (n . -L).
GRADIENT_PER_VIEW = """    mat2 t = transpose(inverse(mat2(dot(mu, e1) / step.x, dot(mv, e1) / step.y,
                                    dot(mu, e2) / step.x, dot(mv, e2) / step.y)));
    vec3 pu = t[0][0] * e1 + t[1][0] * e2, pv = t[0][1] * e1 + t[1][1] * e2;
    float nr = -dot(ng, L);
    nr = nr < 0.0 ? min(nr, -0.01) : max(nr, 0.01);
    return (w * dot(L, axis) / nr) * vec2(dot(pu, ng), dot(pv, ng));"""
TO_WINDOW = [
    ("return depth / c.range;", "return depth * (1.0 / c.range);"),
    (
        "    return r.y * (d - r.x) / ((r.y - r.x) * d);",
        "    float a = r.y / (r.y - r.x);\n    return a - (a * r.x) / d;",
    ),
]
# pcf3 as 9 textureOffset taps around one uv (the atlas's edge clamp in place of the tile clamp).
OFFSET_TAP = (
    "textureOffset(u_shadow_map, vec3(c.uv, clamp(to_window(c, tap_reference(c, vec2(X, Y))), 0.0, 1.0)), ivec2(X, Y))"
)
OFFSETS = " + ".join(OFFSET_TAP.replace("X", str(x)).replace("Y", str(y)) for y in (-1, 0, 1) for x in (-1, 0, 1))
EDITS = {
    "full": [],
    "full_copy": [],  # the same shaders again: the harness's own spread
    "no_lookup": [(VISIBILITY, "    return SHADOW_RESULT(1.0);\n" + VISIBILITY)],
    "one_tap": [(VISIBILITY, ONE_TAP + VISIBILITY)],
    "maths_only": [
        (PCF3, PCF3.replace("filter_grid(c, 1)", "to_window(c, tap_reference(c, vec2(0.0))) > 0.5 ? 1.0 : 0.0"))
    ],
    "filter_none": [(PCF3, PCF3.replace("filter_grid(c, 1)", "shadow_tap(c, vec2(0.0))"))],
    "quad": [(PCF3, PCF3.replace("filter_grid(c, 1)", "filter_quad(c)"))],
    "no_receiver_plane": [(GRADIENT, "    return vec2(0.0);")],
    "no_terminator": [("    if (gl < 0.0 && nl > 0.0) {", "    if (false) {")],
    "gradient_per_view": [(GRADIENT, GRADIENT_PER_VIEW)],
    "to_window_constants": TO_WINDOW,
    "offset_taps": [(PCF3, PCF3.replace("filter_grid(c, 1)", f"({OFFSETS}) / 9.0"))],
}


def frame_ms(renderer: Renderer, frames: int) -> float:
    times = []
    for _ in range(frames):
        start = time.perf_counter()
        renderer.render(read=("srgb",))
        times.append((time.perf_counter() - start) * 1e3)
    return float(np.median(times))


def measure(gl, config: str, trees: dict, blocks: int, frames: int) -> dict:
    scene = peer_scene.load(config)
    renderers = {name: Renderer(scene, context=gl, shaders=ShaderLibrary(gl.ctx, tree)) for name, tree in trees.items()}
    try:
        images = {}
        for name, renderer in renderers.items():
            for _ in range(3):
                images[name] = renderer.render(read=("srgb",)).srgb.astype(np.int16)
        times = interleaved_times(renderers, frame_ms, blocks, frames)
    finally:
        for renderer in renderers.values():
            renderer.close()
    ratios = ratios_to(times, "full")
    return {
        name: {
            "median_ms": round(float(np.median(t)), 2),
            "ratio_to_full": ratios[name][0],
            "ratios": ratios[name][1],
            "max_srgb_diff": int(np.abs(images[name] - images["full"]).max()),
        }
        for name, t in times.items()
    }


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--configs", default="dir_map,spot_map")
    parser.add_argument("--blocks", type=int, default=8)
    parser.add_argument("--frames", type=int, default=8)
    parser.add_argument("--backend", default="egl")
    parser.add_argument("--out", type=Path)
    args = parser.parse_args(argv)
    gl = create_context(args.backend)
    results: dict[str, object] = {"blocks": args.blocks, "frames": args.frames, "configs": {}}
    with tempfile.TemporaryDirectory() as base:
        trees = {
            name: shader_tree(ROOT / "shaders", Path(base), name, [(LOOKUP, old, new) for old, new in edits])
            for name, edits in EDITS.items()
        }
        for config in args.configs.split(","):
            results["configs"][config] = row = measure(gl, config, trees, args.blocks, args.frames)
            for name, v in row.items():
                ms, ratio, diff = v["median_ms"], v["ratio_to_full"], v["max_srgb_diff"]
                print(f"{config:12s} {name:20s} {ms:8.2f} ms  x{ratio:.3f}  sRGB diff {diff}")
    if args.out:
        args.out.write_text(json.dumps(results, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
