"""The tables of the scene format "glrender-scene/1" (internal to the scene loader).

One checker per section of a scene file, built from the combinators in
``scene_checks``, plus the small functions that finish a section (cross-field
rules, building a TextureSpec). Meshes are built by ``scene_loader`` (which
loads mesh files) and the node tree is walked by ``scene_nodes``; both use the
tables here, and ``scene_loader._build_schema`` turns them into JSON Schema.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .geometry import PRIMITIVES
from .limits import (
    MAX_ASSET_FILE_BYTES,
    MAX_IMAGE_FILE_TEXELS,
    MAX_IMAGE_SIDE,
    MAX_PLANE_SUBDIVISIONS,
    MAX_SEGMENTS,
    format_bytes,
)
from .procedural import PROCEDURAL_TEXTURES
from .safe_files import check_regular
from .scene import (
    ALPHA_MODES,
    LIGHT_TYPES,
    LIGHT_UNITS,
    LIGHTING_MODELS,
    MICROFACET_DISTRIBUTIONS,
    SHADING_MODES,
    SHADOW_FILTERS,
    SHADOW_METHODS,
    TEXTURING_MODES,
    TONEMAPS,
    VERTEX_DATA_MODES,
    Camera,
    Features,
    Settings,
    ShadowMapSettings,
    TextureSpec,
)
from .scene_checks import (
    _Bool,
    _Enum,
    _Far,
    _File,
    _fmt,
    _Int,
    _join,
    _Num,
    _Obj,
    _OneOf,
    _Raw,
    _Ref,
    _Str,
    _Vec,
    _WithSchema,
)
from .scene_procedural import FreeParameter, procedural_post

_ANY = _Num()
_POSITIVE = _Num(0, lo_open=True)
_NONNEG = _Num(0)
_UNIT = _Num(0, 1)
_COLOR = _Vec(3, _NONNEG)
_VEC3 = _Vec(3, _ANY)


def _verify_image(path: Path) -> str | None:
    """Why an image file is unusable, from its header and chunk structure (nothing is decoded)."""
    from PIL import Image

    problem = check_regular(path)
    if problem is not None:
        return problem
    if path.stat().st_size > MAX_ASSET_FILE_BYTES:
        return f"file too large (the limit is {format_bytes(MAX_ASSET_FILE_BYTES)})"
    try:
        with Image.open(path) as image:
            width, height = image.size
            if width * height > MAX_IMAGE_FILE_TEXELS:
                return f"a {width}x{height} image exceeds the limit of {MAX_IMAGE_FILE_TEXELS} texels"
            image.verify()
    except Exception as exc:  # noqa: BLE001 -- Pillow raises many types for bad files
        return f"cannot read image: {exc}"
    return None


def _pow2(lo, hi):
    return _Int(
        allowed=tuple(2**i for i in range(lo.bit_length() - 1, hi.bit_length())),
        describe=f"a power of two in [{lo}, {hi}]",
    )


_FEATURES = _Obj(
    {
        "texturing": _Enum(TEXTURING_MODES),
        "shadows": _Bool(),
        "culling": _Bool(),
        "vertex_data": _Enum(VERTEX_DATA_MODES),
    },
    cls=Features,
)

_SETTINGS = _Obj(
    {
        "width": _Int(1, MAX_IMAGE_SIDE),
        "height": _Int(1, MAX_IMAGE_SIDE),
        "samples": _Int(allowed=(1, 2, 4, 8, 16), describe="1, 2, 4, 8 or 16"),
        "background": _COLOR,
        "ambient": _COLOR,
        "features": _FEATURES,
        "tonemap": _Enum(TONEMAPS),
        "exposure": _POSITIVE,  # extensions
        "anisotropy": _Int(1, 16),
        "light_batch": _Int(1, 16),
        "light_units": _Enum(LIGHT_UNITS),
    },
    cls=Settings,
)


def _camera_post(ctx, loc, raw, v):
    def valid(*keys):  # each key absent (a default) or valid
        return all(k in v or k not in raw for k in keys)

    near, far = v.get("near", Camera.near), v.get("far", Camera.far)
    if valid("near", "far") and far <= near:
        ctx.error(_join(loc, "far"), f"must be > near ({_fmt(near)}), got {_fmt(far)}")
    if valid("position", "target", "up"):
        forward = np.subtract(v.get("target", Camera.target), v.get("position", Camera.position))
        if not np.any(forward):
            ctx.error(_join(loc, "target"), "must differ from camera.position")
        elif np.linalg.norm(np.cross(forward, v.get("up", Camera.up))) <= 1e-9 * np.linalg.norm(forward):
            ctx.error(_join(loc, "up"), "must not be zero or parallel to the view direction")
    return Camera(**v)


_CAMERA = _Obj(
    {
        "position": _VEC3,
        "target": _VEC3,
        "up": _VEC3,
        "fov_y": _Num(1e-3, 180, hi_open=True),  # a narrower view's projection has no inverse
        "near": _Num(1e-6),
        "far": _Far(),
    },
    post=_camera_post,
)

_TEXTURE_FILE = _Obj({"file": _File(verify=_verify_image), "srgb": _Bool()}, required=("file",))
_PROCEDURAL_FIELDS = {"procedural": _Enum(PROCEDURAL_TEXTURES), "size": _pow2(4, 4096), "srgb": _Bool()}
_TEXTURE_PROCEDURAL = _Obj(
    _PROCEDURAL_FIELDS,
    required=("procedural",),
    extra=FreeParameter(),
    post=procedural_post(_PROCEDURAL_FIELDS),
    schema_extra={"not": {"required": ["file"]}},
)
_TEXTURE = _OneOf({"file": _TEXTURE_FILE, "procedural": _TEXTURE_PROCEDURAL})


def _make_texture(ctx, name, loc, v):
    if "file" in v:
        return TextureSpec(name, file=v["file"], srgb=v.get("srgb", True))
    kind = v.pop("procedural")
    linear = kind.endswith(("-height", "-normal"))
    return TextureSpec(
        name, procedural=kind, srgb=v.pop("srgb", not linear), size=v.pop("size", TextureSpec.size), params=v
    )


_MAP = _Ref("texture", nullable=True)
_MATERIAL = _Obj(
    {
        "model": _Enum(LIGHTING_MODELS),
        "shading": _Enum(SHADING_MODES),
        "diffuse": _COLOR,
        "specular": _COLOR,
        "shininess": _NONNEG,
        "roughness": _UNIT,
        "metallic": _UNIT,
        "emissive": _COLOR,
        "diffuse_map": _MAP,
        "normal_map": _MAP,
        "height_map": _MAP,
        "bump_scale": _ANY,
        # extensions
        "specular_map": _MAP,
        "emission_map": _MAP,
        "distribution": _Enum(MICROFACET_DISTRIBUTIONS),
        "minnaert_k": _POSITIVE,
        "parallax_scale": _NONNEG,
        "parallax_bias": _ANY,
        "uv_scale": _Vec(2, _POSITIVE),
        # model materials (glTF's metallic-roughness)
        "metal_rough_map": _MAP,
        "occlusion_map": _MAP,
        "occlusion_strength": _UNIT,
        "alpha_mode": _Enum(ALPHA_MODES),
        "alpha_cutoff": _UNIT,
        "opacity": _UNIT,
        "double_sided": _Bool(),
    }
)

# Primitive parameters: checked by name, else by the type of geometry.PRIMITIVES' default.
_PARAM_CHECKS = {
    ("sphere", "subdivisions"): _Int(0, 7),
    "subdivisions": _Int(1, MAX_PLANE_SUBDIVISIONS),
    "segments": _Int(3, MAX_SEGMENTS),
    "sides": _Int(3, MAX_SEGMENTS),
}


def _param_check(kind, name, default):
    check = _PARAM_CHECKS.get((kind, name)) or _PARAM_CHECKS.get(name)
    if check is not None:
        return check
    if isinstance(default, (list, tuple)):
        return _Vec(len(default), _POSITIVE)
    return _Int(1) if isinstance(default, int) else _POSITIVE


_PRIMITIVE_SHAPES = {
    kind: _Obj(
        {
            "primitive": _WithSchema(_Enum(PRIMITIVES), {"const": kind}),
            **{p: _param_check(kind, p, d) for p, d in params.items()},
        },
        required=("primitive",),
    )
    for kind, params in PRIMITIVES.items()
}


class _Primitive:
    """A primitive mesh: the allowed keys depend on its kind."""

    def __call__(self, ctx, loc, v):
        kind = v["primitive"]
        if not (isinstance(kind, str) and kind in _PRIMITIVE_SHAPES):
            return _Enum(PRIMITIVES)(ctx, _join(loc, "primitive"), kind)
        return _PRIMITIVE_SHAPES[kind](ctx, loc, v)

    def schema(self):
        return {"oneOf": [s.schema() for s in _PRIMITIVE_SHAPES.values()]}


_MESH_FILE = _Obj({"file": _File(), "up": _Enum(("y", "z")), "crease_angle": _Num(0, 180)}, required=("file",))
_MESH = _OneOf({"file": _MESH_FILE, "primitive": _Primitive()})


_SHADOW_MAP = _Obj(
    {
        "size": _pow2(16, 8192),
        "filter": _Enum(SHADOW_FILTERS),
        "bias": _NONNEG,
        "slope_bias": _NONNEG,
        "normal_bias": _NONNEG,
        "cascades": _Int(1, 4),
        "split_lambda": _UNIT,
        "blend": _UNIT,
        "light_size": _POSITIVE,
        "debug_cascades": _Bool(),
    },
    cls=ShadowMapSettings,
)

# Keys that mean nothing for a light type are errors ("directional lights have no radius").
_NOT_FOR_TYPE = {
    "point": ("direction", "inner_angle", "outer_angle"),
    "spot": (),
    "directional": ("radius", "attenuation", "inner_angle", "outer_angle"),
}

_LIGHT = _Obj(
    {
        "type": _Enum(LIGHT_TYPES),
        "color": _COLOR,
        "intensity": _NONNEG,
        "radius": _POSITIVE,
        "attenuation": _WithSchema(_Vec(3, _NONNEG), {**_Vec(3, _NONNEG).schema(), "not": {"const": [0, 0, 0]}}),
        "direction": _WithSchema(_VEC3, {**_VEC3.schema(), "not": {"const": [0, 0, 0]}}),
        "inner_angle": _Num(0, 90, hi_open=True),
        "outer_angle": _Num(0, 90, lo_open=True),
        "shadows": _Enum(SHADOW_METHODS),
        "shadow_map": _SHADOW_MAP,
    },
    required=("type",),
    schema_extra={
        "allOf": [
            {
                "if": {"properties": {"type": {"const": t}}, "required": ["type"]},
                "then": {
                    "properties": {
                        **dict.fromkeys(keys, False),
                        **({} if t == "directional" else {"shadow_map": {"properties": {"cascades": {"maximum": 1}}}}),
                    }
                },
            }
            for t, keys in _NOT_FOR_TYPE.items()
        ]
    },
)

_NODE_REF = {"$ref": "#/$defs/node"}
_TRS = ("translation", "rotation", "scale")
_MATRIX_SCHEMA = {
    "type": "array",
    "minItems": 16,
    "maxItems": 16,
    "prefixItems": [{"const": 1 if i == 15 else 0} if i % 4 == 3 else {"type": "number"} for i in range(16)],
}
_NODE = _Obj(
    {
        "name": _Str(),
        "mesh": _Ref("mesh"),
        "material": _Ref("material"),
        "translation": _VEC3,
        "rotation": _VEC3,
        "scale": _Vec(3, _Num(nonzero=True)),
        "matrix": _WithSchema(_Vec(16, _ANY), _MATRIX_SCHEMA),
        "children": _Raw(list, {"type": "array", "items": _NODE_REF}),
        "light": _Raw(dict, {"$ref": "#/$defs/light"}),
        "cast_shadows": _Bool(),
        "receive_shadows": _Bool(),
    },
    schema_extra={"not": {"anyOf": [{"required": ["matrix", k]} for k in _TRS]}},
)
