"""Render targets: HDR colour (RGBA32F) with a DEPTH24_STENCIL8 attachment.

With MSAA the scene is drawn into multisampled colour/depth/stencil
renderbuffers and resolved (blit) into the single-sample target at the end.
The resolve pass then writes 8-bit sRGB into its own target. Deferred shading
(single-sample only) adds the G-buffer: float targets beside the HDR colour,
sharing its depth-stencil buffer, made on first use.
"""

from __future__ import annotations

import numpy as np

from .rawgl import GL_SRGB8_ALPHA8

HDR_DTYPE = "f4"


class GBufferTargets:
    def __init__(self, ctx, raw, size, hdr, depth_stencil: int, layers: tuple):
        """`layers`: (name, float components) of gbuffer.frag's outputs 1, 2, ... (gbuffer_layout.py)."""
        self.layers = layers
        self.textures = {name: ctx.texture(size, components, dtype="f4") for name, components in layers}
        for texture in self.textures.values():
            texture.filter = (0x2600, 0x2600)  # GL_NEAREST: light passes texel-fetch
        self.fbo = ctx.framebuffer(color_attachments=[hdr, *self.textures.values()])
        raw.attach_depth_stencil(self.fbo.glo, depth_stencil)

    def release(self):
        self.fbo.release()
        for texture in self.textures.values():
            texture.release()


class RenderTargets:
    def __init__(self, ctx, raw, size, samples=1):
        self.ctx, self.raw, self.size, self.samples = ctx, raw, tuple(size), samples
        self.hdr = ctx.texture(self.size, 4, dtype=HDR_DTYPE)
        self.hdr.filter = (0x2600, 0x2600)  # GL_NEAREST: the resolve pass texel-fetches
        self.resolved = ctx.framebuffer(color_attachments=[self.hdr])
        self._renderbuffers = [raw.create_depth_stencil(self.resolved.glo, self.size)]
        self.msaa_color = None
        if samples > 1:
            self.msaa_color = ctx.renderbuffer(self.size, 4, samples=samples, dtype=HDR_DTYPE)
            self.scene = ctx.framebuffer(color_attachments=[self.msaa_color])
            self._renderbuffers.append(raw.create_depth_stencil(self.scene.glo, self.size, samples))
        else:
            self.scene = self.resolved
        # 8-bit sRGB: the resolve pass writes linear values and GL encodes them
        # (GL_FRAMEBUFFER_SRGB), a third of the cost of pow() in the shader on llvmpipe.
        self.ldr_texture = ctx.texture(self.size, 4, dtype="f1", internal_format=GL_SRGB8_ALPHA8)
        self.ldr = ctx.framebuffer(color_attachments=[self.ldr_texture])
        self._gbuffer: GBufferTargets | None = None
        self._ldr_scene = None
        self._depth_stencil_only = None
        self._ldr_scratch: np.ndarray | None = None

    @property
    def ldr_scene(self):
        """The sRGB8 colour with the depth-stencil buffer: the target of a one-pass frame
        with no HDR target (direct_ldr.py; single-sample only), made on first use."""
        if self.samples > 1:
            raise ValueError("a frame straight into sRGB8 needs a single-sample target")
        if self._ldr_scene is None:
            self._ldr_scene = self.ctx.framebuffer(color_attachments=[self.ldr_texture])
            self.raw.attach_depth_stencil(self._ldr_scene.glo, self._renderbuffers[0])
        return self._ldr_scene

    @property
    def depth_stencil_only(self):
        """The single-sample depth-stencil buffer with no colour buffer bound (stencil volume
        passes: llvmpipe rasterises them faster without one), made on first use; None with
        MSAA (the scene's depth-stencil is then another buffer)."""
        if self.samples > 1:
            return None
        if self._depth_stencil_only is None:
            glo = self.raw.depth_stencil_framebuffer(self._renderbuffers[0])
            self._depth_stencil_only = (glo, self.ctx.detect_framebuffer(glo))
            self._depth_stencil_only[1].viewport = (0, 0, *self.size)
        return self._depth_stencil_only[1]

    def gbuffer(self, layers: tuple) -> GBufferTargets:
        """The G-buffer (single-sample targets only) with `layers` ((name, components) each);
        one that has them and more after them (the face layer) is kept."""
        if self.samples > 1:
            raise ValueError("deferred shading needs a single-sample target")
        if self._gbuffer is None or self._gbuffer.layers[: len(layers)] != layers:
            if self._gbuffer is not None:
                self._gbuffer.release()
            self._gbuffer = GBufferTargets(self.ctx, self.raw, self.size, self.hdr, self._renderbuffers[0], layers)
        return self._gbuffer

    def framebuffer_sharing_depth(self, colors: list):
        """A framebuffer of the `colors` textures with the single-sample depth-stencil buffer
        of the scene (its stencil and depth tests see what the scene's passes left)."""
        fbo = self.ctx.framebuffer(color_attachments=colors)
        self.raw.attach_depth_stencil(fbo.glo, self._renderbuffers[0])
        return fbo

    def read_hdr(self) -> np.ndarray:
        """Linear HDR colour, (H, W, 3) float32, bottom row first."""
        data = np.frombuffer(self.hdr.read(), dtype=np.float32)
        return data.reshape(self.size[1], self.size[0], 4)[..., :3]

    def read_ldr(self) -> np.ndarray:
        """8-bit sRGB, (H, W, 3) uint8, top row first where the resolve pass wrote it (a
        one-pass frame, direct_ldr.py, leaves it bottom row first): one
        glReadPixels of GL_RGB into a new writable array, no copy after it."""
        out = np.empty((self.size[1], self.size[0], 3), dtype=np.uint8)
        self.ldr.read_into(out, components=3, alignment=1)
        return out

    def read_ldr_stored(self) -> np.ndarray:
        """8-bit sRGB as stored (a one-pass frame, direct_ldr.py: bottom row first), into a
        buffer kept for it and overwritten by the next call: the caller copies it in row
        order. (Reading into a new array and flipping that costs 0.5 ms more at 640x480:
        two arrays of fresh pages.)"""
        if self._ldr_scratch is None:
            self._ldr_scratch = np.empty((self.size[1], self.size[0], 3), dtype=np.uint8)
        self.ldr.read_into(self._ldr_scratch, components=3, alignment=1)
        return self._ldr_scratch

    def read_depth(self) -> np.ndarray:
        return self.raw.read_depth(self.resolved.glo, self.size)

    def read_stencil(self) -> np.ndarray:
        return self.raw.read_stencil(self.resolved.glo, self.size)

    def release(self):
        if self._ldr_scene is not None:
            self._ldr_scene.release()
        if self._depth_stencil_only is not None:
            self.raw.delete_framebuffer(self._depth_stencil_only[0])
        if self._gbuffer is not None:
            self._gbuffer.release()
            self._gbuffer = None
        for rb in self._renderbuffers:
            self.raw.delete_renderbuffer(rb)
        for obj in (self.ldr, self.ldr_texture, self.resolved, self.hdr):
            obj.release()
        if self.msaa_color is not None:
            self.scene.release()
            self.msaa_color.release()
