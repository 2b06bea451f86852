"""Scene files (JSON, format "glrender-scene/1") -> a validated :class:`Scene`.

The format is described by tables of small checkers (``_Num``, ``_Vec``,
``_Obj``, ...). Each checker validates one JSON value at a located path,
records every problem in a ``_Ctx`` and returns the converted value (or
``_BAD``); each can also describe itself as JSON Schema, which is how
``schema/scene-v1.schema.json`` is produced (``_build_schema``) and kept in
sync (a test compares them). What a schema cannot say (references, files,
cross-field rules, the node tree) is checked here in code.

No GL, and no jsonschema at run time.
"""
from __future__ import annotations

import copy
import json
import math
import os
import re
from pathlib import Path
from typing import Iterable, Optional

import numpy as np
import pyrr

from .errors import SceneError
from .geometry import PRIMITIVES, MeshLoadError, build_primitive, load_mesh_file
from .scene import (
    LIGHT_TYPES, LIGHTING_MODELS, MICROFACET_DISTRIBUTIONS, PROCEDURAL_TEXTURES,
    SHADING_MODES, SHADOW_FILTERS, SHADOW_METHODS, TEXTURING_MODES, TONEMAPS,
    VERTEX_DATA_MODES, Camera, Features, Instance, Light, Material, Scene,
    Settings, ShadowMapSettings, TextureSpec, world_bounding_sphere,
)

FORMAT = "glrender-scene/1"
MAX_DEPTH = 64

__all__ = ["FORMAT", "load_scene", "validate_file", "schema_path", "euler_xyz_matrix",
           "local_matrix"]


# --------------------------------------------------------------------------- public API

def load_scene(path, *, allow_outside_paths: bool = False, overrides: Iterable[str] = (),
               data: Optional[dict] = None) -> Scene:
    """Read, validate and resolve a scene; raise SceneError listing every problem.

    `data`, when given, is the already-parsed JSON (`path` then only names the
    scene in messages and anchors relative files). `overrides` are
    ``"dotted.path=value"`` strings applied before validation.
    """
    source = str(path) if path is not None else "<scene>"
    scene_path = Path(os.path.abspath(path)) if path is not None else None
    base_dir = scene_path.parent if scene_path else Path.cwd()
    ctx = _Ctx(source, base_dir, allow_outside_paths)
    if data is None:
        data = _read_json(ctx, scene_path)
        if data is _BAD:
            raise SceneError(ctx.problems, source)
    elif overrides:
        data = copy.deepcopy(data)
    for text in overrides:
        _apply_override(ctx, data, text)
    if isinstance(data, dict):
        for kind, section in (("texture", "textures"), ("material", "materials"), ("mesh", "meshes")):
            if isinstance(data.get(section), dict):
                ctx.known[kind] = sorted(data[section])
    top = _TOP(ctx, "", data)
    if ctx.problems:
        raise SceneError(ctx.problems, source)
    instances, lights = top.get("nodes", ([], []))
    return Scene(path=scene_path, settings=top.get("settings", Settings()),
                 camera=top["camera"], textures=top.get("textures", {}),
                 materials=top.get("materials", {}), meshes=ctx.meshes,
                 instances=instances, lights=lights)


def validate_file(path, allow_outside_paths: bool = False) -> list:
    """The located problems of a scene file; empty when it is valid."""
    try:
        load_scene(path, allow_outside_paths=allow_outside_paths)
    except SceneError as exc:
        return exc.problems
    return []


def schema_path() -> Path:
    """The JSON Schema (draft 2020-12) of the format, shipped as package data."""
    return Path(__file__).resolve().parent / "schema" / "scene-v1.schema.json"


def euler_xyz_matrix(degrees) -> np.ndarray:
    """3x3 rotation for XYZ Euler angles in degrees: R = Rz @ Ry @ Rx (X applied first).

    pyrr's `create_from_*_rotation` matrices, read as acting on column vectors,
    rotate counter-clockwise by the angle (right-handed), which is our convention.
    """
    x, y, z = (math.radians(float(a)) for a in degrees)
    return (pyrr.matrix33.create_from_z_rotation(z) @ pyrr.matrix33.create_from_y_rotation(y)
            @ pyrr.matrix33.create_from_x_rotation(x))


def local_matrix(translation=(0, 0, 0), rotation=(0, 0, 0), scale=(1, 1, 1), matrix=None) -> np.ndarray:
    """A node's local 4x4: T @ R @ S, or its 16-number column-major `matrix`."""
    if matrix is not None:
        return np.array(matrix, dtype=np.float64).reshape(4, 4).T
    t = np.identity(4)
    t[:3, 3] = translation
    r = np.identity(4)
    r[:3, :3] = euler_xyz_matrix(rotation)
    return t @ r @ np.diag([*map(float, scale), 1.0])


# --------------------------------------------------------------------------- context, formatting

_BAD = object()          # "this value was invalid (already reported)"
_PLAIN_KEY = re.compile(r"[\w\-]+")


class _Ctx:
    def __init__(self, source, base_dir: Path, allow_outside: bool):
        self.source, self.base_dir, self.allow_outside = source, base_dir, allow_outside
        self.problems: list = []
        self.known = {"texture": [], "material": [], "mesh": []}
        self.meshes: dict = {}

    def error(self, loc, message):
        """Record a problem; `loc` None: about the file itself, "": the top level."""
        where = "" if loc is None else f"{loc or 'top level'}: "
        self.problems.append(f"{self.source}: {where}{message}")
        return _BAD


def _join(loc: str, key) -> str:
    if isinstance(key, int):
        return f"{loc}[{key}]"
    if not _PLAIN_KEY.fullmatch(key):
        return f"{loc}[{json.dumps(key)}]"
    return f"{loc}.{key}" if loc else key


def _got(value) -> str:
    for kind, name in ((type(None), "null"), (bool, "boolean"), ((int, float), "number"),
                       (str, "string"), (list, "array"), (dict, "object")):
        if isinstance(value, kind):
            return name
    return type(value).__name__


def _fmt(value) -> str:
    if isinstance(value, float):
        if math.isnan(value):
            return "NaN"
        if math.isinf(value):
            return "Infinity" if value > 0 else "-Infinity"
        if value.is_integer() and abs(value) < 1e15:
            return str(int(value))
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value)
    return str(value)


def _is_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _names(values) -> str:
    return ", ".join(sorted(values)) or "none"


# --------------------------------------------------------------------------- checkers

class _Num:
    """A finite number, optionally bounded; ints are accepted, booleans are not."""
    expected, noun = "a number", "numbers"

    def __init__(self, lo=None, hi=None, lo_open=False, hi_open=False, nonzero=False):
        self.lo, self.hi, self.lo_open, self.hi_open, self.nonzero = lo, hi, lo_open, hi_open, nonzero

    def bounds(self) -> str:
        if self.lo is not None and self.hi is not None:
            return f"in {'(' if self.lo_open else '['}{_fmt(self.lo)}, {_fmt(self.hi)}{')' if self.hi_open else ']'}"
        if self.lo is not None:
            return f"{'>' if self.lo_open else '>='} {_fmt(self.lo)}"
        return f"{'<' if self.hi_open else '<='} {_fmt(self.hi)}"

    def in_range(self, v) -> bool:
        lo_ok = self.lo is None or (v > self.lo if self.lo_open else v >= self.lo)
        hi_ok = self.hi is None or (v < self.hi if self.hi_open else v <= self.hi)
        return lo_ok and hi_ok

    def __call__(self, ctx, loc, v):
        if not _is_number(v):
            return ctx.error(loc, f"expected {self.expected}, got {_got(v)}")
        if not math.isfinite(v):
            return ctx.error(loc, f"must be finite, got {_fmt(v)}")
        if not self.in_range(v):
            return ctx.error(loc, f"must be {self.bounds()}, got {_fmt(v)}")
        if self.nonzero and v == 0:
            return ctx.error(loc, f"must be non-zero, got {_fmt(v)}")
        return self.convert(v)

    def convert(self, v):
        return float(v)

    def schema(self) -> dict:
        s = {"type": "number" if self.expected == "a number" else "integer"}
        if self.lo is not None:
            s["exclusiveMinimum" if self.lo_open else "minimum"] = self.lo
        if self.hi is not None:
            s["exclusiveMaximum" if self.hi_open else "maximum"] = self.hi
        if self.nonzero:
            s["not"] = {"const": 0}
        return s


class _Int(_Num):
    """An integer (an integral float such as 2.0 is accepted), a range or a set of values."""
    expected, noun = "an integer", "integers"

    def __init__(self, lo=None, hi=None, allowed=None, describe=None):
        super().__init__(lo, hi)
        self.allowed, self.describe = allowed, describe

    def bounds(self) -> str:
        return self.describe if self.allowed else "an integer " + super().bounds()

    def in_range(self, v) -> bool:
        return v in self.allowed if self.allowed else super().in_range(v)

    def __call__(self, ctx, loc, v):
        if _is_number(v) and math.isfinite(v) and not float(v).is_integer():
            return ctx.error(loc, f"expected an integer, got {_fmt(v)}")
        return super().__call__(ctx, loc, v)

    def convert(self, v):
        return int(v)

    def schema(self) -> dict:
        return {"type": "integer", "enum": list(self.allowed)} if self.allowed else super().schema()


class _Bool:
    def __call__(self, ctx, loc, v):
        return v if isinstance(v, bool) else ctx.error(loc, f"expected a boolean, got {_got(v)}")

    def schema(self):
        return {"type": "boolean"}


class _Str:
    def __call__(self, ctx, loc, v):
        if not isinstance(v, str):
            return ctx.error(loc, f"expected a string, got {_got(v)}")
        return v if v else ctx.error(loc, "must not be empty")

    def schema(self):
        return {"type": "string", "minLength": 1}


class _Enum:
    def __init__(self, values):
        self.values = tuple(values)

    def __call__(self, ctx, loc, v):
        if not isinstance(v, str):
            return ctx.error(loc, f"expected a string, got {_got(v)}")
        if v not in self.values:
            return ctx.error(loc, f"unknown value {json.dumps(v)} (allowed: {_names(self.values)})")
        return v

    def schema(self):
        return {"enum": list(self.values)}


class _Const:
    def __init__(self, value):
        self.value = value
        self.required_hint = f" (must be {json.dumps(value)})"

    def __call__(self, ctx, loc, v):
        if v != self.value or not isinstance(v, str):
            return ctx.error(loc, f"must be {json.dumps(self.value)}, got {json.dumps(v, default=str)}")
        return v

    def schema(self):
        return {"const": self.value}


class _Vec:
    """An array of exactly n items, each checked (and located) separately."""

    def __init__(self, n, item):
        self.n, self.item = n, item
        self.expected = f"an array of {n} {item.noun}"

    def __call__(self, ctx, loc, v):
        if not isinstance(v, list):
            return ctx.error(loc, f"expected {self.expected}, got {_got(v)}")
        if len(v) != self.n:
            return ctx.error(loc, f"expected {self.expected}, got an array of {len(v)}")
        items = [self.item(ctx, _join(loc, i), x) for i, x in enumerate(v)]
        return _BAD if any(x is _BAD for x in items) else tuple(items)

    def schema(self):
        return {"type": "array", "items": self.item.schema(), "minItems": self.n, "maxItems": self.n}


class _Ref:
    """The name of a texture, material or mesh declared in the scene."""

    def __init__(self, kind, nullable=False):
        self.kind, self.nullable = kind, nullable

    def __call__(self, ctx, loc, v):
        if v is None and self.nullable:
            return None
        if not isinstance(v, str):
            return ctx.error(loc, f"expected a string{' or null' if self.nullable else ''}, got {_got(v)}")
        known = ctx.known[self.kind]
        if v not in known:
            return ctx.error(loc, f"unknown {self.kind} {json.dumps(v)} (known: {_names(known)})")
        return v

    def schema(self):
        return {"type": ["string", "null"] if self.nullable else "string"}


class _File:
    """A path relative to the scene's folder -> an absolute resolved Path that exists."""

    def __init__(self, verify=None):
        self.verify = verify

    def __call__(self, ctx, loc, v):
        if _Str()(ctx, loc, v) is _BAD:
            return _BAD
        target = (ctx.base_dir / v).resolve()
        if not ctx.allow_outside and not target.is_relative_to(ctx.base_dir.resolve()):
            return ctx.error(loc, f"path {json.dumps(v)} is outside the scene's folder "
                                  "(pass --allow-outside-paths to allow)")
        if not target.is_file():
            return ctx.error(loc, f"file not found: {v}" if not target.exists() else f"not a file: {v}")
        if self.verify is not None:
            problem = self.verify(target)
            if problem:
                return ctx.error(loc, problem)
        return target

    def schema(self):
        return {"type": "string", "minLength": 1}


def _verify_image(path: Path) -> Optional[str]:
    from PIL import Image
    try:
        with Image.open(path) as image:
            image.verify()
    except Exception as exc:  # Pillow raises many types for bad files
        return f"cannot read image: {exc}"
    return None


class _Param:
    """A free parameter of a procedural texture: a scalar or an array of scalars."""

    def __call__(self, ctx, loc, v):
        if isinstance(v, list):
            items = [self.scalar(ctx, _join(loc, i), x, "a number, string or boolean") for i, x in enumerate(v)]
            return _BAD if any(x is _BAD for x in items) else items
        return self.scalar(ctx, loc, v, "a number, string, boolean or array")

    @staticmethod
    def scalar(ctx, loc, v, expected):
        if isinstance(v, (str, bool)):
            return v
        if _is_number(v):
            return v if math.isfinite(v) else ctx.error(loc, f"must be finite, got {_fmt(v)}")
        return ctx.error(loc, f"expected {expected}, got {_got(v)}")

    def schema(self):
        scalar = ["number", "string", "boolean"]
        return {"type": scalar + ["array"], "items": {"type": scalar}}


class _Obj:
    """An object with a fixed set of keys (or `extra` for free ones).

    Returns the dict of valid values (or `cls(**values)`); `post(ctx, loc, raw,
    values)` may add cross-field checks and return the final value.
    """

    def __init__(self, fields, *, required=(), cls=None, extra=None, post=None, schema_extra=None):
        self.fields, self.required, self.cls, self.extra = fields, tuple(required), cls, extra
        self.post, self.schema_extra = post, schema_extra or {}

    def __call__(self, ctx, loc, v):
        if not isinstance(v, dict):
            return ctx.error(loc, f"expected an object, got {_got(v)}")
        for key in getattr(v, "duplicates", ()):
            ctx.error(_join(loc, key), f"duplicate key {json.dumps(key)}")
        values = {}
        for key in v:
            if key not in self.fields:
                if self.extra is None:
                    ctx.error(_join(loc, key), f"unknown key {json.dumps(key)} (allowed: {_names(self.fields)})")
                elif (r := self.extra(ctx, _join(loc, key), v[key])) is not _BAD:
                    values[key] = r
        for key, check in self.fields.items():
            if key in v:
                if (r := check(ctx, _join(loc, key), v[key])) is not _BAD:
                    values[key] = r
            elif key in self.required:
                ctx.error(_join(loc, key), "required" + getattr(check, "required_hint", ""))
        if self.post is not None:
            return self.post(ctx, loc, v, values)
        return self.cls(**values) if self.cls else values

    def schema(self):
        s = {"type": "object", "properties": {k: c.schema() for k, c in self.fields.items()}}
        if self.required:
            s["required"] = list(self.required)
        s["additionalProperties"] = self.extra.schema() if self.extra else False
        return {**s, **self.schema_extra}


class _Map:
    """An object of user-named entries; `make(ctx, name, loc, value)` builds each valid one."""

    def __init__(self, item, make):
        self.item, self.make = item, make

    def __call__(self, ctx, loc, v):
        if not isinstance(v, dict):
            return ctx.error(loc, f"expected an object, got {_got(v)}")
        for key in getattr(v, "duplicates", ()):
            ctx.error(_join(loc, key), f"duplicate key {json.dumps(key)}")
        out = {}
        for name, raw in v.items():
            before = len(ctx.problems)
            value = self.item(ctx, _join(loc, name), raw)
            if len(ctx.problems) == before and (built := self.make(ctx, name, _join(loc, name), value)) is not _BAD:
                out[name] = built
        return out

    def schema(self):
        return {"type": "object", "additionalProperties": self.item.schema()}


class _OneOf:
    """An object that is one of several shapes, chosen by which key it has."""

    def __init__(self, shapes: dict):
        self.shapes = shapes   # key -> the checker of objects having that key

    def __call__(self, ctx, loc, v):
        if not isinstance(v, dict):
            return ctx.error(loc, f"expected an object, got {_got(v)}")
        has = [k for k in self.shapes if k in v]
        if len(has) != 1:
            keys = " or ".join(json.dumps(k) for k in self.shapes)
            return ctx.error(loc, f"needs exactly one of {keys}" + (", got both" if has else ""))
        return self.shapes[has[0]](ctx, loc, v)

    def schema(self):
        return {"type": "object", "oneOf": [self.shapes[k].schema() for k in self.shapes]}


class _Raw:
    """A value the enclosing code handles itself; only its JSON type is checked here."""

    def __init__(self, kind, schema):
        self.kind, self._schema = kind, schema

    def __call__(self, ctx, loc, v):
        if not isinstance(v, self.kind):
            return ctx.error(loc, f"expected {'an array' if self.kind is list else 'an object'}, got {_got(v)}")
        return v

    def schema(self):
        return self._schema


class _WithSchema:
    """A checker whose schema is given explicitly (what the checker says more precisely)."""

    def __init__(self, check, schema):
        self.check, self._schema = check, schema

    def __call__(self, ctx, loc, v):
        return self.check(ctx, loc, v)

    def schema(self):
        return self._schema


class _Far:
    def __call__(self, ctx, loc, v):
        if v == "infinite" and isinstance(v, str):
            return math.inf
        if not _is_number(v):
            return ctx.error(loc, f'expected a number or "infinite", got {json.dumps(v) if isinstance(v, str) else _got(v)}')
        return _Num(0, lo_open=True)(ctx, loc, v)

    def schema(self):
        return {"anyOf": [{"type": "number", "exclusiveMinimum": 0}, {"const": "infinite"}]}


# --------------------------------------------------------------------------- the format's tables

_ANY = _Num()
_POSITIVE = _Num(0, lo_open=True)
_NONNEG = _Num(0)
_UNIT = _Num(0, 1)
_COLOR = _Vec(3, _NONNEG)
_VEC3 = _Vec(3, _ANY)


def _pow2(lo, hi):
    return _Int(allowed=tuple(2 ** i for i in range(lo.bit_length() - 1, hi.bit_length())),
                describe=f"a power of two in [{lo}, {hi}]")


_FEATURES = _Obj({"texturing": _Enum(TEXTURING_MODES), "shadows": _Bool(), "culling": _Bool(),
                  "vertex_data": _Enum(VERTEX_DATA_MODES)}, cls=Features)

_SETTINGS = _Obj({
    "width": _Int(1), "height": _Int(1),
    "samples": _Int(allowed=(1, 2, 4, 8, 16), describe="1, 2, 4, 8 or 16"),
    "background": _COLOR, "ambient": _COLOR, "features": _FEATURES,
    "tonemap": _Enum(TONEMAPS), "exposure": _POSITIVE,                      # extensions
    "anisotropy": _Int(1, 16),
    "light_batch": _Int(1, 16),
}, cls=Settings)


def _camera_post(ctx, loc, raw, v):
    def valid(*keys):       # each key absent (a default) or valid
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


_CAMERA = _Obj({"position": _VEC3, "target": _VEC3, "up": _VEC3,
                "fov_y": _Num(0, 180, lo_open=True, hi_open=True), "near": _POSITIVE, "far": _Far()},
               post=_camera_post)

_TEXTURE_FILE = _Obj({"file": _File(verify=_verify_image), "srgb": _Bool()}, required=("file",))
_TEXTURE_PROCEDURAL = _Obj({"procedural": _Enum(PROCEDURAL_TEXTURES), "size": _pow2(4, 4096),
                            "srgb": _Bool()}, required=("procedural",), extra=_Param(),
                           schema_extra={"not": {"required": ["file"]}})
_TEXTURE = _OneOf({"file": _TEXTURE_FILE, "procedural": _TEXTURE_PROCEDURAL})


def _make_texture(ctx, name, loc, v):
    if "file" in v:
        return TextureSpec(name, file=v["file"], srgb=v.get("srgb", True))
    kind = v.pop("procedural")
    linear = kind.endswith("-height") or kind.endswith("-normal")
    return TextureSpec(name, procedural=kind, srgb=v.pop("srgb", not linear),
                       size=v.pop("size", TextureSpec.size), params=v)


_MAP = _Ref("texture", nullable=True)
_MATERIAL = _Obj({
    "model": _Enum(LIGHTING_MODELS), "shading": _Enum(SHADING_MODES),
    "diffuse": _COLOR, "specular": _COLOR, "shininess": _NONNEG,
    "roughness": _UNIT, "metallic": _UNIT, "emissive": _COLOR,
    "diffuse_map": _MAP, "normal_map": _MAP, "height_map": _MAP, "bump_scale": _ANY,
    # extensions
    "specular_map": _MAP, "emission_map": _MAP, "distribution": _Enum(MICROFACET_DISTRIBUTIONS),
    "minnaert_k": _POSITIVE, "parallax_scale": _NONNEG, "parallax_bias": _ANY,
    "uv_scale": _Vec(2, _POSITIVE),
})

# Primitive parameters: checked by name, else by the type of geometry.PRIMITIVES' default.
_PARAM_CHECKS = {("sphere", "subdivisions"): _Int(0, 7), "subdivisions": _Int(1),
                 "segments": _Int(3), "sides": _Int(3)}


def _param_check(kind, name, default):
    check = _PARAM_CHECKS.get((kind, name)) or _PARAM_CHECKS.get(name)
    if check is not None:
        return check
    if isinstance(default, (list, tuple)):
        return _Vec(len(default), _POSITIVE)
    return _Int(1) if isinstance(default, int) else _POSITIVE


_PRIMITIVE_SHAPES = {
    kind: _Obj({"primitive": _WithSchema(_Enum(PRIMITIVES), {"const": kind}),
                **{p: _param_check(kind, p, d) for p, d in params.items()}}, required=("primitive",))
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


_MESH = _OneOf({"file": _Obj({"file": _File()}, required=("file",)), "primitive": _Primitive()})


def _make_mesh(ctx, name, loc, v):
    try:
        if "file" in v:
            mesh = load_mesh_file(name, v["file"])
        else:
            params = dict(v)
            mesh = build_primitive(name, params.pop("primitive"), params)
    except MeshLoadError as exc:
        text = str(exc)
        return ctx.error(_join(loc, "file"), text if text.startswith("cannot read mesh file")
                         else f"cannot read mesh file: {text}")
    except Exception as exc:  # a primitive that geometry cannot build
        return ctx.error(loc, f"cannot build primitive: {exc}")
    ctx.meshes[name] = mesh
    return mesh


_SHADOW_MAP = _Obj({
    "size": _pow2(16, 8192), "filter": _Enum(SHADOW_FILTERS), "bias": _NONNEG,
    "slope_bias": _NONNEG, "normal_bias": _NONNEG, "cascades": _Int(1, 4),
    "split_lambda": _UNIT, "blend": _UNIT, "light_size": _POSITIVE, "debug_cascades": _Bool(),
}, cls=ShadowMapSettings)

# Keys that mean nothing for a light type are errors ("directional lights have no radius").
_NOT_FOR_TYPE = {"point": ("direction", "inner_angle", "outer_angle"), "spot": (),
                 "directional": ("radius", "attenuation", "inner_angle", "outer_angle")}

_LIGHT = _Obj({
    "type": _Enum(LIGHT_TYPES), "color": _COLOR, "intensity": _NONNEG, "radius": _POSITIVE,
    "attenuation": _WithSchema(_Vec(3, _NONNEG), {**_Vec(3, _NONNEG).schema(), "not": {"const": [0, 0, 0]}}),
    "direction": _WithSchema(_VEC3, {**_VEC3.schema(), "not": {"const": [0, 0, 0]}}),
    "inner_angle": _Num(0, 90, hi_open=True), "outer_angle": _Num(0, 90, lo_open=True),
    "shadows": _Enum(SHADOW_METHODS), "shadow_map": _SHADOW_MAP,
}, required=("type",), schema_extra={"allOf": [
    {"if": {"properties": {"type": {"const": t}}, "required": ["type"]},
     "then": {"properties": {**{k: False for k in keys},
                             **({} if t == "directional" else
                                {"shadow_map": {"properties": {"cascades": {"maximum": 1}}}})}}}
    for t, keys in _NOT_FOR_TYPE.items()]})

_NODE_REF = {"$ref": "#/$defs/node"}
_TRS = ("translation", "rotation", "scale")
_MATRIX_SCHEMA = {"type": "array", "minItems": 16, "maxItems": 16,
                  "prefixItems": [{"const": 1 if i == 15 else 0} if i % 4 == 3 else {"type": "number"}
                                  for i in range(16)]}
_NODE = _Obj({
    "name": _Str(), "mesh": _Ref("mesh"), "material": _Ref("material"),
    "translation": _VEC3, "rotation": _VEC3, "scale": _Vec(3, _Num(nonzero=True)),
    "matrix": _WithSchema(_Vec(16, _ANY), _MATRIX_SCHEMA),
    "children": _Raw(list, {"type": "array", "items": _NODE_REF}),
    "light": _Raw(dict, {"$ref": "#/$defs/light"}),
    "cast_shadows": _Bool(), "receive_shadows": _Bool(),
}, schema_extra={"dependentRequired": {"mesh": ["material"]},
                 "not": {"anyOf": [{"required": ["matrix", k]} for k in _TRS]}})


class _Nodes:
    """The node tree -> (instances, lights), with world matrices composed."""

    def __call__(self, ctx, loc, v):
        if not isinstance(v, list):
            return ctx.error(loc, f"expected an array, got {_got(v)}")
        walk = _Walk(ctx)
        for i, node in enumerate(v):
            walk.visit(node, _join(loc, i), np.identity(4), 1, set())
        return walk.instances, walk.lights

    def schema(self):
        return {"type": "array", "items": _NODE_REF}


class _Walk:
    def __init__(self, ctx):
        self.ctx, self.names, self.instances, self.lights = ctx, {}, [], []

    def visit(self, raw, loc, parent, depth, ancestors):
        ctx = self.ctx
        if id(raw) in ancestors:
            return ctx.error(loc, "cycle: node refers to an ancestor")
        if depth > MAX_DEPTH:
            return ctx.error(loc, f"nesting deeper than {MAX_DEPTH} levels (possible cycle)")
        node = _NODE(ctx, loc, raw)
        if node is _BAD:
            return
        name = node.get("name")
        if name is not None:
            if name in self.names:
                ctx.error(_join(loc, "name"), f"duplicate node name {json.dumps(name)} (first at {self.names[name]})")
            else:
                self.names[name] = loc
        if "matrix" in raw:
            both = [json.dumps(k) for k in _TRS if k in raw]
            if both:
                ctx.error(_join(loc, "matrix"), f"cannot be combined with {', '.join(both)}")
            if "matrix" in node and not np.allclose(np.array(node["matrix"])[3::4], [0, 0, 0, 1]):
                ctx.error(_join(loc, "matrix"), "must be an affine transform (last row 0, 0, 0, 1)")
        world = parent @ local_matrix(**{k: node[k] for k in (*_TRS, "matrix") if k in node})
        label = name or loc
        if "mesh" in raw:
            if "material" not in raw:
                ctx.error(_join(loc, "material"), 'required when "mesh" is given')
            if _singular(world[:3, :3]):
                ctx.error(loc, 'world matrix is singular (a zero scale or a singular "matrix")')
            elif node.get("mesh") in ctx.meshes and "material" in node:
                center, radius = world_bounding_sphere(ctx.meshes[node["mesh"]], world)
                self.instances.append(Instance(
                    name=label, mesh=node["mesh"], material=node["material"], world=world,
                    cast_shadows=node.get("cast_shadows", True),
                    receive_shadows=node.get("receive_shadows", True),
                    path=loc, sphere_center=center, sphere_radius=radius))
        if "light" in node:
            light = _light(ctx, _join(loc, "light"), node["light"], world, label)
            if light is not _BAD:
                self.lights.append(light)
        ancestors.add(id(raw))
        for i, child in enumerate(node.get("children", ())):
            self.visit(child, f"{_join(loc, 'children')}[{i}]", world, depth + 1, ancestors)
        ancestors.discard(id(raw))


def _singular(m3) -> bool:
    if not np.all(np.isfinite(m3)):
        return True
    s = np.linalg.svd(m3, compute_uv=False)
    return s[0] == 0.0 or s[-1] <= 1e-12 * s[0]


def _light(ctx, loc, raw, world, name):
    f = _LIGHT(ctx, loc, raw)
    if f is _BAD or "type" not in f:
        return _BAD
    kind, before = f["type"], len(ctx.problems)
    for key in _NOT_FOR_TYPE[kind]:
        if key in raw:
            ctx.error(_join(loc, key), f"{kind} lights have no {key}")
    if "attenuation" in f and not any(f["attenuation"]):
        ctx.error(_join(loc, "attenuation"), "must not be all zero")
    if kind == "spot" and all(k in f or k not in raw for k in ("inner_angle", "outer_angle")):
        inner, outer = f.get("inner_angle", Light.inner_angle), f.get("outer_angle", Light.outer_angle)
        if inner > outer:
            if "inner_angle" in raw:
                ctx.error(_join(loc, "inner_angle"), f"must be <= outer_angle ({_fmt(outer)}), got {_fmt(inner)}")
            else:
                ctx.error(_join(loc, "outer_angle"),
                          f"must be >= inner_angle ({_fmt(inner)} by default), got {_fmt(outer)}")
    shadow_map = f.get("shadow_map", ShadowMapSettings())
    if kind != "directional" and shadow_map.cascades > 1:
        ctx.error(_join(_join(loc, "shadow_map"), "cascades"),
                  f"cascades are for directional lights only, got {shadow_map.cascades}")
    direction = None
    if kind != "point":
        if "direction" in raw:
            direction = np.array(f["direction"]) if "direction" in f else None
            if direction is not None and not np.any(direction):
                ctx.error(_join(loc, "direction"), "must not be zero-length")
        else:
            direction = world[:3, :3] @ np.array([0.0, 0.0, -1.0])
            if np.linalg.norm(direction) <= 1e-12:
                ctx.error(loc, "no direction: the node's -Z axis is zero (singular transform); "
                               'give "direction"')
    if len(ctx.problems) > before or (direction is None and kind != "point"):
        return _BAD
    keep = ("color", "intensity", "radius", "attenuation", "inner_angle", "outer_angle", "shadows")
    return Light(name=name, type=kind, **{k: f[k] for k in keep if k in f}, shadow_map=shadow_map,
                 position=None if kind == "directional" else (world @ [0.0, 0.0, 0.0, 1.0])[:3],
                 direction=None if direction is None else direction / np.linalg.norm(direction),
                 path=loc)


_TOP = _Obj({
    "$schema": _Str(),            # ignored: lets editors find the schema
    "format": _Const(FORMAT),
    "settings": _SETTINGS,
    "camera": _CAMERA,
    "textures": _Map(_TEXTURE, _make_texture),
    "materials": _Map(_MATERIAL, lambda ctx, name, loc, v: Material(name, **v)),
    "meshes": _Map(_MESH, _make_mesh),
    "nodes": _Nodes(),
}, required=("format", "camera"))


def _build_schema() -> dict:
    """The JSON Schema of the format, from the tables above (written to schema_path())."""
    top = _TOP.schema()
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": f"glrender scene ({FORMAT})",
        "description": "Structure of a glrender scene file; see docs/scene-format.md. The loader "
                       "also checks what a schema cannot: references, files, far > near, "
                       "inner_angle <= outer_angle, unique node names, finite numbers.",
        **top,
        "$defs": {"node": _NODE.schema(), "light": _LIGHT.schema()},
    }


# --------------------------------------------------------------------------- reading, overrides

class _JSONObject(dict):
    """A parsed JSON object that remembers keys it saw twice."""
    duplicates = ()


def _object_pairs(pairs):
    obj = _JSONObject()
    dups = []
    for key, value in pairs:
        if key in obj and key not in dups:
            dups.append(key)
        obj[key] = value
    if dups:
        obj.duplicates = tuple(dups)
    return obj


def _read_json(ctx, path: Path):
    try:
        text = path.read_text(encoding="utf-8-sig")
    except FileNotFoundError:
        return ctx.error(None, "file not found")
    except UnicodeDecodeError as exc:
        return ctx.error(None, f"not UTF-8 text: {exc}")
    except OSError as exc:
        return ctx.error(None, f"cannot read file: {exc.strerror or exc}")
    try:
        return json.loads(text, object_pairs_hook=_object_pairs)
    except json.JSONDecodeError as exc:
        return ctx.error(f"line {exc.lineno} column {exc.colno}", f"invalid JSON: {exc.msg}")
    except RecursionError:
        return ctx.error(None, "invalid JSON: nested too deeply")


_TOKEN = re.compile(r'(\.)?([\w\-]+)|\[(\d+)\]|\[("(?:[^"\\]|\\.)*")\]')


def _parse_override_path(text):
    tokens, pos = [], 0
    while pos < len(text):
        m = _TOKEN.match(text, pos)
        if m is None or (m.group(2) is not None and bool(m.group(1)) == (pos == 0)):
            return None
        dot, name, index, quoted = m.groups()
        tokens.append(name if name is not None else int(index) if index is not None else json.loads(quoted))
        pos = m.end()
    return tokens or None


def _apply_override(ctx, data, text):
    """Apply "dotted.path=value" (value parsed as JSON, else a plain string)."""
    def bad(message):
        ctx.error(f"override {json.dumps(text)}", message)

    path_text, sep, raw = text.partition("=")
    tokens = _parse_override_path(path_text.strip()) if sep else None
    if tokens is None:
        return bad('expected "path=value" with a path such as settings.width or nodes[2].light.intensity')
    try:
        value = json.loads(raw, object_pairs_hook=_object_pairs)
    except ValueError:
        value = raw
    target, loc = data, ""
    for i, token in enumerate(tokens):
        last = i == len(tokens) - 1
        if isinstance(token, int):
            if not isinstance(target, list):
                return bad(f"{loc or 'the top level'} is not an array")
            if token >= len(target):
                return bad(f"{_join(loc, token)} does not exist ({loc} has {len(target)} elements)")
        elif not isinstance(target, dict):
            return bad(f"{loc or 'the top level'} is not an object")
        elif not last:
            target.setdefault(token, {})
        if last:
            target[token] = value
        else:
            target, loc = target[token], _join(loc, token)
