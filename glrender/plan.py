"""The frame plan's types: typed pass records that carry everything their pass needs.

A plan is derived from the scene, the view and the render options alone (no
GL; `frame_plan.build_plan`), printed by `glrender plan`, asserted in tests
and run as written by the renderer: no technique recomputes a view, a scissor
or a method. A resource one pass makes and a later pass reads (a shadow atlas)
is named by a `ResourceRef` in both records and handed on by that name.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import ClassVar, Optional, Tuple

from .gbuffer_layout import GBufferLayout
from .options import RenderOptions
from .scene import Scene
from .shadow_map_views import ShadowViews
from .variants import Variant
from .view import View

Rect = Tuple[int, int, int, int]  # x, y, w, h in pixels of the plan's size, GL window coordinates


@dataclass(frozen=True)
class Draw:
    instance: int  # index into scene.instances
    variant: Variant
    lights: tuple = ()  # lighting passes: the lights this draw evaluates; () = all of the pass's


@dataclass(frozen=True)
class ResourceRef:
    """A frame resource by name: written by one pass, read by later ones."""

    name: str

    def __str__(self) -> str:
        return self.name


@dataclass
class Pass:
    name: str
    draws: list = field(default_factory=list)
    kind: ClassVar[str] = ""

    @property
    def lights(self) -> tuple:
        """Indices into scene.lights of the lights this pass is for."""
        return ()

    def summary(self) -> dict:
        """What the pass was told besides its draws (printed by `glrender plan`)."""
        return {}


@dataclass
class PrepassPass(Pass):
    """Depth + ambient/emissive (paper section 5)."""

    kind: ClassVar[str] = "prepass"


@dataclass
class StencilVolumesPass(Pass):
    """One light's stencil shadow volumes; `draws` are its casters."""

    light: int = 0
    method: str = "zfail"  # zpass | zfail
    path: str = "cpu"  # cpu silhouettes | gpu extrusion
    scissor: Optional[Rect] = None
    unshadowed: tuple = ()  # lit instances with receive_shadows off
    casters_culled: int = 0
    caster_shape: str = "exact"  # exact | part_hulls | convex_hull (RenderOptions.volume_casters)
    extrusion_planes: tuple = ()  # per draw: world plane (n, k) its volume stops at, None infinite
    caster_methods: tuple = ()  # per draw: zpass | zfail (volume_method "per_caster"); () all `method`
    caster_scissors: tuple = ()  # per draw: its scissor rectangle (RenderOptions.caster_scissors); () `scissor`
    clear_stencil: bool = True  # False: the stencil is known 0 here (shadow_masks.skip_known_clears)
    without_color: bool = False  # drawn into the depth-stencil buffer alone (RenderOptions.volumes_without_color)
    kind: ClassVar[str] = "stencil_volumes"

    @property
    def lights(self) -> tuple:
        return (self.light,)

    def summary(self) -> dict:
        return {
            "method": self.method,
            "path": self.path,
            "scissor": self.scissor,
            "casters_culled": self.casters_culled,
            "unshadowed": list(self.unshadowed),
            **({"caster_shape": self.caster_shape} if self.caster_shape != "exact" else {}),
            **({"finite_volumes": sum(p is not None for p in self.extrusion_planes)} if self.extrusion_planes else {}),
            **({"zfail_casters": self.caster_methods.count("zfail")} if self.caster_methods else {}),
            **({"caster_scissors": list(self.caster_scissors)} if self.caster_scissors else {}),
            **({} if self.clear_stencil else {"stencil_clear": "none, known 0"}),
            **({"target": "depth-stencil only"} if self.without_color else {}),
        }


@dataclass
class TerminatorBandPass(Pass):
    """After a stencil light's lighting pass: the light's terminator band on smooth casters
    (terminator_volumes.py). `draws` light the band only; `sweeps` are the instances whose
    band faces' prisms leave the stencil first."""

    light: int = 0
    method: str = "zfail"
    scissor: Optional[Rect] = None
    sweeps: tuple = ()
    kind: ClassVar[str] = "terminator_band"

    @property
    def lights(self) -> tuple:
        return (self.light,)

    def summary(self) -> dict:
        return {"method": self.method, "scissor": self.scissor, "sweeps": list(self.sweeps)}


@dataclass
class ShadowMapPass(Pass):
    """One light's depth atlas: every view of `views` into its tile of `atlas`."""

    light: int = 0
    views: ShadowViews = field(default_factory=lambda: ShadowViews("spot", 0, []))
    atlas: ResourceRef = ResourceRef("")
    filter: str = "pcf3"
    slope_bias: float = 0.0
    kind: ClassVar[str] = "shadow_map"

    @property
    def lights(self) -> tuple:
        return (self.light,)

    def summary(self) -> dict:
        out = {
            "map": self.views.kind,
            "size": self.views.size,
            "filter": self.filter,
            "casters_per_view": [len(v.casters) for v in self.views.views],
            "atlas": self.atlas.name,
        }
        if self.views.kind == "cascades":
            out["splits"] = [round(float(s), 4) for s in self.views.splits]
        return out


@dataclass
class LightingPass(Pass):
    """Additive lighting of `light_indices` (paper section 5); each draw evaluates its `lights`."""

    light_indices: tuple = ()
    scissor: Optional[Rect] = None
    stencil_lit_only: bool = False  # test stencil == 0 (a volume pass ran before)
    shadow_map: Optional[ResourceRef] = None
    with_ambient: bool = False  # the frame's only pass: depth LESS, ambient added, no prepass
    to_ldr: bool = False  # ... and tone mapped into the sRGB8 target, no resolve (direct_ldr.py)
    kind: ClassVar[str] = "lighting"

    @property
    def lights(self) -> tuple:
        return tuple(self.light_indices)

    @property
    def inputs(self) -> tuple:
        return (self.shadow_map,) if self.shadow_map is not None else ()

    def summary(self) -> dict:
        ldr = {"target": "srgb8"} if self.to_ldr else {}
        return {**({"with_ambient": True} if self.with_ambient else {}), **ldr, **_light_pass_summary(self)}


@dataclass
class GBufferPass(Pass):
    """Deferred shading's first pass: the prepass's depth and ambient, and the surface
    every light needs, into `gbuffer` (deferred.py), laid out as `layout` says
    (gbuffer_layout.py). `slots[k]`: draw k's BRDF slot (0: lit by forward passes);
    `codes[k]`: its surface code in the compact layout."""

    gbuffer: ResourceRef = ResourceRef("g-buffer")
    slots: tuple = ()
    layout: GBufferLayout = GBufferLayout()
    codes: tuple = ()
    kind: ClassVar[str] = "gbuffer"

    @property
    def face_normal(self) -> bool:
        """Whether the geometric normal is stored (a shadow map is looked up)."""
        return self.layout.face_normal

    def summary(self) -> dict:
        return {
            "gbuffer": self.gbuffer.name,
            "layout": self.layout.name,
            "face_normal": self.face_normal,
            "deferred_draws": sum(1 for slot in self.slots if slot),
        }


@dataclass
class DeferredLightingPass(Pass):
    """Additive lighting of `light_indices` from the G-buffer: one full-screen triangle per
    BRDF slot (`screens`: (slot, variant) pairs), with the scissor and stencil test of the
    forward pass it stands for."""

    light_indices: tuple = ()
    scissor: Optional[Rect] = None
    stencil_lit_only: bool = False
    shadow_map: Optional[ResourceRef] = None
    gbuffer: ResourceRef = ResourceRef("g-buffer")
    screens: tuple = ()
    kind: ClassVar[str] = "deferred_lighting"

    @property
    def lights(self) -> tuple:
        return tuple(self.light_indices)

    @property
    def inputs(self) -> tuple:
        return (self.gbuffer,) + ((self.shadow_map,) if self.shadow_map is not None else ())

    def summary(self) -> dict:
        screens = [f"slot {slot}: {variant.label}" for slot, variant in self.screens]
        return {"screens": screens, **_light_pass_summary(self)}


MASK_FORMATS = {1: "R8", 2: "RG8", 4: "RGBA8"}  # LightMaskPass.channels -> the mask target's format


@dataclass
class LightMaskPass(Pass):
    """After a light's stencil volumes: its bit (`bit`) added into the `mask` target where its
    deferred light pass would light (the same stencil test, depth test and scissor); the
    first mask pass of a frame clears the target (shadow_masks.py). `reset`: the target
    cleared to ones, the bit taken out where the stencil is not 0 inside `scissor` (the
    light's casters' rectangle), and with `zero_stencil` the stencil zeroed there."""

    light: int = 0
    bit: int = 0
    scissor: Optional[Rect] = None
    clear: bool = False
    mask: ResourceRef = ResourceRef("light masks")
    channels: int = 1  # of the 8-bit mask target: 8 lights each (R8, RG8 or RGBA8)
    reset: bool = False  # target cleared to ones, the bit taken out where stencil != 0 (mask_resets_stencil)
    zero_stencil: bool = False  # reset: and the stencil zeroed there (no later pass reads it)
    kind: ClassVar[str] = "light_mask"

    @property
    def lights(self) -> tuple:
        return (self.light,)

    def summary(self) -> dict:
        stencil = ("notequal0, zeroed" if self.zero_stencil else "notequal0") if self.reset else "equal0"
        out: dict = {"bit": self.bit, "mask": f"{self.mask.name} ({MASK_FORMATS[self.channels]})", "stencil": stencil}
        if self.clear:
            out["clear"] = True
        if self.scissor is not None:
            out["scissor"] = self.scissor
        return out


@dataclass
class MaskedLightingPass(DeferredLightingPass):
    """The deferred light passes of several lights in one: per BRDF slot one full-screen
    triangle that reads the frame so far and adds each `group` (the lights of one replaced
    pass: (light indices, mask bit or -1, scissor, slots)) in plan order, a masked light only
    where its bit is set, each only inside its scissor and on the slots it lit."""

    groups: tuple = ()
    mask: Optional[ResourceRef] = ResourceRef("light masks")  # None: no light masked
    resolves: bool = False  # the frame's last pass, tone mapped into the sRGB8 target (direct_ldr.py)
    kind: ClassVar[str] = "masked_lighting"

    @property
    def inputs(self) -> tuple:
        return (self.gbuffer,) + ((self.mask,) if self.mask is not None else ())

    def summary(self) -> dict:
        screens = [f"slot {slot}: {variant.label}" for slot, variant in self.screens]
        masked = sum(1 for group in self.groups if group[1] >= 0)
        out: dict = {"screens": screens, "lights": len(self.light_indices), "masked": masked}
        if self.mask is not None:
            out["mask"] = self.mask.name
        if self.scissor is not None:
            out["scissor"] = self.scissor
        if self.resolves:
            out["target"] = "srgb8"
        return out


def _light_pass_summary(p) -> dict:
    """What a forward or deferred light pass prints of its stencil test, shadow map and scissor."""
    out: dict = {}
    if p.stencil_lit_only:
        out["stencil"] = "equal0"
    if p.shadow_map is not None:
        out["shadow_map"] = p.shadow_map.name
    if p.scissor is not None:
        out["scissor"] = p.scissor
    return out


@dataclass
class TransparentPass(Pass):
    """alphaMode BLEND surfaces after the opaque frame, far to near, each lit by every light of
    `light_indices` and its ambient term in one draw (no shadows), blended over the frame."""

    light_indices: tuple = ()
    kind: ClassVar[str] = "transparent"

    @property
    def lights(self) -> tuple:
        return tuple(self.light_indices)

    def summary(self) -> dict:
        return {"order": "back to front", "lights": len(self.light_indices)}


@dataclass
class ResolvePass(Pass):
    """HDR -> 8-bit sRGB, tone mapped by `variant`."""

    variant: Variant = Variant("fullscreen.vert", "resolve.frag")
    kind: ClassVar[str] = "resolve"

    def summary(self) -> dict:
        return {"variant": self.variant}


@dataclass
class LightPlan:
    """What the plan decided for one light."""

    index: int
    name: str
    type: str
    declared_shadows: str
    shadows: str = "none"
    shadows_note: str = ""  # why `shadows` differs from what the scene declared
    skipped: str = ""  # why the light adds nothing to this view
    lit: tuple = ()  # visible instances it reaches
    casters: Optional[tuple] = None  # instances that may shadow the view (shadowed lights)
    scissor: Optional[Rect] = None
    pass_name: str = ""  # the lighting pass it is evaluated in


@dataclass
class FramePlan:
    passes: list
    view: View
    options: RenderOptions
    lights: dict = field(default_factory=dict)  # light name -> LightPlan
    culled: dict = field(default_factory=dict)  # reason -> [instance names]
    skipped_lights: list = field(default_factory=list)
    culling: bool = True
    light_batch: int = 1

    @property
    def size(self) -> tuple:
        return self.view.size

    def passes_of(self, kind: str) -> list:
        return [p for p in self.passes if p.kind == kind]

    def variants(self) -> set:
        screens = {v for p in self.passes if isinstance(p, DeferredLightingPass) for _, v in p.screens}
        return (
            {d.variant for p in self.passes for d in p.draws}
            | screens
            | {p.variant for p in self.passes if isinstance(p, ResolvePass)}
        )

    def draw_count(self) -> int:
        return sum(len(p.draws) for p in self.passes)

    def to_dict(self, scene) -> dict:
        return plan_to_dict(self, scene)

    def describe(self, scene) -> str:
        return describe_plan(self, scene)

    def triangles(self, scene, render_pass: Pass | None = None) -> int:
        """Mesh triangles the draws of one pass (or of the prepass and lighting passes) submit."""
        passes = (
            [render_pass] if render_pass else [p for p in self.passes if p.kind in ("prepass", "gbuffer", "lighting")]
        )
        return sum(scene.meshes[scene.instances[d.instance].mesh].triangle_count for p in passes for d in p.draws)


@dataclass(frozen=True)
class ShadowRequest:
    """What a shadow technique is given to plan one light (`plan_light`)."""

    scene: Scene
    view: View
    options: RenderOptions
    light: int
    casters: tuple  # culled already (paper 4.2.3)
    lit: tuple
    scissor: Optional[Rect]


@dataclass
class ShadowPlan:
    """A shadow technique's answer: its passes before the light's lighting pass, and
    what that lighting pass needs of them."""

    passes: list = field(default_factory=list)
    stencil_lit_only: bool = False
    shadow_map: Optional[ResourceRef] = None
    receiver_defines: dict = field(default_factory=dict)
    terminator_band: tuple = ()  # stencil: smooth closed casters lit also by a TerminatorBandPass

    @property
    def empty(self) -> bool:
        """Nothing to do: the light is lit as an unshadowed one."""
        return not (self.passes or self.stencil_lit_only or self.shadow_map or self.receiver_defines)


# -- printing ------------------------------------------------------------------------


def plan_to_dict(plan: FramePlan, scene) -> dict:
    names = lambda indices: [scene.instances[i].name for i in indices]
    return {
        "size": list(plan.size),
        "culling": plan.culling,
        "light_batch": plan.light_batch,
        "passes": [
            {
                "kind": p.kind,
                "name": p.name,
                "lights": [scene.lights[i].name for i in p.lights],
                "draws": [
                    {
                        "instance": scene.instances[d.instance].name,
                        "variant": d.variant.label,
                        **({"lights": [scene.lights[i].name for i in d.lights]} if d.lights else {}),
                    }
                    for d in p.draws
                ],
                "options": {k: _jsonable(v) for k, v in p.summary().items()},
            }
            for p in plan.passes
        ],
        "lights": {name: _jsonable(_light_dict(lp, names)) for name, lp in plan.lights.items()},
        "culled": plan.culled,
        "skipped_lights": plan.skipped_lights,
        "variants": sorted(v.label for v in plan.variants()),
        "totals": {"passes": len(plan.passes), "draws": plan.draw_count(), "triangles": plan.triangles(scene)},
    }


def _light_dict(lp: LightPlan, names) -> dict:
    out: dict = {"index": lp.index, "type": lp.type, "shadows": lp.shadows, "declared_shadows": lp.declared_shadows}
    if lp.skipped:
        out["skipped"] = lp.skipped
        return out
    out["lit"] = names(lp.lit)
    if lp.casters is not None:
        out["casters"] = names(lp.casters)
    if lp.shadows_note:
        out["shadows_note"] = lp.shadows_note
    out["scissor"] = lp.scissor
    out["pass"] = lp.pass_name
    return out


def describe_plan(plan: FramePlan, scene) -> str:
    w, h = plan.size
    title = f"frame plan: {scene.path.name}" if scene.path else "frame plan"
    lines = [
        f"{title}  {w}x{h}  culling {'on' if plan.culling else 'off'}, light batch {plan.light_batch}",
        f"{len(plan.passes)} passes, {plan.draw_count()} draws, "
        f"{plan.triangles(scene):,} mesh triangles (prepass + lighting)",
    ]
    if plan.lights:
        lines += ["", "lights:"]
        width = max(len(n) for n in plan.lights)
        lines += [f"  {name:<{width}}  {_light_summary(lp, w * h)}" for name, lp in plan.lights.items()]
    lines += ["", "passes:"]
    for n, p in enumerate(plan.passes, 1):
        extra = ", ".join(f"{k}={_short(v)}" for k, v in p.summary().items())
        count = f"{len(p.draws)} draw{'s' if len(p.draws) != 1 else ''}" if p.draws else ""
        head = f"{n:>3}. {p.kind:<16} {p.name}"
        lines.append(head + (f"  [{count}]" if count else "") + (f"  ({extra})" if extra else ""))
        for d in p.draws:
            lit = " <- " + ", ".join(scene.lights[i].name for i in d.lights) if d.lights and len(p.lights) > 1 else ""
            lines.append(f"         {scene.instances[d.instance].name:<20} {d.variant.label}{lit}")
    culled = [(reason, names) for reason, names in plan.culled.items() if names]
    if culled:
        lines.append("")
    lines += [f"culled ({reason}, {len(names)}): {', '.join(names)}" for reason, names in culled]
    if plan.skipped_lights:
        lines.append(
            "lights skipped: "
            + ", ".join(f"{n} ({plan.lights[n].skipped if n in plan.lights else '?'})" for n in plan.skipped_lights)
        )
    return "\n".join(lines)


def _light_summary(lp: LightPlan, full: int) -> str:
    parts = [f"{lp.type:<11}"]
    if lp.skipped:
        return parts[0] + f" skipped: {lp.skipped}"
    shadows = lp.shadows
    if lp.declared_shadows != lp.shadows:
        shadows += f" (declared {lp.declared_shadows}: {lp.shadows_note})"
    parts.append(f"shadows {shadows}")
    parts.append(f"lit {len(lp.lit)}")
    if lp.shadows != "none" or lp.declared_shadows != "none":
        parts.append(f"casters {len(lp.casters or ())}")
    rect = lp.scissor
    if rect is not None:
        parts.append(
            f"scissor {rect[2]}x{rect[3]} at ({rect[0]},{rect[1]}) = {100.0 * rect[2] * rect[3] / max(full, 1):.0f}%"
        )
    parts.append(f"-> {lp.pass_name or '?'}")
    return "  ".join(parts)


def _short(value) -> str:
    text = str(_jsonable(value))
    return text if len(text) <= 60 else text[:57] + "..."


def _jsonable(value):
    if isinstance(value, Variant):
        return value.label
    if isinstance(value, ResourceRef):
        return value.name
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple, set, frozenset)):
        return [_jsonable(v) for v in value]
    if hasattr(value, "tolist"):  # numpy arrays and scalars
        return value.tolist()
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    return str(value)
