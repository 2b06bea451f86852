"""What a forward lighting variant may fold into its code: facts about its lights and its
mesh that hold for every pixel it draws, checked here on the CPU (RenderOptions.specialize).

llvmpipe runs both sides of every branch and every guard of a fragment shader, so a term
the draw cannot need still costs its instructions on every pixel. Each fact below removes
terms whose value it fixes exactly, so the image is the same bit for bit:

- `light_kind_defines`: per-light masks (bit i: light i) that lights.glsl folds once the
  light loop is unrolled (lighting.frag): a directional light's distance falloff (its
  falloff is (1, 0, 0, 0): the factor is 1), w = 0 or 1 instead of the uniform's w, the
  window of an unbounded light (1 / radius = 0: the window is 1), the cone of a light that
  is no spot (cone (-2, -1) and |dot(-L, axis)| <= 1: smoothstep gives 1).
- `AMBIENT_TERM`: a one-pass draw's ambient + emissive term, u_ambient * u_diffuse +
  u_emissive, is the same on every pixel of a material without maps or vertex colours:
  `ambient_term` makes it once on the CPU, in float32 as the shader would (two roundings).
- `NORMALS_NONZERO`: the draw's interpolated vertex normal cannot be (near) zero, so
  normals.glsl's fallback to the face normal (screen-space derivatives, a cross product,
  a normalisation: about a fifth of a one-light Blinn-Phong pixel) is never taken.
"""

from __future__ import annotations

import dataclasses
import math
import weakref

import numpy as np

from .scene import Light, Material, Scene

NORMALS_DEFINE = "NORMALS_NONZERO"
AMBIENT_DEFINE = "AMBIENT_TERM"
# What makes the ambient term vary over a draw (lighting.frag's WITH_AMBIENT branch).
_AMBIENT_VARYING = ("HAS_DIFFUSE_MAP", "HAS_VERTEX_COLOR", "HAS_OCCLUSION_MAP", "HAS_EMISSION_MAP")
# Every triangle's unit vertex normals within this cosine of their mean direction: the
# interpolated normal has at least this length (in object space) inside the triangle.
MIN_NORMAL_MARGIN = 0.1
# The shader's guard is |n|^2 > 1e-20; the bound asks for |n| >= 1e-6 in render space.
MIN_RENDER_LENGTH = 1e-6

_margins: dict = {}  # id(normals array) -> (a weak reference to it, its margin)


def light_kind_defines(lights: list[Light]) -> dict:
    """lights.glsl's per-light masks for the variant of `lights`, each only where it changes
    the code (a mask of 0 is the default: nothing known)."""

    def mask(test) -> int:
        return sum(1 << i for i, light in enumerate(lights) if test(light))

    out = {}
    if any(light.type != "directional" for light in lights):  # HAS_POSITIONAL
        out["LIGHT_DIRECTIONAL_MASK"] = mask(lambda light: light.type == "directional")
        out["LIGHT_POSITIONAL_MASK"] = mask(lambda light: light.type != "directional")
        out["LIGHT_UNBOUNDED_MASK"] = mask(lambda light: light.type != "directional" and math.isinf(light.radius))
    if any(light.type == "spot" for light in lights):  # HAS_SPOT
        out["LIGHT_CONELESS_MASK"] = mask(lambda light: light.type != "spot")
    return {k: v for k, v in out.items() if v}


def normal_margin(normals: np.ndarray, indices: np.ndarray) -> float:
    """The least, over triangles, of min_i n_i . m (m: the unit mean of the triangle's vertex
    normals): any convex combination of the three has at least this length. 0 where some
    triangle's normals cancel (or a normal is zero)."""
    if len(indices) == 0:
        return 1.0
    n = normals.astype(np.float64)[indices]  # (T, 3 vertices, 3)
    mean = n.sum(axis=1)
    length = np.linalg.norm(mean, axis=1)
    if not (length > 0).all():
        return 0.0
    mean /= length[:, None]
    return max(float(np.einsum("tvc,tc->tv", n, mean).min()), 0.0)


def mesh_margin(mesh) -> float:
    """normal_margin of a mesh, kept while its normals array is the same object."""
    normals, key = mesh.normals, id(mesh.normals)
    kept = _margins.get(key)
    if kept is None or kept[0]() is not normals:
        forget = lambda _ref, key=key: _margins.pop(key, None)  # noqa: E731
        kept = _margins[key] = (weakref.ref(normals, forget), normal_margin(normals, mesh.indices))
    return kept[1]


def normals_nonzero(scene: Scene, index: int) -> bool:
    """Whether instance `index`'s interpolated render-space normal keeps a length of at least
    MIN_RENDER_LENGTH: its mesh's margin times the least stretch of its normal matrix
    (inverse transpose of W: at least 1 / |W|_F)."""
    inst = scene.instances[index]
    margin = mesh_margin(scene.meshes[inst.mesh])
    if margin < MIN_NORMAL_MARGIN:
        return False
    stretch = 1.0 / max(float(np.linalg.norm(inst.world[:3, :3])), 1e-300)
    return margin * stretch >= MIN_RENDER_LENGTH


def specialize_defines(scene: Scene, index: int, lights, defines: dict) -> dict:
    """The defines a forward lighting draw of instance `index` under `lights` adds to its
    variant's `defines`."""
    out = light_kind_defines(list(lights))
    smooth = "HAS_NORMAL" in defines and "SHADING_FLAT" not in defines and "SHADING_VERTEX" not in defines
    if smooth and normals_nonzero(scene, index):
        out[NORMALS_DEFINE] = 1
    return out


def ambient_term(ambient, material: Material) -> tuple:
    """u_ambient * u_diffuse + u_emissive as the shader computes it in float32."""
    f32 = np.float32
    term = np.asarray(ambient, f32) * np.asarray(material.diffuse, f32) + np.asarray(material.emissive, f32)
    return tuple(float(v) for v in term.astype(f32))


def with_ambient_terms(scene: Scene, passes: list) -> list:
    """The one-pass draws (single_pass.merge: WITH_AMBIENT) whose ambient term is constant,
    with AMBIENT_TERM (Lighting sets u_ambient_term from `ambient_term`)."""
    out = []
    for p in passes:
        if getattr(p, "with_ambient", False):  # a LightingPass (plan.py, which imports this module's importers)
            p = dataclasses.replace(p, draws=[_ambient_draw(d) for d in p.draws])
        out.append(p)
    return out


def _ambient_draw(draw):
    defines = dict(draw.variant.defines)
    if "WITH_AMBIENT" not in defines or any(k in defines for k in _AMBIENT_VARYING):
        return draw
    defines[AMBIENT_DEFINE] = 1
    return dataclasses.replace(draw, variant=dataclasses.replace(draw.variant, defines=tuple(sorted(defines.items()))))
