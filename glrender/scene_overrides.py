"""``--set`` overrides: ``"dotted.path=value"`` edits applied to a parsed scene before validation.

A path is a key followed by ``.key``, ``[index]`` or ``["any key"]`` parts
(``settings.width``, ``nodes[2].light.intensity``); the value is parsed as
JSON, else taken as a plain string. Missing objects along the path are created;
array elements must exist. Problems are recorded in the load's ``_Ctx``.
"""

from __future__ import annotations

import json
import re
from typing import Any

from .scene_checks import _Ctx, _join, _object_pairs

_TOKEN = re.compile(r'(\.)?([\w\-]+)|\[(\d+)\]|\[("(?:[^"\\]|\\.)*")\]')


def _parse_override_path(text: str) -> list[str | int] | None:
    tokens: list[str | int] = []
    pos = 0
    while pos < len(text):
        m = _TOKEN.match(text, pos)
        if m is None or (m.group(2) is not None and bool(m.group(1)) == (pos == 0)):
            return None
        _dot, name, index, quoted = m.groups()
        tokens.append(name if name is not None else int(index) if index is not None else json.loads(quoted))
        pos = m.end()
    return tokens or None


def _apply_override(ctx: _Ctx, data: Any, text: str) -> None:
    """Apply "dotted.path=value" (value parsed as JSON, else a plain string)."""

    def bad(message: str) -> None:
        shown = text if len(text) <= 80 else text[:77] + "..."
        ctx.error(f"override {json.dumps(shown)}", message)

    path_text, sep, raw = text.partition("=")
    tokens = _parse_override_path(path_text.strip()) if sep else None
    if tokens is None:
        return bad('expected "path=value" with a path such as settings.width or nodes[2].light.intensity')
    try:
        value = json.loads(raw, object_pairs_hook=_object_pairs)
    except RecursionError:
        return bad("the value is nested too deeply")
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
