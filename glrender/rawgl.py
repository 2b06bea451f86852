"""The raw GL entry points moderngl does not expose, in one place.

moderngl has no stencil API and no DEPTH24_STENCIL8 attachment; this module
calls those few functions through ctypes on the current context, with
pointers from the context's own loader (EGL or OSMesa). The render state
(depth, stencil, blend, cull, masks, scissor...) is set here through
render_state.StateTracker, its only caller; objects (buffers, textures,
programs, vertex arrays) are made through moderngl.
"""

from __future__ import annotations

import ctypes
from typing import Callable

import numpy as np

# GL enums (from the GL 4.5 core headers).
GL_NEVER, GL_LESS, GL_EQUAL, GL_LEQUAL = 0x0200, 0x0201, 0x0202, 0x0203
GL_GREATER, GL_NOTEQUAL, GL_GEQUAL, GL_ALWAYS = 0x0204, 0x0205, 0x0206, 0x0207
GL_KEEP, GL_ZERO, GL_REPLACE = 0x1E00, 0, 0x1E01
GL_INCR, GL_DECR, GL_INVERT = 0x1E02, 0x1E03, 0x150A
GL_INCR_WRAP, GL_DECR_WRAP = 0x8507, 0x8508
GL_FRONT, GL_BACK, GL_FRONT_AND_BACK = 0x0404, 0x0405, 0x0408
GL_STENCIL_TEST, GL_DEPTH_CLAMP, GL_SCISSOR_TEST = 0x0B90, 0x864F, 0x0C11
GL_DEPTH_BUFFER_BIT, GL_STENCIL_BUFFER_BIT, GL_COLOR_BUFFER_BIT = 0x100, 0x400, 0x4000
GL_FRAMEBUFFER, GL_READ_FRAMEBUFFER, GL_DRAW_FRAMEBUFFER = 0x8D40, 0x8CA8, 0x8CA9
GL_RENDERBUFFER, GL_DEPTH24_STENCIL8 = 0x8D41, 0x88F0
GL_DEPTH_STENCIL_ATTACHMENT, GL_FRAMEBUFFER_COMPLETE = 0x821A, 0x8CD5
GL_DEPTH_COMPONENT, GL_STENCIL_INDEX, GL_FLOAT, GL_UNSIGNED_BYTE = 0x1902, 0x1901, 0x1406, 0x1401
GL_NEAREST, GL_NONE = 0x2600, 0
GL_STENCIL_BITS_QUERY = 0x0D57
GL_STENCIL_ATTACHMENT_SIZE = 0x8217  # GL_FRAMEBUFFER_ATTACHMENT_STENCIL_SIZE
GL_PACK_ALIGNMENT = 0x0D05

_u, _i, _f, _p = ctypes.c_uint, ctypes.c_int, ctypes.c_float, ctypes.c_void_p
_SIGNATURES = {
    "glEnable": [_u],
    "glDisable": [_u],
    "glIsEnabled": ([_u], ctypes.c_ubyte),
    "glStencilFuncSeparate": [_u, _u, _i, _u],
    "glStencilOpSeparate": [_u, _u, _u, _u],
    "glStencilMask": [_u],
    "glClearStencil": [_i],
    "glClearDepth": [ctypes.c_double],
    "glClearColor": [_f, _f, _f, _f],
    "glClear": [_u],
    "glScissor": [_i, _i, _i, _i],
    "glGenRenderbuffers": [_i, _p],
    "glGenFramebuffers": [_i, _p],
    "glDeleteFramebuffers": [_i, _p],
    "glDrawBuffer": [_u],
    "glReadBuffer": [_u],
    "glDeleteRenderbuffers": [_i, _p],
    "glBindRenderbuffer": [_u, _u],
    "glRenderbufferStorageMultisample": [_u, _i, _u, _i, _i],
    "glBindFramebuffer": [_u, _u],
    "glFramebufferRenderbuffer": [_u, _u, _u, _u],
    "glCheckFramebufferStatus": ([_u], _u),
    "glReadPixels": [_i, _i, _i, _i, _u, _u, _p],
    "glBlitFramebuffer": [_i, _i, _i, _i, _i, _i, _i, _i, _u, _u],
    "glGetFramebufferAttachmentParameteriv": [_u, _u, _u, _p],
    "glPixelStorei": [_u, _i],
    "glDepthMask": [ctypes.c_ubyte],
    "glColorMask": [ctypes.c_ubyte] * 4,
    "glGetBooleanv": [_u, _p],
    "glGetIntegerv": [_u, _p],
    "glGetFloatv": [_u, _p],
    "glDepthFunc": [_u],
    "glCullFace": [_u],
    "glFrontFace": [_u],
    "glBlendFunc": [_u, _u],
    "glBlendEquation": [_u],
    "glPolygonOffset": [_f, _f],
    "glTextureBarrier": [],
}
GL_COLOR_WRITEMASK, GL_DEPTH_WRITEMASK, GL_DEPTH_TEST, GL_BLEND = 0x0C23, 0x0B72, 0x0B71, 0x0BE2
GL_CULL_FACE, GL_FRAMEBUFFER_SRGB, GL_SRGB8_ALPHA8 = 0x0B44, 0x8DB9, 0x8C43
GL_POLYGON_OFFSET_FILL, GL_POLYGON_OFFSET_FACTOR, GL_POLYGON_OFFSET_UNITS = 0x8037, 0x8038, 0x2A00
GL_CW, GL_CCW, GL_ONE, GL_FUNC_ADD = 0x0900, 0x0901, 1, 0x8006
GL_FUNC_REVERSE_SUBTRACT = 0x800B
GL_SRC_ALPHA, GL_ONE_MINUS_SRC_ALPHA = 0x0302, 0x0303
GL_DEPTH_FUNC, GL_CULL_FACE_MODE, GL_FRONT_FACE, GL_SCISSOR_BOX = 0x0B74, 0x0B45, 0x0B46, 0x0C10
GL_BLEND_SRC_RGB, GL_BLEND_DST_RGB, GL_BLEND_EQUATION_RGB = 0x80C9, 0x80C8, 0x8009
GL_STENCIL_FUNC, GL_STENCIL_REF, GL_STENCIL_VALUE_MASK, GL_STENCIL_WRITEMASK = 0x0B92, 0x0B97, 0x0B93, 0x0B98
GL_STENCIL_FAIL, GL_STENCIL_PASS_DEPTH_FAIL, GL_STENCIL_PASS_DEPTH_PASS = 0x0B94, 0x0B95, 0x0B96
GL_STENCIL_BACK_FUNC, GL_STENCIL_BACK_REF, GL_STENCIL_BACK_VALUE_MASK = 0x8800, 0x8CA3, 0x8CA4
GL_STENCIL_BACK_FAIL, GL_STENCIL_BACK_PASS_DEPTH_FAIL, GL_STENCIL_BACK_PASS_DEPTH_PASS = 0x8801, 0x8802, 0x8803
GL_STENCIL_BACK_WRITEMASK = 0x8CA5


class RawGL:
    """ctypes bindings for the current context, resolved once per context."""

    # The entry points of _SIGNATURES, set per instance by __init__ (ctypes functions:
    # arguments converted by their argtypes; the two with a result type return an int).
    glEnable: Callable[..., None]
    glDisable: Callable[..., None]
    glIsEnabled: Callable[..., int]
    glStencilFuncSeparate: Callable[..., None]
    glStencilOpSeparate: Callable[..., None]
    glStencilMask: Callable[..., None]
    glClearStencil: Callable[..., None]
    glClearDepth: Callable[..., None]
    glClearColor: Callable[..., None]
    glClear: Callable[..., None]
    glScissor: Callable[..., None]
    glGenRenderbuffers: Callable[..., None]
    glGenFramebuffers: Callable[..., None]
    glDeleteFramebuffers: Callable[..., None]
    glDrawBuffer: Callable[..., None]
    glReadBuffer: Callable[..., None]
    glDeleteRenderbuffers: Callable[..., None]
    glBindRenderbuffer: Callable[..., None]
    glRenderbufferStorageMultisample: Callable[..., None]
    glBindFramebuffer: Callable[..., None]
    glFramebufferRenderbuffer: Callable[..., None]
    glCheckFramebufferStatus: Callable[..., int]
    glReadPixels: Callable[..., None]
    glBlitFramebuffer: Callable[..., None]
    glGetFramebufferAttachmentParameteriv: Callable[..., None]
    glPixelStorei: Callable[..., None]
    glDepthMask: Callable[..., None]
    glColorMask: Callable[..., None]
    glGetBooleanv: Callable[..., None]
    glGetIntegerv: Callable[..., None]
    glGetFloatv: Callable[..., None]
    glDepthFunc: Callable[..., None]
    glCullFace: Callable[..., None]
    glFrontFace: Callable[..., None]
    glBlendFunc: Callable[..., None]
    glBlendEquation: Callable[..., None]
    glPolygonOffset: Callable[..., None]
    glTextureBarrier: Callable[..., None]

    def __init__(self, get_proc_address):
        for name, sig in _SIGNATURES.items():
            args, res = sig if isinstance(sig, tuple) else (sig, None)
            address = get_proc_address(name)
            if not address:
                raise RuntimeError(f"GL function {name} not found")
            setattr(self, name, ctypes.CFUNCTYPE(res, *args)(address))

    # -- state setters (render_state.StateTracker is their one caller) -------------
    def enable(self, cap: int, on: bool):
        (self.glEnable if on else self.glDisable)(cap)

    def stencil_func(self, func: int, ref: int, mask: int):
        self.glStencilFuncSeparate(GL_FRONT_AND_BACK, func, ref, mask)

    def stencil_ops(self, front_ops, back_ops):
        """Two-sided stencil (glStencilOpSeparate): ops are (sfail, dpfail, dppass)."""
        self.glStencilOpSeparate(GL_FRONT, *front_ops)
        self.glStencilOpSeparate(GL_BACK, *back_ops)

    def write_masks(self, color: bool, depth: bool, stencil: int):
        self.glColorMask(*(int(color),) * 4)
        self.glDepthMask(int(depth))
        self.glStencilMask(stencil)

    def scissor(self, rect):
        """Scissor test on for `rect` (x, y, w, h), or off for None."""
        if rect is None:
            self.glDisable(GL_SCISSOR_TEST)
        else:
            self.glEnable(GL_SCISSOR_TEST)
            self.glScissor(*rect)

    def state(self) -> dict:
        """The GL state render_state.RenderState describes, read back (tests and debugging)."""

        def booleans(pname, count=1):
            out = (ctypes.c_ubyte * count)()
            self.glGetBooleanv(pname, out)
            return tuple(bool(v) for v in out) if count > 1 else bool(out[0])

        def integers(pname, count=1):
            out = (ctypes.c_int * count)()
            self.glGetIntegerv(pname, out)
            return tuple(out) if count > 1 else out[0]

        def floats(pname):
            out = ctypes.c_float(0.0)
            self.glGetFloatv(pname, ctypes.byref(out))
            return out.value

        enabled = {
            name: bool(self.glIsEnabled(cap))
            for name, cap in (
                ("stencil_test", GL_STENCIL_TEST),
                ("scissor_test", GL_SCISSOR_TEST),
                ("depth_clamp", GL_DEPTH_CLAMP),
                ("blend", GL_BLEND),
                ("depth_test", GL_DEPTH_TEST),
                ("cull_face", GL_CULL_FACE),
                ("framebuffer_srgb", GL_FRAMEBUFFER_SRGB),
                ("polygon_offset_fill", GL_POLYGON_OFFSET_FILL),
            )
        }
        face = lambda names: tuple(integers(n) for n in names)
        return {
            "color_mask": booleans(GL_COLOR_WRITEMASK, 4),
            "depth_mask": booleans(GL_DEPTH_WRITEMASK),
            **enabled,
            "depth_func": integers(GL_DEPTH_FUNC),
            "cull_face_mode": integers(GL_CULL_FACE_MODE),
            "front_face": integers(GL_FRONT_FACE),
            "scissor_box": integers(GL_SCISSOR_BOX, 4),
            "blend_func": (integers(GL_BLEND_SRC_RGB), integers(GL_BLEND_DST_RGB)),
            "blend_equation": integers(GL_BLEND_EQUATION_RGB),
            "polygon_offset": (floats(GL_POLYGON_OFFSET_FACTOR), floats(GL_POLYGON_OFFSET_UNITS)),
            "stencil_front": face(
                (
                    GL_STENCIL_FUNC,
                    GL_STENCIL_REF,
                    GL_STENCIL_VALUE_MASK,
                    GL_STENCIL_FAIL,
                    GL_STENCIL_PASS_DEPTH_FAIL,
                    GL_STENCIL_PASS_DEPTH_PASS,
                    GL_STENCIL_WRITEMASK,
                )
            ),
            "stencil_back": face(
                (
                    GL_STENCIL_BACK_FUNC,
                    GL_STENCIL_BACK_REF,
                    GL_STENCIL_BACK_VALUE_MASK,
                    GL_STENCIL_BACK_FAIL,
                    GL_STENCIL_BACK_PASS_DEPTH_FAIL,
                    GL_STENCIL_BACK_PASS_DEPTH_PASS,
                    GL_STENCIL_BACK_WRITEMASK,
                )
            ),
        }

    # -- clears (through render_state.StateTracker.clear, which sets the write masks) ---
    def clear(self, color=None, depth=None, stencil=None):
        """glClear of the buffers given a value; honours the scissor test and the write masks."""
        bits = 0
        if color is not None:
            self.glClearColor(*color)
            bits |= GL_COLOR_BUFFER_BIT
        if depth is not None:
            self.glClearDepth(depth)
            bits |= GL_DEPTH_BUFFER_BIT
        if stencil is not None:
            self.glClearStencil(stencil)
            bits |= GL_STENCIL_BUFFER_BIT
        if bits:
            self.glClear(bits)

    # -- depth-stencil renderbuffers ------------------------------------------
    def create_depth_stencil(self, fbo_glo: int, size, samples=0) -> int:
        """A DEPTH24_STENCIL8 renderbuffer attached to framebuffer `fbo_glo`."""
        rb = ctypes.c_uint(0)
        self.glGenRenderbuffers(1, ctypes.byref(rb))
        self.glBindRenderbuffer(GL_RENDERBUFFER, rb.value)
        self.glRenderbufferStorageMultisample(GL_RENDERBUFFER, samples, GL_DEPTH24_STENCIL8, *size)
        self.glBindRenderbuffer(GL_RENDERBUFFER, 0)
        self.attach_depth_stencil(fbo_glo, rb.value)
        return rb.value

    def attach_depth_stencil(self, fbo_glo: int, rb: int):
        """Attach an existing DEPTH24_STENCIL8 renderbuffer to framebuffer `fbo_glo` (several
        framebuffers may share one: the G-buffer's and the scene's)."""
        self.glBindFramebuffer(GL_FRAMEBUFFER, fbo_glo)
        self.glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_DEPTH_STENCIL_ATTACHMENT, GL_RENDERBUFFER, rb)
        status = self.glCheckFramebufferStatus(GL_FRAMEBUFFER)
        if status != GL_FRAMEBUFFER_COMPLETE:
            raise RuntimeError(f"framebuffer incomplete after depth-stencil attach (0x{status:x})")

    def depth_stencil_framebuffer(self, rb: int) -> int:
        """A framebuffer with renderbuffer `rb` as its depth-stencil and no colour buffer at
        all (draw and read buffers NONE); moderngl makes none without a colour attachment."""
        fbo = ctypes.c_uint(0)
        self.glGenFramebuffers(1, ctypes.byref(fbo))
        self.glBindFramebuffer(GL_FRAMEBUFFER, fbo.value)
        self.glDrawBuffer(GL_NONE)
        self.glReadBuffer(GL_NONE)
        self.attach_depth_stencil(fbo.value, rb)
        return fbo.value

    def delete_framebuffer(self, fbo: int):
        handle = ctypes.c_uint(fbo)
        self.glDeleteFramebuffers(1, ctypes.byref(handle))

    def stencil_bits(self, fbo_glo: int) -> int:
        value = ctypes.c_int(0)
        self.glBindFramebuffer(GL_FRAMEBUFFER, fbo_glo)
        self.glGetFramebufferAttachmentParameteriv(
            GL_FRAMEBUFFER, GL_DEPTH_STENCIL_ATTACHMENT, GL_STENCIL_ATTACHMENT_SIZE, ctypes.byref(value)
        )
        return value.value

    def delete_renderbuffer(self, rb: int):
        handle = ctypes.c_uint(rb)
        self.glDeleteRenderbuffers(1, ctypes.byref(handle))

    def blit(self, src_glo: int, dst_glo: int, size, depth=True):
        """Resolve/copy colour (+ depth and stencil) between framebuffers of equal size."""
        self.glDisable(GL_SCISSOR_TEST)
        self.glBindFramebuffer(GL_READ_FRAMEBUFFER, src_glo)
        self.glBindFramebuffer(GL_DRAW_FRAMEBUFFER, dst_glo)
        w, h = size
        self.glBlitFramebuffer(0, 0, w, h, 0, 0, w, h, GL_COLOR_BUFFER_BIT, GL_NEAREST)
        if depth:
            self.glBlitFramebuffer(0, 0, w, h, 0, 0, w, h, GL_DEPTH_BUFFER_BIT | GL_STENCIL_BUFFER_BIT, GL_NEAREST)
        self.glBindFramebuffer(GL_FRAMEBUFFER, 0)

    # -- readback (bottom row first, as GL stores it) ---------------------------
    def read_depth(self, fbo_glo: int, size) -> np.ndarray:
        return self._read_pixels(fbo_glo, size, GL_DEPTH_COMPONENT, GL_FLOAT, np.float32)

    def read_stencil(self, fbo_glo: int, size) -> np.ndarray:
        return self._read_pixels(fbo_glo, size, GL_STENCIL_INDEX, GL_UNSIGNED_BYTE, np.uint8)

    def _read_pixels(self, fbo_glo: int, size, fmt, gl_type, dtype) -> np.ndarray:
        w, h = size
        out = np.empty((h, w), dtype=dtype)
        self.glBindFramebuffer(GL_FRAMEBUFFER, fbo_glo)
        self.glPixelStorei(GL_PACK_ALIGNMENT, 1)
        self.glReadPixels(0, 0, w, h, fmt, gl_type, out.ctypes.data)
        return out
