"""Fast GL data for in-memory 8-bit textures (model files, the Python API): lookup tables, float32.

`textures.role_data` decodes any texture in float64, which for a 2048^2 RGBA
image is 134 MB per step. An 8-bit source needs none of it: each of its 256
codes maps to one linear value, so a table lookup (sRGB decoded once, in
float64, then rounded to float32) gives every texel at once, straight into
the float16 upload. The same texels as `role_data` within float16's rounding
(the table is exact to float32; both round to float16).
"""

from __future__ import annotations

import numpy as np

CODES = np.arange(256) / 255.0  # an 8-bit code's value
LINEAR_TABLE = CODES.astype(np.float32)
LINEAR_TABLE_16 = CODES.astype(np.float16)


def fast_role_data(spec, role: str, srgb_table: np.ndarray) -> np.ndarray | None:
    """float16 GL data (GL row order) of an in-memory texture for `role` "color" or "normal",
    or None where the general path applies (not 8-bit colour/grey data, or another role);
    `srgb_table`: the linear value of each of the 256 sRGB codes, as float16."""
    data = spec.data
    if data is None or role not in ("color", "normal"):
        return None
    data = np.asarray(data)
    if data.ndim != 3 or data.shape[-1] not in (3, 4) or data.dtype not in (np.uint8, np.float32):
        return None
    rows = data[::-1]
    if role == "color":
        if data.dtype != np.uint8:
            return None
        table = srgb_table if spec.srgb else LINEAR_TABLE_16
        if rows.shape[-1] == 3:
            rows = np.concatenate([rows, np.full(rows.shape[:2] + (1,), 255, np.uint8)], axis=-1)
        out = table[rows]
        out[..., 3] = LINEAR_TABLE_16[rows[..., 3]]
        return out
    n = (LINEAR_TABLE[rows[..., :3]] if data.dtype == np.uint8 else rows[..., :3]) * 2.0 - 1.0
    length = np.sqrt(np.einsum("...i,...i->...", n, n))[..., None]
    n = np.where(length > 1e-6, n / np.maximum(length, 1e-6), np.array([0.0, 0.0, 1.0], np.float32))
    out = np.zeros(rows.shape[:2] + (4,), np.float16)
    out[..., :3] = n
    return out
