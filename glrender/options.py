"""Render options: the switches of the renderer that are not part of a scene.

A scene file says what to draw; `RenderOptions` says how this renderer draws
it where several techniques give the same image (or an image whose difference
is the point of a benchmark). One frozen value, passed to `build_plan` and
`Renderer`; the benchmark and the tests change it with `dataclasses.replace`
(or `RenderOptions.with_`), never by setting a module global.
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace

from .gbuffer_layout import GBUFFER_LAYOUTS

VOLUME_PATHS = ("cpu", "gpu")
VOLUME_METHODS = (None, "zpass", "zfail", "per_caster")
BATCHING_MODES = ("auto", "always")
SHADING_PATHS = ("auto", "forward", "single", "deferred", "masked")
CASTER_SHAPES = ("exact", "part_hulls", "convex_hull")
VOLUME_TERMINATORS = ("stepped", "band")
VOLUME_EXTENTS = ("infinite", "receivers")


@dataclass(frozen=True)
class RenderOptions:
    """How to render; every field's default is the measured-fastest correct choice.

    - `aabb_culling`: after the bounding-sphere frustum test, test each
      surviving instance's world box too (bench/culling.py measures it).
    - `light_scissor`: scissor each light's stencil and lighting passes to the
      screen rectangle of its volume (light_scissor.py).
    - `batching`: "auto" lets the plan's cost model (batching.py) decide which
      unshadowed lights share a lighting pass; "always" fills every pass up to
      `settings.light_batch` lights.
    - `volume_path`: stencil shadow volumes from CPU silhouettes ("cpu", the
      paper's further work) or GPU extrusion of every edge quad ("gpu").
    - `volume_method`: "per_caster" (default) makes the near-plane clip volume test
      per caster: z-pass where it proves z-pass valid, z-fail (with its caps) only
      for the casters whose volume can reach the near rectangle; a light none of
      whose casters needs z-fail keeps its plan. None makes the test per light
      (z-fail for every caster of a light when one needs it, the first plan);
      "zpass" / "zfail" force one (z-pass is wrong with the camera inside a volume:
      forcing it is for tests and benchmarks). Per caster and per light gave the
      same images and lit stencil bit for bit on every scene measured (the lead's
      24-configuration snapshot, TreeScene per light, 23 random z-fail scenes).
    - `volume_casters`: the shape whose shadow volume is drawn: "exact" (the mesh),
      "part_hulls" (the convex hull of each connected part of a caster mesh) or
      "convex_hull" (of the whole mesh): far fewer, larger volume triangles and a
      different shadow, an accuracy knob measured in the benchmark's shadow-volume
      study; hulls need scipy.
    - `volume_terminator`: "stepped" (default) leaves smooth-shaded casters' own
      shadow on the facets behind the terminator, as the stencil says; "band"
      lights that band (terminator_volumes.py: an extra pass per band caster and
      light, about 2.5x the light's volume and lighting passes on a sphere, and
      wrong on concave parts that shadow themselves within an edge length). An
      accuracy knob; shadow maps always lift their test point instead (terminator.py).
    - `volume_extent`: "infinite" (default, the paper's) extrudes shadow volumes to
      infinity; "receivers" stops each caster's volume at a plane behind every
      receiver the light reaches (and the eye, for z-pass): the same shadows, the
      long sides no longer cross the screen (volume_bounds.py). Depth rounding on
      the shorter sides flips a few shadow-boundary pixels (about 1 in 6,000 on the
      TreeScene): an accuracy knob.
    - `caster_scissors`: True (default) draws each shadow-volume caster inside a
      scissor rectangle that holds every receiver pixel its volume can shadow (the
      screen bounds of its box swept to a plane behind the receivers,
      volume_bounds.caster_rects): the same triangles, so the stencil at every
      receiver pixel is bit-identical, and the long sides stop at the rectangle.
      False scissors to the light's rectangle only (the paper's).
    - `mask_resets_stencil`: True (default) makes each light mask pass of the masked path
      (shadow_masks.py) take its light's bit out of a target cleared to ones where the
      stencil is not 0, inside the rectangle its casters' volumes were drawn in, and zero
      the stencil there: the next light's volumes then need no stencil clear, and the
      mask pass no longer covers the light's whole rectangle. The same bits where a light
      applies (bit-identical images); False keeps one stencil clear per light and mask
      passes over the light's rectangle.
    - `volumes_without_color`: True (default) draws the stencil volume passes of the masked
      path (each followed by its light mask pass, which binds the mask target anyway) into
      a framebuffer that has the scene's depth-stencil buffer and no colour buffer: the
      same stencil, and llvmpipe rasterises them about 4% faster than with the RGBA32F HDR
      target bound and its writes masked off. Forward and per-light deferred passes keep
      the scene's target (there the switch would add a framebuffer change per light, and
      it measured 0.97-1.02x).
    - `snap_cascade_texels`: snap cascade origins to whole texels (no shimmer).
    - `max_anisotropy`: upper bound on `settings.anisotropy` (texture filtering).
    - `shading`: "forward" is the paper's multipass (a prepass, then every light
      re-draws the geometry); "single" draws a frame that needs no stencil and has
      one lighting pass in that one pass, no prepass (single_pass.py); "deferred"
      writes a G-buffer once and lights it with a screen pass per light
      (deferred.py; single-sample targets only, Gouraud draws stay forward);
      "masked" is deferred with the stencil-shadowed lights' passes resolved into
      per-light bits of a mask target and one screen pass for all of them and the
      unshadowed lights (shadow_masks.py);
      "auto" takes single where it applies, else masked, deferred or forward by the
      plan's cost estimate (deferred_plan.py). A path a frame cannot take falls
      back to forward (masked: to deferred).
    - `gbuffer`: the deferred G-buffer's layout (gbuffer_layout.py): "compact"
      (default) stores 40 bytes a pixel, the materials' constants in a uniform
      table (what a specular or metallic-roughness map varies per pixel in 8-16
      bytes more; "full" where a frame has 32 surfaces or more); "full" stores
      64 bytes. The same numbers reach the light passes either way
      (bit-identical images).
    - `shadow_map_cache`: keep a light's shadow map from the last frame while nothing it
      depends on changed (the light, its casters and their placement, the map's settings,
      the caster set after culling; cascades: the camera too): shadow_map_cache.py. Off,
      every map is drawn every frame (the paper's per-frame cost, which the benchmark
      reports beside the cached one). Maps are drawn every frame anyway when the vertex
      data is streamed.
    - `cube_face_culling`: a point light's cube face that no visible receiver point can
      look up draws no caster (cube_faces.py; the same image). Off by default: the faces'
      caster culling already leaves out nearly all of that work (TreeScene: none left,
      peer scene: 1,000 of 132,000 map triangles), the test costs about 0.1-0.3 ms of
      Python per light and frame, and it makes a cube map depend on the camera, which
      defeats `shadow_map_cache` across a batch of views.
    - `direct_ldr`: a frame drawn in one unblended pass (the single path, no HDR
      read, single-sample) tone maps in that pass and writes the sRGB8 target, with
      no HDR target and no resolve pass (direct_ldr.py); so does a masked deferred
      frame's last pass where it draws every surface pixel (the resolve folded into
      it); False keeps the resolve.
    - `specialize`: fold what a forward lighting draw knows of its lights and its mesh into
      its shader variant (specialize.py): the same image bit for bit, fewer instructions per
      pixel; False compiles the generic code.
    - `reuse_plan`: render the last frame's plan again while the scene, camera and
      options it was built from are unchanged (plan_cache.py); False rebuilds it
      every frame.
    - `force_state`: apply every render-state field on every change instead of
      only those that differ (debugging a state leak; slower).
    """

    aabb_culling: bool = True
    light_scissor: bool = True
    batching: str = "auto"
    volume_path: str = "cpu"
    volume_method: str | None = "per_caster"
    volume_casters: str = "exact"
    volume_terminator: str = "stepped"
    volume_extent: str = "infinite"
    caster_scissors: bool = True
    mask_resets_stencil: bool = True
    volumes_without_color: bool = True
    snap_cascade_texels: bool = True
    max_anisotropy: float = 16.0
    shading: str = "auto"
    gbuffer: str = "compact"
    shadow_map_cache: bool = True
    cube_face_culling: bool = False
    direct_ldr: bool = True
    specialize: bool = True
    reuse_plan: bool = True
    force_state: bool = False

    def __post_init__(self):
        if self.batching not in BATCHING_MODES:
            raise ValueError(f"RenderOptions.batching: {self.batching!r} (allowed: {', '.join(BATCHING_MODES)})")
        if self.volume_path not in VOLUME_PATHS:
            raise ValueError(f"RenderOptions.volume_path: {self.volume_path!r} (allowed: {', '.join(VOLUME_PATHS)})")
        if self.volume_method not in VOLUME_METHODS:
            raise ValueError(
                f"RenderOptions.volume_method: {self.volume_method!r} (allowed: None, zpass, zfail, per_caster)"
            )
        if self.volume_casters not in CASTER_SHAPES:
            raise ValueError(
                f"RenderOptions.volume_casters: {self.volume_casters!r} (allowed: {', '.join(CASTER_SHAPES)})"
            )
        if self.volume_terminator not in VOLUME_TERMINATORS:
            raise ValueError(
                f"RenderOptions.volume_terminator: {self.volume_terminator!r} "
                f"(allowed: {', '.join(VOLUME_TERMINATORS)})"
            )
        if self.volume_extent not in VOLUME_EXTENTS:
            raise ValueError(
                f"RenderOptions.volume_extent: {self.volume_extent!r} (allowed: {', '.join(VOLUME_EXTENTS)})"
            )
        if self.shading not in SHADING_PATHS:
            raise ValueError(f"RenderOptions.shading: {self.shading!r} (allowed: {', '.join(SHADING_PATHS)})")
        if self.gbuffer not in GBUFFER_LAYOUTS:
            raise ValueError(f"RenderOptions.gbuffer: {self.gbuffer!r} (allowed: {', '.join(GBUFFER_LAYOUTS)})")
        if not self.max_anisotropy >= 1.0:
            raise ValueError(f"RenderOptions.max_anisotropy: {self.max_anisotropy!r} (must be >= 1)")

    def with_(self, **changes) -> RenderOptions:
        """A copy with some fields changed (unknown names raise TypeError)."""
        return replace(self, **changes)

    @classmethod
    def field_names(cls) -> tuple:
        return tuple(f.name for f in fields(cls))


DEFAULT_OPTIONS = RenderOptions()
