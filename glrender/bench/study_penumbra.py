"""Benchmark study `penumbra`: soft-shadow penumbra width against a physical area light,
beside its cost, for each filter and shadow-map size.

The scene is the tests' card-over-floor case (tests/test_soft_shadows.py): a card
2 m above a floor, its straight edge under the light 4 m up (a sphere for point,
a disc for spot lights of radius `radius`; the sun: tan(angular radius) = radius
/ 4 m). The error is the 10-90% width of the GPU's profile across the edge (the
floor's pixels binned by world x) against the width of the visible fraction that
glrender/soft_shadow_reference.py integrates with the CPU ray caster; PCSS is
given the light's size, the fixed filters are what they are whatever the light.
The cost is the median ms of the shadowed frame (render without read-back, GL
finished) over interleaved rounds, and its excess over the same frame unshadowed.
"""

from __future__ import annotations

import math
import statistics
import time

import numpy as np

from .. import reference as ref
from .. import soft_shadow_reference as ssr
from ..renderer import Renderer
from ..scene_loader import load_scene
from .study_penumbra_report import TITLE

LIGHT_HEIGHT, CARD_HEIGHT = 4.0, 2.0
SIZE = (256, 96)  # the study's frame (error and cost)


def cases(quick: bool) -> list:
    """(light type, filter, map size, light radius at 4 m) of each row."""
    if quick:
        return [("spot", f, s, 0.2) for f in ("pcf3", "pcss") for s in (512, 1024)]
    kinds, filters, sizes, radii = (
        ("spot", "point", "directional"),
        ("pcf3", "pcf5", "poisson", "pcss"),
        (512, 1024, 2048),
        (0.05, 0.2, 0.5),
    )
    return [(k, f, s, r) for k in kinds for f in filters for s in sizes for r in radii]


def steps(quick: bool) -> int:
    return len(cases(quick))


def light_dict(kind: str, filter_name: str, size: int, radius: float) -> dict:
    shadow_map = {"filter": filter_name, "size": size, "light_size": radius}
    if kind == "spot":
        light = {"type": "spot", "direction": [0, -1, 0], "outer_angle": 50, "inner_angle": 45}
    elif kind == "point":
        light = {"type": "point"}
    else:
        light = {"type": "directional", "direction": [0, -1, 0]}
        shadow_map["light_size"] = radius / LIGHT_HEIGHT
    return dict(light, intensity=1.0, shadows="map", shadow_map=shadow_map)


def span_of(kind: str, radius: float) -> float:
    """Half the floor's x range in view: the penumbra and some umbra and light each side."""
    return (1.5 if kind == "directional" else 2.5) * radius


def scene_data(light: dict, span: float) -> dict:
    width, height = SIZE
    fov = math.degrees(2 * math.atan(span / 5.0 * height / width))
    node = {"name": "light", "translation": [0, LIGHT_HEIGHT, 0], "light": light}
    return {
        "format": "glrender-scene/1",
        "settings": {"width": width, "height": height, "ambient": [0, 0, 0], "background": [0, 0, 0]},
        "camera": {"position": [0, 1.0, 5.0], "target": [0, 0, 0], "fov_y": fov, "near": 0.1, "far": 50},
        "textures": {},
        "materials": {"m": {"model": "lambert", "diffuse": [0.8, 0.8, 0.8]}},
        "meshes": {"floor": {"primitive": "plane", "size": [6, 6]}, "card": {"primitive": "plane", "size": [3, 6]}},
        "nodes": [
            {"name": "floor", "mesh": "floor", "material": "m"},
            {"name": "card", "mesh": "card", "material": "m", "translation": [-1.5, CARD_HEIGHT, 0.0]},
            node,
        ],
    }


def floor_x(scene):
    """World x of the floor at each pixel (NaN off the floor), and the pixels' mean z."""
    origins, dirs = ref.camera_rays(scene.camera, scene.settings.width, scene.settings.height)
    t = ref.intersect_plane(origins, dirs, [0, 0, 0], [0, 1, 0])
    points = origins + np.where(np.isfinite(t), t, 0.0)[..., None] * dirs
    return np.where(np.isfinite(t), points[..., 0], np.nan), float(points[..., 2][np.isfinite(t)].mean())


def profile(x, vis, span: float, bins: int = 64):
    """(bin centres, mean visibility per bin) over [-span, span]."""
    keep = np.isfinite(x) & np.isfinite(vis)
    edges = np.linspace(-span, span, bins + 1)
    index = np.digitize(x[keep], edges) - 1
    inside = (index >= 0) & (index < bins)
    total = np.bincount(index[inside], vis[keep][inside], bins)
    count = np.bincount(index[inside], None, bins)
    ok = count > 0
    return (0.5 * (edges[1:] + edges[:-1]))[ok], (total / np.maximum(count, 1))[ok]


def reference_profile(kind: str, radius: float, z: float, cache: dict) -> tuple:
    """(x, visible fraction, 10-90% width) of the physical light across the edge at depth z."""
    key = (kind, radius, round(z, 2))
    if key not in cache:
        span = span_of(kind, radius)
        scene = load_scene(None, data=scene_data(light_dict(kind, "pcss", 512, radius), span))
        x = np.linspace(-span, span, 64)
        points = np.stack([x, np.zeros_like(x), np.full_like(x, z)], -1)
        v = ssr.visible_fraction(scene, scene.lights[0], points, np.tile([0.0, 1.0, 0.0], (len(x), 1)))
        cache[key] = (x, v, ssr.penumbra_width(x, v))
    return cache[key]


def _timed(renderer, rounds: int) -> tuple:
    """Median ms of the shadowed and the unshadowed frame, interleaved."""
    light = renderer.scene.lights[0]
    on: list[float] = []
    off: list[float] = []
    for _ in range(rounds):
        for shadows, out in (("map", on), ("none", off)):
            light.shadows = shadows
            start = time.perf_counter()
            renderer.render(read=())
            renderer.ctx.finish()
            out.append((time.perf_counter() - start) * 1e3)
    light.shadows = "map"
    return statistics.median(on), statistics.median(off)


def measure_case(gl, kind, filter_name, size, radius, cache, rounds=5) -> dict:
    span = span_of(kind, radius)
    scene = load_scene(None, data=scene_data(light_dict(kind, filter_name, size, radius), span))
    light = scene.lights[0]
    with Renderer(scene, context=gl) as renderer:
        shadowed = renderer.render(read=("hdr",)).hdr.mean(axis=-1)
        light.shadows = "none"
        plain = renderer.render(read=("hdr",)).hdr.mean(axis=-1)
        light.shadows = "map"
        ms, ms_plain = _timed(renderer, rounds)
    vis = np.where(plain > 1e-7, shadowed / np.maximum(plain, 1e-30), np.nan)
    x, z = floor_x(scene)
    xs, v = profile(x, vis, span)
    width = ssr.penumbra_width(xs, v)
    ref_x, ref_v, expected = reference_profile(kind, radius, z, cache)
    return {
        "light": kind,
        "filter": filter_name,
        "map_size": size,
        "radius": radius,
        "label": f"{kind} {filter_name} {size} r={radius}",
        "width_m": width,
        "reference_width_m": expected,
        "width_error_pct": 100.0 * (width / expected - 1.0),
        "ms_median": ms,
        "ms_over_unshadowed": ms - ms_plain,
        "profile_x": [float(a) for a in xs],
        "profile_v": [float(a) for a in v],
        "reference_x": [float(a) for a in ref_x],
        "reference_v": [float(a) for a in ref_v],
    }


def run_penumbra_study(bench, step) -> dict:
    """Every case on the bench's GL context; `step(label)` after each."""
    cache: dict = {}
    out: dict = {
        "title": TITLE,
        "size": list(SIZE),
        "reference": "the visible fraction of the physical light (soft_shadow_reference.visible_fraction, 256 "
        "rays per receiver, CPU ray caster) at the profile's bin centres; widths are 10-90%",
        "rows": [],
    }
    for kind, filter_name, size, radius in cases(bench.opts.quick):
        try:
            row = measure_case(bench.gl, kind, filter_name, size, radius, cache)
            row["status"] = "ok"
        except Exception as exc:  # noqa: BLE001 - a case that fails is reported, the rest go on
            row = {"label": f"{kind} {filter_name} {size} r={radius}", "status": "skipped", "reason": str(exc)[:200]}
        out["rows"].append(row)
        step(f"penumbra {row['label']}: " + (f"{row['width_error_pct']:+.1f}%" if row["status"] == "ok" else "skipped"))
    return out
