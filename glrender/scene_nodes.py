"""The node tree of a scene file -> instances and lights with world matrices.

Transforms compose parent-first (``world = parent @ local``); a node's local
matrix is ``T @ R @ S`` from its translation, XYZ Euler rotation and scale, or
its column-major ``matrix``. The walk reports cycles, over-deep nesting,
duplicate names, singular world matrices and the light rules that depend on
the light's type or its node (a spot or directional light without a
"direction" points along its node's -Z axis).
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from typing import Any

import numpy as np
import pyrr

from .geometry import MeshLoadError
from .gltf_reader import GltfError
from .limits import MAX_NODES
from .model_scene import instances, read_model
from .scene import Instance, Light, ShadowMapSettings, world_bounding_sphere
from .scene_checks import _BAD, _Ctx, _fmt, _got, _join
from .scene_tables import _LIGHT, _NODE, _NODE_REF, _NOT_FOR_TYPE, _TRS

MAX_DEPTH = 64


# --------------------------------------------------------------------------- matrices


def euler_xyz_matrix(degrees: Sequence[float]) -> np.ndarray:
    """3x3 rotation for XYZ Euler angles in degrees: R = Rz @ Ry @ Rx (X applied first).

    pyrr's `create_from_*_rotation` matrices, read as acting on column vectors,
    rotate counter-clockwise by the angle (right-handed), which is our convention.
    """
    x, y, z = (math.radians(float(a)) for a in degrees)
    return (
        pyrr.matrix33.create_from_z_rotation(z)
        @ pyrr.matrix33.create_from_y_rotation(y)
        @ pyrr.matrix33.create_from_x_rotation(x)
    )


def local_matrix(
    translation: Sequence[float] = (0, 0, 0),
    rotation: Sequence[float] = (0, 0, 0),
    scale: Sequence[float] = (1, 1, 1),
    matrix: Sequence[float] | None = None,
) -> np.ndarray:
    """A node's local 4x4: T @ R @ S, or its 16-number column-major `matrix`."""
    if matrix is not None:
        return np.array(matrix, dtype=np.float64).reshape(4, 4).T
    t = np.identity(4)
    t[:3, 3] = translation
    r = np.identity(4)
    r[:3, :3] = euler_xyz_matrix(rotation)
    return t @ r @ np.diag([*map(float, scale), 1.0])


# --------------------------------------------------------------------------- the node tree


class _Nodes:
    """The node tree -> (instances, lights), with world matrices composed."""

    def __call__(self, ctx: _Ctx, loc: str, v: Any) -> Any:
        if not isinstance(v, list):
            return ctx.error(loc, f"expected an array, got {_got(v)}")
        walk = _Walk(ctx)
        for i, node in enumerate(v):
            walk.visit(node, _join(loc, i), np.identity(4), 1, set())
        return walk.instances, walk.lights

    def schema(self) -> dict:
        return {"type": "array", "items": _NODE_REF}


class _Walk:
    def __init__(self, ctx: _Ctx):
        self.ctx = ctx
        self.names: dict[str, str] = {}  # node name -> where it was first seen
        self.instances: list[Instance] = []
        self.lights: list[Light] = []
        self.count = 0

    def visit(self, raw: Any, loc: str, parent: np.ndarray, depth: int, ancestors: set[int]) -> None:
        ctx = self.ctx
        if id(raw) in ancestors:
            ctx.error(loc, "cycle: node refers to an ancestor")
            return
        if depth > MAX_DEPTH:
            ctx.error(loc, f"nesting deeper than {MAX_DEPTH} levels (possible cycle)")
            return
        self.count += 1
        if self.count > MAX_NODES:
            if self.count == MAX_NODES + 1:
                ctx.error(loc, f"more than {MAX_NODES} nodes (the limit)")
            return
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
        if not np.all(np.isfinite(world)):
            ctx.error(loc, "world transform overflows (the product of the transforms down to this node)")
            return
        label = name or loc
        if "mesh" in raw:
            own_materials = "material" not in raw and node.get("mesh") in ctx.models
            if "material" not in raw and not own_materials:
                ctx.error(_join(loc, "material"), 'required when "mesh" is given')
            if _singular(world[:3, :3]):
                ctx.error(loc, 'world matrix is singular (a zero scale or a singular "matrix")')
            elif node.get("mesh") in ctx.meshes and "material" in node:
                center, radius = world_bounding_sphere(ctx.meshes[node["mesh"]], world)
                self.instances.append(
                    Instance(
                        name=label,
                        mesh=node["mesh"],
                        material=node["material"],
                        world=world,
                        cast_shadows=node.get("cast_shadows", True),
                        receive_shadows=node.get("receive_shadows", True),
                        path=loc,
                        sphere_center=center,
                        sphere_radius=radius,
                    )
                )
            elif own_materials:
                flags = {k: node[k] for k in ("cast_shadows", "receive_shadows") if k in node}
                self.instances.extend(model_instances(ctx, _join(loc, "mesh"), node["mesh"], world, label, flags))
        if "light" in node:
            light = _light(ctx, _join(loc, "light"), node["light"], world, label)
            if light is not _BAD:
                self.lights.append(light)
        ancestors.add(id(raw))
        for i, child in enumerate(node.get("children", ())):
            self.visit(child, f"{_join(loc, 'children')}[{i}]", world, depth + 1, ancestors)
        ancestors.discard(id(raw))


def model_instances(ctx: _Ctx, loc: str, mesh: str, world: np.ndarray, label: str, flags: dict) -> list:
    """The instances of a model file's own meshes and materials under a node (read once per mesh)."""
    parts = ctx.models[mesh]
    if isinstance(parts, tuple):
        file, up, crease = parts
        try:
            parts = ctx.models[mesh] = read_model(
                file, prefix=f"{mesh}/", up=up, crease_angle=crease, headers_only=ctx.mesh_headers_only
            )
        except (GltfError, MeshLoadError, OSError, KeyError, TypeError, ValueError) as exc:
            parts = ctx.models[mesh] = None
            ctx.error(loc, f"cannot read the materials of {file.name}: {exc}")
    if parts is None:
        return []
    ctx.meshes.update(parts.meshes)
    out = instances(parts, world, path=loc.rsplit(".", 1)[0], **flags)
    for inst in out:
        inst.name = f"{label}/{inst.name}"
    return out


def _singular(m3: np.ndarray) -> bool:
    if not np.all(np.isfinite(m3)):
        return True
    s = np.linalg.svd(m3, compute_uv=False)
    return s[0] == 0.0 or s[-1] <= 1e-12 * s[0]


def _light(ctx: _Ctx, loc: str, raw: Any, world: np.ndarray, name: str) -> Any:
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
                ctx.error(
                    _join(loc, "outer_angle"), f"must be >= inner_angle ({_fmt(inner)} by default), got {_fmt(outer)}"
                )
    shadow_map = f.get("shadow_map", ShadowMapSettings())
    if kind != "directional" and shadow_map.cascades > 1:
        ctx.error(
            _join(_join(loc, "shadow_map"), "cascades"),
            f"cascades are for directional lights only, got {shadow_map.cascades}",
        )
    direction = None
    if kind != "point":
        if "direction" in raw:
            direction = np.array(f["direction"]) if "direction" in f else None
            if direction is not None and not np.any(direction):
                ctx.error(_join(loc, "direction"), "must not be zero-length")
        else:
            direction = world[:3, :3] @ np.array([0.0, 0.0, -1.0])
            if np.linalg.norm(direction) <= 1e-12:
                ctx.error(loc, 'no direction: the node\'s -Z axis is zero (singular transform); give "direction"')
    if len(ctx.problems) > before or (direction is None and kind != "point"):
        return _BAD
    keep = ("color", "intensity", "radius", "attenuation", "inner_angle", "outer_angle", "shadows")
    return Light(
        name=name,
        type=kind,
        **{k: f[k] for k in keep if k in f},
        shadow_map=shadow_map,
        position=None if kind == "directional" else (world @ [0.0, 0.0, 0.0, 1.0])[:3],
        direction=None if direction is None else direction / np.linalg.norm(direction),
        path=loc,
    )
