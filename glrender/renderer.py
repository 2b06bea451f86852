"""The renderer: runs a frame plan with one module per pass.

    with Renderer(scene) as renderer:
        frame = renderer.render()          # Frame: hdr, srgb, depth, stats
        frame2 = renderer.render(camera)   # same resources, another view

GPU resources (buffers, programs, textures, targets) are created once and
reused for every frame; `close()` (or leaving the `with` block) releases them.
"""
from __future__ import annotations

import importlib
import time
from dataclasses import dataclass, field

import moderngl
import numpy as np

from . import frame_plan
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
        self.stats = {"draw_calls": 0, "triangles": 0, "passes": []}

    def program(self, variant):
        program = self.renderer.shaders.program(variant.vertex, variant.fragment,
                                                dict(variant.defines), variant.includes)
        if program.glo not in self._program_frame:
            self._program_frame.add(program.glo)
            self.set_uniform(program, "u_view_proj", self.view_proj_bytes)
        return program

    @staticmethod
    def set_uniform(program, name, value):
        if name not in program:
            return
        if isinstance(value, bytes):
            program[name].write(value)
        elif isinstance(value, (list, tuple, np.ndarray)) and np.ndim(value) == 2:
            program[name].write(np.asarray(value, dtype=np.float32).tobytes())
        else:
            program[name].value = tuple(value) if isinstance(value, (list, tuple, np.ndarray)) else value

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
                 size: tuple | None = None):
        self.scene = scene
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
        self.material_binders: list = []
        self._techniques: dict[str, object] = {}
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

    def bind_material(self, program, material, variant):
        for name in ("u_diffuse", "u_specular", "u_emissive"):
            FrameState.set_uniform(program, name, getattr(material, name[2:]))
        for name in ("u_shininess", "u_roughness", "u_metallic", "u_minnaert_k"):
            FrameState.set_uniform(program, name, float(getattr(material, name[2:])))
        FrameState.set_uniform(program, "u_uv_scale", material.uv_scale)
        for binder in self.material_binders:
            binder(program, material, variant)

    # -- frames -------------------------------------------------------------------
    def plan(self, camera: Camera | None = None) -> frame_plan.FramePlan:
        return frame_plan.build_plan(self.scene, camera)

    def render(self, camera: Camera | None = None, read=("hdr", "srgb", "depth")) -> Frame:
        start = time.perf_counter()
        self.gl.make_current()
        camera = camera or self.scene.camera
        plan = self.plan(camera)
        frame = FrameState(self, camera, plan)
        frame.fbo.use()
        self.raw.clear_all((*self.scene.settings.background, 1.0))
        for render_pass in plan.passes:
            if render_pass.kind != "resolve":
                frame.fbo.use()
            self.run_pass(frame, render_pass)
            frame.stats["passes"].append(render_pass.name)
        result = self._read(read)
        self.frames_rendered += 1
        frame.stats["cpu_ms"] = (time.perf_counter() - start) * 1e3
        return Frame(*result, stats=frame.stats, plan=plan)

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
