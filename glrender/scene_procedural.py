"""The parameters of procedural textures, checked by the loader (internal to the scene tables).

Each family (``procedural.py``'s table) has typed, bounded parameters; the
bounds keep memory and time linear in the texture's size (a noise lattice of
``scale * 2**(octaves - 1)`` cells per side is at most MAX_PATTERN_COUNT).
"""

from __future__ import annotations

from typing import Any

from .limits import MAX_NOISE_OCTAVES, MAX_PATTERN_COUNT
from .procedural import PROCEDURAL_TEXTURES, family_parameters
from .scene_checks import _BAD, _Ctx, _fmt, _Int, _join, _names, _Num, _Vec

_COUNT = _Int(1, MAX_PATTERN_COUNT)
_SEED = _Int(0, 2**31 - 1)
_FRACTION = _Num(0, 1, hi_open=True)
_COLOR = _Vec(3, _Num(0, 1))

PARAMETER_CHECKS: dict[str, Any] = {
    "rows": _COUNT,
    "cols": _COUNT,
    "count": _COUNT,
    "squares": _COUNT,
    "scale": _COUNT,
    "mortar": _FRACTION,
    "grout": _FRACTION,
    "octaves": _Int(1, MAX_NOISE_OCTAVES),
    "persistence": _Num(0, 2),
    "seed": _SEED,
    "color_a": _COLOR,
    "color_b": _COLOR,
}


def check_parameters(ctx: _Ctx, loc: str, kind: str, params: dict) -> Any:
    """The valid parameters of a procedural texture of `kind`, or _BAD (problems recorded)."""
    if kind not in PROCEDURAL_TEXTURES:
        return _BAD  # reported by the "procedural" key's own check
    known = family_parameters(kind)
    out, bad = {}, False
    for key, value in params.items():
        if key not in known:
            ctx.error(_join(loc, key), f"unknown parameter of {kind} textures (allowed: {_names(known) or 'none'})")
            bad = True
        elif (checked := PARAMETER_CHECKS[key](ctx, _join(loc, key), value)) is _BAD:
            bad = True
        else:
            out[key] = checked
    if bad:
        return _BAD
    if "octaves" in known:
        scale = out.get("scale", known["scale"])
        octaves = out.get("octaves", known["octaves"])
        cells = scale * 2 ** (octaves - 1)
        if cells > MAX_PATTERN_COUNT:
            where = _join(loc, "octaves" if "octaves" in out else "scale")
            return ctx.error(
                where,
                f"scale * 2^(octaves - 1) = {_fmt(cells)} noise cells per side is too many "
                f"(the limit is {MAX_PATTERN_COUNT})",
            )
    return out


class FreeParameter:
    """Takes a procedural parameter as it is; `procedural_post` checks it by family."""

    def __call__(self, ctx: _Ctx, loc: str, v: Any) -> Any:
        return v

    def schema(self) -> dict:
        unique = {id(c): c for c in PARAMETER_CHECKS.values()}.values()
        return {"anyOf": [c.schema() for c in unique]}


def procedural_post(fields: dict):
    """The `post` of a procedural texture's table: check the free keys by the texture's family."""

    def post(ctx: _Ctx, loc: str, raw: dict, values: dict) -> Any:
        kind = values.get("procedural")
        if kind is None:
            return _BAD
        params = {k: v for k, v in values.items() if k not in fields}
        checked = check_parameters(ctx, loc, kind, params)
        if checked is _BAD:
            return _BAD
        return {**{k: v for k, v in values.items() if k in fields}, **checked}

    return post
