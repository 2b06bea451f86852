"""Render state as data: one frozen record per pass, applied by one tracker.

A pass names the `RenderState` it draws with (a preset below, or a preset
with a field replaced, e.g. its scissor) and calls `StateTracker.apply`; it
restores nothing. The tracker knows what GL holds and sets only the fields
that differ (Doom 3's GL_State; bgfx's table of named states), or every field
on every call with `force=True` (RenderOptions.force_state: for chasing a
state leak). This module and rawgl.py are the only places GL state is set.

moderngl's `Framebuffer.use()` also sets the viewport, the scissor and the
write masks (from values it records per framebuffer); binding goes through
`StateTracker.use`, which puts the tracked state back after it.
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace
from typing import Optional, Tuple

from . import rawgl as gl

DEPTH_FUNCS = {
    "<": gl.GL_LESS,
    "<=": gl.GL_LEQUAL,
    "==": gl.GL_EQUAL,
    ">": gl.GL_GREATER,
    ">=": gl.GL_GEQUAL,
    "!=": gl.GL_NOTEQUAL,
    "always": gl.GL_ALWAYS,
    "never": gl.GL_NEVER,
}
CULL_FACES = {"back": gl.GL_BACK, "front": gl.GL_FRONT}
FRONT_FACES = {"ccw": gl.GL_CCW, "cw": gl.GL_CW}

KEEP = (gl.GL_KEEP, gl.GL_KEEP, gl.GL_KEEP)
Ops = Tuple[int, int, int]  # (stencil fail, depth fail, depth pass)


@dataclass(frozen=True)
class StencilState:
    """Stencil test on: `ref func (stencil & read_mask)`, ops per face, written through `write_mask`."""

    func: int = gl.GL_ALWAYS
    ref: int = 0
    read_mask: int = 0xFF
    front_ops: Ops = KEEP
    back_ops: Ops = KEEP
    write_mask: int = 0xFF


@dataclass(frozen=True)
class RenderState:
    depth_test: bool = True
    depth_func: str = "<"
    depth_write: bool = True
    color_write: bool = True
    blend_add: bool = False  # blend ONE, ONE with FUNC_ADD (additive lights)
    blend_over: bool = False  # blend SRC_ALPHA, ONE_MINUS_SRC_ALPHA (transparent surfaces)
    blend_subtract: bool = False  # blend ONE, ONE with FUNC_REVERSE_SUBTRACT: dst - src (light masks)
    cull: Optional[str] = "back"  # "back", "front" or None (both faces drawn)
    front_face: str = "ccw"
    stencil: Optional[StencilState] = None  # None: stencil test off
    depth_clamp: bool = False
    polygon_offset: Tuple[float, float] = (0.0, 0.0)  # (factor, units); (0, 0) is off
    scissor: Optional[Tuple[int, int, int, int]] = None
    srgb_write: bool = False  # GL_FRAMEBUFFER_SRGB: encode writes into sRGB targets

    def with_(self, **changes) -> RenderState:
        return replace(self, **changes)


# -- presets, one per pass --------------------------------------------------------------

# Paper section 5: depth (LESS) and ambient + emissive, back faces culled.
PREPASS = RenderState()

# The single pass of a frame with no HDR target (direct_ldr.py): the prepass's state, sRGB encoded.
PREPASS_SRGB = PREPASS.with_(srgb_write=True)

# Additive light passes over the prepass's depth: EQUAL, no depth writes, ONE + ONE.
LIGHTING = RenderState(depth_func="==", depth_write=False, blend_add=True)
# ... only where the light's shadow volumes left stencil 0 (lit).
LIGHTING_LIT_ONLY = LIGHTING.with_(stencil=StencilState(gl.GL_EQUAL, 0, 0xFF, KEEP, KEEP, 0x00))

# Deferred light passes: a full-screen triangle at the far plane, GREATER passes where a
# surface is (not the background); additive as the forward light passes.
DEFERRED_LIGHT = RenderState(depth_func=">", depth_write=False, blend_add=True, cull=None)
DEFERRED_LIGHT_LIT_ONLY = DEFERRED_LIGHT.with_(stencil=LIGHTING_LIT_ONLY.stencil)
# Light masks (shadow_masks.py): a light's bit added where its stencil test passes, as the
# deferred light pass it stands for tests it; then one pass lights every masked light,
# reading the frame so far at its own pixel and writing the sum (no blend).
LIGHT_MASK = DEFERRED_LIGHT_LIT_ONLY
MASKED_LIGHTS = DEFERRED_LIGHT.with_(blend_add=False)
# ... or (RenderOptions.mask_resets_stencil) the light's bit taken out of a target cleared to
# ones where the stencil is not 0; the zeroing one also sets the stencil to 0 there (depth
# test passed or not), so that the next light's volumes find it clear.
LIGHT_MASK_SUBTRACT = DEFERRED_LIGHT.with_(
    blend_add=False, blend_subtract=True, stencil=StencilState(gl.GL_NOTEQUAL, 0, 0xFF, KEEP, KEEP, 0x00)
)
_ZERO_STENCIL = (gl.GL_KEEP, gl.GL_ZERO, gl.GL_ZERO)
LIGHT_MASK_ZEROING = LIGHT_MASK_SUBTRACT.with_(
    stencil=StencilState(gl.GL_NOTEQUAL, 0, 0xFF, _ZERO_STENCIL, _ZERO_STENCIL, 0xFF)
)

# Shadow volumes (Everitt & Kilgard 2002): both faces in one pass, INCR_WRAP/DECR_WRAP.
_INCR, _DECR = gl.GL_INCR_WRAP, gl.GL_DECR_WRAP
STENCIL_OPS = {
    "zpass": ((gl.GL_KEEP, gl.GL_KEEP, _INCR), (gl.GL_KEEP, gl.GL_KEEP, _DECR)),
    "zfail": ((gl.GL_KEEP, _DECR, gl.GL_KEEP), (gl.GL_KEEP, _INCR, gl.GL_KEEP)),  # Carmack's reverse
}
_VOLUME = RenderState(depth_write=False, color_write=False, cull=None)


def stencil_volumes(method: str, depth_clamp: bool) -> RenderState:
    """Volume sides and caps for z-pass or z-fail; z-fail clamps depth (its far cap lies at
    infinity), the near cap never does (it must match the prepass's depth bit for bit)."""
    return _VOLUME_STATES[(method, depth_clamp)]


_VOLUME_STATES = {
    (method, clamp): _VOLUME.with_(stencil=StencilState(gl.GL_ALWAYS, 0, 0xFF, *ops), depth_clamp=clamp)
    for method, ops in STENCIL_OPS.items()
    for clamp in (False, True)
}

# Receivers that take no shadow: stencil back to 0 where they are the visible surface.
_ZERO = (gl.GL_KEEP, gl.GL_KEEP, gl.GL_ZERO)
UNSHADOW = RenderState(
    depth_func="==", depth_write=False, color_write=False, stencil=StencilState(gl.GL_ALWAYS, 0, 0xFF, _ZERO, _ZERO)
)

# The terminator band pass (terminator_volumes.py): the band faces' prisms counted in the
# low 7 bits, bit 7 marks the band pixels it lit, cleared to 0 at the end.
BAND_MARK = 0x80
_MARK = (gl.GL_KEEP, gl.GL_KEEP, gl.GL_REPLACE)
BAND_LIGHTING = LIGHTING.with_(stencil=StencilState(gl.GL_EQUAL, BAND_MARK, 0x7F, _MARK, _MARK, BAND_MARK))
BAND_UNMARK = UNSHADOW.with_(stencil=StencilState(gl.GL_EQUAL, BAND_MARK, BAND_MARK, _ZERO, _ZERO))


def band_volumes(method: str, depth_clamp: bool, undo: bool) -> RenderState:
    """A volume state counting in the low 7 bits; `undo`: with the opposite sign."""
    state = stencil_volumes(method, depth_clamp)
    stencil = state.stencil
    assert stencil is not None
    ops = (stencil.back_ops, stencil.front_ops) if undo else (stencil.front_ops, stencil.back_ops)
    return state.with_(stencil=replace(stencil, front_ops=ops[0], back_ops=ops[1], write_mask=0x7F))


# Shadow-map depth: occluders two-sided (as the CPU reference treats them), slope-scaled bias.
SHADOW_DEPTH = RenderState(color_write=False, cull=None)

# alphaMode BLEND surfaces over the finished opaque frame: depth tested, not written.
TRANSPARENT = RenderState(depth_write=False, blend_over=True)

# HDR -> sRGB8 full-screen triangle, encoded by GL.
RESOLVE = RenderState(depth_test=False, depth_write=False, cull=None, srgb_write=True)

PRESETS = {
    "prepass": PREPASS,
    "prepass_srgb": PREPASS_SRGB,
    "lighting": LIGHTING,
    "lighting_lit_only": LIGHTING_LIT_ONLY,
    "deferred_light": DEFERRED_LIGHT,
    "deferred_light_lit_only": DEFERRED_LIGHT_LIT_ONLY,
    "masked_lights": MASKED_LIGHTS,
    "light_mask_subtract": LIGHT_MASK_SUBTRACT,
    "light_mask_zeroing": LIGHT_MASK_ZEROING,
    "unshadow": UNSHADOW,
    "shadow_depth": SHADOW_DEPTH,
    "resolve": RESOLVE,
    "transparent": TRANSPARENT,
    **{f"volumes_{m}{'_clamped' if c else ''}": s for (m, c), s in _VOLUME_STATES.items()},
}


# -- the tracker ---------------------------------------------------------------------------


def _set_stencil(raw, stencil: StencilState | None, current: StencilState | None):
    raw.enable(gl.GL_STENCIL_TEST, stencil is not None)
    if stencil is None:
        return
    if current is None or (stencil.func, stencil.ref, stencil.read_mask) != (
        current.func,
        current.ref,
        current.read_mask,
    ):
        raw.stencil_func(stencil.func, stencil.ref, stencil.read_mask)
    if current is None or (stencil.front_ops, stencil.back_ops) != (current.front_ops, current.back_ops):
        raw.stencil_ops(stencil.front_ops, stencil.back_ops)


def _stencil_write_mask(state: RenderState) -> int:
    return state.stencil.write_mask if state.stencil is not None else 0xFF


def _set_masks(raw, state: RenderState):
    raw.write_masks(state.color_write, state.depth_write, _stencil_write_mask(state))


def _set_polygon_offset(raw, offset):
    raw.enable(gl.GL_POLYGON_OFFSET_FILL, offset != (0.0, 0.0))
    raw.glPolygonOffset(*offset)


# field -> how to set it: (raw, new state, state GL holds or None when unknown)
_SETTERS = {
    "depth_test": lambda raw, s, c: raw.enable(gl.GL_DEPTH_TEST, s.depth_test),
    "depth_func": lambda raw, s, c: raw.glDepthFunc(DEPTH_FUNCS[s.depth_func]),
    "blend_add": lambda raw, s, c: _set_blend(raw, s),
    "blend_over": lambda raw, s, c: _set_blend(raw, s),
    "blend_subtract": lambda raw, s, c: _set_blend(raw, s),
    "cull": lambda raw, s, c: _set_cull(raw, s.cull),
    "front_face": lambda raw, s, c: raw.glFrontFace(FRONT_FACES[s.front_face]),
    "stencil": lambda raw, s, c: _set_stencil(raw, s.stencil, c.stencil if c else None),
    "depth_clamp": lambda raw, s, c: raw.enable(gl.GL_DEPTH_CLAMP, s.depth_clamp),
    "polygon_offset": lambda raw, s, c: _set_polygon_offset(raw, s.polygon_offset),
    "scissor": lambda raw, s, c: raw.scissor(s.scissor),
    "srgb_write": lambda raw, s, c: raw.enable(gl.GL_FRAMEBUFFER_SRGB, s.srgb_write),
}
_MASK_FIELDS = ("depth_write", "color_write")
assert set(_SETTERS) | set(_MASK_FIELDS) == {f.name for f in fields(RenderState)}


def _set_blend(raw, state: RenderState):
    on = state.blend_add or state.blend_over or state.blend_subtract
    raw.enable(gl.GL_BLEND, on)
    if on:
        if state.blend_over:
            raw.glBlendFunc(gl.GL_SRC_ALPHA, gl.GL_ONE_MINUS_SRC_ALPHA)
        else:
            raw.glBlendFunc(gl.GL_ONE, gl.GL_ONE)
        raw.glBlendEquation(gl.GL_FUNC_REVERSE_SUBTRACT if state.blend_subtract else gl.GL_FUNC_ADD)


def _set_cull(raw, cull: str | None):
    raw.enable(gl.GL_CULL_FACE, cull is not None)
    if cull is not None:
        raw.glCullFace(CULL_FACES[cull])


class StateTracker:
    """Applies `RenderState`s to one GL context, setting only what changed."""

    def __init__(self, raw, force: bool = False):
        self.raw = raw
        self.force = force
        self.current: RenderState | None = None  # None: unknown, the next apply sets everything
        self.changes = 0  # fields set since creation (a cost counter)

    def apply(self, state: RenderState):
        current = None if self.force else self.current
        if state is current:
            return
        raw = self.raw
        for name, setter in _SETTERS.items():
            if current is None or getattr(current, name) != getattr(state, name):
                setter(raw, state, current)
                self.changes += 1
        if (
            current is None
            or current.color_write != state.color_write
            or current.depth_write != state.depth_write
            or _stencil_write_mask(current) != _stencil_write_mask(state)
        ):
            _set_masks(raw, state)
            self.changes += 1
        self.current = state

    def invalidate(self):
        """Forget what GL holds (after code outside this tracker changed state)."""
        self.current = None

    def use(self, fbo, viewport=None):
        """Bind `fbo` (optionally with a viewport) and put back the masks and scissor its
        `use()` replaced with moderngl's per-framebuffer records."""
        if viewport is not None:
            fbo.viewport = viewport
        fbo.use()
        state = self.current
        if state is not None:
            _set_masks(self.raw, state)
            self.raw.scissor(state.scissor)

    def clear(self, color=None, depth=None, stencil=None, rect=None):
        """Clear the bound framebuffer's buffers that are given a value, inside `rect` (or all
        of it), whatever the current state's masks; the tracked state holds afterwards."""
        raw = self.raw
        raw.scissor(rect)
        raw.write_masks(
            color is not None or (self.current is not None and self.current.color_write),
            depth is not None or (self.current is not None and self.current.depth_write),
            0xFF if stencil is not None else (_stencil_write_mask(self.current) if self.current is not None else 0xFF),
        )
        raw.clear(color, depth, stencil)
        if self.current is not None:
            _set_masks(raw, self.current)
            raw.scissor(self.current.scissor)
        else:
            raw.scissor(None)

    def texture_barrier(self):
        """Make the draws so far visible to texture reads (glTextureBarrier): a pass may then
        read the colour target it draws into, each fragment its own pixel, before writing it."""
        self.raw.glTextureBarrier()

    def blit(self, src_glo: int, dst_glo: int, size, depth: bool = True):
        """Copy (resolve) between framebuffers; the blit is unscissored, the scissor is put back."""
        self.raw.blit(src_glo, dst_glo, size, depth)
        self.raw.scissor(self.current.scissor if self.current is not None else None)
