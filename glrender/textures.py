"""GL textures of the materials: files (Pillow) and procedural textures, cached per (texture, role).

Roles and what a texture becomes for each:

=========  =================================================================
role       GL texture
=========  =================================================================
color      diffuse, specular and emission maps: RGBA16F, linear. A texture
           with ``srgb: true`` (the default for files and colour
           procedurals) is decoded from sRGB (IEC 61966-2-1) in float64 numpy
           before upload.
normal     the normal map of a draw: RGBA16F holding the unit tangent-space
           normal itself (xyz in [-1, 1], not biased). An RGB source is
           decoded as ``n = 2 rgb - 1`` and renormalised; a single-channel
           source is a height map, converted with the paper's Equation 1
           (central differences, below) and the material's ``bump_scale``.
height     the height map of parallax (offset) mapping: R16F in [0, 1].
=========  =================================================================

Why float16 and not GL_SRGB8_ALPHA8: both decode 8-bit sRGB texels exactly
enough (float16 keeps 11 significant bits, a relative error <= 2^-11 = 4.9e-4,
far below one 8-bit step), but Mesa rounds every *generated mip level* of an
sRGB8 texture back to 8 bits (a 0/1 checker averages to code 187, linear 0.497,
instead of 0.5), and procedural float textures and 16-bit files would lose
their extra precision in 8 bits. Float16 linear keeps every level within
2^-11. The price is 8 bytes per texel instead of 4.

Orientation: images are top row first (as in PNG); the GL texture has the
image's top row at v = 1 (the OpenGL convention: row 0 of the upload is v = 0),
u runs along the image's columns. Tangent space: x along +u, y along +v, z
along the surface normal.

Equation 1 (paper 3.2), with `s` = ``bump_scale`` and `map` the height in
[0, 1] indexed by texel (x along u, y along v)::

    tau  = (1, 0, s (map[x+1, y] - map[x-1, y]))
    beta = (0, 1, s (map[x, y+1] - map[x, y-1]))
    N    = normalize(tau x beta) = normalize(-s dx, -s dy, 1)

The differences are taken across two texels, as written, so the strength of a
given `bump_scale` depends on the texture's resolution: a ramp of slope
``dh/du = k`` at ``size`` texels tilts by ``atan(2 s k / size)``. Tileable
procedural textures wrap around their edges; other textures (files,
``ramp-height``) use the one-sided difference doubled at the border.

Filtering: trilinear (LINEAR_MIPMAP_LINEAR, full mip chain) and repeat
wrapping; anisotropic filtering at the driver's maximum (at most 16) where
GL_EXT/ARB_texture_filter_anisotropic exists.

PNG: 8-bit and 16-bit, grey, grey+alpha, RGB, RGBA and palette through Pillow;
Pillow reduces 16-bit colour PNGs to 8 bits, so non-interlaced 16-bit colour
PNGs are decoded by ``png16.py`` (capped inflate, vectorised row filters) at full
precision. Files are read with ``safe_files.read_regular`` (regular files, size cap)
and refused beyond ``limits.MAX_IMAGE_FILE_TEXELS`` from their header, before decoding.
JPEG and the other formats Pillow reads work as well. A file that cannot be
read raises :class:`TextureError` (a ``SceneError``) naming the texture and
the file.
"""

from __future__ import annotations

import io
from pathlib import Path

import moderngl
import numpy as np

from . import procedural
from .errors import SceneError
from .limits import MAX_ASSET_FILE_BYTES, MAX_IMAGE_FILE_TEXELS
from .png16 import read_png16
from .safe_files import FileRefused, read_regular
from .texture_decode import CODES, fast_role_data

# Texture units of the material maps (a pass's own textures, e.g. shadow maps, use others).
UNITS = {"diffuse": 0, "specular": 1, "emission": 2, "normal": 3, "height": 4, "metal_rough": 5, "occlusion": 11}
SAMPLERS = {
    "diffuse": "u_diffuse_map",
    "specular": "u_specular_map",
    "emission": "u_emission_map",
    "normal": "u_normal_map",
    "height": "u_height_map",
    "metal_rough": "u_metal_rough_map",
    "occlusion": "u_occlusion_map",
}
# The variant define that makes a draw sample each map (variants.py).
DEFINES = {
    "diffuse": "HAS_DIFFUSE_MAP",
    "specular": "HAS_SPECULAR_MAP",
    "emission": "HAS_EMISSION_MAP",
    "normal": "HAS_NORMAL_MAP",
    "height": "HAS_PARALLAX",
    "metal_rough": "HAS_METAL_ROUGH_MAP",
    "occlusion": "HAS_OCCLUSION_MAP",
}
COLOR_ROLES = ("diffuse", "specular", "emission", "metal_rough", "occlusion")  # sampled as RGBA


class TextureError(SceneError):
    """A texture that cannot be made (unreadable file, unusable data)."""


# ------------------------------------------------------------------ pixel data (numpy, no GL)


def srgb_decode(encoded) -> np.ndarray:
    """sRGB-encoded values in [0, 1] -> linear (IEC 61966-2-1), float64."""
    c = np.clip(np.asarray(encoded, dtype=np.float64), 0.0, 1.0)
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def load_image(path) -> np.ndarray:
    """An image file as float64 values in [0, 1] (not decoded), top row first.

    Shape (H, W) for grey, (H, W, C) otherwise (C = 2 grey+alpha, 3 RGB, 4 RGBA).
    Raises whatever Pillow or zlib raise for a bad file.
    """
    from PIL import Image

    blob = read_regular(Path(path), MAX_ASSET_FILE_BYTES)
    values = read_png16(blob)
    if values is not None:
        return values
    with Image.open(io.BytesIO(blob)) as image:
        width, height = image.size
        if width * height > MAX_IMAGE_FILE_TEXELS:  # from the header, before decoding
            raise FileRefused(f"a {width}x{height} image exceeds the limit of {MAX_IMAGE_FILE_TEXELS} texels")
        image.load()
        mode = image.mode
        if mode in ("I;16", "I;16B", "I;16L", "I;16N"):
            return np.asarray(image, dtype=np.float64) / 65535.0
        if mode == "I":  # Pillow's mode for 16-bit grey PNGs
            return np.clip(np.asarray(image, dtype=np.float64) / 65535.0, 0.0, 1.0)
        if mode == "F":
            return np.clip(np.asarray(image, dtype=np.float64), 0.0, 1.0)
        if mode == "1":
            return np.asarray(image.convert("L"), dtype=np.float64) / 255.0
        if mode not in ("L", "LA", "RGB", "RGBA"):
            converted = image.convert("RGBA" if "A" in mode or "transparency" in image.info else "RGB")
            return np.asarray(converted, dtype=np.float64) / 255.0
        return np.asarray(image, dtype=np.float64) / 255.0


def _channels(values: np.ndarray) -> tuple:
    """(colour (H, W, 3), alpha (H, W) or None) of grey, grey+alpha, RGB or RGBA data."""
    if values.ndim == 2:
        return np.repeat(values[..., None], 3, axis=-1), None
    c = values.shape[-1]
    if c == 1:
        return np.repeat(values, 3, axis=-1), None
    if c == 2:
        return np.repeat(values[..., :1], 3, axis=-1), values[..., 1]
    return values[..., :3], (values[..., 3] if c >= 4 else None)


def height_of(values: np.ndarray) -> np.ndarray:
    """Height in [0, 1] (H, W) from grey data, or the mean of the colour channels."""
    if values.ndim == 2:
        return values
    return _channels(values)[0].mean(axis=-1)


def height_to_normal(height: np.ndarray, strength: float, wrap: bool) -> np.ndarray:
    """Equation 1 of the paper: unit tangent-space normals (H, W, 3) from a height map.

    `height` is indexed [v, u] with v INCREASING with the row (GL order: row 0 is v = 0);
    differences across two texels, scaled by `strength`; `wrap` for tileable maps.
    """
    h = np.asarray(height, dtype=np.float64)
    if wrap:
        dx = np.roll(h, -1, axis=1) - np.roll(h, 1, axis=1)
        dy = np.roll(h, -1, axis=0) - np.roll(h, 1, axis=0)
    else:
        dx = 2.0 * np.gradient(h, axis=1) if h.shape[1] > 1 else np.zeros_like(h)
        dy = 2.0 * np.gradient(h, axis=0) if h.shape[0] > 1 else np.zeros_like(h)
    # tau = (1, 0, s dx), beta = (0, 1, s dy): tau x beta = (-s dx, -s dy, 1).
    n = np.stack([-strength * dx, -strength * dy, np.ones_like(h)], axis=-1)
    return n / np.linalg.norm(n, axis=-1, keepdims=True)


def decode_normal_map(rgb: np.ndarray) -> np.ndarray:
    """Biased RGB (n * 0.5 + 0.5) -> unit normals; a zero vector becomes (0, 0, 1)."""
    n = 2.0 * np.asarray(rgb, dtype=np.float64)[..., :3] - 1.0
    length = np.linalg.norm(n, axis=-1, keepdims=True)
    return np.where(length > 1e-6, n / np.maximum(length, 1e-6), np.array([0.0, 0.0, 1.0]))


def texture_values(spec, base_dir: Path | None = None) -> np.ndarray:
    """The raw values of a scene texture (procedural, file or in-memory): float [0, 1], top row first."""
    if spec.data is not None:
        data = np.asarray(spec.data)
        return data / 255.0 if data.dtype == np.uint8 else np.clip(data.astype(np.float64), 0.0, 1.0)
    if spec.procedural is not None:
        try:
            return np.asarray(procedural.generate(spec.procedural, spec.size, spec.params), dtype=np.float64)
        except ValueError as exc:
            raise TextureError(f"texture {spec.name!r}: {exc}") from None
    path = Path(spec.file)
    if not path.is_absolute() and base_dir is not None:
        path = Path(base_dir) / path
    try:
        values = load_image(path)
    except Exception as exc:  # Pillow, zlib and the PNG reader raise many types
        raise TextureError(f"texture {spec.name!r}: cannot read image file {path}: {exc}") from None
    if values.size == 0 or not np.all(np.isfinite(values)):
        raise TextureError(f"texture {spec.name!r}: image file {path} holds no usable pixels")
    return values


def _tileable(spec) -> bool:
    return spec.procedural is not None and procedural.is_tileable(spec.procedural)


def role_data(spec, role: str, values: np.ndarray, bump_scale: float = 1.0) -> np.ndarray:
    """What the GL texture of `role` holds, float32, in GL row order (row 0 = v 0).

    color: (H, W, 4) linear RGBA; normal: (H, W, 4) unit xyz + 0; height: (H, W).
    """
    gl_rows = values[::-1]
    if role == "color":
        rgb, alpha = _channels(gl_rows)
        if spec.srgb:
            rgb = srgb_decode(rgb)
        alpha = np.ones(rgb.shape[:2]) if alpha is None else alpha
        return np.concatenate([rgb, alpha[..., None]], axis=-1).astype(np.float32)
    if role == "normal":
        if gl_rows.ndim == 2:
            n = height_to_normal(gl_rows, float(bump_scale), _tileable(spec))
        else:
            n = decode_normal_map(_channels(gl_rows)[0])
        return np.concatenate([n, np.zeros(n.shape[:2] + (1,))], axis=-1).astype(np.float32)
    if role == "height":
        return np.clip(height_of(gl_rows), 0.0, 1.0).astype(np.float32)
    raise ValueError(f"unknown texture role {role!r}")


def is_height_source(values: np.ndarray) -> bool:
    return values.ndim == 2


# ------------------------------------------------------------------ GL side


class TextureCache:
    """GL textures of one scene, created on first use, one per (texture, role[, bump_scale])."""

    def __init__(self, ctx, scene, max_anisotropy: float = 16.0, assets=None):
        self.ctx, self.scene, self.assets = ctx, scene, assets
        self._height_source: dict[str, bool] = {}  # name -> single-channel data (kept: no pixels)
        self._textures: dict[tuple, moderngl.Texture] = {}
        extensions = ctx.extensions
        self.anisotropic = bool(
            {"GL_EXT_texture_filter_anisotropic", "GL_ARB_texture_filter_anisotropic"} & set(extensions)
        )
        wanted = float(scene.settings.anisotropy)
        self.anisotropy = min(wanted, max_anisotropy, float(ctx.max_anisotropy)) if self.anisotropic else 1.0
        self.bytes = 0

    def values(self, name: str) -> np.ndarray:
        """The texture's source values (read or generated again on each call: not kept)."""
        spec = self.scene.textures.get(name)
        if spec is None:
            raise TextureError(f"material map refers to unknown texture {name!r}")
        if self.assets is None or spec.data is not None:
            values = texture_values(spec, self.scene.base_dir)
        else:
            values = self.assets.texture_values(
                _source_key(spec, self.scene.base_dir), lambda: texture_values(spec, self.scene.base_dir)
            )
        self._height_source[name] = is_height_source(values)
        return values

    def key(self, name: str, role: str, bump_scale: float = 1.0) -> tuple:
        # Only a normal map made from a height map depends on the material (its bump_scale).
        if role == "normal":
            if name not in self._height_source:
                self.values(name)
            if self._height_source[name]:
                return (name, role, float(bump_scale))
        return (name, role)

    def get(self, name: str, role: str, bump_scale: float = 1.0) -> moderngl.Texture:
        spec = self.scene.textures.get(name)
        if spec is not None and spec.data is not None and name not in self._height_source:
            self._height_source[name] = np.ndim(spec.data) == 2  # as values() finds, without decoding
        values = self.values(name) if role == "normal" and name not in self._height_source else None
        key = self.key(name, role, bump_scale)
        texture = self._textures.get(key)
        if texture is None:
            # An in-memory colour or normal texture takes the fast path: no float64 pass.
            data = fast_role_data(spec, role, _srgb_table()) if spec is not None and spec.data is not None else None
            if data is None:
                values = self.values(name) if values is None else values
                data = role_data(self.scene.textures[name], role, values, bump_scale)
            # Our texels are freed before the mip chain is made (Mesa holds a copy by then): the
            # peak is one texture's levels and not our float16 image besides.
            texture, data, values = self._upload(data), None, None
            self._build_mips(texture)
            _apply_sampler(texture, self.scene.textures[name])
            self._textures[key] = texture
        return texture

    def _upload(self, data: np.ndarray) -> moderngl.Texture:
        h, w = data.shape[:2]
        components = 1 if data.ndim == 2 else data.shape[2]
        half = np.ascontiguousarray(data, dtype=np.float16)
        texture = self.ctx.texture((w, h), components, half, dtype="f2", alignment=1)  # no bytes copy
        texture.repeat_x = texture.repeat_y = True
        self.bytes += int(half.nbytes * 4 // 3)  # with the mip chain
        return texture

    def _build_mips(self, texture: moderngl.Texture) -> None:
        texture.build_mipmaps()
        texture.filter = (moderngl.LINEAR_MIPMAP_LINEAR, moderngl.LINEAR)
        if self.anisotropic:
            texture.anisotropy = self.anisotropy

    def bind(self, program, material, variant, names=None):
        """Bind the maps `variant` samples to their units and set the samplers (and parallax);
        `names`: the program's member names, when the caller has them as a set."""
        names = program if names is None else names
        defines = dict(variant.defines)
        for role, define in DEFINES.items():
            if define not in defines:
                continue
            if role == "normal":
                name = material.normal_map or material.height_map
            elif role == "height":
                name = material.height_map
            else:
                name = getattr(material, f"{role}_map")
            if not name:
                continue
            self.get(name, "color" if role in COLOR_ROLES else role, material.bump_scale).use(location=UNITS[role])
            sampler = SAMPLERS[role]
            if sampler in names:
                program[sampler].value = UNITS[role]
        if "HAS_PARALLAX" in defines and "u_parallax" in names:
            program["u_parallax"].value = (float(material.parallax_scale), float(material.parallax_bias))

    @property
    def count(self) -> int:
        return len(self._textures)

    def keys(self) -> list:
        """(texture, role[, bump_scale]) of every GL texture made so far."""
        return list(self._textures)

    def release(self):
        for texture in self._textures.values():
            texture.release()
        self._textures.clear()
        self.bytes = 0


def _srgb_table() -> np.ndarray:
    """The linear value of each 8-bit sRGB code, float16 (texture_decode.py), made once."""
    global _SRGB_TABLE
    if _SRGB_TABLE is None:
        _SRGB_TABLE = srgb_decode(CODES).astype(np.float16)
    return _SRGB_TABLE


_SRGB_TABLE: np.ndarray | None = None


def _apply_sampler(texture, spec) -> None:
    """A texture's own wrap and filter (glTF samplers), where they differ from the defaults."""
    wrap = getattr(spec, "wrap", ("repeat", "repeat"))
    if tuple(wrap) != ("repeat", "repeat"):
        texture.repeat_x, texture.repeat_y = (w == "repeat" for w in wrap)
    kind = getattr(spec, "filter", "trilinear")
    if kind != "trilinear":
        smooth = moderngl.NEAREST if kind == "nearest" else moderngl.LINEAR
        texture.filter = (smooth, smooth)


def _source_key(spec, base_dir) -> tuple:
    """What a texture's decoded values depend on: its file (and modification time) or its
    procedural parameters."""
    source = None
    if spec.file is not None:
        path = Path(spec.file)
        if not path.is_absolute() and base_dir is not None:
            path = Path(base_dir) / path
        source = (str(path.resolve()), path.stat().st_mtime if path.exists() else None)
    return (spec.procedural, source, spec.size, spec.srgb, repr(sorted(spec.params.items())))


def needs_textures(variant) -> bool:
    """Whether a draw of `variant` samples any material map."""
    names = {k for k, _ in variant.defines}
    return any(d in names for d in DEFINES.values())
