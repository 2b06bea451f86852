"""Hostile files for the tests: decompression bombs, FIFOs, huge PNGs, glTF that reaches outside."""

from __future__ import annotations

import base64
import bz2
import copy
import gzip
import json
import os
import struct
import zipfile
import zlib
from pathlib import Path

import numpy as np

from glrender.limits import MAX_INFLATED_BYTES

MiB = 1 << 20

BASE_SCENE = {
    "format": "glrender-scene/1",
    "settings": {"width": 64, "height": 48, "background": [0.02, 0.02, 0.03], "ambient": [0.05, 0.05, 0.05]},
    "camera": {"position": [0, 2, 6], "target": [0, 0.8, 0], "up": [0, 1, 0], "fov_y": 50, "near": 0.1, "far": 100},
    "materials": {
        "floor": {"model": "lambert", "diffuse": [0.6, 0.6, 0.6]},
        "red": {"model": "blinn-phong", "diffuse": [0.8, 0.1, 0.1], "specular": [0.6, 0.6, 0.6], "shininess": 48},
    },
    "meshes": {"floor": {"primitive": "plane", "size": [10, 10]}, "ball": {"primitive": "sphere", "radius": 1.0}},
    "nodes": [
        {"name": "floor", "mesh": "floor", "material": "floor"},
        {"name": "ball", "mesh": "ball", "material": "red", "translation": [0, 1, 0]},
        {"name": "lamp", "translation": [2, 4, 2], "light": {"type": "point", "intensity": 12, "radius": 15}},
    ],
}

CUBE_OBJ = (
    "v -0.5 0 -0.5\nv 0.5 0 -0.5\nv 0.5 0 0.5\nv -0.5 0 0.5\nv -0.5 1 -0.5\nv 0.5 1 -0.5\nv 0.5 1 0.5\nv -0.5 1 0.5\n"
    "f 1 2 3\nf 1 3 4\nf 5 8 7\nf 5 7 6\nf 1 5 6\nf 1 6 2\nf 2 6 7\nf 2 7 3\nf 3 7 8\nf 3 8 4\nf 4 8 5\nf 4 5 1\n"
)


def scene(**changes) -> dict:
    """The base scene with top-level sections replaced or edited by functions."""
    data = copy.deepcopy(BASE_SCENE)
    for key, value in changes.items():
        if callable(value):
            value(data)
        else:
            data[key] = value
    return data


def with_mesh_file(data: dict, file: str) -> dict:
    data["meshes"]["ball"] = {"file": file}
    return data


def write_json(path: Path, data: dict) -> Path:
    path.write_text(json.dumps(data))
    return path


def _bomb_size() -> int:
    return MAX_INFLATED_BYTES + 2 * MiB


def gzip_bomb(path: Path) -> Path:
    """Concatenated gzip members of 1 MiB each, inflating past the cap (a few hundred KB on disk)."""
    member = gzip.compress(b"#" * MiB, compresslevel=9)
    path.write_bytes(member * (_bomb_size() // MiB))
    return path


def bz2_bomb(path: Path) -> Path:
    stream = bz2.compress(b"#" * MiB, 9)
    path.write_bytes(stream * (_bomb_size() // MiB))
    return path


def zip_bomb(path: Path) -> Path:
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as archive, archive.open("mesh.obj", "w") as member:
        block = b"#" * MiB
        for _ in range(_bomb_size() // MiB):
            member.write(block)
    return path


def _chunk(kind: bytes, data: bytes) -> bytes:
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)


def png(path: Path, width: int, height: int, depth: int, colour: int, idat: bytes) -> Path:
    header = struct.pack(">IIBBBBB", width, height, depth, colour, 0, 0, 0)
    path.write_bytes(b"\x89PNG\r\n\x1a\n" + _chunk(b"IHDR", header) + _chunk(b"IDAT", idat) + _chunk(b"IEND", b""))
    return path


def zeros_stream(total: int) -> bytes:
    """A zlib stream of `total` zero bytes, compressed in steps (never held inflated)."""
    z = zlib.compressobj(9)
    block = bytes(MiB)
    parts = [z.compress(block) for _ in range(total // MiB)]
    parts.append(z.compress(bytes(total % MiB)))
    return b"".join(parts) + z.flush()


def png_idat_bomb(path: Path, depth: int) -> Path:
    """A 4x4 RGB PNG whose image data inflates to 64 MiB (its header implies 100 bytes or less)."""
    return png(path, 4, 4, depth, 2, zeros_stream(64 * MiB))


def huge_png(path: Path, side: int = 8192) -> Path:
    """A side x side 8-bit RGB PNG of zeros: small on disk, huge decoded."""
    return png(path, side, side, 8, 2, zeros_stream((1 + 3 * side) * side))


def gltf_triangle(folder: Path, name: str, buffer_uri: str, buffer_path: Path) -> Path:
    """A one-triangle glTF whose buffer is `buffer_uri` (written at `buffer_path`)."""
    positions = np.array([[-1, 0, 0], [1, 0, 0], [0, 2, 0]], dtype="<f4").tobytes()
    indices = np.array([0, 1, 2], dtype="<u2").tobytes() + b"\0\0"
    blob = positions + indices
    buffer_path.write_bytes(blob)
    doc = {
        "asset": {"version": "2.0"},
        "buffers": [{"uri": buffer_uri, "byteLength": len(blob)}],
        "bufferViews": [
            {"buffer": 0, "byteOffset": 0, "byteLength": len(positions)},
            {"buffer": 0, "byteOffset": len(positions), "byteLength": 6},
        ],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3", "min": [-1, 0, 0], "max": [1, 2, 0]},
            {"bufferView": 1, "componentType": 5123, "count": 3, "type": "SCALAR"},
        ],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1}]}],
        "nodes": [{"mesh": 0}],
        "scenes": [{"nodes": [0]}],
        "scene": 0,
    }
    path = folder / name
    path.write_text(json.dumps(doc))
    return path


def data_uri(blob: bytes) -> str:
    return "data:application/octet-stream;base64," + base64.b64encode(blob).decode()


def fifo(path: Path) -> Path:
    os.mkfifo(path)
    return path


def glb_with_embedded_image(path: Path, image: bytes) -> Path:
    """A one-triangle GLB with UVs and a material whose base colour texture is `image` (in the BIN chunk)."""
    positions = np.array([[-1, 0, 0], [1, 0, 0], [0, 2, 0]], "<f4").tobytes()
    uvs = np.array([[0, 0], [1, 0], [0, 1]], "<f4").tobytes()
    indices = np.array([0, 1, 2], "<u2").tobytes() + b"\0\0"
    head = positions + uvs + indices
    binary = head + image + b"\0" * (-len(image) % 4)
    views = [(0, 36), (36, 24), (60, 6), (len(head), len(image))]
    doc = {
        "asset": {"version": "2.0"},
        "buffers": [{"byteLength": len(binary)}],
        "bufferViews": [{"buffer": 0, "byteOffset": o, "byteLength": n} for o, n in views],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3", "min": [-1, 0, 0], "max": [1, 2, 0]},
            {"bufferView": 1, "componentType": 5126, "count": 3, "type": "VEC2"},
            {"bufferView": 2, "componentType": 5123, "count": 3, "type": "SCALAR"},
        ],
        "images": [{"bufferView": 3, "mimeType": "image/png"}],
        "textures": [{"source": 0}],
        "materials": [{"pbrMetallicRoughness": {"baseColorTexture": {"index": 0}}, "normalTexture": {"index": 0}}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0, "TEXCOORD_0": 1}, "indices": 2, "material": 0}]}],
        "nodes": [{"mesh": 0}],
        "scenes": [{"nodes": [0]}],
        "scene": 0,
    }
    text = json.dumps(doc).encode()
    text += b" " * (-len(text) % 4)
    chunks = struct.pack("<I", len(text)) + b"JSON" + text + struct.pack("<I", len(binary)) + b"BIN\0" + binary
    path.write_bytes(b"glTF" + struct.pack("<II", 2, 12 + len(chunks)) + chunks)
    return path
