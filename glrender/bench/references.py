"""Independent CPU references for the accuracy studies, and the error metrics against them.

`raster_hit` (eye visibility) and `shadow_mask_fast` (shadow rays) compute
exactly what `glrender.reference.raycast_instances` and `reference.shadow_mask`
compute, 100-1000x faster (tests/test_benchmark.py checks them pixel for
pixel); `References` caches them per run; `shadow_errors` and
`shading_errors` score a configuration's GL images against them.
"""

from __future__ import annotations

import time
from types import ModuleType
from typing import TYPE_CHECKING, Optional

import numpy as np

from .pictures import colour_error_image, shadow_images
from .records import short_error

if TYPE_CHECKING:  # the CPU references themselves need no GL: only the error metrics render
    from .measure import Bench

_reference_module: Optional[ModuleType]  # None when glrender.reference cannot be imported
try:
    from .. import reference as _reference_module
except ImportError as _exc:  # scipy / trimesh (the bench and test extras): only the accuracy studies need them
    _reference_module, _REFERENCE_MISSING = None, short_error(_exc)
try:
    import flip_evaluator  # optional (the bench extra): without it there is no FLIP column
except ImportError:
    flip_evaluator = None


def _reference():
    """glrender.reference, or ImportError saying what is missing."""
    if _reference_module is None:
        raise ImportError(f"glrender.reference is not importable ({_REFERENCE_MISSING}): pip install .[bench]")
    return _reference_module


# --------------------------------------------------------------------------- CPU reference (eye visibility)


def raster_hit(scene, width: int, height: int) -> dict:
    """What every pixel centre sees, as `reference.raycast_instances` returns it.

    The nearest surface per pixel centre is found by a vectorised numpy scanline
    test over the projected world triangles (two-sided, z-buffered), then the
    hit is computed exactly as the ray cast does (ray-plane intersection,
    barycentrics, interpolated normal) with `reference._World`. The same result
    as a ray cast at pixel centres, in seconds instead of minutes; no GL is used.
    Triangles that cross the near plane are left out (counted in
    ``near_clipped``).
    """
    R = _reference()
    world = R._World(scene)
    cam = scene.camera
    vp = cam.projection_matrix(width / height) @ cam.view_matrix()
    tri = world.tri_pos  # (F, 3, 3)
    F = len(tri)
    clip = np.concatenate([tri, np.ones((F, 3, 1))], -1) @ vp.T  # (F, 3, 4)
    w = clip[..., 3]
    front = np.all(w > 1e-9, axis=1)
    near_clipped = int(np.sum(~front & np.any(w > 0, axis=1)))
    with np.errstate(divide="ignore", invalid="ignore"):
        ndc = clip[..., :3] / w[..., None]
    col = (ndc[..., 0] + 1.0) / 2.0 * width - 0.5
    row = (1.0 - ndc[..., 1]) / 2.0 * height - 0.5
    zw = ndc[..., 2] * 0.5 + 0.5
    area = (col[:, 1] - col[:, 0]) * (row[:, 2] - row[:, 0]) - (col[:, 2] - col[:, 0]) * (row[:, 1] - row[:, 0])
    ok = front & (np.abs(area) > 1e-12) & np.all(np.isfinite(col), axis=1)
    c0 = np.ceil(col.min(1)).clip(0, width - 1)
    c1 = np.floor(col.max(1)).clip(-1, width - 1)
    r0 = np.ceil(row.min(1)).clip(0, height - 1)
    r1 = np.floor(row.max(1)).clip(-1, height - 1)
    ok &= (col.max(1) >= 0) & (col.min(1) <= width - 1) & (row.max(1) >= 0) & (row.min(1) <= height - 1)
    ok &= (c1 >= c0) & (r1 >= r0) & (zw.min(1) <= 1.0) & (zw.max(1) >= 0.0)
    faces = np.flatnonzero(ok)
    span = np.maximum(c1 - c0, r1 - r0)[faces] + 1
    cand_pix, cand_z, cand_f = [], [], []
    lo = 0
    for s in (1, 2, 4, 8, 16, 32, 64, 128, 256, 512, 1024, 2048, 4096):
        sel = faces[(span > lo) & (span <= s)]
        lo = s
        if len(sel) == 0:
            continue
        grid_y, grid_x = np.meshgrid(np.arange(s), np.arange(s), indexing="ij")
        dx, dy = grid_x.ravel(), grid_y.ravel()
        chunk = max(1, (1 << 22) // (s * s))
        for k in range(0, len(sel), chunk):
            f = sel[k : k + chunk]
            px = c0[f][:, None] + dx[None, :]
            py = r0[f][:, None] + dy[None, :]
            inb = (px <= c1[f][:, None]) & (py <= r1[f][:, None])
            x0, x1, x2 = col[f, 0:1], col[f, 1:2], col[f, 2:3]
            y0, y1, y2 = row[f, 0:1], row[f, 1:2], row[f, 2:3]
            a = area[f][:, None]
            l0 = ((x1 - px) * (y2 - py) - (x2 - px) * (y1 - py)) / a
            l1 = ((x2 - px) * (y0 - py) - (x0 - px) * (y2 - py)) / a
            l2 = 1.0 - l0 - l1
            eps = -1e-9
            inside = inb & (l0 >= eps) & (l1 >= eps) & (l2 >= eps)
            z = l0 * zw[f, 0:1] + l1 * zw[f, 1:2] + l2 * zw[f, 2:3]
            inside &= (z >= 0.0) & (z <= 1.0)
            ii, jj = np.nonzero(inside)
            cand_pix.append((py[ii, jj] * width + px[ii, jj]).astype(np.int64))
            cand_z.append(z[ii, jj])
            cand_f.append(f[ii])
    n = width * height
    face = np.full(n, -1, dtype=np.int64)
    if cand_pix:
        pix, z, fc = np.concatenate(cand_pix), np.concatenate(cand_z), np.concatenate(cand_f)
        order = np.lexsort((z, pix))
        pix, fc = pix[order], fc[order]
        first = np.unique(pix, return_index=True)[1]
        face[pix[first]] = fc[first]
    origins, dirs = R.camera_rays(cam, width, height)
    o, d = origins.reshape(-1, 3), dirs.reshape(-1, 3)
    hit = face >= 0
    t = np.full(n, np.inf)
    if hit.any():
        fh = face[hit]
        v0 = tri[fh, 0]
        fn = np.cross(tri[fh, 1] - v0, tri[fh, 2] - v0)
        with np.errstate(divide="ignore", invalid="ignore"):
            t[hit] = np.einsum("ij,ij->i", v0 - o[hit], fn) / np.einsum("ij,ij->i", d[hit], fn)
    return {**R.hit_record(world, cam, width, height, o, d, t, face), "near_clipped": near_clipped}


def shadow_mask_fast(scene, light, positions, normals, valid, grid: int = 128) -> np.ndarray:
    """`reference.shadow_mask`, exactly (same origins, offsets, occluders and t range),
    with light-space binning instead of trimesh's ray-box candidates.

    Point/spot lights: the casters' triangles are binned on the six faces of a cube
    around the light (a triangle with every corner in front of a face lands in the
    bins of its projected bounding box; one that straddles the face's plane in all
    of them), each shadow ray in the bin of its direction; directional lights: an
    orthographic grid across the light. A ray can only meet triangles of its own
    bin, which are tested exactly (Moller-Trumbore, two-sided).
    """
    R = _reference()
    valid = np.asarray(valid, dtype=bool)
    lit = np.zeros(valid.shape, dtype=bool)
    P = np.asarray(positions, dtype=np.float64)[valid]
    Ng = R._normalize(np.asarray(normals, dtype=np.float64)[valid])
    if len(P) == 0:
        return lit
    casters = R._World(scene, only=lambda inst: inst.cast_shadows)
    eps = 1e-4 * R._World(scene).extent
    tri = casters.tri_pos
    if light.type == "directional":
        d = R._normalize(-np.asarray(light.direction, float))
        side = np.where(Ng @ d >= 0.0, 1.0, -1.0)[:, None]
        O = P + eps * side * Ng
        D = np.broadcast_to(d, O.shape)
        tmax = np.full(len(O), np.inf)
        e1 = R._normalize(np.cross(d, [0.0, 0.0, 1.0] if abs(d[1]) > 0.5 else [0.0, 1.0, 0.0]))
        e2 = np.cross(d, e1)
        tu, tv = tri @ e1, tri @ e2  # (T, 3)
        pu, pv = O @ e1, O @ e2
        lo_u, hi_u = tu.min(), tu.max()
        lo_v, hi_v = tv.min(), tv.max()
        su = (hi_u - lo_u) / grid or 1.0
        sv = (hi_v - lo_v) / grid or 1.0
        tb = (
            np.floor((tu.min(1) - lo_u) / su).clip(0, grid - 1),
            np.floor((tu.max(1) - lo_u) / su).clip(0, grid - 1),
            np.floor((tv.min(1) - lo_v) / sv).clip(0, grid - 1),
            np.floor((tv.max(1) - lo_v) / sv).clip(0, grid - 1),
        )
        tri_bins = _expand_bins(np.arange(len(tri)), *tb, grid, 0)
        inside = (pu >= lo_u) & (pu <= hi_u) & (pv >= lo_v) & (pv <= hi_v)
        pb = np.where(
            inside,
            np.floor((pu - lo_u) / su).clip(0, grid - 1) * grid + np.floor((pv - lo_v) / sv).clip(0, grid - 1),
            -1,
        ).astype(np.int64)
    else:
        lp = np.asarray(light.position, float)
        side = np.where(np.einsum("ij,ij->i", Ng, lp - P) >= 0.0, 1.0, -1.0)[:, None]
        O = P + eps * side * Ng
        D = lp - O  # t in (0, 1): closer than the light
        tmax = np.ones(len(O))
        rel_t = tri - lp  # (T, 3, 3)
        rel_p = O - lp
        parts, pb = [], np.full(len(O), -1, dtype=np.int64)
        axis_p = np.abs(rel_p).argmax(1)
        delta = 1e-9 * R._World(scene).extent
        sign_p = np.sign(rel_p[np.arange(len(O)), axis_p])
        for face in range(6):
            a, s = face // 2, (1.0 if face % 2 == 0 else -1.0)
            b, c = [k for k in range(3) if k != a]
            depth = s * rel_t[..., a]  # (T, 3)
            # Clip each triangle to depth >= delta (its part in front of the face's plane),
            # then bound the projection of the clipped polygon: its corners in front and the
            # points where its edges cross depth = delta. (Only points within delta * sqrt(3)
            # of the light are lost, and no caster comes that close.)
            front_v = depth > delta
            keep = np.flatnonzero(front_v.any(axis=1))
            dk, rk = depth[keep], rel_t[keep]
            us, vs, ms = [], [], []
            for k in range(3):
                with np.errstate(divide="ignore", invalid="ignore"):
                    us.append(rk[:, k, b] / dk[:, k])
                    vs.append(rk[:, k, c] / dk[:, k])
                ms.append(dk[:, k] > delta)
                j = (k + 1) % 3
                cross = (dk[:, k] > delta) != (dk[:, j] > delta)
                with np.errstate(divide="ignore", invalid="ignore"):
                    f = np.where(cross, (delta - dk[:, k]) / np.where(cross, dk[:, j] - dk[:, k], 1.0), 0.0)
                q = rk[:, k] + f[:, None] * (rk[:, j] - rk[:, k])
                us.append(q[:, b] / delta)
                vs.append(q[:, c] / delta)
                ms.append(cross)
            U, V, M = np.stack(us, 1), np.stack(vs, 1), np.stack(ms, 1)
            u0 = np.where(M, U, np.inf).min(1)
            u1 = np.where(M, U, -np.inf).max(1)
            v0 = np.where(M, V, np.inf).min(1)
            v1 = np.where(M, V, -np.inf).max(1)
            meets = (u1 >= -1) & (u0 <= 1) & (v1 >= -1) & (v0 <= 1)
            idx, u0, u1, v0, v1 = keep[meets], u0[meets], u1[meets], v0[meets], v1[meets]
            cell = lambda x: np.floor((np.clip(x, -1, 1) + 1.0) / 2.0 * grid).clip(0, grid - 1)
            parts.append(_expand_bins(idx, cell(u0), cell(u1), cell(v0), cell(v1), grid, face * grid * grid))
            mine = (axis_p == a) & (sign_p == s)
            if mine.any():
                dp = s * rel_p[mine, a]
                pu, pv = rel_p[mine, b] / dp, rel_p[mine, c] / dp
                pb[mine] = (face * grid * grid + cell(pu) * grid + cell(pv)).astype(np.int64)
        tri_bins = np.concatenate(parts, axis=1) if parts else np.zeros((2, 0), dtype=np.int64)
    occluded = _any_hit(tri, tri_bins, pb, O, D, tmax)
    lit[valid] = ~occluded
    return lit


def _expand_bins(tri_index, u0, u1, v0, v1, grid, offset):
    """(bin, triangle) pairs for each triangle's rectangle of bins [u0..u1] x [v0..v1]."""
    u0, u1, v0, v1 = (np.asarray(x, dtype=np.int64) for x in (u0, u1, v0, v1))
    nu, nv = u1 - u0 + 1, v1 - v0 + 1
    count = nu * nv
    if count.sum() == 0:
        return np.zeros((2, 0), dtype=np.int64)
    owner = np.repeat(np.arange(len(tri_index)), count)
    start = np.repeat(np.cumsum(count) - count, count)
    k = np.arange(count.sum()) - start
    iu = u0[owner] + k // nv[owner]
    iv = v0[owner] + k % nv[owner]
    return np.stack([offset + iu * grid + iv, np.asarray(tri_index, dtype=np.int64)[owner]])


def _any_hit(tri, tri_bins, point_bins, O, D, tmax, chunk_pairs: int = 4_000_000) -> np.ndarray:
    """Whether each ray O + t D, 0 < t < tmax, meets a triangle of its bin."""
    n = len(O)
    hit = np.zeros(n, dtype=bool)
    if tri_bins.shape[1] == 0:
        return hit
    order = np.argsort(tri_bins[0], kind="stable")
    bins, tris = tri_bins[0][order], tri_bins[1][order]
    ok = point_bins >= 0
    pts = np.flatnonzero(ok)
    pbin = point_bins[ok]
    start = np.searchsorted(bins, pbin, "left")
    count = np.searchsorted(bins, pbin, "right") - start
    v0, e1, e2 = tri[:, 0], tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
    csum = np.cumsum(count)
    lo = 0
    while lo < len(pts):
        base = csum[lo - 1] if lo else 0
        hi = int(np.searchsorted(csum, base + chunk_pairs, "right"))
        hi = max(hi, lo + 1)
        c = count[lo:hi]
        total = int(c.sum())
        if total:
            ray = np.repeat(pts[lo:hi], c)
            off = np.arange(total) - np.repeat(np.cumsum(c) - c, c)
            t_idx = tris[np.repeat(start[lo:hi], c) + off]
            o, d = O[ray], D[ray]
            a, b = e1[t_idx], e2[t_idx]
            pvec = np.cross(d, b)
            det = np.einsum("ij,ij->i", a, pvec)
            good = np.abs(det) > 1e-300
            inv = np.where(good, 1.0 / np.where(good, det, 1.0), 0.0)
            tvec = o - v0[t_idx]
            u = np.einsum("ij,ij->i", tvec, pvec) * inv
            qvec = np.cross(tvec, a)
            v = np.einsum("ij,ij->i", d, qvec) * inv
            t = np.einsum("ij,ij->i", b, qvec) * inv
            h = good & (u >= 0.0) & (v >= 0.0) & (u + v <= 1.0) & (t > 0.0) & (t < tmax[ray])
            if h.any():
                hit[np.unique(ray[h])] = True
        lo = hi
    return hit


# --------------------------------------------------------------------------- error metrics


def color_errors(test_srgb8, ref_srgb8, valid, flip_out: list | None = None) -> dict:
    """Mean and 99th-percentile colour error (8-bit sRGB levels, max over channels per
    pixel) over `valid`, and mean FLIP (LDR) over the whole image when available
    (its map appended to `flip_out` when given)."""
    t = np.asarray(test_srgb8, dtype=np.float64)
    r = np.asarray(ref_srgb8, dtype=np.float64)
    diff = np.abs(t - r).max(axis=-1)
    v = diff[valid] if valid is not None else diff.ravel()
    out = {
        "color_mean_err": float(v.mean()) if v.size else None,
        "color_p99_err": float(np.percentile(v, 99)) if v.size else None,
        "color_pixels": int(v.size),
    }
    out["flip"] = flip_error(t / 255.0, r / 255.0, flip_out)
    return out


def flip_error(test01, ref01, map_out: list | None = None):
    if flip_evaluator is None:
        return None
    try:
        flip_map, mean, _params = flip_evaluator.evaluate(
            np.ascontiguousarray(ref01, dtype=np.float32),
            np.ascontiguousarray(test01, dtype=np.float32),
            "LDR",
            applyMagma=False,
        )
        if map_out is not None:
            map_out.append(np.asarray(flip_map))
        return float(mean)
    except Exception:  # noqa: BLE001
        return None


class References:
    """CPU references at the accuracy size, computed once per run."""

    def __init__(self, bench: Bench, size):
        self.bench, self.size = bench, tuple(size)
        self._hits: dict[str, tuple] = {}  # key -> (scene, raster_hit, seconds)
        self._masks: dict[tuple[str, int], tuple] = {}  # (light kind, index) -> (lit mask, seconds)
        self._unshadowed: dict[tuple[str, int], np.ndarray] = {}  # (light kind, index) -> HDR sum

    def scene(self, p):
        return self.bench.scene(p, self.size)

    def hit(self, key: str, p: dict):
        if key not in self._hits:
            t0 = time.perf_counter()
            scene = self.scene(p)
            self._hits[key] = (scene, raster_hit(scene, *self.size), time.perf_counter() - t0)
        return self._hits[key]

    def shadow_mask(self, light_kind: str, index: int):
        """The ray-cast lit mask of one light (positions from the CPU eye-visibility pass)."""
        key = (light_kind, index)
        if key not in self._masks:
            p = {"light_kind": light_kind, "lights": 5, "texturing": "none", "shadows": "none"}
            scene, hit, _ = self.hit(f"lights-{light_kind}", p)
            valid = hit["instance"] >= 0
            t0 = time.perf_counter()
            lit = shadow_mask_fast(scene, scene.lights[index], hit["position"], hit["geometric_normal"], valid)
            self._masks[key] = (lit, time.perf_counter() - t0)
        return self._masks[key][0]

    def unshadowed(self, light_kind: str, index: int):
        """GL HDR of one light without shadows, no ambient (the denominator of the GL mask)."""
        key = (light_kind, index)
        if key not in self._unshadowed:
            p = {
                "light_kind": light_kind,
                "lights": 5,
                "texturing": "none",
                "shadows": "none",
                "only_light": index,
                "ambient": [0, 0, 0],
                "culling": True,
            }
            _scene, frame = self.bench.render_images(p, self.size, read=("hdr",))
            self._unshadowed[key] = frame.hdr.astype(np.float64).sum(-1)
        return self._unshadowed[key]

    def timings(self) -> dict:
        return {
            "eye_visibility_s": {k: round(v[2], 3) for k, v in self._hits.items()},
            "shadow_rays_s": {f"{k[0]}-{k[1]}": round(v[1], 3) for k, v in self._masks.items()},
        }


def shadow_errors(bench: Bench, refs: References, p: dict, picture: tuple | None = None) -> dict:
    """Wrong shadow-mask pixels of configuration p, light by light, vs the ray cast.

    `picture` = (study, label): each light's frame, reference and wrong pixels go to bench.pictures."""
    R = _reference()
    kind = p.get("light_kind", "point")
    count = 1 if kind == "sun" else int(p.get("lights", 5))
    scene, hit, _ = refs.hit(
        f"lights-{kind}", {"light_kind": kind, "lights": 5, "texturing": "none", "shadows": "none"}
    )
    inst = hit["instance"]
    edges = R.edge_band(inst, 1)
    receives = np.zeros(inst.shape, dtype=bool)
    for k, instance in enumerate(scene.instances):
        if instance.receive_shadows:
            receives |= inst == k
    per_light = []
    wrong_total = valid_total = wrong_inner = valid_inner = 0
    for i in range(count):
        ref_lit = refs.shadow_mask(kind, i)
        off = refs.unshadowed(kind, i)
        q = dict(p, only_light=i, ambient=[0, 0, 0], texturing="none")
        _s, frame = bench.render_images(q, refs.size, read=("hdr",))
        on = frame.hdr.astype(np.float64).sum(-1)
        reached = off > 1e-4 * max(float(off.max()), 1e-12)
        gl_lit = on > 0.5 * off
        valid = (inst >= 0) & receives & reached & ~edges
        wrong = valid & (gl_lit != ref_lit)
        inner = valid & ~R.edge_band(ref_lit, 1)
        if picture is not None:
            _add_shadow_picture(bench, picture, scene.lights[i].name, (on, off, ref_lit, gl_lit, valid))
        per_light.append(
            {
                "light": scene.lights[i].name,
                "valid_px": int(valid.sum()),
                "wrong_px": int(wrong.sum()),
                "wrong_pct": 100.0 * wrong.sum() / max(valid.sum(), 1),
                "wrong_pct_beyond_1px_of_edge": 100.0 * (wrong & inner).sum() / max(inner.sum(), 1),
                "false_shadow_px": int((valid & ~gl_lit & ref_lit).sum()),
                "false_light_px": int((valid & gl_lit & ~ref_lit).sum()),
            }
        )
        wrong_total += int(wrong.sum())
        valid_total += int(valid.sum())
        wrong_inner += int((wrong & inner).sum())
        valid_inner += int(inner.sum())
    return {
        "wrong_shadow_pct": 100.0 * wrong_total / max(valid_total, 1),
        "wrong_shadow_pct_beyond_edge": 100.0 * wrong_inner / max(valid_inner, 1),
        "shadow_valid_px": valid_total,
        "per_light": per_light,
    }


def _add_shadow_picture(bench: Bench, picture: tuple, light: str, masks: tuple):
    study, label = picture
    on, off, ref_lit, gl_lit, valid = masks
    frame, reference, error, weight = shadow_images(on, off, ref_lit, gl_lit, valid)
    view = light
    bench.pictures.reference(study, reference, view)
    wrong = 100.0 * weight.sum() / max(valid.sum(), 1)
    bench.pictures.add(study, label, frame, error, weight, f"{wrong:.2f}% wrong ({light})", view)


def shading_errors(bench: Bench, refs: References, p: dict, reference: str, picture: tuple | None = None) -> dict:
    """Colour error of configuration p (GL, texturing none, no shadows) vs a CPU shade.

    `picture` = (study, label): the frame, the CPU shade and the FLIP map go to bench.pictures."""
    R = _reference()
    if reference == "fine":
        ref_p = dict(p, shading="pixel", tessellation=2)
        key = "fine2"
    else:
        ref_p = dict(p)
        key = "coarse"
    ref_p = {
        k: v
        for k, v in ref_p.items()
        if k in ("lights", "texturing", "shadows", "shading", "model", "tessellation", "light_kind")
    }
    ref_p.update(texturing="none", shadows="none")
    scene, hit, _ = refs.hit(f"shade-{key}-{ref_p.get('model')}-{ref_p.get('shading')}", ref_p)
    ref = R.to_srgb8(R.shade(scene, hit))
    q = dict(p, texturing="none", shadows="none")
    _s, frame = bench.render_images(q, refs.size, read=("srgb",))
    valid = (hit["instance"] >= 0) & ~R.edge_band(hit["instance"], 1)
    flip_maps: list = []
    out = color_errors(frame.srgb, ref, valid, flip_maps)
    if picture is not None:
        study, label = picture
        error, weight = colour_error_image(frame.srgb, ref, flip_maps[0] if flip_maps else None, valid)
        bench.pictures.reference(study, ref)
        metric = f"FLIP {out['flip']:.4f}" if out.get("flip") is not None else f"{out['color_mean_err']:.2f} levels"
        bench.pictures.add(study, label, frame.srgb, error, weight, metric)
    return out
