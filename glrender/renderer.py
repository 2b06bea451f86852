"""The renderer: runs a frame plan with one module per pass.

    with Renderer(scene) as renderer:
        frame = renderer.render()          # Frame: hdr, srgb, depth, stats
        frame2 = renderer.render(camera)   # same resources, another view

GPU resources (buffers, programs, textures, targets) are created once and
reused for every frame; `close()` (or leaving the `with` block) releases them.
"""
from __future__ import annotations

import importlib
import math
import time
from dataclasses import dataclass, field

import moderngl
import numpy as np

from . import frame_plan, textures
from .context import GLContext, create_context
from .gpu_mesh import GpuMesh
from .rawgl import RawGL
from .scene import Camera, Scene
from .shader_library import ShaderLibrary
from .targets import RenderTargets


@dataclass
class Frame:
    hdr: np.ndarray | None       # (H, W, 3) float32 linear, top row first
    srgb: np.ndarray | None      # (H, W, 3) uint8, top row first
    depth: np.ndarray | None     # (H, W) float32 window depth, top row first
    stats: dict = field(default_factory=dict)
    plan: frame_plan.FramePlan | None = None


def _f4(matrix: np.ndarray) -> bytes:
    """A float64 row-major numpy matrix as GL's column-major float32 bytes."""
    return np.ascontiguousarray(matrix.T, dtype=np.float32).tobytes()


def _scale_rect(rect, plan_size, target_size):
    if tuple(plan_size) == tuple(target_size):
        return tuple(int(v) for v in rect)
    sx, sy = target_size[0] / plan_size[0], target_size[1] / plan_size[1]
    x0, y0 = math.floor(rect[0] * sx), math.floor(rect[1] * sy)
    x1, y1 = math.ceil((rect[0] + rect[2]) * sx), math.ceil((rect[1] + rect[3]) * sy)
    return (x0, y0, x1 - x0, y1 - y0)


def plan_stats(scene: Scene, plan) -> dict:
    """The statistics a frame starts with: what the plan decided (culling, lights).

    Pass modules add to them while the frame runs: `draw_calls` and
    `triangles` (FrameState.draw counts its own), and their own entries under
    `stats["lights"][light name]` (merge with `setdefault(name, {}).update(...)`).
    """
    full = scene.settings.width * scene.settings.height
    lights = {}
    for name, info in plan.lights.items():
        entry = {"type": info["type"], "shadows": info.get("shadows", "none")}
        if info.get("declared_shadows", entry["shadows"]) != entry["shadows"]:
            entry["declared_shadows"] = info["declared_shadows"]
        if info.get("skipped"):
            entry["skipped"] = info["skipped"]
        else:
            rect = info.get("scissor")
            entry["lit_objects"] = len(info.get("lit", ()))
            if "casters" in info:
                entry["casters"] = len(info["casters"])
            entry["scissor"] = list(rect) if rect is not None else None
            entry["scissor_px"] = rect[2] * rect[3] if rect is not None else full
            entry["scissor_fraction"] = round(entry["scissor_px"] / max(full, 1), 4)
            entry["pass"] = info.get("pass")
        lights[name] = entry
    return {
        "draw_calls": 0, "triangles": 0, "passes": [], "passes_run": 0, "pass_stats": [],
        "culling": plan.culling, "light_batch": plan.light_batch,
        "culled": {reason: len(names) for reason, names in plan.culled.items()},
        "lights_skipped": list(plan.skipped_lights),
        "lights": lights,
    }


def _merge_light_stats(stats: dict, planned: dict):
    """Put the plan's per-light entries back beside what the pass modules wrote."""
    lights = stats.setdefault("lights", {})
    for name, entry in planned.items():
        merged = lights.setdefault(name, {})
        for key, value in entry.items():
            merged.setdefault(key, value)


def format_stats(stats: dict) -> str:
    """`render --stats`: the frame statistics as a readable table."""
    lines = [f"passes run {stats.get('passes_run', len(stats.get('passes', ())))}, "
             f"draw calls {stats.get('draw_calls', 0)}, triangles {stats.get('triangles', 0):,}, "
             f"cpu {stats.get('cpu_ms', 0.0):.2f} ms (plan {stats.get('plan_ms', 0.0):.2f} ms)"
             + (f", wall {stats['wall_ms']:.2f} ms, gpu queries {stats['gpu_ms']:.2f} ms"
                if "wall_ms" in stats else "")]
    culled = ", ".join(f"{k} {v}" for k, v in stats.get("culled", {}).items())
    lines.append(f"culling {'on' if stats.get('culling', True) else 'off'}: {culled or 'nothing'}; "
                 f"light batch {stats.get('light_batch', 1)}")
    if stats.get("lights_skipped"):
        lines.append("lights skipped: " + ", ".join(stats["lights_skipped"]))
    for name, entry in stats.get("lights", {}).items():
        rest = {k: v for k, v in entry.items() if k not in ("type", "shadows")}
        lines.append(f"  light {name}: {entry.get('type')}, shadows {entry.get('shadows')}; "
                     + ", ".join(f"{k}={v}" for k, v in rest.items()))
    timed = any("wall_ms" in p for p in stats.get("pass_stats", ()))
    header = f"  {'pass':<44} {'draws':>6} {'triangles':>10} {'cpu ms':>8}"
    if timed:
        header += f" {'wall ms':>8} {'gpu ms':>8}"
    lines.append(header)
    for p in stats.get("pass_stats", ()):
        row = f"  {p['name'][:44]:<44} {p['draw_calls']:>6} {p['triangles']:>10,} {p['cpu_ms']:>8.2f}"
        if timed:
            row += f" {p.get('wall_ms', 0.0):>8.2f} {p.get('gpu_ms', 0.0):>8.2f}"
        lines.append(row)
    if timed and stats.get("timing_note"):
        lines.append("  " + stats["timing_note"])
    return "\n".join(lines)


TIMING_NOTE = ("timing: each pass is followed by glFinish; wall ms = submit + finish (on a software "
               "rasterizer such as llvmpipe this is the pass's real cost); gpu ms = GL_TIME_ELAPSED, "
               "which llvmpipe does not fill with its deferred rasterization")


class FrameState:
    """What the passes of one frame share: matrices, counters and draw helpers."""

    def __init__(self, renderer: "Renderer", camera: Camera, plan):
        self.renderer = renderer
        self.ctx, self.raw, self.scene = renderer.ctx, renderer.raw, renderer.scene
        self.targets = renderer.targets
        self.fbo = renderer.targets.scene
        self.camera, self.plan = camera, plan
        self.eye = np.asarray(camera.position, dtype=np.float64)
        view = camera.view_matrix()
        view[:3, 3] = 0.0   # camera-relative: the eye is the origin of render space
        self.projection = camera.projection_matrix(self.scene.aspect)
        self.view_proj = self.projection @ view
        self.view_proj_bytes = _f4(self.view_proj)
        self._model_bytes: dict[int, tuple] = {}
        self._program_frame: set[int] = set()
        self.stats = plan_stats(self.scene, plan)

    def program(self, variant):
        program = self.renderer.shaders.program(variant.vertex, variant.fragment,
                                                dict(variant.defines), variant.includes)
        if program.glo not in self._program_frame:
            self._program_frame.add(program.glo)
            self.set_uniform(program, "u_view_proj", self.view_proj_bytes)
        return program

    def set_uniform(self, program, name, value):
        self.renderer.set_uniform(program, name, value)

    def model_uniforms(self, index: int) -> tuple:
        cached = self._model_bytes.get(index)
        if cached is None:
            inst = self.scene.instances[index]
            model = inst.world.copy()
            model[:3, 3] -= self.eye     # float64 subtraction: exact for huge offsets
            cached = (_f4(model), np.ascontiguousarray(inst.normal_matrix.T, dtype=np.float32).tobytes())
            self._model_bytes[index] = cached
        return cached

    def draw(self, draw, program):
        inst = self.scene.instances[draw.instance]
        model, normal = self.model_uniforms(draw.instance)
        program["u_model"].write(model)
        if "u_normal_matrix" in program:
            program["u_normal_matrix"].write(normal)
        self.renderer.bind_material(program, self.scene.materials[inst.material], draw.variant)
        mesh = self.renderer.gpu_meshes[inst.mesh]
        mesh.draw(program)
        self.stats["draw_calls"] += 1
        self.stats["triangles"] += mesh.triangle_count

    def bind_pass_resources(self, program, render_pass):
        """Textures a lighting pass samples besides the material's (a shadow map)."""
        if "shadow_map" in render_pass.options:
            self.renderer.technique("shadow_maps").bind(self, program, render_pass)

    def apply_scissor(self, rect):
        """Scissor to `rect` (x, y, w, h) in pixels of the scene's settings size
        (the size plans are made for), scaled outward when the target differs."""
        if rect is not None:
            rect = _scale_rect(rect, (self.scene.settings.width, self.scene.settings.height),
                               self.targets.size)
        self.fbo.scissor = rect

    def fullscreen(self, program):
        self.renderer.fullscreen_vao(program).render(moderngl.TRIANGLES, vertices=3)


# Which module runs each kind of pass of a frame plan.
PASS_MODULES = {
    "prepass": "prepass",
    "stencil_volumes": "shadow_volumes",
    "shadow_map": "shadow_maps",
    "lighting": "lighting",
    "resolve": "resolve",
}


class Renderer:
    """Renders one scene, many frames. See the module docstring."""

    def __init__(self, scene: Scene, backend: str | None = None, context: GLContext | None = None,
                 size: tuple | None = None, timing: bool = False):
        self.scene = scene
        self.timing = timing     # per-pass wall and timer-query times (serialises the passes)
        self._own_context = context is None
        self.gl = context or create_context(backend)
        self.gl.make_current()
        self.ctx = self.gl.ctx
        self.raw = RawGL(self.gl.get_proc_address)
        self.shaders = ShaderLibrary(self.ctx)
        self.size = size or (scene.settings.width, scene.settings.height)
        stream = scene.settings.features.vertex_data == "stream"
        self.gpu_meshes = {name: GpuMesh(self.ctx, mesh, stream) for name, mesh in scene.meshes.items()}
        self.targets = RenderTargets(self.ctx, self.raw, self.size, scene.settings.samples)
        self._fullscreen_vaos = {}
        self.textures = None
        self._techniques: dict[str, object] = {}
        self._uniform_values: dict[tuple, object] = {}
        self._timer_queries: list = []
        self.frames_rendered = 0

    # -- passes -----------------------------------------------------------------------
    def technique(self, module_name: str):
        """The per-renderer state of a pass module (its GPU resources), created on first use.

        A pass module either exposes `run(frame, pass)` (stateless) or a class
        `Technique(renderer)` with `run(frame, pass)` and `release()`.
        """
        technique = self._techniques.get(module_name)
        if technique is None:
            module = importlib.import_module(f"glrender.{module_name}")
            technique = module.Technique(self) if hasattr(module, "Technique") else module
            self._techniques[module_name] = technique
        return technique

    def run_pass(self, frame, render_pass):
        self.technique(PASS_MODULES[render_pass.kind]).run(frame, render_pass)

    # -- resources -----------------------------------------------------------------
    def fullscreen_vao(self, program):
        vao = self._fullscreen_vaos.get(program.glo)
        if vao is None:
            vao = self.ctx.vertex_array(program, [])
            self._fullscreen_vaos[program.glo] = vao
        return vao

    def set_uniform(self, program, name, value):
        """Write a uniform unless the program already holds that value.

        Uniform values live in the program object across draws and frames, so a
        value written once (a material's colours, a light's position) is not
        sent again; `_uniform_values` remembers what each program holds.
        """
        if name not in program:
            return
        if isinstance(value, bytes):
            key = value
        elif isinstance(value, (list, tuple, np.ndarray)):
            key = np.asarray(value, dtype=np.float32).tobytes() if np.ndim(value) == 2 else tuple(value)
        else:
            key = value
        slot = (program.glo, name)
        if self._uniform_values.get(slot) == key:
            return
        self._uniform_values[slot] = key
        if isinstance(key, bytes):
            program[name].write(key)
        else:
            program[name].value = key

    def bind_material(self, program, material, variant):
        for name in ("u_diffuse", "u_specular", "u_emissive"):
            self.set_uniform(program, name, getattr(material, name[2:]))
        for name in ("u_shininess", "u_roughness", "u_metallic", "u_minnaert_k"):
            self.set_uniform(program, name, float(getattr(material, name[2:])))
        self.set_uniform(program, "u_uv_scale", material.uv_scale)
        if variant is not None and textures.needs_textures(variant):
            if self.textures is None:
                self.textures = textures.TextureCache(self.ctx, self.scene)
            self.textures.bind(program, material, variant)

    # -- frames -------------------------------------------------------------------
    def plan(self, camera: Camera | None = None) -> frame_plan.FramePlan:
        return frame_plan.build_plan(self.scene, camera)

    def render(self, camera: Camera | None = None, read=("hdr", "srgb", "depth"),
               timing: bool | None = None) -> Frame:
        """One frame. `timing` (default: the renderer's) adds per-pass wall and
        timer-query times; it finishes the GL queue after every pass."""
        timing = self.timing if timing is None else timing
        start = time.perf_counter()
        self.gl.make_current()
        camera = camera or self.scene.camera
        plan = self.plan(camera)
        plan_ms = (time.perf_counter() - start) * 1e3
        frame = FrameState(self, camera, plan)
        stats = frame.stats
        planned_lights = {name: dict(entry) for name, entry in stats["lights"].items()}
        stats["plan_ms"] = plan_ms
        frame.fbo.use()
        self.raw.clear_all((*self.scene.settings.background, 1.0))
        if timing:
            self.ctx.finish()
        for number, render_pass in enumerate(plan.passes):
            calls, triangles = stats["draw_calls"], stats["triangles"]
            query = self._timer_query(number) if timing else None
            pass_start = time.perf_counter()
            if render_pass.kind != "resolve":
                frame.fbo.use()
            if query is not None:
                with query:
                    self.run_pass(frame, render_pass)
            else:
                self.run_pass(frame, render_pass)
            submitted = time.perf_counter()
            record = {"name": render_pass.name, "kind": render_pass.kind,
                      "lights": [self.scene.lights[i].name for i in render_pass.lights],
                      "draw_calls": stats["draw_calls"] - calls,
                      "triangles": stats["triangles"] - triangles,
                      "cpu_ms": (submitted - pass_start) * 1e3}
            if query is not None:
                self.ctx.finish()
                record["wall_ms"] = (time.perf_counter() - pass_start) * 1e3
                record["_query"] = query
            stats["passes"].append(render_pass.name)
            stats["pass_stats"].append(record)
        stats["passes_run"] = len(stats["passes"])
        result = self._read(read)
        if timing:
            for record in stats["pass_stats"]:
                query = record.pop("_query")
                record["gpu_ms"] = query.elapsed / 1e6
            stats["gpu_ms"] = sum(p["gpu_ms"] for p in stats["pass_stats"])
            stats["wall_ms"] = sum(p["wall_ms"] for p in stats["pass_stats"])
            stats["timing_note"] = TIMING_NOTE
        _merge_light_stats(stats, planned_lights)
        self.frames_rendered += 1
        stats["cpu_ms"] = (time.perf_counter() - start) * 1e3
        return Frame(*result, stats=stats, plan=plan)

    def _timer_query(self, number: int):
        """The n-th pass's timer query, reused from frame to frame (moderngl cannot release one)."""
        while len(self._timer_queries) <= number:
            self._timer_queries.append(self.ctx.query(time=True))
        return self._timer_queries[number]

    def _read(self, read):
        flip = lambda a: np.ascontiguousarray(a[::-1])
        hdr = flip(self.targets.read_hdr()) if "hdr" in read else None
        srgb = flip(self.targets.read_ldr()) if "srgb" in read else None
        depth = flip(self.targets.read_depth()) if "depth" in read else None
        if not read:
            self.ctx.finish()
        return hdr, srgb, depth

    def read_stencil(self) -> np.ndarray:
        return np.ascontiguousarray(self.targets.read_stencil()[::-1])

    @property
    def renderer_string(self) -> str:
        return self.gl.renderer

    # -- lifetime ----------------------------------------------------------------------
    def close(self):
        if self.ctx is None:
            return
        self.gl.make_current()
        for vao in self._fullscreen_vaos.values():
            vao.release()
        for mesh in self.gpu_meshes.values():
            mesh.release()
        for technique in self._techniques.values():
            if hasattr(technique, "release"):
                technique.release()
        if self.textures is not None:
            self.textures.release()
        self.targets.release()
        self.shaders.release()
        if self._own_context:
            self.gl.release()
        self.ctx = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
