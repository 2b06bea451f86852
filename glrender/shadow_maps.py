"""Shadow maps (Williams 1978): a depth-only pass per shadow-mapped light, then
a depth-compare lookup (sampler2DShadow) in that light's lighting pass
(shaders/include/shadow_lookup.glsl). Every light keeps one depth atlas; what
it holds is planned in shadow_map_views.py (spot: one view; point: six
guard-banded cube faces, since llvmpipe, Mesa 22.3, returns 0 for every
samplerCubeShadow compare; directional: 1 to 4 cascades).

Bias (per light, `shadow_map`): `slope_bias` is the polygon offset factor of
the depth pass; the lookup compares each tap with the receiver's own plane
there (one-sided receiver-plane depth bias) less `bias` (a fraction of the
map's depth range, in linear depth) and one texel of the plane's slope, so
edges do not move; `normal_bias` optionally lifts the receiver along its
geometric normal (docs/lighting.md, "Shadow maps").

Faces are drawn two-sided into the maps, as the CPU reference treats occluders.

Plan side (no GL): `plan_light` -> a `ShadowMapPass` naming its atlas. GL
side: `ShadowMaps` draws it and publishes the atlas as a `ShadowAtlas`
resource under that name; the lighting pass binds it. An atlas whose content
key (shadow_map_cache.py) is the one it was drawn with is not drawn again
(`RenderOptions.shadow_map_cache`); spot and cube maps are drawn in a space
around the light, so that the camera is not in them.
"""

from __future__ import annotations

from dataclasses import dataclass

import moderngl

from .plan import Draw, ResourceRef, ShadowMapPass, ShadowPlan, ShadowRequest
from .render_state import SHADOW_DEPTH
from .shadow_map_bytes import MapBytes
from .shadow_map_cache import content_key, map_origin, may_cache
from .shadow_map_views import (
    DEPTH_UNIT,
    DEPTH_VARIANT,
    SHADOW_UNIT,
    ShadowViews,
    light_views,
    receiver_defines,
)
from .variants import Variant, surface_defines, used_maps


def plan_light(request: ShadowRequest) -> ShadowPlan:
    """The light's depth pass and the atlas its lighting pass reads; nothing when no
    caster falls in any of the map's views."""
    scene = request.scene
    light = scene.lights[request.light]
    seen = None
    if request.options.cube_face_culling:
        seen = (request.view, [i for i in request.lit if scene.instances[i].receive_shadows])
    views = light_views(
        scene, request.view.camera, light, list(request.casters), request.options.snap_cascade_texels, seen
    )
    if not views.casters:
        return ShadowPlan()
    atlas = ResourceRef(f"shadow atlas: {light.name}")
    depth = ShadowMapPass(
        f"shadow map: {light.name}",
        [Draw(i, caster_variant(scene, i)) for i in views.casters],
        light=request.light,
        views=views,
        atlas=atlas,
        filter=light.shadow_map.filter,
        slope_bias=light.shadow_map.slope_bias,
    )
    return ShadowPlan([depth], shadow_map=atlas, receiver_defines=receiver_defines(light, views))


def caster_variant(scene, index: int) -> Variant:
    """The depth pass's draw: DEPTH_VARIANT, or a cut-out one for alpha-masked materials."""
    inst = scene.instances[index]
    material = scene.materials[inst.material]
    if material.alpha_mode != "mask":
        return DEPTH_VARIANT
    maps = used_maps(material, scene.settings.features, scene.meshes[inst.mesh].uvs is not None)
    defines = surface_defines(material, maps, "depth")
    return Variant(DEPTH_VARIANT.vertex, DEPTH_VARIANT.fragment, tuple(sorted((k, 1) for k in defines)))


# The uniforms the depth pass writes: a program with no other uniform (attributes are
# "in_*") draws a caster with one write, the placement, where FrameState.draw would find
# nothing else to write (no normal matrix, material or terminator uniform).
DEPTH_WRITES = frozenset({"u_render_from_object", "u_light_clip_from_render"})


@dataclass
class Atlas:
    """One light's depth texture and its framebuffer, kept across frames; `content`: the
    content key (shadow_map_cache.py) of what it holds, None when it must be drawn."""

    key: tuple
    texture: object
    fbo: object
    content: tuple | None = None

    def release(self):
        self.fbo.release()
        self.texture.release()


@dataclass
class ShadowAtlas:
    """The frame resource a lighting pass samples: the atlas and its lookup uniforms."""

    texture: object
    uniforms: dict
    raw_sampler: object

    def bind(self, frame, program):
        names = frame.renderer.shaders.names(program)
        if "u_shadow_map" in names:
            self.texture.use(SHADOW_UNIT)
            frame.set_uniform(program, "u_shadow_map", SHADOW_UNIT)
        if "u_shadow_depth" in names:  # PCSS blocker search: the depths, no compare
            self.texture.use(DEPTH_UNIT)
            self.raw_sampler.use(DEPTH_UNIT)
            frame.set_uniform(program, "u_shadow_depth", DEPTH_UNIT)
        for name, value in self.uniforms.items():
            frame.set_uniform(program, name, value)


class ShadowMaps:
    """GPU side: one depth atlas per shadow-mapped light, reused across frames."""

    def __init__(self, renderer) -> None:
        self.ctx = renderer.ctx
        self.atlases: dict = {}  # light index -> Atlas
        self._raw_depth = None  # sampler without compare (PCSS blocker search)
        self.bytes = MapBytes()  # placements, clip matrices, lookup uniforms kept across frames
        self._plain: dict = {}  # program -> whether its casters draw with one write (plain_program)

    def atlas(self, light_index: int, views: ShadowViews, filter_name: str) -> Atlas:
        cols, rows = views.grid
        key = (cols * views.size, rows * views.size, filter_name)
        atlas = self.atlases.get(light_index)
        if atlas is not None and atlas.key == key:
            return atlas
        if atlas is not None:
            atlas.release()
        texture = self.ctx.depth_texture(key[:2])
        texture.compare_func = "<="
        smooth = moderngl.NEAREST if filter_name == "none" else moderngl.LINEAR
        texture.filter = (smooth, smooth)
        texture.repeat_x = texture.repeat_y = False
        atlas = self.atlases[light_index] = Atlas(key, texture, self.ctx.framebuffer(depth_attachment=texture))
        return atlas

    def raw_sampler(self):
        if self._raw_depth is None:
            self._raw_depth = self.ctx.sampler(
                repeat_x=False, repeat_y=False, compare_func="", filter=(moderngl.NEAREST, moderngl.NEAREST)
            )
        return self._raw_depth

    def run(self, frame, render_pass: ShadowMapPass):
        light = frame.scene.lights[render_pass.light]
        views = render_pass.views
        atlas = self.atlas(render_pass.light, views, render_pass.filter)
        origin = map_origin(light, views, frame.view.eye)
        content = (
            content_key(frame.scene, render_pass, origin) if may_cache(frame.scene, frame.renderer.options) else None
        )
        cached = content is not None and atlas.content == content
        if not cached:
            self.draw_views(frame, render_pass, atlas, origin)
            atlas.content = content
        uniforms = self.bytes.lookup(render_pass.light, light, views, frame.view.camera)
        frame.resources[render_pass.atlas] = ShadowAtlas(atlas.texture, uniforms, self.raw_sampler())
        self.record(frame, light, views)
        frame.stats["lights"][light.name]["shadow_map_cached"] = cached

    def draw_views(self, frame, render_pass: ShadowMapPass, atlas: Atlas, origin):
        """Every view into its tile, in a space whose origin is `origin` (map_origin)."""
        views = render_pass.views
        frame.state.apply(SHADOW_DEPTH.with_(polygon_offset=(render_pass.slope_bias, 0.0)))
        frame.state.use(atlas.fbo, (0, 0, *atlas.key[:2]))
        frame.state.clear(depth=1.0)
        program = frame.program(DEPTH_VARIANT)
        origin_key = origin.tobytes()
        instances, light = frame.scene.instances, render_pass.light
        draws = {d.instance: d for d in render_pass.draws}
        models = {i: self.bytes.model(light, i, instances[i].world, origin, origin_key) for i in draws}
        for k, view in enumerate(views.views):
            col, row = views.tile(k)
            frame.state.viewport(atlas.fbo, (col * views.size, row * views.size, views.size, views.size))
            clip = self.bytes.clip(light, k, view, origin, origin_key)
            program["u_light_clip_from_render"].write(clip)
            self.draw_casters(frame, [draws[i] for i in view.casters], program, clip, models)

    def draw_casters(self, frame, draws: list, program, clip: bytes, models: dict):
        """The casters of one view: plain depth draws with one uniform write each (what
        FrameState.draw does for them, without its look-ups), cut-out casters as it draws them."""
        plain = self.plain_program(frame, program)
        place = program["u_render_from_object"]
        for draw in draws:
            index = draw.instance
            if draw.variant is DEPTH_VARIANT and plain:
                place.write(models[index])
                frame.draw_mesh(index, program, count_triangles=True)
            elif draw.variant is DEPTH_VARIANT:
                frame.draw(draw, program, models[index])
            else:  # a cut-out caster (alpha mask)
                masked = frame.program(draw.variant)
                masked["u_light_clip_from_render"].write(clip)
                frame.draw(draw, masked, models[index])

    def plain_program(self, frame, program) -> bool:
        """Whether FrameState.draw would write nothing but the placement with `program` in the
        current state (no other uniform, culling already off for double-sided materials)."""
        plain = self._plain.get(program.glo)
        if plain is None:
            names = frame.renderer.shaders.names(program)
            plain = self._plain[program.glo] = all(n in DEPTH_WRITES or n.startswith("in_") for n in names)
        return plain and frame.state.current is not None and frame.state.current.cull is None

    @staticmethod
    def record(frame, light, views: ShadowViews):
        stats = frame.stats["lights"].setdefault(light.name, {})
        stats.update(
            shadow_map=views.kind,
            shadow_map_size=views.size,
            shadow_map_views=len(views.views),
            shadow_map_casters=sum(len(v.casters) for v in views.views),
        )  # draws, all views
        if views.kind == "cascades":
            stats.update(
                cascades=len(views.views),
                cascade_splits=[float(s) for s in views.splits],
                cascade_texel=[float(v.texel) for v in views.views],
            )

    def release(self):
        for atlas in self.atlases.values():
            atlas.release()
        self.atlases.clear()
        self.bytes.clear()
        if self._raw_depth is not None:
            self._raw_depth.release()
            self._raw_depth = None
