"""The checkers that scene files are validated with (internal to the scene loader).

Each checker validates one JSON value at a located path (``"nodes[2].light"``),
records every problem in a ``_Ctx`` and returns the converted value, or
``_BAD`` when the value was invalid (already reported). Each can also describe
itself as JSON Schema (``schema()``), which is how the shipped schema file is
generated from the same tables that check (see ``scene_loader._build_schema``).

The format's tables built from these live in ``scene_tables``.
"""

from __future__ import annotations

import json
import math
import re
import stat
from collections.abc import Iterable
from pathlib import Path
from typing import Any, Callable

from .assets import AssetCache
from .limits import MAX_MAGNITUDE
from .safe_files import file_kind

# --------------------------------------------------------------------------- context, formatting

_BAD = object()  # "this value was invalid (already reported)"
_PLAIN_KEY = re.compile(r"[\w\-]+")


class _Ctx:
    """What one load collects: problems, the declared names, the loaded meshes."""

    def __init__(self, source: str, base_dir: Path, allow_outside: bool, assets: AssetCache | None = None):
        self.source, self.base_dir, self.allow_outside = source, base_dir, allow_outside
        self.assets = assets
        self.mesh_headers_only = False  # validate: count mesh files from their headers, do not parse
        self.problems: list[str] = []
        self.known: dict[str, list[str]] = {"texture": [], "material": [], "mesh": []}
        self.meshes: dict[str, Any] = {}
        self.models: dict[str, Any] = {}  # mesh name -> a model file's parts (read when a node needs them)

    def error(self, loc: str | None, message: str) -> Any:
        """Record a problem; `loc` None: about the file itself, "": the top level."""
        where = "" if loc is None else f"{loc or 'top level'}: "
        self.problems.append(f"{self.source}: {where}{message}")
        return _BAD


def _join(loc: str, key: Any) -> str:
    if isinstance(key, int):
        return f"{loc}[{key}]"
    if not _PLAIN_KEY.fullmatch(key):
        return f"{loc}[{json.dumps(key)}]"
    return f"{loc}.{key}" if loc else key


def _got(value: Any) -> str:
    for kind, name in (
        (type(None), "null"),
        (bool, "boolean"),
        ((int, float), "number"),
        (str, "string"),
        (list, "array"),
        (dict, "object"),
    ):
        if isinstance(value, kind):
            return name
    return type(value).__name__


def _fmt(value: Any) -> str:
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
    if isinstance(value, int) and value.bit_length() > 64:
        try:
            return f"an integer of {len(str(abs(value)))} digits"
        except ValueError:  # beyond Python's int-to-text limit
            return f"an integer of about {int(value.bit_length() * math.log10(2)) + 1} digits"
    return str(value)


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _names(values: Iterable[str]) -> str:
    return ", ".join(sorted(values)) or "none"


def _quote(text: str, most: int = 200) -> str:
    """A user's string in a message: JSON-quoted (escapes, so no line can be forged), shortened."""
    return json.dumps(text if len(text) <= most else text[: most - 3] + "...")


def _quoted_names(values: Iterable[str]) -> str:
    """User-chosen names, each quoted with escapes (a name cannot forge a line of output)."""
    return ", ".join(json.dumps(v) for v in sorted(values)) or "none"


def _number_problem(v: Any) -> str | None:
    """Why a JSON number is unusable: not finite, or beyond MAX_MAGNITUDE (huge integers included)."""
    if isinstance(v, int) and v.bit_length() > 1000:  # float(v) would overflow
        return f"must be within [-{_fmt(MAX_MAGNITUDE)}, {_fmt(MAX_MAGNITUDE)}], got {_fmt(v)}"
    if not math.isfinite(v):
        return f"must be finite, got {_fmt(v)}"
    if abs(v) > MAX_MAGNITUDE:
        return f"must be within [-{_fmt(MAX_MAGNITUDE)}, {_fmt(MAX_MAGNITUDE)}], got {_fmt(v)}"
    return None


# --------------------------------------------------------------------------- checkers


class _Num:
    """A finite number, optionally bounded; ints are accepted, booleans are not."""

    expected, noun = "a number", "numbers"

    def __init__(
        self,
        lo: float | None = None,
        hi: float | None = None,
        lo_open: bool = False,
        hi_open: bool = False,
        nonzero: bool = False,
    ):
        self.lo, self.hi, self.lo_open, self.hi_open, self.nonzero = lo, hi, lo_open, hi_open, nonzero

    def bounds(self) -> str:
        if self.lo is not None and self.hi is not None:
            return f"in {'(' if self.lo_open else '['}{_fmt(self.lo)}, {_fmt(self.hi)}{')' if self.hi_open else ']'}"
        if self.lo is not None:
            return f"{'>' if self.lo_open else '>='} {_fmt(self.lo)}"
        return f"{'<' if self.hi_open else '<='} {_fmt(self.hi)}"

    def in_range(self, v: Any) -> bool:
        lo_ok = self.lo is None or (v > self.lo if self.lo_open else v >= self.lo)
        hi_ok = self.hi is None or (v < self.hi if self.hi_open else v <= self.hi)
        return lo_ok and hi_ok

    def __call__(self, ctx: _Ctx, loc: str, v: Any) -> Any:
        if not _is_number(v):
            return ctx.error(loc, f"expected {self.expected}, got {_got(v)}")
        if not isinstance(v, int) and not math.isfinite(v):  # ints (of any size) compare exactly below
            return ctx.error(loc, f"must be finite, got {_fmt(v)}")
        if not self.in_range(v):
            return ctx.error(loc, f"must be {self.bounds()}, got {_fmt(v)}")
        if self.nonzero and v == 0:
            return ctx.error(loc, f"must be non-zero, got {_fmt(v)}")
        if (problem := _number_problem(v)) is not None:
            return ctx.error(loc, problem)
        return self.convert(v)

    def convert(self, v: Any) -> Any:
        return float(v)

    def schema(self) -> dict:
        s: dict[str, Any] = {"type": "number" if self.expected == "a number" else "integer"}
        s["exclusiveMinimum" if self.lo_open else "minimum"] = -MAX_MAGNITUDE if self.lo is None else self.lo
        s["exclusiveMaximum" if self.hi_open else "maximum"] = MAX_MAGNITUDE if self.hi is None else self.hi
        if self.nonzero:
            s["not"] = {"const": 0}
        return s


class _Int(_Num):
    """An integer (an integral float such as 2.0 is accepted), a range or a set of values."""

    expected, noun = "an integer", "integers"

    def __init__(
        self, lo: float | None = None, hi: float | None = None, allowed: tuple | None = None, describe: str = ""
    ):
        super().__init__(lo, hi)
        self.allowed, self.describe = allowed, describe

    def bounds(self) -> str:
        return self.describe if self.allowed else "an integer " + super().bounds()

    def in_range(self, v: Any) -> bool:
        return v in self.allowed if self.allowed else super().in_range(v)

    def __call__(self, ctx: _Ctx, loc: str, v: Any) -> Any:
        if _is_number(v) and isinstance(v, float) and math.isfinite(v) and not v.is_integer():
            return ctx.error(loc, f"expected an integer, got {_fmt(v)}")
        return super().__call__(ctx, loc, v)

    def convert(self, v: Any) -> Any:
        return int(v)

    def schema(self) -> dict:
        return {"type": "integer", "enum": list(self.allowed)} if self.allowed else super().schema()


class _Bool:
    def __call__(self, ctx: _Ctx, loc: str, v: Any) -> Any:
        return v if isinstance(v, bool) else ctx.error(loc, f"expected a boolean, got {_got(v)}")

    def schema(self) -> dict:
        return {"type": "boolean"}


class _Str:
    def __call__(self, ctx: _Ctx, loc: str, v: Any) -> Any:
        if not isinstance(v, str):
            return ctx.error(loc, f"expected a string, got {_got(v)}")
        return v if v else ctx.error(loc, "must not be empty")

    def schema(self) -> dict:
        return {"type": "string", "minLength": 1}


class _Enum:
    def __init__(self, values: Iterable[str]):
        self.values = tuple(values)

    def __call__(self, ctx: _Ctx, loc: str, v: Any) -> Any:
        if not isinstance(v, str):
            return ctx.error(loc, f"expected a string, got {_got(v)}")
        if v not in self.values:
            return ctx.error(loc, f"unknown value {_quote(v)} (allowed: {_names(self.values)})")
        return v

    def schema(self) -> dict:
        return {"enum": list(self.values)}


class _Const:
    def __init__(self, value: str):
        self.value = value
        self.required_hint = f" (must be {json.dumps(value)})"

    def __call__(self, ctx: _Ctx, loc: str, v: Any) -> Any:
        if v != self.value or not isinstance(v, str):
            got = _quote(v) if isinstance(v, str) else _fmt(v) if _is_number(v) else _got(v)
            return ctx.error(loc, f"must be {json.dumps(self.value)}, got {got}")
        return v

    def schema(self) -> dict:
        return {"const": self.value}


class _Vec:
    """An array of exactly n items, each checked (and located) separately."""

    def __init__(self, n: int, item: _Num):
        self.n, self.item = n, item
        self.expected = f"an array of {n} {item.noun}"

    def __call__(self, ctx: _Ctx, loc: str, v: Any) -> Any:
        if not isinstance(v, list):
            return ctx.error(loc, f"expected {self.expected}, got {_got(v)}")
        if len(v) != self.n:
            return ctx.error(loc, f"expected {self.expected}, got an array of {len(v)}")
        items = [self.item(ctx, _join(loc, i), x) for i, x in enumerate(v)]
        return _BAD if any(x is _BAD for x in items) else tuple(items)

    def schema(self) -> dict:
        return {"type": "array", "items": self.item.schema(), "minItems": self.n, "maxItems": self.n}


class _Ref:
    """The name of a texture, material or mesh declared in the scene."""

    def __init__(self, kind: str, nullable: bool = False):
        self.kind, self.nullable = kind, nullable

    def __call__(self, ctx: _Ctx, loc: str, v: Any) -> Any:
        if v is None and self.nullable:
            return None
        if not isinstance(v, str):
            return ctx.error(loc, f"expected a string{' or null' if self.nullable else ''}, got {_got(v)}")
        known = ctx.known[self.kind]
        if v not in known:
            return ctx.error(loc, f"unknown {self.kind} {_quote(v)} (known: {_quoted_names(known)})")
        return v

    def schema(self) -> dict:
        return {"type": ["string", "null"] if self.nullable else "string"}


class _File:
    """A path relative to the scene's folder -> an absolute resolved Path that exists."""

    def __init__(self, verify: Callable[[Path], str | None] | None = None):
        self.verify = verify

    def __call__(self, ctx: _Ctx, loc: str, v: Any) -> Any:
        if _Str()(ctx, loc, v) is _BAD:
            return _BAD
        try:
            target = (ctx.base_dir / v).resolve()
            outside = not target.is_relative_to(ctx.base_dir.resolve())
            mode = target.stat().st_mode if target.exists() else None
        except (OSError, ValueError, RuntimeError) as exc:  # NUL byte, name too long, link loop
            return ctx.error(loc, f"unusable path {_quote(v)}: {getattr(exc, 'strerror', None) or exc}")
        if not ctx.allow_outside and outside:
            return ctx.error(
                loc, f"path {_quote(v)} is outside the scene's folder (pass --allow-outside-paths to allow)"
            )
        if mode is None:
            return ctx.error(loc, f"file not found: {_quote(v)}")
        if not stat.S_ISREG(mode):
            return ctx.error(loc, f"not a regular file ({file_kind(mode)}): {_quote(v)}")
        if self.verify is not None:
            problem = self.verify(target)
            if problem:
                return ctx.error(loc, problem)
        return target

    def schema(self) -> dict:
        return {"type": "string", "minLength": 1}


class _Obj:
    """An object with a fixed set of keys (or `extra` for free ones).

    Returns the dict of valid values (or `cls(**values)`); `post(ctx, loc, raw,
    values)` may add cross-field checks and return the final value.
    """

    def __init__(
        self,
        fields: dict,
        *,
        required: Iterable[str] = (),
        cls: Callable[..., Any] | None = None,
        extra: Any = None,
        post: Callable[..., Any] | None = None,
        schema_extra: dict | None = None,
    ):
        self.fields, self.required, self.cls, self.extra = fields, tuple(required), cls, extra
        self.post, self.schema_extra = post, schema_extra or {}

    def __call__(self, ctx: _Ctx, loc: str, v: Any) -> Any:
        if not isinstance(v, dict):
            return ctx.error(loc, f"expected an object, got {_got(v)}")
        for key in getattr(v, "duplicates", ()):
            ctx.error(_join(loc, key), f"duplicate key {json.dumps(key)}")
        values: dict[str, Any] = {}
        for key in v:
            if key not in self.fields:
                if self.extra is None:
                    ctx.error(_join(loc, key), f"unknown key {_quote(key)} (allowed: {_names(self.fields)})")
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

    def schema(self) -> dict:
        s: dict[str, Any] = {"type": "object", "properties": {k: c.schema() for k, c in self.fields.items()}}
        if self.required:
            s["required"] = list(self.required)
        s["additionalProperties"] = self.extra.schema() if self.extra else False
        return {**s, **self.schema_extra}


class _Map:
    """An object of user-named entries; `make(ctx, name, loc, value)` builds each valid one."""

    def __init__(self, item: Any, make: Callable[..., Any]):
        self.item, self.make = item, make

    def __call__(self, ctx: _Ctx, loc: str, v: Any) -> Any:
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

    def schema(self) -> dict:
        return {"type": "object", "additionalProperties": self.item.schema()}


class _OneOf:
    """An object that is one of several shapes, chosen by which key it has."""

    def __init__(self, shapes: dict):
        self.shapes = shapes  # key -> the checker of objects having that key

    def __call__(self, ctx: _Ctx, loc: str, v: Any) -> Any:
        if not isinstance(v, dict):
            return ctx.error(loc, f"expected an object, got {_got(v)}")
        has = [k for k in self.shapes if k in v]
        if len(has) != 1:
            keys = " or ".join(json.dumps(k) for k in self.shapes)
            return ctx.error(loc, f"needs exactly one of {keys}" + (", got both" if has else ""))
        return self.shapes[has[0]](ctx, loc, v)

    def schema(self) -> dict:
        return {"type": "object", "oneOf": [self.shapes[k].schema() for k in self.shapes]}


class _Raw:
    """A value the enclosing code handles itself; only its JSON type is checked here."""

    def __init__(self, kind: type, schema: dict):
        self.kind, self._schema = kind, schema

    def __call__(self, ctx: _Ctx, loc: str, v: Any) -> Any:
        if not isinstance(v, self.kind):
            return ctx.error(loc, f"expected {'an array' if self.kind is list else 'an object'}, got {_got(v)}")
        return v

    def schema(self) -> dict:
        return self._schema


class _WithSchema:
    """A checker whose schema is given explicitly (what the checker says more precisely)."""

    def __init__(self, check: Any, schema: dict):
        self.check, self._schema = check, schema

    def __call__(self, ctx: _Ctx, loc: str, v: Any) -> Any:
        return self.check(ctx, loc, v)

    def schema(self) -> dict:
        return self._schema


class _Far:
    def __call__(self, ctx: _Ctx, loc: str, v: Any) -> Any:
        if v == "infinite" and isinstance(v, str):
            return math.inf
        if not _is_number(v):
            return ctx.error(
                loc, f'expected a number or "infinite", got {json.dumps(v) if isinstance(v, str) else _got(v)}'
            )
        return _Num(0, lo_open=True)(ctx, loc, v)

    def schema(self) -> dict:
        return {"anyOf": [{"type": "number", "exclusiveMinimum": 0}, {"const": "infinite"}]}


# --------------------------------------------------------------------------- parsed JSON


class _JSONObject(dict):
    """A parsed JSON object that remembers keys it saw twice."""

    duplicates: tuple[str, ...] = ()


def _object_pairs(pairs: Iterable[tuple[str, Any]]) -> _JSONObject:
    obj = _JSONObject()
    dups: list[str] = []
    for key, value in pairs:
        if key in obj and key not in dups:
            dups.append(key)
        obj[key] = value
    if dups:
        obj.duplicates = tuple(dups)
    return obj
