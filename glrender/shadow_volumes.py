"""Stencil shadow volumes (paper 3.3.2 and 5; Everitt & Kilgard 2002).

Shadow geometry, built once per mesh when the renderer first needs it: every
face keeps its own three corners, each carrying the face's plane, and every
edge shared by two faces gets a degenerate quad between the two faces' copies
of the edge. `shadow_volume.vert` sends the corners of faces turned away from
the light to infinity (w = 0): the quad of a silhouette edge opens into a side
of the volume, the others stay zero-area (left to the rasteriser to drop, as
the paper says), the lit faces are the near cap and the unlit faces the cap at
infinity. A mesh that is not closed (after welding positions: an edge not
shared by exactly two oppositely wound faces) is made closed by adding every
face again with the opposite winding: the volume then counts every crossing
of the surface, so open meshes (the `plane` primitive, a cup) shadow exactly.

Two ways to draw it (`path`):
- "gpu": all the edge quads every frame; the vertex shader tests each face.
- "cpu": the faces are tested in numpy per light and frame (the paper's further
  work) and only the silhouette quads (and the caps) are sent.
bench/shadow_volume_paths.py measures both; the faster is RenderOptions.volume_path's default.
z-pass needs no caps for a closed caster; an open one's lit faces that the eye
sees through (culled in the prepass) are drawn as its near cap (`caps_needed`).

Per light: stencil cleared inside the light's scissor rectangle only, volumes
drawn with colour and depth writes off, depth test LESS, no culling, both
faces in one pass (glStencilOpSeparate, INCR_WRAP/DECR_WRAP on 8 bits), then
the light's additive pass where stencil == 0. z-fail (Carmack's reverse) is
used unless the camera is provably outside every volume: z-pass is wrong
exactly when a volume reaches the near rectangle, i.e. when a caster meets the
convex hull of the near rectangle and the light (the near-plane clip volume).

z-fail needs the cap at infinity and the far parts of the sides, which a
finite far plane would clip. The scene's projection is kept (an infinite far
plane would change every depth and cost depth precision for all passes) and
GL_DEPTH_CLAMP is enabled instead: what lies beyond the far plane rasterises at
depth 1, behind every visible surface, which is all z-fail needs to know. (A
volume part in front of the near plane rasterises at depth 0, in front of
everything: z-fail rightly ignores it.) The near cap alone is drawn unclamped:
it must match the prepass's depth bit for bit (LESS fails on it, so it counts
in z-fail), and clamping changes how a face crossing the near or far plane is
clipped.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import moderngl
import numpy as np

from . import terminator_volumes
from .culling import instance_boxes
from .geometry import MeshData
from .plan import Draw, ShadowPlan, ShadowRequest, StencilVolumesPass
from .render_state import UNSHADOW, RenderState, stencil_volumes
from .transforms import rect_area
from .variants import Variant
from .view import View
from .volume_bounds import caster_scissors, finite_volumes, render_plane

FACING_EPS = 1e-6  # the light this close to a face's plane (relative) counts as in front
WELD_TOLERANCE = 1e-6  # relative to the mesh's bounding radius
FACES_ALL, FACES_LIT, FACES_UNLIT, FACES_LIT_SEEN_THROUGH = 0, 1, 2, 3  # shadow_volume.vert's u_faces


def volume_variant(path: str, finite: bool = False) -> Variant:
    defines = ((("CPU_SILHOUETTE", 1),) if path == "cpu" else ()) + ((("FINITE_EXTRUSION", 1),) if finite else ())
    return Variant("shadow_volume.vert", "shadow_volume.frag", defines)


MASK_VARIANT = Variant("shadow_volume.vert", "shadow_volume.frag", (("NO_EXTRUDE", 1),))


# -- shadow geometry (no GL) ---------------------------------------------------


@dataclass
class ShadowGeometry:
    name: str
    corner_vertex: np.ndarray  # (3F,) mesh vertex of each face corner; face f = corners 3f..3f+2
    planes: np.ndarray  # (F, 4) float64 object-space planes (n, d), n . x + d = 0
    quads: np.ndarray  # (E, 4) corners (b1, a1, a2, b2) of each edge's degenerate quad
    quad_faces: np.ndarray  # (E, 2) the faces (f1, f2) whose edges a1->b1, b2->a2 it joins
    closed: bool  # False: faces were doubled with the opposite winding
    side: np.ndarray  # (F,) +1 for the mesh's faces, -1 for their reversed copies
    mesh_vertices: int
    mesh_triangles: int

    @property
    def faces(self) -> int:
        return len(self.planes)

    @property
    def corners(self) -> int:
        return len(self.corner_vertex)

    def gpu_indices(self) -> np.ndarray:
        """Caps (every face) then the two triangles of every edge quad, uint32."""
        q = self.quads
        return np.concatenate([np.arange(self.corners), q[:, [0, 1, 2, 0, 2, 3]].ravel()]).astype(np.uint32)

    def size(self) -> dict:
        """Shadow geometry against the mesh (the paper: about three times)."""
        return {
            "mesh_vertices": self.mesh_vertices,
            "mesh_triangles": self.mesh_triangles,
            "shadow_vertices": self.corners,
            "cap_triangles": self.faces,
            "quad_triangles": 2 * len(self.quads),
            "closed": self.closed,
            "index_ratio": (self.faces + 2 * len(self.quads)) / max(self.mesh_triangles, 1),
            "vertex_ratio": self.corners / max(self.mesh_vertices, 1),
        }


def weld(positions: np.ndarray, tolerance: float) -> np.ndarray:
    """One id per distinct position (coordinates rounded to `tolerance`): the seam and pole
    duplicates of a lat-long sphere, the corners of a box's faces, become one vertex."""
    grid = np.round(np.asarray(positions, dtype=np.float64) / tolerance).astype(np.int64)
    return np.unique(grid, axis=0, return_inverse=True)[1].ravel()


def pair_half_edges(tri: np.ndarray):
    """Half-edge 3f + k runs tri[f, k] -> tri[f, k+1]. Returns (pairs (P, 2) of opposite
    half-edges of an edge shared by exactly two faces, the unpaired half-edges)."""
    u, v = tri.ravel(), np.roll(tri, -1, axis=1).ravel()
    key = np.minimum(u, v).astype(np.int64) * (int(tri.max()) + 1) + np.maximum(u, v)
    order = np.argsort(key, kind="stable")
    k = key[order]
    starts = np.flatnonzero(np.r_[True, k[1:] != k[:-1]])
    counts = np.diff(np.r_[starts, len(k)])
    h, g = order[starts[counts == 2]], order[starts[counts == 2] + 1]
    opposite = u[h] != u[g]
    pairs = np.stack([h[opposite], g[opposite]], 1)
    paired = np.zeros(len(u), dtype=bool)
    paired[pairs.ravel()] = True
    return pairs, np.flatnonzero(~paired)


def face_planes(corners: np.ndarray) -> np.ndarray:
    """(F, 3, 3) corner positions -> (F, 4) planes with unit normals along the CCW winding."""
    n = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    length = np.linalg.norm(n, axis=1, keepdims=True)
    n = np.where(length > 0, n / np.where(length > 0, length, 1), 0.0)
    return np.concatenate([n, -np.einsum("ij,ij->i", n, corners[:, 0])[:, None]], 1)


def build_geometry(mesh) -> ShadowGeometry:
    positions = mesh.positions.astype(np.float64)
    ids = weld(positions, WELD_TOLERANCE * max(mesh.sphere_radius, 1e-30))
    faces = mesh.indices.astype(np.int64)
    tri = ids[faces]
    keep = (tri[:, 0] != tri[:, 1]) & (tri[:, 1] != tri[:, 2]) & (tri[:, 2] != tri[:, 0])
    faces, tri = faces[keep], tri[keep]  # faces collapsed by the weld have no area
    pairs, unpaired = pair_half_edges(tri) if len(tri) else (np.zeros((0, 2), np.int64), [])
    closed = len(unpaired) == 0
    if not closed:
        # The two-sided shell: face F + f is face f wound the other way, corners (0, 2, 1).
        # Its half-edge 2 - k is half-edge k reversed (Everitt-Kilgard need only that every
        # half-edge meets its opposite once), so the shell is closed whatever the input.
        count = len(faces)
        rev = lambda h: 3 * (count + h // 3) + (2 - h % 3)
        pairs = np.concatenate([pairs, rev(pairs), np.stack([unpaired, rev(unpaired)], 1)])
        faces = np.concatenate([faces, faces[:, [0, 2, 1]]])
    side = np.where(np.arange(len(faces)) < len(tri), 1.0, -1.0)
    h, g = pairs[:, 0], pairs[:, 1]
    end = lambda e: 3 * (e // 3) + (e % 3 + 1) % 3
    return ShadowGeometry(
        mesh.name,
        faces.ravel(),
        face_planes(positions[faces]),
        np.stack([end(h), h, end(g), g], 1),
        np.stack([h // 3, g // 3], 1),
        closed,
        side,
        len(mesh.positions),
        mesh.triangle_count,
    )


def hull_geometry(mesh, per_part: bool = False) -> tuple:
    """(positions, ShadowGeometry) of the mesh's convex hull, or of the convex hull of each
    of its connected parts (`per_part`: a tree crown of several blobs keeps the gaps
    between them): closed casters with far fewer silhouette edges than a bumpy mesh
    (RenderOptions.volume_casters). A flat part keeps its own faces. Needs scipy (qhull,
    connected components), for this option only."""
    try:
        from scipy.sparse import coo_matrix
        from scipy.sparse.csgraph import connected_components
        from scipy.spatial import ConvexHull, QhullError
    except ImportError as exc:
        raise RuntimeError(f"RenderOptions.volume_casters needs scipy for hulls ({exc})") from exc
    points = np.asarray(mesh.positions, dtype=np.float64)
    tri = mesh.indices.reshape(-1, 3).astype(np.int64)
    parts = np.zeros(len(tri), dtype=np.int64)
    if per_part and len(tri):
        ids = weld(points, WELD_TOLERANCE * max(mesh.sphere_radius, 1e-30))[tri]  # faces sharing a position
        n = int(ids.max()) + 1
        edges = coo_matrix(
            (np.ones(2 * len(ids)), (np.r_[ids[:, 0], ids[:, 1]], np.r_[ids[:, 1], ids[:, 2]])), shape=(n, n)
        )
        parts = connected_components(edges, directed=False)[1][ids[:, 0]]
    positions: list[np.ndarray] = []
    faces: list[np.ndarray] = []
    offset = 0
    for part in np.unique(parts):
        part_tri = tri[parts == part]
        part_points = points[np.unique(part_tri)]
        try:
            hull = ConvexHull(part_points)
        except QhullError:  # flat (a plane, a card): the part stands for itself
            used, local = np.unique(part_tri, return_inverse=True)
            hull_points, hull_faces = points[used], local.reshape(-1, 3)
        else:
            hull_points, hull_faces = _wound_hull(part_points, hull)
        faces.append(hull_faces + offset)
        positions.append(hull_points)
        offset += len(hull_points)
    merged = np.concatenate(positions).astype(np.float32) if positions else mesh.positions
    proxy = MeshData(
        f"{mesh.name} (hulls)", merged, np.zeros_like(merged), np.concatenate(faces) if faces else mesh.indices, None
    )
    return merged, build_geometry(proxy)


def _wound_hull(points: np.ndarray, hull) -> tuple:
    """A qhull hull's vertices and triangles wound outward (qhull's facets are not)."""
    used, faces = np.unique(hull.simplices, return_inverse=True)
    faces = faces.reshape(-1, 3)
    corners = points[used][faces]
    normal = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    outward = np.einsum("ij,ij->i", normal, hull.equations[:, :3]) > 0
    return points[used], np.where(outward[:, None], faces, faces[:, [0, 2, 1]])


# -- per light and caster (no GL) ----------------------------------------------


def in_object(world: np.ndarray, point=None, direction=None) -> np.ndarray:
    """A world point (w = 1) or direction (w = 0) in an instance's object space, as a
    homogeneous vec4 for plane tests; negated under a mirroring world matrix, so that a
    face's front follows its winding in the world (and on screen)."""
    m3 = world[:3, :3]
    sign = 1.0 if np.linalg.det(m3) > 0 else -1.0
    if direction is not None:
        return sign * np.append(np.linalg.solve(m3, np.asarray(direction, dtype=np.float64)), 0.0)
    return sign * np.append(np.linalg.solve(m3, np.asarray(point, dtype=np.float64) - world[:3, 3]), 1.0)


def light_in_object(light, world: np.ndarray, mesh) -> tuple:
    """The light in the caster's object space (`in_object`) and the facing test's tolerance."""
    if light.type == "directional":
        towards = in_object(world, direction=-np.asarray(light.direction, dtype=np.float64))
        return towards, FACING_EPS * float(np.linalg.norm(towards[:3]))
    local = in_object(world, point=light.position)
    reach = float(np.linalg.norm(local[:3] * local[3] - mesh.sphere_center)) + mesh.sphere_radius  # w = +-1
    return local, FACING_EPS * reach


def facing(geometry: ShadowGeometry, light_object: np.ndarray, eps: float) -> np.ndarray:
    """Faces in front of the light (bool (F,)); the light on a face's plane counts as in front,
    so a light exactly at a vertex never extrudes that vertex (to a direction of length 0)."""
    return geometry.planes @ light_object >= -eps


def silhouette_triangles(geometry: ShadowGeometry, lit: np.ndarray, far_cap: bool) -> np.ndarray:
    """CPU path: the triangles of the silhouette quads (and of the cap at infinity), as
    indices into the doubled corner buffer (corner c kept, corner c + 3F sent to infinity)."""
    n = geometry.corners
    lit1, lit2 = lit[geometry.quad_faces[:, 0]], lit[geometry.quad_faces[:, 1]]
    edge = lit1 != lit2
    far = np.where(lit1[edge, None], [0, 0, n, n], [n, n, 0, 0])  # the unlit face's copy goes far
    q = geometry.quads[edge] + far
    parts = [q[:, [0, 1, 2, 0, 2, 3]].ravel()]
    if far_cap:
        parts.append(np.arange(n).reshape(-1, 3)[~lit].ravel() + n)
    return np.concatenate(parts).astype(np.uint32)


def seen_through(geometry: ShadowGeometry, eye_object: np.ndarray) -> np.ndarray:
    """Faces whose mesh face the prepass culls (turned away from the eye): bool (F,)."""
    return geometry.side * (geometry.planes @ eye_object) <= 0.0


def near_cap_triangles(geometry: ShadowGeometry, faces: np.ndarray) -> np.ndarray:
    """CPU path: the chosen (lit) faces, unextruded: the near cap."""
    return np.arange(geometry.corners).reshape(-1, 3)[faces].ravel().astype(np.uint32)


def caps_needed(geometry: ShadowGeometry, method: str) -> tuple:
    """(near cap: None, "all" or "seen through"; far cap: bool).

    z-fail counts what lies behind a pixel: both caps, whole. z-pass counts what lies in
    front of it, and where the prepass drew the mesh face it is either the visible surface
    itself or hides what lies behind: only lit faces whose mesh face is culled (turned away
    from the eye, seen through) count: the inside of an open mesh, or a reversed copy
    behind a face the eye sees from behind. A closed caster has none that the eye,
    outside it, can see through.
    """
    if method == "zfail":
        return "all", True
    return (None if geometry.closed else "seen through"), False


def camera_relative_light(light, eye) -> tuple:
    if light.type == "directional":
        return tuple(float(v) for v in (*np.asarray(light.direction, dtype=np.float64), 0.0))
    return tuple(float(v) for v in (*(np.asarray(light.position, dtype=np.float64) - eye), 1.0))


_SCISSORED_STATES: dict = {}  # (method, clamp, scissor) -> RenderState, made once


def scissored_volume_state(method: str, depth_clamp: bool, scissor) -> RenderState:
    """`stencil_volumes(method, depth_clamp)` with `scissor`: one record per rectangle, not a
    new one per caster and frame (the tracker then also skips it by identity)."""
    key = (method, depth_clamp, scissor)
    state = _SCISSORED_STATES.get(key)
    if state is None:
        if len(_SCISSORED_STATES) > 4096:
            _SCISSORED_STATES.clear()
        state = _SCISSORED_STATES[key] = stencil_volumes(method, depth_clamp).with_(scissor=scissor)
    return state


# -- planning (no GL) ----------------------------------------------------------------


def near_clip_volume(corners: np.ndarray, light):
    """The convex hull of the near-plane rectangle (its 4 world `corners`, View.near_corners)
    and the light (a ray from a point of the near rectangle to the light stays inside it):
    (outward planes (n, d), its finite points, the direction it runs to infinity in or
    None), or None when it is degenerate."""
    centre = corners.mean(axis=0)
    directional = light.type == "directional"
    towards = -np.asarray(light.direction, dtype=np.float64) if directional else light.position - centre
    normal = np.cross(corners[1] - corners[0], corners[3] - corners[0])
    normal /= np.linalg.norm(normal)
    side = float(normal @ towards)
    if abs(side) <= 1e-9 * np.linalg.norm(towards):
        return None
    near = np.append(-np.sign(side) * normal, np.sign(side) * normal @ corners[0])
    edges = np.roll(corners, -1, axis=0) - corners  # a -> b around the rectangle
    to_light = np.broadcast_to(towards, corners.shape) if directional else light.position - corners
    n = np.cross(edges, to_light)
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    n = np.where((np.einsum("ij,ij->i", n, centre - corners) > 0)[:, None], -n, n)
    sides = np.concatenate([n, -np.einsum("ij,ij->i", n, corners)[:, None]], axis=1)
    points = corners if directional else np.vstack([corners, light.position])
    return np.vstack([near, sides]), points, (towards if directional else None)


def hull_meets_boxes(hull, centres: np.ndarray, extents: np.ndarray) -> np.ndarray:
    """Conservative convex hull / box overlap for (N, 3) box centres and half extents:
    separating axes from the hull's faces and the boxes' (world) axes; touching counts as
    meeting. (N,) bool."""
    planes, points, towards = hull
    slack = 1e-7 * (1.0 + np.abs(centres) + extents)  # (N, 3)
    outside_face = np.any(
        centres @ planes[:, :3].T + planes[:, 3] > extents @ np.abs(planes[:, :3]).T + slack.max(axis=1)[:, None],
        axis=1,
    )
    lo, hi = points.min(axis=0), points.max(axis=0)
    if towards is not None:  # runs to infinity towards a directional light
        lo, hi = np.where(towards < 0, -np.inf, lo), np.where(towards > 0, np.inf, hi)
    outside_axis = np.any((lo > centres + extents + slack) | (hi < centres - extents - slack), axis=1)
    return ~(outside_face | outside_axis)


def choose_method(scene, view: View, light, casters, forced: str | None = None) -> str:
    """z-pass only when no caster's box meets the near-plane clip volume: then no volume
    reaches the near rectangle and the camera is outside all of them (`forced`: the
    RenderOptions.volume_method override)."""
    if forced:
        return forced
    hull = near_clip_volume(view.near_corners, light)
    if hull is None:
        return "zfail"
    centres, extents = instance_boxes(scene, casters)
    return "zfail" if bool(np.any(hull_meets_boxes(hull, centres, extents))) else "zpass"


def caster_methods(scene, view: View, light, casters) -> tuple:
    """`choose_method` per caster: z-fail only for the casters whose box meets the
    near-plane clip volume."""
    hull = near_clip_volume(view.near_corners, light)
    if hull is None:
        return tuple("zfail" for _ in casters)
    centres, extents = instance_boxes(scene, casters)
    return tuple("zfail" if meets else "zpass" for meets in hull_meets_boxes(hull, centres, extents))


def plan_light(request: ShadowRequest) -> ShadowPlan:
    """The light's stencil pass; its lighting pass then lights where stencil == 0.

    `request.casters` are already culled (inside the light's volume, and in the
    frustum or with a shadow that can reach it, paper 4.2.3)."""
    scene, options = request.scene, request.options
    light = scene.lights[request.light]
    path = options.volume_path
    methods: tuple = ()
    if options.volume_method == "per_caster":
        methods = caster_methods(scene, request.view, light, request.casters)
        method = "zpass" if methods and all(m == "zpass" for m in methods) else "zfail"
        methods = methods if len(set(methods)) > 1 else ()
    else:
        method = choose_method(scene, request.view, light, request.casters, options.volume_method)
    planes = finite_volumes(request, "zpass" if "zpass" in (method, *methods) else "zfail")
    volumes = StencilVolumesPass(
        f"shadow volumes: {light.name}",
        [Draw(i, volume_variant(path, plane is not None)) for i, plane in zip(request.casters, planes)],
        light=request.light,
        method=method,
        path=path,
        scissor=request.scissor,
        unshadowed=tuple(i for i in request.lit if not scene.instances[i].receive_shadows),
        casters_culled=sum(inst.cast_shadows for inst in scene.instances) - len(request.casters),
        caster_shape=options.volume_casters,
        extrusion_planes=planes if any(p is not None for p in planes) else (),
        caster_methods=methods,
        caster_scissors=caster_scissors(request),
    )
    band = terminator_volumes.band_receivers(request, mesh_closed)
    return ShadowPlan([volumes], stencil_lit_only=True, terminator_band=band)


def mesh_closed(mesh) -> bool:
    """Whether the mesh's shadow geometry is closed without doubling its faces, once per mesh."""
    closed = mesh.__dict__.get("_glrender_volume_closed")
    if closed is None:
        closed = mesh.__dict__["_glrender_volume_closed"] = build_geometry(mesh).closed
    return closed


# -- GL ---------------------------------------------------------------------------


class VolumeBuffers:
    """One caster mesh's shadow geometry on the GPU: corners kept (0..3F) and sent to
    infinity (3F..6F, CPU path), a static index buffer (GPU path), a stream one (CPU path)."""

    def __init__(self, ctx, geometry: ShadowGeometry, positions: np.ndarray):
        self.geometry = geometry
        corners = positions[geometry.corner_vertex].astype(np.float32)
        n = geometry.corners
        self.buffers = {
            "in_position": ctx.buffer(np.concatenate([corners, corners]).tobytes()),
            "in_plane": ctx.buffer(np.repeat(geometry.planes, 3, axis=0).astype(np.float32).tobytes()),
            "in_extrude": ctx.buffer(np.r_[np.zeros(n), np.ones(n)].astype(np.float32).tobytes()),
            "in_side": ctx.buffer(np.repeat(geometry.side, 3).astype(np.float32).tobytes()),
        }
        self.formats = {"in_position": "3f", "in_plane": "4f", "in_extrude": "1f", "in_side": "1f"}
        self.static = ctx.buffer(geometry.gpu_indices().tobytes())
        self.stream = ctx.buffer(reserve=4 * (3 * geometry.faces + 6 * len(geometry.quads)) or 4, dynamic=True)
        self.ctx = ctx
        self._vaos: dict[tuple[int, bool], moderngl.VertexArray] = {}  # by (program.glo, stream)
        self.cached: dict = {}  # (instance, light, caps) -> _CachedIndices

    def vao(self, program, stream: bool):
        key = (program.glo, stream)
        if key not in self._vaos:
            content = [(self.buffers[a], self.formats[a], a) for a in self.buffers if a in program]
            self._vaos[key] = self.ctx.vertex_array(
                program, content, self.stream if stream else self.static, index_element_size=4
            )
        return self._vaos[key]

    def draw_range(self, frame, program, first: int, count: int) -> int:
        """GPU path: `count` indices of the static buffer from `first`; returns triangles sent."""
        frame.submit(self.vao(program, False).render, moderngl.TRIANGLES, vertices=count, first=first)
        return count // 3

    def draw_indices(self, frame, program, indices: np.ndarray) -> int:
        """CPU path: the triangles chosen this frame."""
        if len(indices):
            frame.submit(self.stream.orphan)
            frame.submit(self.stream.write, indices.tobytes())
            frame.submit(self.vao(program, True).render, moderngl.TRIANGLES, vertices=len(indices))
        return len(indices) // 3

    def draw_cached(self, frame, program, slot, key, make, states) -> int:
        """CPU path, static casters and lights: the near cap and the sides of one (caster,
        light) kept in a GPU buffer while `key` (the light in object space, the caps) holds;
        `make()` gives them (near, sides) when it changes. Returns triangles sent."""
        entry = self.cached.get(slot)
        if entry is None or entry.key != key:
            near, sides = make()
            if entry is not None:
                entry.release()
            entry = self.cached[slot] = _CachedIndices(
                key, self.ctx.buffer(np.concatenate([near, sides]).tobytes() or b"\0\0\0\0"), len(near), len(sides)
            )
        vao = entry.vaos.get(program.glo)
        if vao is None:
            content = [(self.buffers[a], self.formats[a], a) for a in self.buffers if a in program]
            vao = entry.vaos[program.glo] = self.ctx.vertex_array(program, content, entry.buffer, index_element_size=4)
        for state, first, count in ((states[0], 0, entry.near), (states[1], entry.near, entry.sides)):
            if count:
                frame.state.apply(state)
                frame.submit(vao.render, moderngl.TRIANGLES, vertices=count, first=first)
        return (entry.near + entry.sides) // 3

    def release(self):
        for obj in (*self._vaos.values(), *self.buffers.values(), self.static, self.stream):
            obj.release()
        for entry in self.cached.values():
            entry.release()
        self.cached.clear()


@dataclass
class _CachedIndices:
    key: tuple
    buffer: moderngl.Buffer
    near: int
    sides: int
    vaos: dict = field(default_factory=dict)

    def release(self):
        for vao in self.vaos.values():
            vao.release()
        self.buffer.release()


class StencilVolumes:
    """The renderer's shadow-volume state: the shadow geometry of every caster mesh."""

    def __init__(self, renderer):
        self.renderer = renderer
        self._object_lights: dict = {}  # (instance, light) -> (where both are, light_in_object)
        self.volumes: dict = {}  # (mesh name, caster shape) -> VolumeBuffers, or None: nothing casts

    def volume(self, mesh_name: str, shape: str):
        """The shadow geometry of a caster mesh (or of its convex hull), built on first use."""
        key = (mesh_name, shape)
        if key not in self.volumes:
            mesh = self.renderer.scene.meshes[mesh_name]
            positions, geometry = mesh.positions, None
            if shape in ("convex_hull", "part_hulls"):
                positions, geometry = hull_geometry(mesh, per_part=shape == "part_hulls")
            else:
                geometry = build_geometry(mesh)
            self.volumes[key] = VolumeBuffers(self.renderer.ctx, geometry, positions) if geometry.faces else None
        return self.volumes[key]

    def run(self, frame, render_pass: StencilVolumesPass):
        light = frame.scene.lights[render_pass.light]
        method, path = render_pass.method, render_pass.path
        scissor = frame.scissor(render_pass.scissor)
        frame.state.apply(scissored_volume_state(method, False, scissor))
        stencil_only = frame.targets.depth_stencil_only if render_pass.without_color else None
        if stencil_only is not None:  # single sample: every frame target has this depth-stencil
            frame.state.use(stencil_only)  # and no colour buffer
        if render_pass.clear_stencil:  # else known 0 (shadow_masks.skip_known_clears)
            frame.state.clear(stencil=0, rect=scissor)  # the light's rectangle only
        planes = render_pass.extrusion_planes or (None,) * len(render_pass.draws)
        methods = render_pass.caster_methods or (method,) * len(render_pass.draws)
        rects = render_pass.caster_scissors or (render_pass.scissor,) * len(render_pass.draws)
        light_render = camera_relative_light(light, frame.view.eye)  # once per pass, not per caster
        triangles = sum(
            self.draw_volume(
                frame, draw, light, m, path, frame.scissor(rect), render_pass.caster_shape, plane, light_render
            )
            for draw, plane, m, rect in zip(render_pass.draws, planes, methods, rects)
            if rect is None or rect[2] * rect[3] > 0
        )
        self.unshadow(frame, render_pass.unshadowed, scissor)
        frame.stats["triangles"] += triangles
        frame.stats["lights"].setdefault(light.name, {}).update(
            {
                "method": method,
                "path": path,
                "scissor_area": rect_area(render_pass.scissor, frame.view.size),
                "casters_drawn": len(render_pass.draws),
                "casters_culled": render_pass.casters_culled,
                "shadow_triangles": triangles,
            }
        )

    def draw_volume(
        self, frame, draw, light, method, path, scissor, shape="exact", plane=None, light_render=None
    ) -> int:
        """One caster's volume; returns the triangles sent. The near cap is drawn without
        depth clamp: clamping changes how a face crossing the near or far plane is clipped,
        and with it the interpolated depth that must equal the prepass's bit for bit."""
        inst = frame.scene.instances[draw.instance]
        volume = self.volume(inst.mesh, shape)
        if volume is None:
            return 0
        geometry = volume.geometry
        program = frame.program(draw.variant)
        program["u_render_from_object"].write(frame.model_uniforms(draw.instance)[0])
        if light_render is None:
            light_render = camera_relative_light(light, frame.view.eye)
        frame.set_uniform(program, "u_light_render", light_render)
        if plane is not None:
            frame.set_uniform(program, "u_extrude_plane", render_plane(plane, frame.view.eye))
        light_object, eps = self.light_in_object(light, inst, frame.scene.meshes[inst.mesh])
        eye_object = in_object(inst.world, point=frame.view.eye) if path == "gpu" or not geometry.closed else None
        near_cap, far_cap = caps_needed(geometry, method)
        unclamped = scissored_volume_state(method, False, scissor)
        sides = scissored_volume_state(method, method == "zfail", scissor)
        frame.stats["draw_calls"] += 1 + (near_cap is not None) + (path == "gpu" and far_cap)
        if path == "cpu":
            eye_key = eye_object.tobytes() if near_cap == "seen through" and eye_object is not None else b""

            def make():
                lit = facing(geometry, light_object, eps)
                near = np.zeros(0, np.uint32)
                if near_cap:
                    faces = lit if near_cap == "all" else lit & seen_through(geometry, eye_object)
                    near = near_cap_triangles(geometry, faces)
                return near, silhouette_triangles(geometry, lit, far_cap)

            key = (light_object.tobytes(), eps, eye_key)
            slot = (draw.instance, light.name, near_cap, far_cap)
            return volume.draw_cached(frame, program, slot, key, make, (unclamped, sides))
        frame.set_uniform(program, "u_light_object", light_object)
        frame.set_uniform(program, "u_eye_object", eye_object)
        frame.set_uniform(program, "u_facing_eps", eps)
        caps, sent = 3 * geometry.faces, 0
        near_faces = FACES_LIT if near_cap == "all" else FACES_LIT_SEEN_THROUGH
        for faces, wanted, state in ((near_faces, near_cap, unclamped), (FACES_UNLIT, far_cap, sides)):
            if wanted:
                frame.state.apply(state)
                frame.set_uniform(program, "u_faces", faces)
                sent += volume.draw_range(frame, program, 0, caps)
        frame.state.apply(sides)
        frame.set_uniform(program, "u_faces", FACES_ALL)
        return sent + volume.draw_range(frame, program, caps, 6 * len(geometry.quads))

    def light_in_object(self, light, inst, mesh) -> tuple:
        """`light_in_object`, remembered while the instance and the light stay where they are."""
        where = light.position if light.type != "directional" else light.direction
        key = (inst.world.tobytes(), np.asarray(where, dtype=np.float64).tobytes(), light.type)
        slot = (id(inst), light.name)
        cached = self._object_lights.get(slot)
        if cached is None or cached[0] != key:
            cached = self._object_lights[slot] = (key, light_in_object(light, inst.world, mesh))
        return cached[1]

    @staticmethod
    def unshadow(frame, instances, scissor):
        """Receivers with receive_shadows off: stencil back to 0 where they are the visible surface."""
        if not instances:
            return
        frame.state.apply(UNSHADOW.with_(scissor=scissor))
        program = frame.program(MASK_VARIANT)
        for index in instances:
            program["u_render_from_object"].write(frame.model_uniforms(index)[0])
            frame.draw_mesh(index, program)

    def release(self):
        for volume in self.volumes.values():
            if volume is not None:
                volume.release()
        self.volumes.clear()
