"""Independent CPU references for checking GPU images: numpy + trimesh, no GL.

Written from ``docs/lighting.md`` (units, BRDF terms, guards), not from the
GLSL. Every image is float64, shaped (H, W, ...), TOP ROW FIRST as in PNG; the
centre of pixel (row i, col j) is at NDC ``x = (j + .5) / W * 2 - 1``,
``y = 1 - (i + .5) / H * 2``. The vector functions (``light_vectors``,
``brdf_term``) take any leading shape ``(..., 3)``.

Ray casting uses trimesh's rtree intersector (``RayMeshIntersector``) on the
instances in world space. To keep it usable at image sizes, each instance has
its own intersector and only the rays that meet its world bounding sphere are
sent to it; the faces are numbered as in one combined mesh (instances in scene
order), with a face -> instance map.
"""

from __future__ import annotations

import math

import numpy as np
import trimesh
from scipy import ndimage
from trimesh.ray.ray_triangle import RayMeshIntersector

_CHUNK = 1 << 16  # rays per trimesh query (bounds the candidate arrays)


# ---------------------------------------------------------------- small helpers


def _dot(a, b):
    return np.einsum("...i,...i->...", a, b)


def _normalize(v, fallback=None):
    """Unit rows; rows shorter than 1e-12 become `fallback` (or stay zero)."""
    v = np.asarray(v, dtype=np.float64)
    length = np.linalg.norm(v, axis=-1, keepdims=True)
    out = v / np.where(length > 1e-12, length, 1.0)
    if fallback is not None:
        out = np.where(length > 1e-12, out, np.broadcast_to(fallback, out.shape))
    return out


def pixel_ndc(width, height):
    """NDC (x, y) of every pixel centre, each (H, W), top row first."""
    x = (np.arange(width) + 0.5) / width * 2.0 - 1.0
    y = 1.0 - (np.arange(height) + 0.5) / height * 2.0
    return np.meshgrid(x, y)


# ---------------------------------------------------------------- camera


def camera_rays(camera, width, height):
    """Eye rays of the look-at perspective camera: (origins, unit directions), each (H, W, 3)."""
    x, y = pixel_ndc(width, height)
    tan_half = math.tan(math.radians(camera.fov_y) / 2.0)
    # Eye space: x_ndc = (f / aspect) x_e / -z_e, y_ndc = f y_e / -z_e, f = 1 / tan(fov/2).
    eye = np.stack([x * tan_half * (width / height), y * tan_half, -np.ones_like(x)], -1)
    rot = camera.view_matrix()[:3, :3]  # world -> eye rotation; eye -> world is its transpose
    dirs = _normalize(eye @ rot)
    origins = np.broadcast_to(np.asarray(camera.position, dtype=np.float64), dirs.shape).copy()
    return origins, dirs


def _view_proj(camera, width, height):
    return camera.projection_matrix(width / height) @ camera.view_matrix()


def project_to_window(camera, width, height, points):
    """World points (..., 3) -> (row, col, window depth), fractional pixel coordinates (centre = integer)."""
    clip = np.concatenate([points, np.ones(points.shape[:-1] + (1,))], -1) @ _view_proj(camera, width, height).T
    with np.errstate(divide="ignore", invalid="ignore"):
        ndc = clip[..., :3] / clip[..., 3:]
    col = (ndc[..., 0] + 1.0) / 2.0 * width - 0.5
    row = (1.0 - ndc[..., 1]) / 2.0 * height - 0.5
    return row, col, ndc[..., 2] * 0.5 + 0.5


def depth_to_world(depth, camera, width, height):
    """Unproject a window-depth image (H, W) in [0, 1], top row first, to world positions (H, W, 3).

    Depth 1 on an infinite-far camera unprojects to infinity (inf/nan); mask it with ``depth < 1``.
    """
    x, y = pixel_ndc(width, height)
    ndc = np.stack([x, y, 2.0 * np.asarray(depth, dtype=np.float64) - 1.0, np.ones_like(x)], -1)
    world = ndc @ np.linalg.inv(_view_proj(camera, width, height)).T
    with np.errstate(divide="ignore", invalid="ignore"):
        return world[..., :3] / world[..., 3:]


# ---------------------------------------------------------------- analytic primitives


def intersect_sphere(origins, dirs, center, radius):
    """Nearest positive ray parameter t of a sphere, inf for a miss (same shape as origins[..., 0])."""
    oc = origins - np.asarray(center, dtype=np.float64)
    a = _dot(dirs, dirs)
    b = _dot(oc, dirs)
    c = _dot(oc, oc) - radius * radius
    disc = b * b - a * c
    root = np.sqrt(np.maximum(disc, 0.0))
    t0, t1 = (-b - root) / a, (-b + root) / a
    t = np.where(t0 > 0.0, t0, np.where(t1 > 0.0, t1, np.inf))
    return np.where(disc >= 0.0, t, np.inf)


def plane_from_world(world, size):
    """The `plane` primitive (size [w, d] on local XZ, normal +Y) under `world`:
    (point, unit normal, half_extents, axes) for :func:`intersect_plane`."""
    world = np.asarray(world, dtype=np.float64)
    normal = _normalize(np.linalg.inv(world[:3, :3]).T @ np.array([0.0, 1.0, 0.0]))
    axes = np.stack([world[:3, 0], world[:3, 2]])  # images of local X and Z (not unit)
    return world[:3, 3].copy(), normal, np.asarray(size, dtype=np.float64) / 2.0, axes


def intersect_plane(origins, dirs, point, normal, half_extents=None, axes=None, *, world=None, size=None):
    """Ray parameter t (> 0, inf for a miss) of a two-sided plane.

    With `half_extents` and `axes` (2, 3) the plane is the parallelogram
    ``point + u axes[0] + v axes[1]``, ``|u| <= half_extents[0]``, ``|v| <= half_extents[1]``
    (axes need not be unit). ``world=M, size=[w, d]`` instead describes a `plane` primitive
    instance (see :func:`plane_from_world`); `point` and `normal` are then ignored.
    """
    if world is not None:
        point, normal, half_extents, axes = plane_from_world(world, size)
    point, normal = np.asarray(point, dtype=np.float64), np.asarray(normal, dtype=np.float64)
    denom = _dot(dirs, normal)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = _dot(point - origins, normal) / denom
    ok = (np.abs(denom) > 1e-12) & (t > 0.0)
    if half_extents is not None:
        axes = np.asarray(axes, dtype=np.float64)
        q = origins + np.where(ok, t, 0.0)[..., None] * dirs - point
        coords = (q @ axes.T) @ np.linalg.inv(axes @ axes.T).T  # solve q = u a0 + v a1 (Gram matrix)
        ok &= np.all(np.abs(coords) <= np.asarray(half_extents) * (1 + 1e-12), axis=-1)
    return np.where(ok, t, np.inf)


# ---------------------------------------------------------------- trimesh ray casting


class _World:
    """The scene's instances in world space, faces numbered as one combined mesh."""

    def __init__(self, scene, only=None):
        self.parts = []  # (instance index, face offset, Trimesh, sphere centre, sphere radius)
        tri_pos, tri_nrm, face_n, face_inst = [], [], [], []
        offset = 0
        for k, inst in enumerate(scene.instances):
            if only is not None and not only(inst):
                continue
            mesh = scene.meshes[inst.mesh]
            w, nm = np.asarray(inst.world, dtype=np.float64), inst.normal_matrix
            local = mesh.positions.astype(np.float64)
            pos = local @ w[:3, :3].T + w[:3, 3]
            faces = mesh.indices.astype(np.int64)
            tm = trimesh.Trimesh(pos, faces, process=False, validate=False)
            lo, hi = pos.min(0), pos.max(0)
            centre = (lo + hi) / 2.0
            radius = float(np.linalg.norm(pos - centre, axis=1).max()) * (1 + 1e-9) + 1e-9
            self.parts.append((k, offset, tm, centre, radius))
            tri_pos.append(pos[faces])
            tri_nrm.append((mesh.normals.astype(np.float64) @ nm.T)[faces])  # not renormalised per vertex
            lf = local[faces]
            face_n.append(_normalize(np.cross(lf[:, 1] - lf[:, 0], lf[:, 2] - lf[:, 0]) @ nm.T))
            face_inst.append(np.full(len(faces), k))
            offset += len(faces)
        cat = lambda xs, shape: np.concatenate(xs) if xs else np.zeros(shape)
        self.tri_pos, self.tri_nrm = cat(tri_pos, (0, 3, 3)), cat(tri_nrm, (0, 3, 3))
        self.face_normal = cat(face_n, (0, 3))
        self.face_instance = cat(face_inst, (0,)).astype(np.int64)
        self.extent = float(np.linalg.norm(np.ptp(self.tri_pos.reshape(-1, 3), axis=0))) if offset else 1.0

    def nearest(self, origins, dirs, tmin=0.0, tmax=np.inf, cull_backfaces=False):
        """Nearest hit with tmin < t < tmax of each ray (n, 3): (t with inf for none, global face or -1).

        `cull_backfaces` ignores faces whose world winding (CCW = front) faces away from the ray.
        """
        n = len(origins)
        tmin, tmax = np.broadcast_to(tmin, (n,)), np.broadcast_to(tmax, (n,))
        best_t, best_f = np.full(n, np.inf), np.full(n, -1, dtype=np.int64)
        for _k, offset, tm, centre, radius in self.parts:
            # Cull: only rays whose [tmin, tmax] segment meets the bounding sphere.
            oc = origins - centre
            b = _dot(oc, dirs)
            disc = b * b - _dot(dirs, dirs) * (_dot(oc, oc) - radius * radius)
            root = np.sqrt(np.maximum(disc, 0.0))
            rays = np.flatnonzero((disc >= 0) & (-b + root > tmin) & (-b - root < np.minimum(tmax, best_t)))
            if len(rays) == 0:
                continue
            inter = RayMeshIntersector(tm)
            for lo in range(0, len(rays), _CHUNK):
                r = rays[lo : lo + _CHUNK]
                tri, ri = inter.intersects_id(origins[r], dirs[r], multiple_hits=True)
                if len(tri) == 0:
                    continue
                ray = r[ri]
                fn = tm.face_normals[tri]
                with np.errstate(divide="ignore", invalid="ignore"):
                    t = _dot(tm.triangles[tri][:, 0] - origins[ray], fn) / _dot(dirs[ray], fn)
                keep = (t > tmin[ray]) & (t < tmax[ray]) & (t < best_t[ray])
                if cull_backfaces:
                    keep &= _dot(dirs[ray], fn) < 0.0
                ray, t, face = ray[keep], t[keep], tri[keep] + offset
                order = np.lexsort((t, ray))  # first (nearest) hit per ray
                ray, t, face = ray[order], t[order], face[order]
                first = np.unique(ray, return_index=True)[1]
                ray, t, face = ray[first], t[first], face[first]
                closer = t < best_t[ray]
                best_t[ray[closer]], best_f[ray[closer]] = t[closer], face[closer]
        return best_t, best_f

    def surface(self, points, face):
        """Barycentrics, interpolated unit normal and geometric normal at points on faces (n, 3)."""
        bary = trimesh.triangles.points_to_barycentric(self.tri_pos[face], points)
        geo = self.face_normal[face]
        smooth = _normalize(np.einsum("nk,nki->ni", bary, self.tri_nrm[face]), fallback=geo)
        return bary, smooth, geo


def raycast_instances(scene, width, height, cull_backfaces=False):
    """First hit of every eye ray against every instance (world space), clipped to [near, far] eye depth.

    Faces are two-sided unless `cull_backfaces` (then clockwise-seen faces are skipped, as GL culling).

    Returns a dict of (H, W[, 3]) float64 arrays: ``t`` (inf for a miss), ``position``,
    ``normal`` (barycentric interpolation of the world vertex normals, normalised),
    ``geometric_normal`` (face normal through the normal matrix), ``barycentric``,
    ``depth`` (window depth), ``face`` (index in the combined mesh, -1) and
    ``instance`` (index into scene.instances, -1 for a miss). Misses hold NaN vectors.
    """
    cam = scene.camera
    origins, dirs = camera_rays(cam, width, height)
    o, d = origins.reshape(-1, 3), dirs.reshape(-1, 3)
    forward = _normalize(np.asarray(cam.target, float) - np.asarray(cam.position, float))
    along = d @ forward  # eye depth per unit t
    world = _World(scene)
    t, face = world.nearest(o, d, cam.near / along, cam.far / along, cull_backfaces)
    return hit_record(world, cam, width, height, o, d, t, face)


def hit_record(world, cam, width, height, origins, dirs, t, face) -> dict:
    """`raycast_instances`' result from each pixel ray's (origins, dirs) hit distance `t` and
    face (-1: none): the surface there (position, normals, barycentrics), its instance and
    window depth, as (H, W[, 3]) arrays."""
    hit = face >= 0
    n = len(origins)
    pos, normal, geo, bary = (np.full((n, 3), np.nan) for _ in range(4))
    pos[hit] = origins[hit] + t[hit, None] * dirs[hit]
    if hit.any():
        bary[hit], normal[hit], geo[hit] = world.surface(pos[hit], face[hit])
    instance = np.where(hit, world.face_instance[np.maximum(face, 0)] if len(world.face_instance) else -1, -1)
    depth = np.where(hit, project_to_window(cam, width, height, np.where(hit[:, None], pos, 0.0))[2], 1.0)
    shape = (height, width)
    return {
        "t": t.reshape(shape),
        "position": pos.reshape(shape + (3,)),
        "normal": normal.reshape(shape + (3,)),
        "geometric_normal": geo.reshape(shape + (3,)),
        "barycentric": bary.reshape(shape + (3,)),
        "depth": depth.reshape(shape),
        "face": face.reshape(shape),
        "instance": instance.reshape(shape),
    }


# ---------------------------------------------------------------- lights


def _smoothstep(e0, e1, x):
    """GLSL smoothstep, 3t^2 - 2t^3; a hard step at e0 when e0 >= e1."""
    if e1 <= e0:
        return (x >= e0).astype(np.float64)
    t = np.clip((x - e0) / (e1 - e0), 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


def light_vectors(light, positions, normals=None):
    """(L unit (..., 3), scale (...)) for surface points; ``scale = intensity * attenuation * spot``.

    The light's colour is NOT included: one light adds ``color * scale * term``.
    A light at the point (d = 0) gives L = `normals` (or 0 without them), per the doc's guard.
    """
    positions = np.asarray(positions, dtype=np.float64)
    shape = positions.shape[:-1]
    if light.type == "directional":
        L = np.broadcast_to(_normalize(-np.asarray(light.direction, float)), positions.shape).copy()
        return L, np.full(shape, float(light.intensity))
    v = np.asarray(light.position, float) - positions
    d = np.linalg.norm(v, axis=-1)
    L = _normalize(v, fallback=np.zeros(3) if normals is None else normals)
    # window(d) = clamp(1 - (d/r)^4, 0, 1)^2, zero at and beyond r, 1 for r = inf.
    r = float(light.radius)
    if math.isinf(r):
        window = np.ones(shape)
    else:
        window = np.where(d < r, np.clip(1.0 - (d / max(r, 1e-300)) ** 4, 0.0, 1.0) ** 2, 0.0)
    kc, kl, kq = (float(k) for k in light.attenuation)
    attenuation = window / np.maximum(kc + kl * d + kq * d * d, 1e-4)  # denominator >= 1e-4
    spot = np.ones(shape)
    if light.type == "spot":
        # smoothstep(cos(outer), cos(inner), dot(-L, axis)), glTF half-angles from the axis.
        axis = _normalize(np.asarray(light.direction, float))
        spot = _smoothstep(
            math.cos(math.radians(light.outer_angle)), math.cos(math.radians(light.inner_angle)), _dot(-L, axis)
        )
    return L, float(light.intensity) * attenuation * spot


# ---------------------------------------------------------------- BRDF terms


def _alpha(roughness):
    return max(float(roughness), 0.02) ** 2  # alpha = max(roughness, 0.02)^2


def distribution_term(NH, roughness, distribution="ggx"):
    """Microfacet D(N.H) of cook-torrance (normalised: integral of D N.H over the hemisphere = 1)."""
    a2 = _alpha(roughness) ** 2
    NH = np.clip(NH, 0.0, 1.0)
    if distribution == "beckmann":
        # exp((NH^2 - 1) / (a^2 NH^2)) / (pi a^2 NH^4); NH >= 1e-4 keeps it 0 (not nan) at grazing H.
        NH = np.maximum(NH, 1e-4)
        nh2 = NH * NH
        return np.exp((nh2 - 1.0) / (a2 * nh2)) / (math.pi * a2 * nh2 * nh2)
    if distribution != "ggx":
        raise ValueError(f"unknown distribution {distribution!r}")
    k = NH * NH * (a2 - 1.0) + 1.0  # GGX a^2 / (pi (NH^2 (a^2 - 1) + 1)^2)
    return a2 / (math.pi * k * k)


def smith_g1(x, roughness):
    """Separable Smith-GGX G1(x) = 2x / (x + sqrt(a^2 + (1 - a^2) x^2))."""
    a2 = _alpha(roughness) ** 2
    return 2.0 * x / np.maximum(x + np.sqrt(a2 + (1.0 - a2) * x * x), 1e-300)


def _spec_pow(base, shininess):
    """pow(clamp(base, 1e-8, 1), shininess): 1 for exponent 0, finite for 10 000."""
    return np.clip(base, 1e-8, 1.0) ** float(shininess)


def brdf_term(model, N, L, V, material):
    """The doc's ``term(model)`` (RGB, shape (..., 3)) for unit N, L, V; zero where N.L <= 0."""
    N, L, V = (np.asarray(a, dtype=np.float64) for a in (N, L, V))
    N, L, V = np.broadcast_arrays(N, L, V)
    kd = np.asarray(material.diffuse, dtype=np.float64)
    ks = np.asarray(material.specular, dtype=np.float64)
    nl_raw, nv_raw = _dot(N, L), _dot(N, V)
    lit = nl_raw > 0.0
    NL = np.maximum(nl_raw, 0.0)[..., None]
    H = _normalize(L + V, fallback=N)  # L = -V: H undefined, use N
    NH = _dot(N, H)[..., None]
    with np.errstate(divide="ignore", invalid="ignore", over="ignore", under="ignore"):
        if model == "lambert":
            term = kd * NL
        elif model == "phong":
            R = 2.0 * nl_raw[..., None] * N - L  # reflect(-L, N)
            term = kd * NL + ks * _spec_pow(_dot(R, V)[..., None], material.shininess)
        elif model == "blinn-phong":
            term = kd * NL + ks * _spec_pow(NH, material.shininess)
        elif model == "blinn-phong-normalized":
            s = float(material.shininess)
            term = kd * NL + ks * ((s + 8.0) / 8.0) * _spec_pow(NH, s) * NL
        elif model == "cook-torrance":
            m = float(material.metallic)
            f0 = (1.0 - m) * 0.08 * ks + m * kd  # F0 = mix(0.08 specular, diffuse, metallic)
            vh = np.clip(_dot(V, H), 0.0, 1.0)[..., None]
            F = f0 + (1.0 - f0) * (1.0 - vh) ** 5  # Schlick
            NV = np.maximum(nv_raw, 1e-4)[..., None]
            D = distribution_term(NH, material.roughness, material.distribution)
            G = smith_g1(NL, material.roughness) * smith_g1(NV, material.roughness)
            # NL [ (1 - F)(1 - metallic) diffuse + pi D F G / (4 NL NV) ]
            spec = math.pi * D * F * G / (4.0 * np.maximum(NL, 1e-300) * NV)
            term = NL * ((1.0 - F) * (1.0 - m) * kd + spec)
        elif model == "oren-nayar":
            s2 = float(material.roughness) ** 2
            A, B = 1.0 - 0.5 * s2 / (s2 + 0.33), 0.45 * s2 / (s2 + 0.09)
            th_i, th_r = np.arccos(np.clip(nl_raw, -1, 1)), np.arccos(np.clip(nv_raw, -1, 1))
            alpha, beta = np.maximum(th_i, th_r), np.minimum(th_i, th_r)
            lp = L - nl_raw[..., None] * N  # projections on the tangent plane
            vp = V - nv_raw[..., None] * N
            norms = np.linalg.norm(lp, axis=-1) * np.linalg.norm(vp, axis=-1)
            cos_phi = np.where(norms > 1e-12, _dot(lp, vp) / np.where(norms > 1e-12, norms, 1), 0.0)
            # diffuse NL (A + B max(0, cos(phi_i - phi_r)) sin(alpha) tan(beta))
            factor = A + B * np.maximum(cos_phi, 0.0) * np.sin(alpha) * np.tan(beta)
            term = kd * NL * factor[..., None]
        elif model == "minnaert":
            k = float(material.minnaert_k)
            NV = np.maximum(nv_raw, 1e-4)[..., None]
            term = kd * NL**k * NV ** (k - 1.0)  # diffuse NL^k NV^(k-1)
        else:
            raise ValueError(f"unknown lighting model {model!r}")
    term = np.broadcast_to(term, N.shape)
    return np.where(lit[..., None], term, 0.0)


# ---------------------------------------------------------------- shading


def _light_mask(shadow, index):
    if shadow is None:
        return None
    if isinstance(shadow, dict):
        return shadow.get(index)
    return shadow[index] if index < len(shadow) else None


def shade(scene, hit, light_index=None, shadow=None, ambient=True):
    """Linear HDR image (H, W, 3) from a :func:`raycast_instances` hit dict (material colours only).

    ``ambient * diffuse + emissive`` (if `ambient`) plus, for each light (all, one index or a
    list of indices), ``color * scale * term``. `shadow` is a sequence (or dict) indexed like
    scene.lights of optional (H, W) lit masks (bool or float) multiplied into that light, on
    instances with receive_shadows only. Shading 'pixel' uses the interpolated normal, 'flat'
    the geometric one, 'vertex' evaluates the lights at the triangle's corners and interpolates
    (shadow still per pixel). Pixels without a hit get the background colour.
    """
    settings = scene.settings
    inst_map = hit["instance"]
    out = np.empty(inst_map.shape + (3,))
    out[...] = np.asarray(settings.background, dtype=np.float64)
    if light_index is None:
        lights = list(range(len(scene.lights)))
    else:
        lights = [light_index] if np.isscalar(light_index) else list(light_index)
    eye = np.asarray(scene.camera.position, dtype=np.float64)
    world = None
    for k in np.unique(inst_map[inst_map >= 0]):
        inst = scene.instances[k]
        mat = scene.materials[inst.material]
        sel = inst_map == k
        P = hit["position"][sel]
        color = np.zeros_like(P)
        if ambient:
            color += np.asarray(settings.ambient, float) * np.asarray(mat.diffuse, float)
            color += np.asarray(mat.emissive, float)
        if mat.shading == "vertex":
            world = world or _World(scene)
            face, bary = hit["face"][sel], hit["barycentric"][sel]
            corners = world.tri_pos[face]  # (n, 3 corners, 3)
            normals = _normalize(world.tri_nrm[face], fallback=world.face_normal[face][:, None, :])
        else:
            corners = P[:, None, :]
            normals = (hit["geometric_normal"] if mat.shading == "flat" else hit["normal"])[sel][:, None, :]
        V = _normalize(eye - corners)
        for li in lights:
            light = scene.lights[li]
            L, scale = light_vectors(light, corners, normals)
            rad = np.asarray(light.color, float) * scale[..., None] * brdf_term(mat.model, normals, L, V, mat)
            rad = np.einsum("nk,nki->ni", bary, rad) if mat.shading == "vertex" else rad[:, 0]
            mask = _light_mask(shadow, li)
            if mask is not None and inst.receive_shadows:
                rad = rad * np.asarray(mask, dtype=np.float64)[sel][:, None]
            color += rad
        out[sel] = color
    return out


def shadow_mask(scene, light, positions, normals, valid):
    """Geometric visibility of `light` from surface points: lit bool (H, W) (False where not `valid`).

    Each valid point is moved by ``1e-4 * scene extent`` along its geometric normal, to the side
    facing the light, and a ray is cast towards the light (point/spot: only occluders closer than
    the light count; directional: along -direction to infinity) against the instances with
    cast_shadows. Points beyond a light's radius or outside a spot cone get their visibility all
    the same: the attenuation (in :func:`light_vectors`) is what zeroes them.
    """
    valid = np.asarray(valid, dtype=bool)
    lit = np.zeros(valid.shape, dtype=bool)
    P = np.asarray(positions, dtype=np.float64)[valid]
    Ng = _normalize(np.asarray(normals, dtype=np.float64)[valid])
    if len(P) == 0:
        return lit
    world = _World(scene, only=lambda inst: inst.cast_shadows)
    eps = 1e-4 * _World(scene).extent
    if light.type == "directional":
        dirs = np.broadcast_to(_normalize(-np.asarray(light.direction, float)), P.shape)
        side = np.where(_dot(Ng, dirs) >= 0.0, 1.0, -1.0)[:, None]
        origins = P + eps * side * Ng
        tmax = np.inf
    else:
        lp = np.asarray(light.position, float)
        side = np.where(_dot(Ng, lp - P) >= 0.0, 1.0, -1.0)[:, None]
        origins = P + eps * side * Ng
        v = lp - origins
        tmax = np.linalg.norm(v, axis=-1)
        dirs = _normalize(v, fallback=Ng)
    t, _face = world.nearest(origins, np.ascontiguousarray(dirs), 0.0, tmax)
    lit[valid] = np.isinf(t)
    return lit


# ---------------------------------------------------------------- output and comparison helpers


def srgb_encode(linear):
    """The sRGB transfer function (IEC 61966-2-1) of linear values clamped to [0, 1]."""
    c = np.clip(np.asarray(linear, dtype=np.float64), 0.0, 1.0)
    return np.where(c <= 0.0031308, 12.92 * c, 1.055 * np.power(c, 1.0 / 2.4) - 0.055)


def to_srgb8(linear):
    """Clamp to [0, 1], sRGB-encode and round to uint8."""
    return np.round(srgb_encode(linear) * 255.0).astype(np.uint8)


def edge_band(mask, width=1):
    """Bool (H, W): pixels within `width` pixels (square neighbourhood) of a change in `mask`.

    `mask` may be bool or an integer label image (e.g. the hit 'instance' map).
    """
    a = np.asarray(mask)
    if a.dtype == bool:
        a = a.astype(np.uint8)
    size = 2 * int(width) + 1
    return ndimage.maximum_filter(a, size=size, mode="nearest") != ndimage.minimum_filter(a, size=size, mode="nearest")
