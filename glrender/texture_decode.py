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
NORMAL_TABLE = LINEAR_TABLE * 2.0 - 1.0  # float32, as the float path computes it per texel
BAND_ROWS = 128  # rows of a band: 2048 x 128 texels are 3-6 MB of float32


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
        return _color_8bit(rows, srgb_table if spec.srgb else LINEAR_TABLE_16)
    out = np.zeros(rows.shape[:2] + (4,), np.float16)
    if data.dtype == np.uint8:
        _unit_normals_8bit(rows, out)
        return out
    n = rows[..., :3] * 2.0 - 1.0
    length = np.sqrt(np.einsum("...i,...i->...", n, n))[..., None]
    n = np.where(length > 1e-6, n / np.maximum(length, 1e-6), np.array([0.0, 0.0, 1.0], np.float32))
    out[..., :3] = n
    return out


def _color_8bit(rows: np.ndarray, table: np.ndarray) -> np.ndarray:
    """RGB(A) codes -> float16 RGBA: colour through `table`, alpha linear (1 without one), in
    bands of rows (each band's lookups stay in cache)."""
    out = np.empty(rows.shape[:2] + (4,), np.float16)
    if rows.shape[-1] == 3:
        out[..., 3] = LINEAR_TABLE_16[255]
    for start in range(0, rows.shape[0], BAND_ROWS):
        band = rows[start : start + BAND_ROWS]
        out[start : start + BAND_ROWS, :, :3] = np.take(table, band[..., :3])
        if rows.shape[-1] == 4:
            out[start : start + BAND_ROWS, :, 3] = np.take(LINEAR_TABLE_16, band[..., 3])
    return out


def _unit_normals_8bit(rows: np.ndarray, out: np.ndarray) -> None:
    """Biased 8-bit normals -> unit xyz in `out`, in bands of rows (a few MB of float32 at a
    time instead of several full-size temporaries). Element for element the same float32
    arithmetic as the float path: code * 2 - 1 from a table, then divided by its length. No
    8-bit code is 0.5, so no length is below 1/255 and none needs the zero-vector fallback."""
    for start in range(0, rows.shape[0], BAND_ROWS):
        n = NORMAL_TABLE[rows[start : start + BAND_ROWS, :, :3]]
        length = np.sqrt(np.einsum("...i,...i->...", n, n))[..., None]
        out[start : start + BAND_ROWS, :, :3] = n / length
