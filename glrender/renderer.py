"""The renderer: runs a frame plan as written, one runner per kind of pass.

    with Renderer(scene) as renderer:
        frame = renderer.render()          # Frame: hdr, srgb, depth, stats
        frame2 = renderer.render(camera)   # same resources, another view

Per frame: one `View` (frame_plan.plan_view), one `FramePlan` built from it,
then each pass record handed to its runner (techniques.PASS_RUNNERS) with the
`FrameState` below: the view, the render-state tracker, the frame's resources
by name, counters and draw helpers. GPU resources (buffers, programs,
textures, targets, shadow atlases) are created once and reused for every
frame; `close()` (or leaving the `with` block) releases them.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import moderngl
import numpy as np

from . import direct_ldr, frame_plan, plan_cache, terminator, textures
from .assets import AssetCache
from .budget import check_resources
from .context import GLContext, create_context
from .errors import SceneError
from .frame_stats import TIMING_NOTE, format_stats, merge_light_stats, plan_stats
from .gpu_mesh import GpuMesh
from .instrument import GLWorkMeter
from .limits import DEFAULT_MAX_MEMORY, driver_limits
from .options import DEFAULT_OPTIONS, RenderOptions
from .plan import FramePlan
from .rawgl import RawGL
from .render_state import PREPASS, StateTracker
from .scene import Camera, Scene
from .shader_library import ShaderLibrary
from .targets import RenderTargets
from .techniques import PASS_RUNNERS
from .transforms import gl_matrix
from .view import View

__all__ = ["Frame", "FrameState", "Renderer", "format_stats"]


@dataclass
class Frame:
    hdr: np.ndarray | None  # (H, W, 3) float32 linear, top row first
    srgb: np.ndarray | None  # (H, W, 3) uint8, top row first
    depth: np.ndarray | None  # (H, W) float32 window depth, top row first
    stats: dict = field(default_factory=dict)
    plan: FramePlan | None = None


_same = lambda value: value  # noqa: E731
# The material's uniforms (the field is the name without `u_`) and the conversion of its value.
MATERIAL_UNIFORMS = (
    *((name, _same) for name in ("u_diffuse", "u_specular", "u_emissive", "u_uv_scale")),
    *((name, float) for name in ("u_shininess", "u_roughness", "u_metallic", "u_minnaert_k")),
    *((name, float) for name in ("u_occlusion_strength", "u_alpha_cutoff", "u_opacity")),  # model materials
)


def scale_rect(rect, plan_size, target_size):
    """A rectangle in pixels of the plan's size, scaled outward to the target's."""
    if rect is None or tuple(plan_size) == tuple(target_size):
        return None if rect is None else tuple(int(v) for v in rect)
    sx, sy = target_size[0] / plan_size[0], target_size[1] / plan_size[1]
    x0, y0 = math.floor(rect[0] * sx), math.floor(rect[1] * sy)
    x1, y1 = math.ceil((rect[0] + rect[2]) * sx), math.ceil((rect[1] + rect[3]) * sy)
    return (x0, y0, x1 - x0, y1 - y0)


class FrameState:
    """What the passes of one frame share: the view, the state tracker, resources, counters."""

    def __init__(self, renderer: Renderer, plan: FramePlan):
        self.renderer = renderer
        self.scene, self.plan, self.view = renderer.scene, plan, plan.view
        self.state: StateTracker = renderer.state
        self.targets = renderer.targets
        self.target = renderer.targets.scene  # what the passes draw into (direct_ldr: the sRGB8 one)
        self.resources: dict = {}  # ResourceRef -> what the pass that made it left
        self.stats = plan_stats(self.scene, plan)
        self._clip_from_render = gl_matrix(self.view.clip_from_render)
        self._model_bytes: dict[int, tuple] = {}
        self._program_frame: set[int] = set()
        meter = renderer.gl_meter
        self.submit = meter.measure if meter is not None else _call

    def program(self, variant):
        program = self.renderer.variant_program(variant)
        if program.glo not in self._program_frame:
            self._program_frame.add(program.glo)
            self.set_uniform(program, "u_clip_from_render", self._clip_from_render)
        return program

    def set_uniform(self, program, name, value):
        self.renderer.set_uniform(program, name, value)

    def scissor(self, rect):
        """A plan rectangle (pixels of the scene's settings size) in pixels of the target."""
        return scale_rect(rect, self.view.size, self.targets.size)

    def model_uniforms(self, index: int) -> tuple:
        """(render_from_object, normal matrix) of an instance, as GL bytes, once per frame."""
        cached = self._model_bytes.get(index)
        if cached is None:
            cached = self._model_bytes[index] = self.renderer.instance_uniforms(index, self.view.eye)
        return cached

    def draw(self, draw, program, model: bytes | None = None):
        """One instance with its material: the draws of the prepass, lighting and depth passes
        (`model`: u_render_from_object for a pass whose space has another origin than the eye)."""
        inst = self.scene.instances[draw.instance]
        eye_model, normal = self.model_uniforms(draw.instance)
        program["u_render_from_object"].write(eye_model if model is None else model)
        if "u_normal_from_object" in self.renderer.shaders.names(program):
            program["u_normal_from_object"].write(normal)
        if "u_terminator_height" in self.renderer.shaders.names(program):  # shadow-map receivers
            program["u_terminator_height"].value = self.renderer.terminator_height(draw.instance)
        material = self.scene.materials[inst.material]
        self.renderer.bind_material(program, material, draw.variant)
        culling = self.state.current
        if material.double_sided and culling is not None and culling.cull is not None:
            self.state.apply(culling.with_(cull=None))  # both faces; the pass's state after the draw
            self.draw_mesh(draw.instance, program, count_triangles=True)
            self.state.apply(culling)
        else:
            self.draw_mesh(draw.instance, program, count_triangles=True)

    def draw_mesh(self, index: int, program, count_triangles: bool = False):
        """An instance's mesh with whatever `program` reads, uniforms already set
        (`count_triangles`: a scene draw, counted in stats["triangles"])."""
        mesh = self.renderer.gpu_meshes[self.scene.instances[index].mesh]
        mesh.draw(program, self.submit)
        self.stats["draw_calls"] += 1
        if count_triangles:
            self.stats["triangles"] += mesh.triangle_count

    def fullscreen(self, program):
        self.submit(self.renderer.fullscreen_vao(program).render, moderngl.TRIANGLES, vertices=3)
        self.stats["draw_calls"] += 1


def _call(fn, *args, **kwargs):
    return fn(*args, **kwargs)


class Renderer:
    """Renders one scene, many frames. See the module docstring.

    `options`: how to render (RenderOptions); `assets`: an AssetCache shared with
    other renderers (decoded textures); `shaders`: a ShaderLibrary on the same
    context shared with other renderers (its programs compile once; the caller
    releases it); `gl_meter`: a GLWorkMeter that times every GL call doing a
    frame's work; `timing`: per-pass wall and timer-query times.
    """

    def __init__(
        self,
        scene: Scene,
        backend: str | None = None,
        context: GLContext | None = None,
        size: tuple | None = None,
        timing: bool = False,
        options: RenderOptions | None = None,
        assets: AssetCache | None = None,
        gl_meter: GLWorkMeter | None = None,
        shaders: ShaderLibrary | None = None,
        max_memory: int | None = DEFAULT_MAX_MEMORY,
    ):
        self.scene = scene
        self.options = options or DEFAULT_OPTIONS
        self.timing = timing  # per-pass wall and timer-query times (serialises the passes)
        self.assets = assets
        self.gl_meter = gl_meter
        self._own_context = context is None
        self.gl = context or create_context(backend)
        self.gl.make_current()
        self.ctx = self.gl.ctx
        self._refuse_unaffordable(scene, size, max_memory)
        self.raw = RawGL(self.gl.get_proc_address)
        self.state = StateTracker(self.raw, self.options.force_state, gl_meter.measure if gl_meter else None)
        self._own_shaders = shaders is None
        self.shaders = shaders or ShaderLibrary(self.ctx)
        self.size = size or (scene.settings.width, scene.settings.height)
        stream = scene.settings.features.vertex_data == "stream"
        self.gpu_meshes = {name: GpuMesh(self.ctx, mesh, stream) for name, mesh in scene.meshes.items()}
        self.targets = RenderTargets(self.ctx, self.raw, self.size, scene.settings.samples)
        self._fullscreen_vaos: dict = {}
        self.textures: textures.TextureCache | None = None
        self.runners: dict = {}
        self._uniform_values: dict[tuple, object] = {}
        self._plans = plan_cache.PlanCache()
        self._instance_uniforms: dict[int, tuple] = {}  # instance -> (world bytes, eye bytes, uniforms)
        self._terminator_heights: dict[int, tuple] = {}  # instance -> ((mesh, world bytes), height)
        self._material_uniforms: dict[int, tuple] = {}  # program -> ((uniform, conversion), ...)
        self._needs_textures: dict = {}  # variant -> whether its draws bind material maps
        self._variant_programs: dict = {}  # variant -> its program (ShaderLibrary.program)
        self.ldr_clear_colors: dict = {}  # (background, exposure, tone map) -> direct_ldr.clear_color
        self._timer_queries: list = []
        self.frames_rendered = 0

    def _refuse_unaffordable(self, scene: Scene, size: tuple | None, max_memory: int | None) -> None:
        """SceneError, before anything is allocated, for a scene beyond the driver's limits,
        the static bounds or the memory budget (budget.py)."""
        problems = check_resources(scene, driver_limits(self.ctx), max_memory, size)
        if problems:
            if self._own_context:
                self.gl.release()
            raise SceneError(problems)

    # -- passes -----------------------------------------------------------------------
    def runner(self, pass_type):
        """The runner of a kind of pass (its GPU resources), created on first use."""
        runner = self.runners.get(pass_type)
        if runner is None:
            runner = self.runners[pass_type] = PASS_RUNNERS[pass_type](self)
        return runner

    def run_pass(self, frame: FrameState, render_pass):
        self.runner(type(render_pass)).run(frame, render_pass)

    # -- resources -----------------------------------------------------------------
    def fullscreen_vao(self, program):
        vao = self._fullscreen_vaos.get(program.glo)
        if vao is None:
            vao = self.ctx.vertex_array(program, [])
            self._fullscreen_vaos[program.glo] = vao
        return vao

    def variant_program(self, variant):
        """The compiled program of a shader variant (the library's, looked up once per variant)."""
        program = self._variant_programs.get(variant)
        if program is None:
            program = self._variant_programs[variant] = self.shaders.program(
                variant.vertex, variant.fragment, dict(variant.defines), variant.includes
            )
        return program

    def set_uniform(self, program, name, value):
        """Write a uniform unless the program already holds that value.

        Uniform values live in the program object across draws and frames, so a
        value written once (a material's colours, a light's position) is not
        sent again; `_uniform_values` remembers what each program holds.
        """
        if name not in self.shaders.names(program):
            return
        kind = type(value)
        if kind is bytes or kind is float or kind is int:
            key = value
        elif kind is tuple and all(type(v) is float or type(v) is int for v in value):
            key = value  # a vector of Python numbers, compared as it is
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

    def instance_uniforms(self, index: int, eye) -> tuple:
        """(render_from_object, normal matrix) of an instance as GL bytes, kept from frame to
        frame while its world matrix (and, for the first, the eye) holds the same bytes."""
        world = self.scene.instances[index].world
        world_key, eye_key = world.tobytes(), eye.tobytes()
        kept = self._instance_uniforms.get(index)
        if kept is not None and kept[0] == world_key and kept[1] == eye_key:
            return kept[2]
        if kept is not None and kept[0] == world_key:
            normal = kept[2][1]
        else:
            normal = np.ascontiguousarray(self.scene.instances[index].normal_matrix.T, dtype=np.float32).tobytes()
        render_from_object = world.copy()
        render_from_object[:3, 3] -= eye  # float64 subtraction: exact for huge offsets
        out = (gl_matrix(render_from_object), normal)
        self._instance_uniforms[index] = (world_key, eye_key, out)
        return out

    def terminator_height(self, index: int) -> float:
        """terminator.terminator_height of an instance (a matrix 2-norm), kept while its mesh
        and world matrix are the same."""
        inst = self.scene.instances[index]
        world_key = (inst.mesh, inst.world.tobytes())
        kept = self._terminator_heights.get(index)
        if kept is None or kept[0] != world_key:
            kept = self._terminator_heights[index] = (world_key, terminator.terminator_height(self.scene, index))
        return kept[1]

    def bind_material(self, program, material, variant):
        names = self._material_uniforms.get(program.glo)
        if names is None:  # the material uniforms this program has (a depth program: none)
            names = self._material_uniforms[program.glo] = tuple(
                (name, convert) for name, convert in MATERIAL_UNIFORMS if name in self.shaders.names(program)
            )
        for name, convert in names:
            self.set_uniform(program, name, convert(getattr(material, name[2:])))
        needs = self._needs_textures.get(variant)
        if needs is None:
            needs = self._needs_textures[variant] = variant is not None and textures.needs_textures(variant)
        if needs:
            if self.textures is None:
                self.textures = textures.TextureCache(self.ctx, self.scene, self.options.max_anisotropy, self.assets)
            self.textures.bind(program, material, variant, self.shaders.names(program))

    # -- frames -------------------------------------------------------------------
    def view(self, camera: Camera | None = None) -> View:
        return frame_plan.plan_view(self.scene, camera)

    def plan(self, camera: Camera | None = None, read=("hdr", "srgb", "depth")) -> FramePlan:
        """The plan of the frame `render(camera, read)` draws."""
        return frame_plan.build_plan(self.scene, options=self.options, view=self.view(camera), hdr_output="hdr" in read)

    def _frame_plan(self, camera: Camera | None, read) -> tuple:
        """(the frame's plan, whether it is the last frame's): reused while its inputs are
        unchanged (plan_cache.py), unless RenderOptions.reuse_plan is off."""
        if not self.options.reuse_plan:
            return self.plan(camera, read), False
        key = plan_cache.plan_key(self.scene, camera or self.scene.camera, self.options, "hdr" in read)
        return self._plans.get(key, lambda: self.plan(camera, read))

    def render(self, camera: Camera | None = None, read=("hdr", "srgb", "depth"), timing: bool | None = None) -> Frame:
        """One frame. `timing` (default: the renderer's) adds per-pass wall and
        timer-query times; it finishes the GL queue after every pass."""
        timing = self.timing if timing is None else timing
        start = time.perf_counter()
        self.gl.make_current()
        self.state.invalidate()  # another renderer may share this context
        plan, reused = self._frame_plan(camera, read)
        plan_ms = (time.perf_counter() - start) * 1e3
        frame = FrameState(self, plan)
        stats = frame.stats
        planned_lights = {name: dict(entry) for name, entry in stats["lights"].items()}
        stats["plan_ms"], stats["plan_reused"] = plan_ms, reused
        background = (*self.scene.settings.background, 1.0)
        to_ldr = direct_ldr.writes_ldr(plan)
        if to_ldr:  # one pass into sRGB8: the background is cleared as the bytes it encodes to
            background, frame.target = direct_ldr.clear_color(self), self.targets.ldr_scene
            self.state.apply(PREPASS)
        self.state.use(frame.target)
        self.state.clear(color=background, depth=1.0, stencil=0)
        if timing:
            self.ctx.finish()
        for number, render_pass in enumerate(plan.passes):
            stats["pass_stats"].append(self._run_recorded(frame, render_pass, number if timing else None))
            stats["passes"].append(render_pass.name)
        stats["passes_run"] = len(stats["passes"])
        hdr, srgb, depth = self._read(read, frame.submit, direct_ldr.stored_bottom_first(plan))
        if timing:
            for record in stats["pass_stats"]:
                record["gpu_ms"] = record.pop("_query").elapsed / 1e6
            stats["gpu_ms"] = sum(p["gpu_ms"] for p in stats["pass_stats"])
            stats["wall_ms"] = sum(p["wall_ms"] for p in stats["pass_stats"])
            stats["timing_note"] = TIMING_NOTE
        merge_light_stats(stats, planned_lights)
        self.frames_rendered += 1
        stats["cpu_ms"] = (time.perf_counter() - start) * 1e3
        return Frame(hdr, srgb, depth, stats=stats, plan=plan)

    def _run_recorded(self, frame: FrameState, render_pass, timed_number: int | None) -> dict:
        """Run one pass; its record for `stats["pass_stats"]` (with a timer query when timed)."""
        stats = frame.stats
        calls, triangles = stats["draw_calls"], stats["triangles"]
        query = self._timer_query(timed_number) if timed_number is not None else None
        pass_start = time.perf_counter()
        if render_pass.kind != "resolve":
            self.state.use(frame.target)
        if query is not None:
            with query:
                self.run_pass(frame, render_pass)
        else:
            self.run_pass(frame, render_pass)
        record = {
            "name": render_pass.name,
            "kind": render_pass.kind,
            "lights": [self.scene.lights[i].name for i in render_pass.lights],
            "draw_calls": stats["draw_calls"] - calls,
            "triangles": stats["triangles"] - triangles,
            "cpu_ms": (time.perf_counter() - pass_start) * 1e3,
        }
        if query is not None:
            self.ctx.finish()
            record["wall_ms"] = (time.perf_counter() - pass_start) * 1e3
            record["_query"] = query
        return record

    def _timer_query(self, number: int):
        """The n-th pass's timer query, reused from frame to frame (moderngl cannot release one)."""
        while len(self._timer_queries) <= number:
            self._timer_queries.append(self.ctx.query(time=True))
        return self._timer_queries[number]

    def _read(self, read, submit, bottom_first_ldr: bool = False):
        flip = lambda a: np.ascontiguousarray(a[::-1])
        hdr = flip(submit(self.targets.read_hdr)) if "hdr" in read else None
        srgb = None
        if "srgb" in read and bottom_first_ldr:  # the last pass drew it itself (direct_ldr.py)
            srgb = submit(self.targets.read_ldr_stored)[::-1].copy()
        elif "srgb" in read:
            srgb = submit(self.targets.read_ldr)  # the resolve wrote it top row first
        depth = flip(submit(self.targets.read_depth)) if "depth" in read else None
        if not read:
            submit(self.ctx.finish)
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
        for runner in self.runners.values():
            runner.release()
        if self.textures is not None:
            self.textures.release()
        self.targets.release()
        if self._own_shaders:
            self.shaders.release()
        if self._own_context:
            self.gl.release()
        self.ctx = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
