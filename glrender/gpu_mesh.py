"""Vertex and index buffers of meshes, and vertex arrays per (mesh, program).

Each attribute lives in its own buffer so a vertex array binds only the
attributes its program reads: no normals for a flat-shaded or depth-only draw,
no UVs without textures, no tangents without normal maps. Buffers an
attribute nothing uses are never created.
"""

from __future__ import annotations

import numpy as np

from .geometry import MeshData
from .tangents import mesh_tangents

ATTRIBUTE_FORMATS = {"in_position": "3f", "in_normal": "3f", "in_uv": "2f", "in_tangent": "4f", "in_color": "4f"}


class GpuMesh:
    def __init__(self, ctx, mesh: MeshData, stream: bool = False):
        self.ctx = ctx
        self.mesh = mesh
        self.stream = stream
        self._arrays = {"in_position": mesh.positions, "in_normal": mesh.normals}
        if mesh.uvs is not None:
            self._arrays["in_uv"] = mesh.uvs
        if mesh.colors is not None:
            self._arrays["in_color"] = mesh.colors
        if mesh.tangents is not None:  # the file's own (glTF TANGENT)
            self._arrays["in_tangent"] = mesh.tangents
        # Attributes computed only when a program first reads them (no normal map: no tangents).
        self._lazy = {"in_tangent": lambda: mesh_tangents(mesh)}
        self._buffers: dict[str, object] = {}
        self.index_buffer = ctx.buffer(mesh.indices.tobytes(), dynamic=stream)
        self._vaos: dict[int, object] = {}
        self.triangle_count = mesh.triangle_count
        self.upload_bytes = 0

    @property
    def uploaded_attributes(self) -> set:
        """The attributes that have a GL buffer (created when a program first read them)."""
        return set(self._buffers)

    def _array(self, name: str) -> np.ndarray:
        if name not in self._arrays and name in self._lazy:
            self._arrays[name] = np.ascontiguousarray(self._lazy.pop(name)(), dtype=np.float32)
        if name not in self._arrays:
            raise KeyError(f"mesh {self.mesh.name!r} has no attribute {name}")
        return self._arrays[name]

    def _buffer(self, name: str):
        if name not in self._buffers:
            self._buffers[name] = self.ctx.buffer(self._array(name).tobytes(), dynamic=self.stream)
        return self._buffers[name]

    def vao(self, program):
        """The vertex array binding exactly the attributes `program` reads."""
        key = program.glo
        vao = self._vaos.get(key)
        if vao is None:
            names = [name for name in ATTRIBUTE_FORMATS if name in program]
            content = [(self._buffer(n), ATTRIBUTE_FORMATS[n], n) for n in names]
            vao = self.ctx.vertex_array(program, content, self.index_buffer, index_element_size=4)
            self._vaos[key] = vao
        return vao

    def attributes_of(self, program) -> list[str]:
        return [name for name in ATTRIBUTE_FORMATS if name in program]

    def stream_upload(self, program, submit):
        """Re-send the vertex data a draw reads (vertex_data "stream", the paper's vertex arrays)."""
        for name in self.attributes_of(program):
            data = self._array(name)
            submit(self._buffer(name).orphan)
            submit(self._buffer(name).write, data.tobytes())
            self.upload_bytes += data.nbytes
        submit(self.index_buffer.orphan)
        submit(self.index_buffer.write, self.mesh.indices.tobytes())
        self.upload_bytes += self.mesh.indices.nbytes

    def draw(self, program, submit=None):
        """Draw with the attributes `program` reads; `submit(fn, *args)` runs each GL call
        (the renderer's GLWorkMeter when it has one)."""
        if submit is None:
            if self.stream:
                self.stream_upload(program, _call)
            self.vao(program).render()
            return
        if self.stream:
            self.stream_upload(program, submit)
        submit(self.vao(program).render)

    def release(self):
        for vao in self._vaos.values():
            vao.release()
        for buf in self._buffers.values():
            buf.release()
        self.index_buffer.release()
        self._vaos.clear()
        self._buffers.clear()


def _call(fn, *args):
    return fn(*args)
