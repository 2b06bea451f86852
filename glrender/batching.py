"""Which unshadowed lights share a lighting pass: the plan's cost model (no GL).

Lights that need no stencil test (unshadowed) can share lighting passes of up
to `settings.light_batch` lights: one draw per object evaluates every light of
the pass that reaches it (`Draw.lights`), instead of one pass per light. A
shared pass loses the per-light scissors, so the plan merges lights where the
cost estimate below says that is cheaper (`RenderOptions.batching = "auto"`),
or fills every pass (`"always"`).
"""

from __future__ import annotations

import numpy as np

from .culling import instance_spheres
from .plan import Draw, LightingPass
from .transforms import sphere_pixel_rects, union_rect
from .variants import Variant
from .view import View

# Cost estimate, in units of one pixel shaded by one light; calibrated on
# llvmpipe (bench/batching.py): a triangle through a lighting pass's vertex
# stage costs about 8 pixel-lights, a pass about 5000, and a pixel's base cost
# (depth test, texture fetches, blending) about one light's BRDF. A draw's pixels
# are estimated as half its bounding sphere's screen rectangle (clipped to the
# pass's scissor).
COST_TRIANGLE = 8.0
COST_PASS = 5000.0
COST_PIXEL_BASE = 1.0
COST_PIXEL_LIGHT = 1.0
PIXEL_FILL = 0.5


def instance_rects(scene, view: View) -> np.ndarray:
    """Every instance's bounding-sphere pixel rectangle (x, y, w, h), (N, 4) float: once per plan."""
    if not scene.instances:
        return np.zeros((0, 4))
    centers, radii = instance_spheres(scene)
    return sphere_pixel_rects(view.eye_from_world, view.clip_from_eye, centers, radii, view.size).astype(np.float64)


def covered_pixels(rects: np.ndarray, view: View, instances, rect=None) -> float:
    """The cost model's estimate of the pixels draws of `instances` cover: half of each
    bounding sphere's screen rectangle (`rects`: instance_rects), clipped to `rect` (None:
    the view)."""
    instances = list(instances)
    if not instances:
        return 0.0
    obj = rects[instances]
    rect = rect or (0, 0, *view.size)
    w = np.minimum(obj[:, 0] + obj[:, 2], rect[0] + rect[2]) - np.maximum(obj[:, 0], rect[0])
    h = np.minimum(obj[:, 1] + obj[:, 3], rect[1] + rect[3]) - np.maximum(obj[:, 1], rect[1])
    return float(np.sum(np.maximum(w, 0.0) * np.maximum(h, 0.0)) * PIXEL_FILL)


def group_lights(scene, view: View, batchable: dict, batch_size: int, visible: list, mode: str = "auto") -> list:
    """Unshadowed lights -> groups (tuples of light indices); a group of one is a per-light pass.

    `batchable`: light index -> (the visible instances it lights, its scissor or None)."""
    order = sorted(batchable)
    if batch_size <= 1 or len(order) <= 1:
        return [(li,) for li in order]
    rects = {li: batchable[li][1] for li in order}
    if mode == "always" or all(r is None for r in rects.values()):
        # No scissor to lose: sharing a pass only saves work.
        return [tuple(order[i : i + batch_size]) for i in range(0, len(order), batch_size)]
    position = {index: n for n, index in enumerate(visible)}
    width, height = view.size
    obj = instance_rects(scene, view)[visible]
    obj[:, 2:] += obj[:, :2]  # (x0, y0, x1, y1)
    tris = np.array([scene.meshes[scene.instances[i].mesh].triangle_count for i in visible], dtype=np.float64)
    masks = {}
    for li in order:
        m = np.zeros(len(visible))
        m[[position[i] for i in batchable[li][0]]] = 1.0
        masks[li] = m
    full = (0, 0, width, height)
    x0, y0, x1, y1 = (np.ascontiguousarray(obj[:, k]) for k in range(4))
    vertex = COST_TRIANGLE * tris

    def cost(members, counts=None):
        if counts is None:
            counts = sum(masks[li] for li in members)
        rect = union_rect([rects[li] for li in members]) or full
        w = np.minimum(x1, rect[0] + rect[2]) - np.maximum(x0, rect[0])
        h = np.minimum(y1, rect[1] + rect[3]) - np.maximum(y0, rect[1])
        pixels = np.maximum(w, 0.0) * np.maximum(h, 0.0) * PIXEL_FILL
        used = np.minimum(counts, 1.0)
        return COST_PASS + float(used @ (vertex + COST_PIXEL_BASE * pixels) + COST_PIXEL_LIGHT * (counts @ pixels))

    def area(li):
        r = rects[li] or full
        return r[2] * r[3]

    groups: list[list] = []  # [members, cost, counts]
    for li in sorted(order, key=lambda l: (-area(l), l)):
        single = cost([li], masks[li])
        best, best_gain = None, 0.0
        for group in groups:
            if len(group[0]) >= batch_size:
                continue
            counts = group[2] + masks[li]
            merged = cost(group[0] + [li], counts)
            gain = group[1] + single - merged
            if gain > best_gain:
                best, best_gain, best_cost, best_counts = group, gain, merged, counts
        if best is None:
            groups.append([[li], single, masks[li]])
        else:
            best[0].append(li)
            best[1], best[2] = best_cost, best_counts
    return sorted((tuple(sorted(g[0])) for g in groups), key=lambda g: g[0])


def batched_pass(scene, members, batchable, var) -> LightingPass:
    """One lighting pass for several unshadowed lights; each draw evaluates those that reach it."""
    lit_of = {li: set(batchable[li][0]) for li in members}
    draws = []
    for i in sorted(set().union(*lit_of.values())):
        reaching = tuple(li for li in members if i in lit_of[li])
        variant = var.lighting(i, tuple(scene.lights[li] for li in reaching))
        if len(reaching) > 1 and ("SHADING_VERTEX", 1) in variant.defines:
            # Gouraud: llvmpipe interpolates from plane equations at the window
            # origin, so an interpolated sum of lights differs from the sum of the
            # interpolated lights by up to ~2e-5 relative along thin triangles.
            # One draw per light keeps the image that of per-light passes.
            draws += [Draw(i, var.lighting(i, (scene.lights[li],)), (li,)) for li in reaching]
        else:
            draws.append(Draw(i, variant, reaching))
    # Grouped by variant (fewer program changes); each pixel gets one draw per
    # pass (depth EQUAL), so the order does not change the sums.
    first: dict[Variant, int] = {}
    for d in draws:
        first.setdefault(d.variant, len(first))
    draws.sort(key=lambda d: (first[d.variant], d.lights))
    rect = union_rect([batchable[li][1] for li in members])
    return LightingPass(
        "lighting: " + " + ".join(scene.lights[li].name for li in members),
        draws,
        light_indices=tuple(members),
        scissor=rect,
    )
