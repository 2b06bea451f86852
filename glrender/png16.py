"""16-bit colour PNGs at full precision (Pillow reduces them to 8 bits), decoded in numpy.

`read_png16(data)` takes a file's bytes and returns float64 values in [0, 1]
for a non-interlaced 16-bit grey+alpha, RGB or RGBA PNG, or None for any
other file (Pillow reads those). The image data is inflated with a cap of
exactly the size the header implies (`safe_files.inflate`), so an IDAT that
inflates to gigabytes stops at the first byte too many.

The row filters (PNG 9.2) are undone along anti-diagonals: a byte depends
only on its left, upper and upper-left neighbours, so every pixel on one
anti-diagonal ``row + column = k`` can be reconstructed at once, whatever
filter each row uses. That is ``height + width - 1`` numpy steps instead of
a Python loop over every byte.
"""

from __future__ import annotations

import struct

import numpy as np

from .limits import MAX_IMAGE_FILE_TEXELS
from .safe_files import FileRefused, inflate

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_CHANNELS = {2: 3, 4: 2, 6: 4}  # colour type -> channels (grey+alpha, RGB, RGBA)


def _paeth(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    p = a + b - c
    pa, pb, pc = np.abs(p - a), np.abs(p - b), np.abs(p - c)
    return np.where((pa <= pb) & (pa <= pc), a, np.where(pb <= pc, b, c))


def unfilter(data: bytes, height: int, stride: int, bpp: int) -> np.ndarray:
    """Undo the PNG row filters (0 None, 1 Sub, 2 Up, 3 Average, 4 Paeth): (height, stride) uint8."""
    raw = np.frombuffer(data, dtype=np.uint8)
    if len(raw) < height * (stride + 1):
        raise ValueError("truncated image data")
    rows = raw[: height * (stride + 1)].reshape(height, stride + 1)
    kinds = rows[:, 0].astype(np.int32)
    if np.any(kinds > 4):
        bad = int(np.argmax(kinds > 4))
        raise ValueError(f"unknown PNG filter type {int(kinds[bad])} in row {bad}")
    width = stride // bpp
    filtered = rows[:, 1:].reshape(height, width, bpp).astype(np.int32)
    # out[r + 1, c + 1] is pixel (r, c); row 0 and column 0 are the zero border.
    out = np.zeros((height + 1, width + 1, bpp), dtype=np.int32)
    for k in range(height + width - 1):
        r = np.arange(max(0, k - width + 1), min(height, k + 1))
        c = k - r
        x = filtered[r, c]
        left, up, corner = out[r + 1, c], out[r, c + 1], out[r, c]
        kind = kinds[r][:, None]
        predicted = np.select(
            [kind == 1, kind == 2, kind == 3, kind == 4],
            [left, up, (left + up) >> 1, _paeth(left, up, corner)],
            default=0,
        )
        out[r + 1, c + 1] = (x + predicted) & 0xFF
    return out[1:, 1:].reshape(height, stride).astype(np.uint8)


def _chunks(blob: bytes):
    pos = 8
    while pos + 8 <= len(blob):
        length, kind = struct.unpack(">I4s", blob[pos : pos + 8])
        yield kind, blob[pos + 8 : pos + 8 + length]
        if kind == b"IEND":
            return
        pos += 12 + length


def read_png16(blob: bytes) -> np.ndarray | None:
    """A 16-bit grey+alpha / RGB / RGBA non-interlaced PNG as float64 (H, W, C); None for other files."""
    if not blob.startswith(PNG_SIGNATURE) or len(blob) < 33 or blob[12:16] != b"IHDR":
        return None
    width, height, depth, colour, _comp, _filt, interlace = struct.unpack(">IIBBBBB", blob[16:29])
    channels = _CHANNELS.get(colour)
    if depth != 16 or channels is None or interlace != 0:
        return None
    if width == 0 or height == 0 or width * height > MAX_IMAGE_FILE_TEXELS:
        raise FileRefused(f"a {width}x{height} image exceeds the limit of {MAX_IMAGE_FILE_TEXELS} texels")
    bpp = 2 * channels
    stride = width * bpp
    idat = b"".join(data for kind, data in _chunks(blob) if kind == b"IDAT")
    expected = height * (stride + 1)
    pixels = inflate(idat, "zlib", expected, "the PNG image data")
    rows = unfilter(pixels, height, stride, bpp)
    return rows.view(">u2").reshape(height, width, channels).astype(np.float64) / 65535.0
