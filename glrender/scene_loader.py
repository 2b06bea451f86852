"""Scene files (JSON, format "glrender-scene/1") -> a validated :class:`Scene`.

The format is described by tables of small checkers (``_Num``, ``_Vec``,
``_Obj``, ...). Each checker validates one JSON value at a located path,
records every problem in a ``_Ctx`` and returns the converted value (or
``_BAD``); each can also describe itself as JSON Schema, which is how
``schema/scene-v1.schema.json`` is produced (``_build_schema``) and kept in
sync (a test compares them). What a schema cannot say (references, files,
cross-field rules, the node tree) is checked in code.

This module is the entry point: reading the file, overrides, the top-level
table and mesh loading. The rest lives in

- ``scene_checks``: the checker combinators, ``_Ctx`` and message formatting;
- ``scene_tables``: the format's tables (settings, camera, textures, materials,
  meshes, lights, nodes);
- ``scene_nodes``: the node tree -> instances and lights, world matrices;
- ``scene_overrides``: ``"dotted.path=value"`` overrides.

No GL, and no jsonschema at run time.
"""

from __future__ import annotations

import copy
import json
import os
from collections.abc import Iterable
from pathlib import Path
from typing import Any, cast

import numpy as np

from .assets import AssetCache
from .errors import SceneError
from .geometry import MeshData, MeshLoadError, build_primitive, load_mesh_file, primitive_triangles
from .gltf_materials import physical_to_glrender
from .gltf_reader import GltfError
from .limits import MAX_PRIMITIVE_TRIANGLES, MAX_SCENE_FILE_BYTES
from .mesh_files import MeshHeader, mesh_header
from .model_parts import ModelParts
from .model_scene import attach, is_model_file, oriented_mesh, read_model, scene_data
from .safe_files import FileRefused, read_regular
from .scene import Light, Material, Scene, Settings
from .scene_checks import _BAD, _Const, _Ctx, _join, _Map, _Obj, _object_pairs, _Str
from .scene_nodes import _Nodes, euler_xyz_matrix, local_matrix
from .scene_overrides import _apply_override
from .scene_tables import (
    _CAMERA,
    _LIGHT,
    _MATERIAL,
    _MESH,
    _NODE,
    _SETTINGS,
    _TEXTURE,
    _make_texture,
)

FORMAT = "glrender-scene/1"

__all__ = ["FORMAT", "euler_xyz_matrix", "load_scene", "local_matrix", "schema_path", "validate_file"]


# --------------------------------------------------------------------------- public API


def load_scene(
    path: str | os.PathLike | None,
    *,
    allow_outside_paths: bool = False,
    overrides: Iterable[str] = (),
    data: dict | None = None,
    assets: AssetCache | None = None,
    mesh_headers_only: bool = False,
) -> Scene:
    """Read, validate and resolve a scene; raise SceneError listing every problem.

    `data`, when given, is the already-parsed JSON (`path` then only names the
    scene in messages and anchors relative files). `overrides` are
    ``"dotted.path=value"`` strings applied before validation. `assets`, when
    given, caches parsed mesh files (by path and modification time) across
    loads; each scene gets its own copies. `mesh_headers_only` (``glrender
    validate``): mesh files are read with the caps and counted from their headers
    (`mesh_files.MeshHeader`), not parsed; such a scene is for checking, not rendering.
    """
    if data is None and path is not None and is_model_file(path):
        return load_model_scene(path, overrides=overrides, assets=assets, headers_only=mesh_headers_only)
    source = str(path) if path is not None else "<scene>"
    scene_path = Path(os.path.abspath(path)) if path is not None else None
    base_dir = scene_path.parent if scene_path else Path.cwd()
    ctx = _Ctx(source, base_dir, allow_outside_paths, assets)
    ctx.mesh_headers_only = mesh_headers_only
    if data is None:
        data = _read_json(ctx, cast(Path, scene_path))  # path None needs data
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
    with np.errstate(all="ignore"):  # overflow is checked for (finite results), not warned about
        top = _TOP(ctx, "", data)
    if ctx.problems:
        raise SceneError(ctx.problems, source)
    instances, lights = top.get("nodes", ([], []))
    settings = top.get("settings", Settings())
    if settings.light_units == "physical":
        _physical_lights(ctx, lights)
        if ctx.problems:
            raise SceneError(ctx.problems, source)
    textures, materials = top.get("textures", {}), top.get("materials", {})
    for parts in ctx.models.values():  # model files whose own materials nodes use
        if isinstance(parts, ModelParts):
            textures.update(parts.textures)
            materials.update(parts.materials)
    return Scene(
        path=scene_path,
        settings=settings,
        camera=top["camera"],
        textures=textures,
        materials=materials,
        meshes=ctx.meshes,
        instances=instances,
        lights=lights,
    )


def load_model_scene(
    path: str | os.PathLike,
    *,
    overrides: Iterable[str] = (),
    assets: AssetCache | None = None,
    parts=None,
    headers_only: bool = False,
) -> Scene:
    """A model file (.glb, .gltf, .obj) as a scene: its materials, its camera or a framing one,
    its lights or the default rig (model_scene.py); `overrides` apply to the settings, camera
    and light nodes. `parts`: already read (the Python API). `headers_only` (validate): the
    file checked, counted and sized from headers, nothing decoded (model_headers.py)."""
    source = str(path)
    if parts is None:
        try:
            parts = read_model(path, headers_only=headers_only)
        except FileNotFoundError:
            raise SceneError([f"{source}: file not found"], source) from None
        except (GltfError, MeshLoadError, OSError, KeyError, TypeError, ValueError) as exc:
            raise SceneError([f"{source}: cannot read model file: {exc}"], source) from None
    data = scene_data(parts)
    return attach(load_scene(path, overrides=overrides, data=data, assets=assets), parts)


def _physical_lights(ctx: _Ctx, lights: list) -> None:
    """settings.light_units "physical": candela / lux -> glrender's units (I / pi), inverse square."""
    for light in lights:
        if light.type != "directional":
            if tuple(light.attenuation) != Light.attenuation:
                ctx.error(_join(light.path, "attenuation"), "physical light units fall off with the inverse square")
            light.attenuation = (0.0, 0.0, 1.0)
        light.intensity = physical_to_glrender(light.intensity)


def validate_file(path: str | os.PathLike, allow_outside_paths: bool = False) -> list[str]:
    """The located problems of a scene file; empty when it is valid."""
    try:
        load_scene(path, allow_outside_paths=allow_outside_paths)
    except SceneError as exc:
        return exc.problems
    return []


def schema_path() -> Path:
    """The JSON Schema (draft 2020-12) of the format, shipped as package data."""
    return Path(__file__).resolve().parent / "schema" / "scene-v1.schema.json"


# --------------------------------------------------------------------------- meshes, the top level


def _load_mesh_file(ctx: _Ctx, name: str, path: Path) -> MeshData:
    """`load_mesh_file` (looked up here, so it can be patched), through the asset cache if any."""
    load = lambda: load_mesh_file(name, path, ctx.base_dir, ctx.allow_outside)
    if ctx.assets is None:
        return load()
    try:
        key = (name, str(path), os.path.getmtime(path))
    except OSError:  # gone since it was checked: the loader reports it
        return load()
    return ctx.assets.mesh(key, load)


def _make_mesh(ctx: _Ctx, name: str, loc: str, v: dict) -> Any:
    mesh: MeshData | MeshHeader
    try:
        if "file" in v and ctx.mesh_headers_only:
            mesh = mesh_header(name, v["file"], ctx.base_dir, ctx.allow_outside)
            if is_model_file(v["file"]):  # its own materials are read from headers (model_instances)
                ctx.models[name] = (v["file"], v.get("up", "y"), v.get("crease_angle"))
        elif "file" in v:
            mesh = _load_mesh_file(ctx, name, v["file"])
            mesh = oriented_mesh(mesh, v.get("up", "y"), v.get("crease_angle"))
            if is_model_file(v["file"]):
                ctx.models[name] = (v["file"], v.get("up", "y"), v.get("crease_angle"))
        else:
            params = dict(v)
            kind = params.pop("primitive")
            triangles = primitive_triangles(kind, params)
            if triangles > MAX_PRIMITIVE_TRIANGLES:
                return ctx.error(
                    loc, f"a {kind} of {triangles} triangles is too many (the limit is {MAX_PRIMITIVE_TRIANGLES})"
                )
            mesh = build_primitive(name, kind, params)
    except (OSError, ValueError, KeyError, IndexError, TypeError) as exc:  # a header mesh_header cannot read
        if not (ctx.mesh_headers_only and "file" in v):
            raise
        return ctx.error(_join(loc, "file"), f"cannot read mesh file: {getattr(exc, 'strerror', None) or exc}")
    except MeshLoadError as exc:
        text = str(exc)
        return ctx.error(
            _join(loc, "file"), text if text.startswith("cannot read mesh file") else f"cannot read mesh file: {text}"
        )
    except Exception as exc:  # noqa: BLE001 -- a primitive that geometry cannot build
        return ctx.error(loc, f"cannot build primitive: {exc}")
    ctx.meshes[name] = mesh
    return mesh


_TOP = _Obj(
    {
        "$schema": _Str(),  # ignored: lets editors find the schema
        "format": _Const(FORMAT),
        "settings": _SETTINGS,
        "camera": _CAMERA,
        "textures": _Map(_TEXTURE, _make_texture),
        "materials": _Map(_MATERIAL, lambda ctx, name, loc, v: Material(name, **v)),
        "meshes": _Map(_MESH, _make_mesh),
        "nodes": _Nodes(),
    },
    required=("format", "camera"),
)


def _build_schema() -> dict:
    """The JSON Schema of the format, from the tables (written to schema_path())."""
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


# --------------------------------------------------------------------------- reading


def _read_json(ctx: _Ctx, path: Path) -> Any:
    try:
        text = read_regular(path, MAX_SCENE_FILE_BYTES).decode("utf-8-sig")
    except FileNotFoundError:
        return ctx.error(None, "file not found")
    except UnicodeDecodeError as exc:
        return ctx.error(None, f"not UTF-8 text: {exc}")
    except FileRefused as exc:
        return ctx.error(None, str(exc))
    except OSError as exc:
        return ctx.error(None, f"cannot read file: {exc.strerror or exc}")
    try:
        return json.loads(text, object_pairs_hook=_object_pairs)
    except json.JSONDecodeError as exc:
        return ctx.error(f"line {exc.lineno} column {exc.colno}", f"invalid JSON: {exc.msg}")
    except RecursionError:
        return ctx.error(None, "invalid JSON: nested too deeply")
    except ValueError as exc:  # e.g. an integer of more than 4300 digits
        return ctx.error(None, f"invalid JSON: {exc}")
