"""The raw GL entry points moderngl does not expose, in one place.

moderngl has no stencil API and no DEPTH24_STENCIL8 attachment; this module
calls those few functions through ctypes on the current context, with
pointers from the context's own loader (EGL or OSMesa). Every other piece of
GL state is set through moderngl.
"""
from __future__ import annotations

import ctypes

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
GL_NEAREST = 0x2600
GL_STENCIL_BITS_QUERY = 0x0D57
GL_STENCIL_ATTACHMENT_SIZE = 0x8217  # GL_FRAMEBUFFER_ATTACHMENT_STENCIL_SIZE
GL_PACK_ALIGNMENT = 0x0D05

_u, _i, _f, _p = ctypes.c_uint, ctypes.c_int, ctypes.c_float, ctypes.c_void_p
_SIGNATURES = {
    "glEnable": [_u], "glDisable": [_u], "glIsEnabled": ([_u], ctypes.c_ubyte),
    "glStencilFuncSeparate": [_u, _u, _i, _u], "glStencilOpSeparate": [_u, _u, _u, _u],
    "glStencilMask": [_u], "glClearStencil": [_i], "glClearDepth": [ctypes.c_double],
    "glClearColor": [_f, _f, _f, _f], "glClear": [_u], "glScissor": [_i, _i, _i, _i],
    "glGenRenderbuffers": [_i, _p], "glDeleteRenderbuffers": [_i, _p],
    "glBindRenderbuffer": [_u, _u], "glRenderbufferStorageMultisample": [_u, _i, _u, _i, _i],
    "glBindFramebuffer": [_u, _u], "glFramebufferRenderbuffer": [_u, _u, _u, _u],
    "glCheckFramebufferStatus": ([_u], _u), "glReadPixels": [_i, _i, _i, _i, _u, _u, _p],
    "glBlitFramebuffer": [_i, _i, _i, _i, _i, _i, _i, _i, _u, _u],
    "glGetFramebufferAttachmentParameteriv": [_u, _u, _u, _p], "glPixelStorei": [_u, _i],
    "glDepthMask": [ctypes.c_ubyte], "glColorMask": [ctypes.c_ubyte] * 4,
    "glGetBooleanv": [_u, _p],
}
GL_COLOR_WRITEMASK, GL_DEPTH_WRITEMASK, GL_DEPTH_TEST, GL_BLEND = 0x0C23, 0x0B72, 0x0B71, 0x0BE2
GL_CULL_FACE, GL_FRAMEBUFFER_SRGB, GL_SRGB8_ALPHA8 = 0x0B44, 0x8DB9, 0x8C43


class RawGL:
    """ctypes bindings for the current context, resolved once per context."""

    def __init__(self, get_proc_address):
        for name, sig in _SIGNATURES.items():
            args, res = (sig if isinstance(sig, tuple) else (sig, None))
            address = get_proc_address(name)
            if not address:
                raise RuntimeError(f"GL function {name} not found")
            setattr(self, name, ctypes.CFUNCTYPE(res, *args)(address))

    # -- stencil ---------------------------------------------------------
    def stencil_off(self):
        self.glDisable(GL_STENCIL_TEST)
        self.glStencilMask(0xFF)

    def stencil_test(self, func, ref=0, mask=0xFF):
        """Test only: pass where `ref func stencil`, never write."""
        self.glEnable(GL_STENCIL_TEST)
        self.glStencilFuncSeparate(GL_FRONT_AND_BACK, func, ref, mask)
        self.glStencilOpSeparate(GL_FRONT_AND_BACK, GL_KEEP, GL_KEEP, GL_KEEP)
        self.glStencilMask(0x00)

    def stencil_two_sided(self, front_ops, back_ops, func=GL_ALWAYS, ref=0, mask=0xFF):
        """Two-sided stencil (glStencilOpSeparate): ops are (sfail, dpfail, dppass)."""
        self.glEnable(GL_STENCIL_TEST)
        self.glStencilFuncSeparate(GL_FRONT_AND_BACK, func, ref, mask)
        self.glStencilOpSeparate(GL_FRONT, *front_ops)
        self.glStencilOpSeparate(GL_BACK, *back_ops)
        self.glStencilMask(0xFF)

    def clear_stencil(self, value=0, rect=None):
        """Clear stencil to `value`, only inside `rect` (x, y, w, h) when given."""
        self.glStencilMask(0xFF)
        self.glClearStencil(value)
        if rect is not None:
            self.glEnable(GL_SCISSOR_TEST)
            self.glScissor(*rect)
        self.glClear(GL_STENCIL_BUFFER_BIT)
        if rect is not None:
            self.glDisable(GL_SCISSOR_TEST)

    def depth_clamp(self, on: bool):
        (self.glEnable if on else self.glDisable)(GL_DEPTH_CLAMP)

    def framebuffer_srgb(self, on: bool):
        """sRGB encoding of writes into an sRGB colour attachment (done by the driver)."""
        (self.glEnable if on else self.glDisable)(GL_FRAMEBUFFER_SRGB)

    # -- write masks -------------------------------------------------------
    def write_masks(self, fbo, color: bool, depth: bool):
        """Colour and depth write masks, in effect now.

        moderngl's `Framebuffer.color_mask`/`depth_mask` setters only record the
        value; it reaches GL at the next `fbo.use()`. Record it (so a later
        `use()` restores the same) and apply it at once.
        """
        if fbo.color_attachments:
            fbo.color_mask = (color,) * 4
        fbo.depth_mask = depth
        self.glColorMask(*(int(color),) * 4)
        self.glDepthMask(int(depth))

    def state(self) -> dict:
        """The pieces of GL state that passes set and must restore (for tests and debugging)."""
        def boolean(pname, count=1):
            out = (ctypes.c_ubyte * count)()
            self.glGetBooleanv(pname, out)
            return tuple(bool(v) for v in out) if count > 1 else bool(out[0])
        enabled = {name: bool(self.glIsEnabled(cap)) for name, cap in (
            ("stencil_test", GL_STENCIL_TEST), ("scissor_test", GL_SCISSOR_TEST),
            ("depth_clamp", GL_DEPTH_CLAMP), ("blend", GL_BLEND), ("depth_test", GL_DEPTH_TEST),
            ("cull_face", GL_CULL_FACE), ("framebuffer_srgb", GL_FRAMEBUFFER_SRGB))}
        return {"color_mask": boolean(GL_COLOR_WRITEMASK, 4), "depth_mask": boolean(GL_DEPTH_WRITEMASK),
                **enabled}

    # -- clears ----------------------------------------------------------
    def clear_all(self, color, depth=1.0, stencil=0):
        self.glDisable(GL_SCISSOR_TEST)
        self.glColorMask(1, 1, 1, 1)
        self.glDepthMask(1)
        self.glStencilMask(0xFF)
        self.glClearColor(*color)
        self.glClearDepth(depth)
        self.glClearStencil(stencil)
        self.glClear(GL_COLOR_BUFFER_BIT | GL_DEPTH_BUFFER_BIT | GL_STENCIL_BUFFER_BIT)

    # -- depth-stencil renderbuffers ------------------------------------------
    def create_depth_stencil(self, fbo_glo: int, size, samples=0) -> int:
        """A DEPTH24_STENCIL8 renderbuffer attached to framebuffer `fbo_glo`."""
        rb = ctypes.c_uint(0)
        self.glGenRenderbuffers(1, ctypes.byref(rb))
        self.glBindRenderbuffer(GL_RENDERBUFFER, rb.value)
        self.glRenderbufferStorageMultisample(GL_RENDERBUFFER, samples, GL_DEPTH24_STENCIL8, *size)
        self.glBindRenderbuffer(GL_RENDERBUFFER, 0)
        self.glBindFramebuffer(GL_FRAMEBUFFER, fbo_glo)
        self.glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_DEPTH_STENCIL_ATTACHMENT, GL_RENDERBUFFER, rb.value)
        status = self.glCheckFramebufferStatus(GL_FRAMEBUFFER)
        if status != GL_FRAMEBUFFER_COMPLETE:
            raise RuntimeError(f"framebuffer incomplete after depth-stencil attach (0x{status:x})")
        return rb.value

    def stencil_bits(self, fbo_glo: int) -> int:
        value = ctypes.c_int(0)
        self.glBindFramebuffer(GL_FRAMEBUFFER, fbo_glo)
        self.glGetFramebufferAttachmentParameteriv(GL_FRAMEBUFFER, GL_DEPTH_STENCIL_ATTACHMENT,
                                                   GL_STENCIL_ATTACHMENT_SIZE, ctypes.byref(value))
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
            self.glBlitFramebuffer(0, 0, w, h, 0, 0, w, h,
                                   GL_DEPTH_BUFFER_BIT | GL_STENCIL_BUFFER_BIT, GL_NEAREST)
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
