"""The shadow terminator of smooth-shaded casters under stencil shadow volumes.

A facet turned from the light (geometric N.L < 0) is inside its own mesh's
volume, yet where its interpolated normal still faces the light (N.L > 0) the
smooth surface is lit: a stepped dark band before the terminator (terminator.py
is the shadow-map side). For a closed mesh the stencil count at a point is the
number of back faces f whose prism {y - t L: y in f, t >= 0} holds it (plus the
mesh's inside). The band faces B, back faces with a corner whose vertex normal
faces the light, are what a smooth surface would not count: the band pass

1. subtracts the prisms of B from the stencil (their first `band_depth`: the same
   surface is drawn again, reversed, for B moved that far from the light, see
   terminator_band.py): the faces of B as a near cap and
   their copies at infinity reversed, and the silhouette quads of the edges
   around B, those between B and the lit faces reversed (the same quads the
   volume pass drew, so they cancel exactly), those between B and the other
   back faces as the silhouette of "lit or B" (Everitt-Kilgard counts with the
   classification lit | B, which still contains every face that faces the light,
   so no count goes negative);
2. lights the band pixels (geometric N.L < 0 < N.L, `TERMINATOR_BAND` 2) where the
   stencil is then 0. The light's lighting pass lit all other pixels of these
   casters (`TERMINATOR_BAND` 1 drops the band there), so each pixel is lit once,
   by the same shading, and every count but the band faces' prisms stays: other
   objects' shadows on the band and the mesh's self-shadow from farther than an
   edge remain;
3. adds the prisms back, and clears the pixels it lit (marked in bit 7 of the
   stencil, the counts run in the low 7 bits meanwhile) to 0: the stencil ends 0
   exactly where the light lit, as after any light pass.

Meshes with terminator height 0 (flat, planes, boxes), open meshes, flat or Gouraud
shading and hull casters are left as they were: the same plan and image.
"""

from __future__ import annotations

import numpy as np

from .plan import Draw, LightingPass, ShadowPlan, ShadowRequest, StencilVolumesPass, TerminatorBandPass
from .terminator import mesh_terminator_height
from .variants import used_maps

BAND_DEFINE = "TERMINATOR_BAND"  # 1: the lighting pass leaves the band out; 2: only the band


def smooth_shaded(scene, index: int) -> bool:
    """Per-pixel shading with interpolated normals (not flat, not Gouraud, one-sided)."""
    inst = scene.instances[index]
    material = scene.materials[inst.material]
    maps = used_maps(material, scene.settings.features, scene.meshes[inst.mesh].uvs is not None)
    pixel = material.shading == "pixel" or ("normal" in maps and material.shading != "flat")
    return pixel and not getattr(material, "double_sided", False)


def band_receivers(request: ShadowRequest, closed) -> tuple:
    """The light's lit casters with a terminator band (with RenderOptions.volume_terminator
    "band"): smooth-shaded receivers whose mesh is closed (`closed(mesh)`) with a terminator
    height > 0, cast as themselves."""
    scene = request.scene
    if request.options.volume_terminator != "band" or request.options.volume_casters != "exact":
        return ()
    casters = set(request.casters)
    out = []
    for i in request.lit:
        inst = scene.instances[i]
        mesh = scene.meshes[inst.mesh]
        smooth = i in casters and inst.receive_shadows and smooth_shaded(scene, i)
        if smooth and mesh_terminator_height(mesh) > 0.0 and closed(mesh):
            out.append(i)
    return tuple(out)


def band_pass(scene, variants, shadow: ShadowPlan, lighting: LightingPass) -> TerminatorBandPass:
    """The pass after a stencil light's `lighting` pass that lights its casters' bands."""
    light = lighting.light_indices[0]
    volumes = next(p for p in shadow.passes if isinstance(p, StencilVolumesPass))
    band = {**shadow.receiver_defines, BAND_DEFINE: 2}
    draws = [Draw(i, variants.lighting(i, (scene.lights[light],), band)) for i in shadow.terminator_band]
    return TerminatorBandPass(
        f"terminator band: {scene.lights[light].name}",
        draws,
        light=light,
        method=volumes.method,
        scissor=lighting.scissor,
        sweeps=shadow.terminator_band,
    )


def band_faces(geometry, normals, positions, light_object, lit, height: float, eps: float) -> np.ndarray:
    """Back faces (not `lit`) with a corner whose vertex normal faces the light: bool (F,).

    `light_object` is the light in object space, unsigned (w = 1 a point, 0 a direction).
    At a point p = sum b_i v_i of a face, N.(l - p) = sum b_i (n_i.(l - v_i) + n_i.(v_i - p))
    and n_i.(v_i - p) is at most the terminator height: a corner within `height` of facing a
    point light is enough."""
    corner = geometry.corner_vertex.reshape(-1, 3)
    n = normals[corner]
    if light_object[3] == 0.0:
        faces_light = np.einsum("fci,i->fc", n, light_object[:3]) > -eps
    else:
        towards = light_object[:3] / light_object[3] - positions[corner]
        faces_light = np.einsum("fci,fci->fc", n, towards) > -height - eps
    return ~lit & faces_light.any(axis=1) & (geometry.side > 0)


def band_depth(mesh) -> float:
    """How far behind the band faces their prisms leave the count (object space): the
    mesh's longest edge, once per mesh."""
    depth = mesh.__dict__.get("_glrender_band_depth")
    if depth is None:
        tri = np.asarray(mesh.positions, dtype=np.float64)[mesh.indices.reshape(-1, 3)]
        edges = np.linalg.norm(np.roll(tri, -1, axis=1) - tri, axis=2)
        depth = mesh.__dict__["_glrender_band_depth"] = float(edges.max()) if len(tri) else 0.0
    return depth


def moved_away(positions: np.ndarray, light_object: np.ndarray, depth: float) -> np.ndarray:
    """Vertices moved `depth` along the light's rays, away from it (unsigned object-space light)."""
    if light_object[3] == 0.0:
        away = np.broadcast_to(-light_object[:3] / np.linalg.norm(light_object[:3]), positions.shape)
    else:
        away = positions - light_object[:3] / light_object[3]
        away = away / np.maximum(np.linalg.norm(away, axis=1, keepdims=True), 1e-30)
    return positions + depth * away


def sweep_triangles(geometry, lit: np.ndarray, band: np.ndarray, zfail: bool) -> tuple:
    """(near cap, the rest): indices into the doubled corner buffer (corner c kept, c + 3F at
    infinity) of the surface S(lit | band) - S(lit), whose count is minus the prisms of `band`."""
    n = geometry.corners
    f1, f2 = geometry.quad_faces[:, 0], geometry.quad_faces[:, 1]
    near_band = band[f1] | band[f2]  # the other edges are the same in both classifications

    def silhouette(classes):
        a, b = classes[f1[near_band]], classes[f2[near_band]]
        edge = a != b
        far = np.where(a[edge, None], [0, 0, n, n], [n, n, 0, 0])  # the unlit face's copy goes far
        return geometry.quads[near_band][edge] + far

    parts = [silhouette(lit | band)[:, [0, 1, 2, 0, 2, 3]].ravel(), silhouette(lit)[:, [0, 2, 1, 0, 3, 2]].ravel()]
    caps = np.arange(n).reshape(-1, 3)[band]
    near = caps.ravel() if zfail else np.zeros(0, np.int64)
    if zfail:
        parts.append((caps + n)[:, [0, 2, 1]].ravel())
    return near.astype(np.uint32), np.concatenate(parts).astype(np.uint32)
