"""The machine's floors: the cheapest this GL can draw the benchmark's passes, and each configuration's sum of them.

`measure_floors` times a depth-only full-screen pass and the TreeScene's
geometry with raw moderngl, and the renderer's own full-screen lighting pass
on a screen-filling plane; `floor_for` adds up a configuration's floors (a
lower bound of its frame time).
"""

from __future__ import annotations

import math
import time
from typing import cast

import moderngl
import numpy as np

from ..rawgl import RawGL
from ..render_state import RenderState, StateTracker
from ..scene_loader import load_scene
from .configs import scene_data
from .measure import Bench, load_average
from .paper import ISSUE_FLOORS
from .spread import boot_medians, load_fields

DEPTH_ONLY = RenderState(color_write=False, cull=None)  # depth test LESS, writes on

_DEPTH_VS = """#version 330
uniform float u_z;
void main() {
    vec2 p = vec2(float((gl_VertexID & 1) * 4 - 1), float((gl_VertexID >> 1) * 4 - 1));
    gl_Position = vec4(p, u_z, 1.0);
}"""
_GEOM_VS = """#version 330
uniform mat4 u_mvp;
in vec3 in_position;
void main() { gl_Position = u_mvp * vec4(in_position, 1.0); }"""
_EMPTY_FS = """#version 330
void main() {}"""


def _floor_plane_data(size, model: str, lights: int) -> dict:
    """A plane filling the whole screen, seen from above, with `lights` point lights."""
    nodes: list[dict] = [{"name": "floor", "mesh": "plane", "material": "m"}]
    for k in range(lights):
        a = 2 * math.pi * k / max(lights, 1)
        nodes.append(
            {
                "name": f"l{k}",
                "translation": [2.0 * math.cos(a), 3.0, 2.0 * math.sin(a)],
                "light": {"type": "point", "intensity": 0.5},
            }
        )
    mat = {"model": model, "diffuse": [0.6, 0.6, 0.6], "specular": [0.3, 0.3, 0.3], "shininess": 32}
    if model == "cook-torrance":
        mat["roughness"] = 0.35
    return {
        "format": "glrender-scene/1",
        "settings": {
            "width": int(size[0]),
            "height": int(size[1]),
            "light_batch": 1,
            "features": {"texturing": "none", "shadows": False, "culling": False},
        },
        "camera": {"position": [0, 5, 0], "target": [0, 0, 0], "up": [0, 0, -1], "fov_y": 60, "near": 0.1, "far": 50},
        "materials": {"m": mat},
        "meshes": {"plane": {"primitive": "plane", "size": [200, 200]}},
        "nodes": nodes,
    }


def measure_floors(bench: Bench) -> dict:
    """The machine's floors at the benchmark size, measured here:

    - depth-only full-screen pass (raw moderngl, depth test on, no colour);
    - geometry throughput: the TreeScene's triangles drawn depth-only (triangles/s);
    - full-screen Blinn-Phong and Cook-Torrance (GGX) lighting passes: the renderer's
      own lighting pass on a screen-filling plane, the slope of frame time over 0..4 lights;
    - the fixed frame: clear + full-screen prepass + resolve (the same scene, no light).
    """
    opts = bench.opts
    size = tuple(opts.size)
    gl = bench.gl
    assert gl is not None, "Bench.open() first"
    ctx = gl.ctx
    gl.make_current()
    out: dict = {"size": list(size), "load_blocks": [[load_average(), None]]}
    reps = 20 if opts.quick else 60
    # depth-only full screen
    depth = ctx.depth_texture(size)
    fbo = ctx.framebuffer(depth_attachment=depth)
    prog = ctx.program(vertex_shader=_DEPTH_VS, fragment_shader=_EMPTY_FS)
    vao = ctx.vertex_array(prog, [])
    state = StateTracker(RawGL(gl.get_proc_address))
    try:
        state.apply(DEPTH_ONLY)
        state.use(fbo)

        def depth_run(n):
            state.clear(depth=1.0)
            ctx.finish()
            t0 = time.perf_counter()
            for i in range(n):
                prog["u_z"].value = 0.9 - 0.8 * i / n  # each draw passes and writes
                vao.render(moderngl.TRIANGLES, vertices=3)
            ctx.finish()
            return (time.perf_counter() - t0) * 1e3

        depth_run(3)
        runs = [depth_run(reps) for _ in range(3)]
        single = [depth_run(1) for _ in range(3)]
        out["depth_only_ms"] = max(1e-4, (float(np.median(runs)) - float(np.median(single))) / (reps - 1))
        # geometry throughput
        scene = load_scene(bench.scene_path, data=scene_data(bench.base, {"lights": 1}, size), assets=bench.assets)
        pos_parts, idx_parts, base = [], [], 0
        for inst in scene.instances:  # indexed, as the renderer draws (vertex reuse)
            m = scene.meshes[inst.mesh]
            w = inst.world
            pos_parts.append(m.positions.astype(np.float64) @ w[:3, :3].T + w[:3, 3])
            idx_parts.append(m.indices.astype(np.uint32) + base)
            base += len(m.positions)
        pos = np.concatenate(pos_parts).astype(np.float32)
        idx = np.concatenate(idx_parts).astype(np.uint32)
        tris = len(idx)
        vbo = ctx.buffer(pos.tobytes())
        ibo = ctx.buffer(idx.tobytes())
        gprog = ctx.program(vertex_shader=_GEOM_VS, fragment_shader=_EMPTY_FS)
        gvao = ctx.vertex_array(gprog, [(vbo, "3f", "in_position")], ibo, index_element_size=4)
        mvp = scene.camera.projection_matrix(size[0] / size[1]) @ scene.camera.view_matrix()
        cast(moderngl.Uniform, gprog["u_mvp"]).write(np.ascontiguousarray(mvp.T, dtype=np.float32).tobytes())
        greps = 6 if opts.quick else 20

        def geom_run(n):
            state.clear(depth=1.0)
            ctx.finish()
            t0 = time.perf_counter()
            for _ in range(n):
                gvao.render(moderngl.TRIANGLES)
            ctx.finish()
            return (time.perf_counter() - t0) * 1e3

        geom_run(2)
        g = float(np.median([geom_run(greps) for _ in range(3)]))
        out["geometry_ms_per_treescene"] = g / greps
        out["geometry_tris_per_s"] = tris * greps / (g / 1e3)
        out["geometry_triangles"] = tris
        gvao.release()
        gprog.release()
        vbo.release()
        ibo.release()
    finally:
        vao.release()
        prog.release()
        fbo.release()
        depth.release()
    # the renderer's full-screen lighting passes
    counts = (0, 1, 2) if opts.quick else (0, 1, 2, 4)
    for model, key in (("blinn-phong", "blinn_phong_ms"), ("cook-torrance", "ggx_ms")):
        xs, ys, boots = [], [], []
        for n in counts:
            scene = load_scene(None, data=_floor_plane_data(size, model, n), assets=bench.assets)
            renderer = bench.renderer(scene, size)
            try:
                for _ in range(3):
                    renderer.render(read=())
                samples: list[float] = []
                t_end = time.perf_counter() + (0.15 if opts.quick else 0.6)
                while time.perf_counter() < t_end or len(samples) < 3:
                    t0 = time.perf_counter()
                    renderer.render(read=())
                    samples.append((time.perf_counter() - t0) * 1e3)
            finally:
                renderer.close()
            xs.append(n)
            ys.append(float(np.median(samples)))
            boots.append(boot_medians(samples, seed=n))
        slope, _intercept = np.polyfit(xs, ys, 1)
        out[key] = float(max(slope, 1e-4))
        slopes = np.polyfit(xs, np.stack(boots), 1)[0]  # the slope over every resample of the medians
        out[key.replace("_ms", "_ms_ci")] = [float(v) for v in np.percentile(slopes, (2.5, 97.5))]
        out[key.replace("_ms", "_frames_ms")] = dict(zip(map(str, xs), ys))
        if model == "blinn-phong":
            out["fixed_frame_ms"] = float(ys[0])  # clear + full-screen prepass + resolve, 0 lights
    out["issue_figures"] = ISSUE_FLOORS
    out["load_blocks"][0][1] = load_average()
    out.update(load_fields(out["load_blocks"]))
    return out


def floor_for(rec: dict, floors: dict, coverage: float) -> float | None:
    """The sum of machine floors for a configuration's passes (a lower bound of its frame):
    fixed frame + triangles / geometry rate + per light coverage x full-screen shading +
    per shadow-map face its texels at the depth-only rate."""
    if not floors or rec.get("status") != "ok":
        return None
    p = rec["params"]
    w, h = rec["size"]
    scale = (w * h) / float(floors["size"][0] * floors["size"][1])
    shade = floors["ggx_ms"] if p.get("model") == "cook-torrance" else floors["blinn_phong_ms"]
    total = floors.get("fixed_frame_ms", 0.0) * scale
    total += rec.get("triangles", 0) / floors["geometry_tris_per_s"] * 1e3
    passes = (rec.get("profile") or {}).get("passes") or []
    # Every light is shaded over the covered pixels at least once, whatever the passes
    # (forward per light, batched, one pass, deferred): the configuration's light count.
    lights = p.get("lights")
    if lights is None:
        lights = sum(
            len(q.get("lights") or [1]) if q.get("kind") == "masked_lighting" else 1
            for q in passes
            if q.get("kind") in ("lighting", "deferred_lighting", "masked_lighting")
        )
    if not passes and lights == 0:
        lights = len([n for n in rec.get("stats", {}).get("passes", []) if "lighting" in str(n)])
    total += int(lights) * shade * scale * coverage
    sm = p.get("shadow_map") or {}
    if p.get("shadows") == "map":
        texels = float(sm.get("size", 1024)) ** 2
        faces = sum(1 for q in passes if q.get("kind") == "shadow_map") or int(p.get("lights", 1))
        total += faces * floors["depth_only_ms"] * texels / float(floors["size"][0] * floors["size"][1])
    return total
