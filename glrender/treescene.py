#!/usr/bin/env python3
"""Generate ``scenes/treescene.json`` and ``scenes/treescene/*.obj``.

A procedural stand-in for the paper's TreeScene (Appendix A: 16,280 triangles,
4 textures, 5 lights, bump mapping): a small, expensive environment in which
every object is largely visible from the camera.

- a ground: a shallow terrain grid, open (it does not cast shadows);
- three trees: trunk and branches as tapered, curved tubes (one closed body
  each), foliage as closed low-poly blobs (displaced icospheres);
- five rocks (displaced, squashed icospheres);
- exactly 4 textures as in the paper: bark colour + bark height (trunks;
  the rocks reuse the bark height as their bump map), leaves, ground colour
  (the ground has no height map);
- five coloured point lights with stencil shadow volumes;
- a 3/4 view camera at 640x480.

Every mesh except the ground is closed: after welding positions each edge is
shared by exactly two faces and every body winds outwards (checked with
trimesh before anything is written, and again on the written files). The
output is deterministic: the same seed gives byte-identical files.

Usage: ``python bench/treescene_gen.py [--out scenes] [--seed N]`` (a wrapper of
:func:`main`); `glrender bench` calls :func:`generate` into a cache folder when
it runs outside a checkout that holds ``scenes/treescene.json``.
"""

from __future__ import annotations

import argparse
import json
import math
import re
import sys
from pathlib import Path

import numpy as np

TARGET_TRIANGLES = 16280  # the paper's TreeScene
DEFAULT_SEED = 2004
SCENE_NAME = "treescene"
GROUND_SIZE = 20.0  # metres, square, centred on the origin

CAMERA = {
    "position": [9.0, 6.2, 10.0],
    "target": [0.0, 1.9, -0.8],
    "up": [0, 1, 0],
    "fov_y": 50,
    "near": 0.1,
    "far": 80,
}
WIDTH, HEIGHT = 640, 480

# x, z, height, scale, branches, trunk rings, crown icosphere subdivisions.
# Counts per tree: trunk 2*16*rings + 32, branch 2*8*6 + 16 = 112, crown 20*4^s,
# branch-end clumps 320 each; the ground grid takes the rest (36 x 45 cells).
TREES = [
    (-4.2, 3.0, 4.2, 1.00, 6, 12, 3),
    (0.3, -1.2, 3.8, 0.90, 6, 12, 3),
    (4.4, -4.6, 3.4, 0.80, 5, 11, 2),
]
TRUNK_SEGMENTS = 16
BRANCH_SEGMENTS, BRANCH_RINGS = 8, 6
ROCKS = 5


# --------------------------------------------------------------------------
# Mesh parts: welded positions + per-corner UVs and normals


class Part:
    """Triangles over welded positions, with UVs and normals per face corner."""

    def __init__(self, positions, faces, corner_uv, corner_normals):
        self.positions = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
        self.faces = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
        self.corner_uv = np.asarray(corner_uv, dtype=np.float64).reshape(-1, 3, 2)
        self.corner_normals = np.asarray(corner_normals, dtype=np.float64).reshape(-1, 3, 3)
        assert len(self.faces) == len(self.corner_uv) == len(self.corner_normals)

    @property
    def triangle_count(self) -> int:
        return len(self.faces)

    @staticmethod
    def merge(parts):
        offset, faces = 0, []
        for p in parts:
            faces.append(p.faces + offset)
            offset += len(p.positions)
        return Part(
            np.concatenate([p.positions for p in parts]),
            np.concatenate(faces),
            np.concatenate([p.corner_uv for p in parts]),
            np.concatenate([p.corner_normals for p in parts]),
        )


def _unit(v):
    v = np.asarray(v, dtype=np.float64)
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.maximum(n, 1e-12)


def smooth_normals(positions, faces):
    """Area-weighted vertex normals over `faces` (one smoothing group)."""
    a, b, c = (positions[faces[:, k]] for k in range(3))
    fn = np.cross(b - a, c - a)
    vn = np.zeros_like(positions)
    for k in range(3):
        np.add.at(vn, faces[:, k], fn)
    return _unit(vn)


def icosphere(subdivisions: int):
    """Unit icosphere: (vertices, faces) with outward CCW faces, deterministic order."""
    t = (1.0 + math.sqrt(5.0)) / 2.0
    verts = [
        (-1, t, 0),
        (1, t, 0),
        (-1, -t, 0),
        (1, -t, 0),
        (0, -1, t),
        (0, 1, t),
        (0, -1, -t),
        (0, 1, -t),
        (t, 0, -1),
        (t, 0, 1),
        (-t, 0, -1),
        (-t, 0, 1),
    ]
    faces = [
        (0, 11, 5),
        (0, 5, 1),
        (0, 1, 7),
        (0, 7, 10),
        (0, 10, 11),
        (1, 5, 9),
        (5, 11, 4),
        (11, 10, 2),
        (10, 7, 6),
        (7, 1, 8),
        (3, 9, 4),
        (3, 4, 2),
        (3, 2, 6),
        (3, 6, 8),
        (3, 8, 9),
        (4, 9, 5),
        (2, 4, 11),
        (6, 2, 10),
        (8, 6, 7),
        (9, 8, 1),
    ]
    points = [np.array(v, dtype=np.float64) / math.sqrt(1 + t * t) for v in verts]

    def mid(cache: dict, i: int, j: int) -> int:
        """The index of the unit midpoint of edge (i, j), appended to `points` once per subdivision."""
        key = (min(i, j), max(i, j))
        if key not in cache:
            points.append(_unit(points[i] + points[j]))
            cache[key] = len(points) - 1
        return cache[key]

    for _ in range(subdivisions):
        cache: dict = {}
        new_faces = []
        for a, b, c in faces:
            ab, bc, ca = mid(cache, a, b), mid(cache, b, c), mid(cache, c, a)
            new_faces += [(a, ab, ca), (b, bc, ab), (c, ca, bc), (ab, bc, ca)]
        faces = new_faces
    v = np.array(points)
    f = np.array(faces, dtype=np.int64)
    p0, p1, p2 = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    assert np.all(np.einsum("ij,ij->i", np.cross(p1 - p0, p2 - p0), p0 + p1 + p2) > 0)
    return v, f


def spherical_corner_uv(directions, faces, u_repeat=1.0, v_repeat=1.0):
    """Longitude/latitude UVs per face corner, seam-corrected (u continues past 1)."""
    d = _unit(directions)
    u = 0.5 + np.arctan2(d[:, 0], d[:, 2]) / (2.0 * math.pi)
    v = 0.5 + np.arcsin(np.clip(d[:, 1], -1.0, 1.0)) / math.pi
    cu = u[faces].copy()
    cv = v[faces]
    wrap = cu.max(axis=1) - cu.min(axis=1) > 0.5
    cu[wrap] = np.where(cu[wrap] < 0.5, cu[wrap] + 1.0, cu[wrap])
    pole = np.hypot(d[:, 0], d[:, 2])[faces] < 1e-9
    for k in range(3):  # a pole's longitude is the mean of its face's others
        rows = pole[:, k]
        if np.any(rows):
            others = [j for j in range(3) if j != k]
            cu[rows, k] = cu[rows][:, others].mean(axis=1)
    return np.stack([cu * u_repeat, cv * v_repeat], -1)


def blob(center, radius, scale, subdivisions, rng, roughness=0.18, lumps=7, u_repeat=2.0):
    """A closed, star-shaped displaced icosphere (foliage clump or rock)."""
    dirs, faces = icosphere(subdivisions)
    axes = _unit(rng.normal(size=(lumps, 3)))
    amps = rng.uniform(0.3, 1.0, lumps) * roughness / math.sqrt(lumps) * 2.0
    freqs = rng.uniform(2.0, 4.5, lumps)
    phases = rng.uniform(0.0, 2 * math.pi, lumps)
    disp = 1.0 + (amps * np.cos(freqs * (dirs @ axes.T) + phases)).sum(axis=1)
    assert disp.min() > 0.3
    pos = dirs * disp[:, None] * radius * np.asarray(scale) + np.asarray(center)
    normals = smooth_normals(pos, faces)
    return Part(pos, faces, spherical_corner_uv(dirs, faces, u_repeat, 1.0), normals[faces])


def tube(centers, radii, segments, u_repeat=1.0, tip_length=1.0):
    """A closed tapered tube along a polyline: side, flat start cap, conical tip.

    Ring frames are parallel-transported along the path; around a ring the
    vertex at angle a is c + r (sin a e1 + cos a e2) with (e1, t, e2) right
    handed, like the primitives' (x, y, z), so u runs around and v along the
    tube and (dP/du, dP/dv, N) is right-handed.
    """
    centers = np.asarray(centers, dtype=np.float64)
    radii = np.asarray(radii, dtype=np.float64)
    rings = len(centers)
    tang = np.gradient(centers, axis=0)
    tang = _unit(tang)
    ref = np.array([0.0, 0.0, 1.0]) if abs(tang[0, 1]) > 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = _unit(np.cross(tang[0], ref))
    frames = []
    for k in range(rings):
        e1 = _unit(e1 - np.dot(e1, tang[k]) * tang[k])
        frames.append((e1, np.cross(e1, tang[k])))
    ang = 2.0 * math.pi * np.arange(segments) / segments
    sa, ca = np.sin(ang), np.cos(ang)
    ring_pos = np.stack(
        [centers[k] + radii[k] * (sa[:, None] * frames[k][0] + ca[:, None] * frames[k][1]) for k in range(rings)]
    )  # (rings, S, 3)
    seg_len = np.linalg.norm(np.diff(centers, axis=0), axis=1)
    arc = np.concatenate([[0.0], np.cumsum(seg_len)])
    circumference = 2.0 * math.pi * float(radii.mean())
    vcoord = arc / circumference * u_repeat
    tip = centers[-1] + tang[-1] * radii[-1] * tip_length * 1.5
    start = centers[0]
    pos = np.concatenate([ring_pos.reshape(-1, 3), [start, tip]])
    i_start, i_tip = rings * segments, rings * segments + 1

    k, j = np.meshgrid(np.arange(rings - 1), np.arange(segments), indexing="ij")
    k, j = k.ravel(), j.ravel()
    jn = (j + 1) % segments
    lo, lo_n = k * segments + j, k * segments + jn
    hi, hi_n = (k + 1) * segments + j, (k + 1) * segments + jn
    side = np.concatenate([np.stack([hi, lo, lo_n], 1), np.stack([hi, lo_n, hi_n], 1)])
    uu = j / segments * u_repeat
    uu_n = (j + 1) / segments * u_repeat
    vl, vh = vcoord[k], vcoord[k + 1]
    side_uv = np.concatenate(
        [
            np.stack([np.stack([uu, vh], 1), np.stack([uu, vl], 1), np.stack([uu_n, vl], 1)], 1),
            np.stack([np.stack([uu, vh], 1), np.stack([uu_n, vl], 1), np.stack([uu_n, vh], 1)], 1),
        ]
    )
    side_n = smooth_normals(pos, side)[side]

    jj = np.arange(segments)
    jjn = (jj + 1) % segments
    cap = np.stack([np.full(segments, i_start), jjn, jj], 1)  # ring 0
    cap_uv = (
        np.stack(
            [
                np.tile([0.5, 0.5], (segments, 1)),
                np.stack([0.5 + 0.5 * np.sin(ang[jjn]), 0.5 + 0.5 * np.cos(ang[jjn])], 1),
                np.stack([0.5 + 0.5 * sa, 0.5 + 0.5 * ca], 1),
            ],
            1,
        )
        * 0.25
    )
    cap_n = np.broadcast_to(-tang[0], (segments, 3, 3))
    top = (rings - 1) * segments
    tip_f = np.stack([np.full(segments, i_tip), top + jj, top + jjn], 1)
    v_end = vcoord[-1]
    v_tip = v_end + radii[-1] * tip_length * 1.5 / circumference * u_repeat
    tip_uv = np.stack(
        [
            np.stack([(jj + 0.5) / segments * u_repeat, np.full(segments, v_tip)], 1),
            np.stack([jj / segments * u_repeat, np.full(segments, v_end)], 1),
            np.stack([(jj + 1) / segments * u_repeat, np.full(segments, v_end)], 1),
        ],
        1,
    )
    tip_n = smooth_normals(pos, tip_f)[tip_f]
    return Part(
        pos,
        np.concatenate([side, cap, tip_f]),
        np.concatenate([side_uv, cap_uv, tip_uv]),
        np.concatenate([side_n, cap_n, tip_n]),
    )


# --------------------------------------------------------------------------
# The scene


class Terrain:
    """A shallow, smooth height field: a few random plane waves."""

    def __init__(self, rng):
        self.k = rng.uniform(0.25, 0.7, 4)[:, None] * _unit(rng.normal(size=(4, 2)))
        self.amp = np.array([0.18, 0.1, 0.07, 0.04])
        self.phase = rng.uniform(0.0, 2 * math.pi, 4)

    def height(self, x, z):
        x, z = np.asarray(x, dtype=np.float64), np.asarray(z, dtype=np.float64)
        arg = np.multiply.outer(x, self.k[:, 0]) + np.multiply.outer(z, self.k[:, 1]) + self.phase
        return (self.amp * np.sin(arg)).sum(axis=-1)

    def gradient(self, x, z):
        x, z = np.asarray(x, dtype=np.float64), np.asarray(z, dtype=np.float64)
        arg = np.multiply.outer(x, self.k[:, 0]) + np.multiply.outer(z, self.k[:, 1]) + self.phase
        c = self.amp * np.cos(arg)
        return (c * self.k[:, 0]).sum(axis=-1), (c * self.k[:, 1]).sum(axis=-1)


def ground_part(terrain, nx, nz, size=GROUND_SIZE, tile=2.5):
    xs = np.linspace(-size / 2, size / 2, nx + 1)
    zs = np.linspace(-size / 2, size / 2, nz + 1)
    xx, zz = np.meshgrid(xs, zs, indexing="ij")  # i along x, j along z
    yy = terrain.height(xx, zz)
    pos = np.stack([xx, yy, zz], -1).reshape(-1, 3)
    gx, gz = terrain.gradient(xx, zz)
    nrm = _unit(np.stack([-gx, np.ones_like(gx), -gz], -1)).reshape(-1, 3)
    # u along +x, v along -z: (dP/du, dP/dv, N) right-handed with N up.
    uv = np.stack([(xx + size / 2) / tile, (size / 2 - zz) / tile], -1).reshape(-1, 2)
    i, j = np.meshgrid(np.arange(nx), np.arange(nz), indexing="ij")
    a = (i * (nz + 1) + j).ravel()
    b = a + (nz + 1)  # i + 1
    c = a + 1  # j + 1
    d = b + 1
    faces = np.concatenate([np.stack([a, c, b], 1), np.stack([b, c, d], 1)])
    return Part(pos, faces, uv[faces], nrm[faces])


def tree_parts(terrain, x, z, height, scale, n_branches, trunk_rings, crown_subdiv, rng):
    """(wood, foliage) parts of one tree, and its foliage blob spheres."""
    ground_y = float(terrain.height(x, z))
    lean_dir = _unit(np.array([rng.normal(), 0.0, rng.normal()]))
    lean = rng.uniform(0.15, 0.35) * scale
    r_base, r_top = 0.24 * scale, 0.09 * scale
    base = np.array([x, ground_y - 0.35, z])
    s = np.linspace(0.0, 1.0, trunk_rings + 1)
    side = np.cross(lean_dir, [0.0, 1.0, 0.0])
    trunk_len = height + 0.35

    def trunk_point(t):
        t = np.asarray(t, dtype=np.float64)
        return (
            base
            + np.multiply.outer(t * trunk_len, [0.0, 1.0, 0.0])
            + np.multiply.outer(lean * t**2, lean_dir)
            + np.multiply.outer(0.05 * scale * np.sin(t * 7.0), side)
        )

    def trunk_radius(t):
        return r_top + (r_base - r_top) * (1.0 - t) ** 1.3 + 0.12 * scale * (1.0 - t) ** 10

    centers = trunk_point(s)
    wood = [tube(centers, trunk_radius(s), TRUNK_SEGMENTS, u_repeat=1.0, tip_length=2.0)]
    crown_top = trunk_point(1.0)
    foliage = [blob(crown_top + [0.0, 0.45 * scale, 0.0], 1.25 * scale, (1.0, 0.85, 1.0), crown_subdiv, rng)]
    spheres = [(crown_top + [0.0, 0.45 * scale, 0.0], 1.25 * scale)]
    phi0 = rng.uniform(0.0, 2 * math.pi)
    for b in range(n_branches):
        f = 0.45 + 0.4 * (b + rng.uniform(0.0, 0.8)) / n_branches
        phi = phi0 + b * 2.39996 + rng.uniform(-0.3, 0.3)
        elev = math.radians(rng.uniform(22.0, 45.0))
        d = np.array([math.cos(elev) * math.sin(phi), math.sin(elev), math.cos(elev) * math.cos(phi)])
        length = rng.uniform(1.3, 2.0) * scale * (1.15 - 0.4 * f)
        bend = rng.uniform(0.15, 0.3)
        t = np.linspace(0.0, 1.0, BRANCH_RINGS + 1)
        p0 = trunk_point(f)
        centers = p0 + np.multiply.outer(t * length, d) + np.multiply.outer(bend * length * t**2, [0, 1, 0])
        r0 = 0.6 * trunk_radius(f)
        radii = r0 * (1.0 - 0.65 * t)
        wood.append(tube(centers, radii, BRANCH_SEGMENTS, u_repeat=1.0, tip_length=2.0))
        end_dir = _unit(centers[-1] - centers[-2])
        r_blob = rng.uniform(0.6, 0.8) * scale
        c = centers[-1] + end_dir * 0.35 * r_blob
        foliage.append(blob(c, r_blob, (1.0, 0.8, 1.0), 2, rng))
        spheres.append((c, r_blob))
    return Part.merge(wood), Part.merge(foliage), spheres


def place_rocks(terrain, rng, avoid, count=ROCKS):
    rocks, placed = [], []
    while len(rocks) < count:
        x, z = rng.uniform(-6.5, 6.5), rng.uniform(-6.5, 6.5)
        size = rng.uniform(0.35, 0.8)
        if any(math.hypot(x - ax, z - az) < ar + size + 0.4 for ax, az, ar in avoid + placed):
            continue
        y = float(terrain.height(x, z)) + 0.2 * size
        squash = (1.0, rng.uniform(0.5, 0.75), rng.uniform(0.7, 0.95))
        rot = rng.uniform(0.0, 2 * math.pi)
        part = blob((0.0, 0.0, 0.0), size, squash, 2, rng, roughness=0.22, lumps=9, u_repeat=2.0)
        c, s = math.cos(rot), math.sin(rot)
        rot_m = np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
        part = Part(part.positions @ rot_m.T + [x, y, z], part.faces, part.corner_uv, part.corner_normals @ rot_m.T)
        rocks.append(part)
        placed.append((x, z, size))
    return rocks


def ground_grid(triangles):
    """The most nearly square nx x nz grid with 2 nx nz == triangles (or closest)."""
    best = None
    for nx in range(8, 200):
        nz = max(round(triangles / (2 * nx)), 1)
        key = (abs(2 * nx * nz - triangles), abs(math.log(nx / nz)))
        if best is None or key < best[0]:
            best = (key, nx, nz)
    return best[1], best[2]


LIGHTS = [
    # name, position, colour, intensity
    ("key", [6.0, 7.5, 6.0], [1.0, 0.92, 0.78], 1.6),
    ("fill", [-7.5, 5.5, 5.5], [0.62, 0.72, 1.0], 1.1),
    ("back", [1.5, 6.5, -8.0], [1.0, 0.78, 0.62], 1.2),
    ("rim", [-5.5, 4.5, -5.5], [0.72, 1.0, 0.75], 0.9),
    ("top", [0.0, 8.5, 1.5], [1.0, 0.82, 0.95], 1.0),
]
LIGHT_RADIUS = 18.0


def scene_json(meshes):
    textures = {
        "bark": {"procedural": "bark", "size": 512},
        "bark_h": {"procedural": "bark-height", "size": 512},
        "leaves": {"procedural": "leaves", "size": 512},
        "ground": {"procedural": "ground", "size": 512},
    }  # exactly the paper's 4 textures (Appendix A): bark colour + height, leaves, ground
    materials = {
        "bark": {
            "model": "blinn-phong",
            "shading": "pixel",
            "diffuse": [0.9, 0.88, 0.85],
            "specular": [0.08, 0.08, 0.08],
            "shininess": 12,
            "diffuse_map": "bark",
            "height_map": "bark_h",
            "bump_scale": 2.0,
        },
        "leaves": {
            "model": "blinn-phong",
            "shading": "pixel",
            "diffuse": [0.9, 0.95, 0.85],
            "specular": [0.2, 0.22, 0.18],
            "shininess": 24,
            "diffuse_map": "leaves",
        },
        "ground": {
            "model": "blinn-phong",
            "shading": "pixel",
            "diffuse": [0.9, 0.9, 0.88],
            "specular": [0.04, 0.04, 0.04],
            "shininess": 8,
            "diffuse_map": "ground",
        },
        "rock": {
            "model": "blinn-phong",
            "shading": "pixel",
            "diffuse": [0.46, 0.44, 0.41],
            "specular": [0.15, 0.15, 0.15],
            "shininess": 20,
            "height_map": "bark_h",
            "bump_scale": 1.5,
        },
    }
    mesh_entries, nodes = {}, []
    for name, (material, _part) in meshes.items():
        mesh_entries[name] = {"file": f"{SCENE_NAME}/{name}.obj"}
        node = {"name": name, "mesh": name, "material": material}
        if name == "ground":
            node["cast_shadows"] = False
        nodes.append(node)
    for name, pos, color, intensity in LIGHTS:
        nodes.append(
            {
                "name": f"light_{name}",
                "translation": pos,
                "light": {
                    "type": "point",
                    "color": color,
                    "intensity": intensity,
                    "radius": LIGHT_RADIUS,
                    "attenuation": [1.0, 0.0, 0.02],
                    "shadows": "volume",
                },
            }
        )
    return {
        "format": "glrender-scene/1",
        "settings": {
            "width": WIDTH,
            "height": HEIGHT,
            "samples": 1,
            "background": [0.03, 0.04, 0.06],
            "ambient": [0.05, 0.05, 0.05],
            "features": {"texturing": "bump", "shadows": True, "culling": True, "vertex_data": "static"},
        },
        "camera": CAMERA,
        "textures": textures,
        "materials": materials,
        "meshes": mesh_entries,
        "nodes": nodes,
    }


def build(seed=DEFAULT_SEED):
    """All meshes in order: {name: (material, Part)}."""
    rng = np.random.default_rng(seed)
    terrain = Terrain(rng)
    meshes, avoid = {}, []
    for i, (x, z, h, scale, nb, rings, crown) in enumerate(TREES, start=1):
        wood, foliage, _spheres = tree_parts(terrain, x, z, h, scale, nb, rings, crown, rng)
        meshes[f"trunk{i}"] = ("bark", wood)
        meshes[f"foliage{i}"] = ("leaves", foliage)
        avoid.append((x, z, 0.6 * scale))
    for i, rock in enumerate(place_rocks(terrain, rng, avoid), start=1):
        meshes[f"rock{i}"] = ("rock", rock)
    others = sum(p.triangle_count for _, p in meshes.values())
    nx, nz = ground_grid(TARGET_TRIANGLES - others)
    return {"ground": ("ground", ground_part(terrain, nx, nz)), **meshes}


# --------------------------------------------------------------------------
# Checks and output


def _fmt(values) -> list:
    """Five significant digits, tiny values snapped to zero, no '-0'."""
    out = []
    for v in np.round(np.asarray(values, dtype=np.float64).ravel(), 5):
        s = f"{v:.5g}"
        out.append("0" if s in ("-0", "0") else s)
    return out


def obj_text(name, part, header) -> str:
    lines = [f"# {header}", f"# {name}: {part.triangle_count} triangles"]
    p = _fmt(part.positions)
    lines += [f"v {p[i]} {p[i + 1]} {p[i + 2]}" for i in range(0, len(p), 3)]
    uv_s = _fmt(part.corner_uv)
    uv_keys = [f"{uv_s[i]} {uv_s[i + 1]}" for i in range(0, len(uv_s), 2)]
    n_s = _fmt(_unit(part.corner_normals.reshape(-1, 3)))
    n_keys = [f"{n_s[i]} {n_s[i + 1]} {n_s[i + 2]}" for i in range(0, len(n_s), 3)]
    uv_index: dict[str, int] = {}
    n_index: dict[str, int] = {}
    for k in uv_keys:
        uv_index.setdefault(k, len(uv_index) + 1)
    for k in n_keys:
        n_index.setdefault(k, len(n_index) + 1)
    lines += [f"vt {k}" for k in uv_index]
    lines += [f"vn {k}" for k in n_index]
    for f in range(part.triangle_count):
        corners = []
        for c in range(3):
            ci = 3 * f + c
            corners.append(f"{part.faces[f, c] + 1}/{uv_index[uv_keys[ci]]}/{n_index[n_keys[ci]]}")
        lines.append("f " + " ".join(corners))
    return "\n".join(lines) + "\n"


def check_closed(label, vertices, faces):
    """Raise unless the welded mesh is watertight, consistently and outward wound."""
    import trimesh

    mesh = trimesh.Trimesh(np.asarray(vertices, dtype=np.float64), np.asarray(faces), process=True)
    problems = []
    if not mesh.is_watertight:
        problems.append("not watertight")
    if not mesh.is_winding_consistent:
        problems.append("inconsistent winding")
    for k, body in enumerate(mesh.split(only_watertight=False)):
        if body.volume <= 0.0:
            problems.append(f"body {k} winds inwards (volume {body.volume:.4g})")
    if problems:
        raise AssertionError(f"{label}: " + ", ".join(problems))


def check_framing(scene, meshes):
    """Every caster lies inside the camera's view (with a margin)."""
    from glrender.scene import Camera

    cam = Camera(
        position=tuple(CAMERA["position"]),
        target=tuple(CAMERA["target"]),
        up=tuple(CAMERA["up"]),
        fov_y=CAMERA["fov_y"],
        near=CAMERA["near"],
        far=CAMERA["far"],
    )
    m = cam.projection_matrix(WIDTH / HEIGHT) @ cam.view_matrix()
    for name, (_mat, part) in meshes.items():
        if name == "ground":
            continue
        p = np.c_[part.positions, np.ones(len(part.positions))] @ m.T
        ndc = p[:, :3] / p[:, 3:4]
        if not (np.all(p[:, 3] > 0) and np.abs(ndc[:, :2]).max() < 0.97):
            raise AssertionError(f"{name} is not inside the camera's view (|ndc| max {np.abs(ndc[:, :2]).max():.3f})")


def check_lights(meshes):
    for name, pos, _c, _i in LIGHTS:
        for mesh, (_m, part) in meshes.items():
            lo, hi = part.positions.min(axis=0) - 0.3, part.positions.max(axis=0) + 0.3
            if mesh != "ground" and np.all(np.asarray(pos) > lo) and np.all(np.asarray(pos) < hi):
                raise AssertionError(f"light {name} is inside the bounds of {mesh}")


def _json_text(obj) -> str:
    text = json.dumps(obj, indent=2)
    # Put short lists of numbers on one line.
    return (
        re.sub(
            r"\[\s+([-0-9.eE,\s]+?)\s+\]",
            lambda m: "[" + ", ".join(x.strip() for x in m.group(1).split(",")) + "]",
            text,
        )
        + "\n"
    )


def generate(out="scenes", seed=DEFAULT_SEED, verbose=False) -> dict:
    """Write ``<out>/treescene.json`` and ``<out>/treescene/*.obj``; return triangle counts."""
    out = Path(out)
    meshes = build(seed)
    for name, (_m, part) in meshes.items():
        if name != "ground":
            check_closed(name, part.positions, part.faces)
    scene = scene_json(meshes)
    check_framing(scene, meshes)
    check_lights(meshes)
    counts = {name: part.triangle_count for name, (_m, part) in meshes.items()}
    total = sum(counts.values())
    if abs(total - TARGET_TRIANGLES) > 0.01 * TARGET_TRIANGLES:
        raise AssertionError(f"{total} triangles, not within 1% of {TARGET_TRIANGLES}")

    mesh_dir = out / SCENE_NAME
    mesh_dir.mkdir(parents=True, exist_ok=True)
    header = f"glrender TreeScene, generated by bench/treescene_gen.py (seed {seed}); do not edit"
    for name, (_m, part) in meshes.items():
        path = mesh_dir / f"{name}.obj"
        path.write_text(obj_text(name, part, header), encoding="utf-8", newline="\n")
    (out / f"{SCENE_NAME}.json").write_text(_json_text(scene), encoding="utf-8", newline="\n")

    # Check what was written, as the renderer will read it.
    from glrender.geometry import load_mesh_file

    for name, (_m, part) in meshes.items():
        data = load_mesh_file(name, mesh_dir / f"{name}.obj")
        if data.uvs is None or data.triangle_count != part.triangle_count:
            raise AssertionError(f"{name}.obj does not read back with its UVs and {part.triangle_count} faces")
        if name != "ground":
            check_closed(f"{name}.obj", data.positions, data.indices)
    if verbose:
        for name, n in counts.items():
            print(f"{name:10s} {n:6d} triangles")
        print(f"{'total':10s} {total:6d} triangles (target {TARGET_TRIANGLES})")
    return {"meshes": counts, "total": total}


def main(argv=None, default_out="scenes") -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=str(default_out), help=f"output folder (default: {default_out})")
    parser.add_argument("--seed", type=int, default=DEFAULT_SEED)
    args = parser.parse_args(argv)
    generate(args.out, args.seed, verbose=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
