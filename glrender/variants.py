"""Shader variants: the `#define`s and includes a draw needs, derived from the scene.

Nothing is defined for a feature the draw does not use, so a scene without
textures compiles no texture lookups, binds no UV attribute and creates no
UV buffer; a flat-shaded draw reads no normals.
"""

from __future__ import annotations

from dataclasses import dataclass

from .scene import Features, Light, Material, Scene
from .specialize import specialize_defines

BRDF_FILES = {
    "lambert": "brdf/lambert.glsl",
    "phong": "brdf/phong.glsl",
    "blinn-phong": "brdf/blinn_phong.glsl",
    "blinn-phong-normalized": "brdf/blinn_phong_normalized.glsl",
    "cook-torrance": "brdf/cook_torrance.glsl",
    "oren-nayar": "brdf/oren_nayar.glsl",
    "minnaert": "brdf/minnaert.glsl",
}


# The shadow-map lookup (glrender/shadow_maps.py), for receivers whose extra defines ask for it.
SHADOW_LOOKUP = "include/shadow_lookup.glsl"


@dataclass(frozen=True)
class Variant:
    vertex: str
    fragment: str
    defines: tuple = ()  # sorted (name, value) pairs
    includes: tuple = ()

    @property
    def label(self) -> str:
        names = [f"{k}={v}" if v != 1 or k.endswith("_COUNT") else k for k, v in self.defines]
        stem = self.fragment.rsplit(".", 1)[0]
        stem += "".join("+" + inc.rsplit("/", 1)[-1].rsplit(".", 1)[0] for inc in self.includes)
        return stem + ("[" + ",".join(names) + "]" if names else "")


def used_maps(material: Material, features: Features, has_uvs: bool) -> dict:
    """Which of the material's texture maps a draw samples under `features`."""
    if features.texturing == "none" or not has_uvs:
        return {}
    maps = {"diffuse": material.diffuse_map, "specular": material.specular_map, "emission": material.emission_map}
    maps.update(metal_rough=material.metal_rough_map, occlusion=material.occlusion_map)
    if features.texturing == "bump":
        maps["normal"] = material.normal_map or material.height_map
        if material.parallax_scale > 0:
            maps["height"] = material.height_map  # parallax (offset) mapping
    return {k: v for k, v in maps.items() if v}


def surface_defines(material: Material, maps: dict, stage: str) -> dict:
    """The model-material features of a draw (docs/scene-format.md, "Model materials"), for
    `stage` "ambient" (prepass and ambient terms), "light" or "depth" (shadow maps); none are
    defined for a material that does not use them."""
    defines = {
        "HAS_VERTEX_COLOR": material.vertex_colors and stage != "depth",
        "ALPHA_MASK": material.alpha_mode == "mask",
        "ALPHA_BLEND": material.alpha_mode == "blend" and stage == "light",
        "HAS_OCCLUSION_MAP": "occlusion" in maps and stage == "ambient",
        "HAS_METAL_ROUGH_MAP": "metal_rough" in maps and stage == "light",
        "DOUBLE_SIDED": material.double_sided and stage == "light",
    }
    if (defines["ALPHA_MASK"] or defines["ALPHA_BLEND"]) and "diffuse" in maps:
        defines.update(HAS_DIFFUSE_MAP=True, HAS_UV=True)  # the cut-out reads the base colour's alpha
    if defines["HAS_OCCLUSION_MAP"] or defines["HAS_METAL_ROUGH_MAP"]:
        defines["HAS_UV"] = True
    return {k: v for k, v in defines.items() if v}


def prepass_variant(material: Material, features: Features, has_uvs: bool) -> Variant:
    maps = used_maps(material, features, has_uvs)
    defines = {"HAS_DIFFUSE_MAP": "diffuse" in maps, "HAS_EMISSION_MAP": "emission" in maps}
    defines["HAS_UV"] = any(defines.values())
    defines.update(surface_defines(material, maps, "ambient"))
    # Parallax shifts the prepass's lookups exactly as the lighting passes' (same uv).
    parallax = "height" in maps and defines["HAS_UV"]
    defines.update(HAS_PARALLAX=parallax, HAS_NORMAL=parallax, HAS_TANGENT=parallax)
    return Variant("prepass.vert", "prepass.frag", tuple(sorted((k, 1) for k, v in defines.items() if v)))


def light_defines(lights: list[Light]) -> dict:
    return {
        "LIGHT_COUNT": len(lights),
        "HAS_POSITIONAL": any(l.type != "directional" for l in lights),
        "HAS_SPOT": any(l.type == "spot" for l in lights),
    }


def lighting_variant(
    material: Material, features: Features, has_uvs: bool, lights: list[Light], extra: dict | None = None
) -> Variant:
    maps = used_maps(material, features, has_uvs)
    shading = material.shading
    if "normal" in maps and shading != "pixel":
        shading = "pixel"  # normal mapping needs per-pixel lighting (paper 3.2)
    defines = {
        f"SHADING_{shading.upper()}": True,
        "HAS_NORMAL": shading != "flat",
        "HAS_DIFFUSE_MAP": "diffuse" in maps,
        "HAS_SPECULAR_MAP": "specular" in maps and shading != "vertex",
        "HAS_NORMAL_MAP": "normal" in maps,
        "HAS_TANGENT": "normal" in maps,  # the in_tangent attribute (tangents.py)
        "HAS_PARALLAX": "height" in maps,
        "DISTRIBUTION_BECKMANN": material.model == "cook-torrance" and material.distribution == "beckmann",
    }
    defines["HAS_UV"] = defines["HAS_DIFFUSE_MAP"] or defines["HAS_SPECULAR_MAP"] or defines["HAS_NORMAL_MAP"]
    defines.update(surface_defines(material, maps, "light"))
    defines.update(light_defines(lights))
    defines.update(extra or {})
    return Variant(
        "lighting.vert",
        "lighting.frag",
        tuple(sorted((k, 1 if v is True else v) for k, v in defines.items() if v)),
        (BRDF_FILES[material.model],) + ((SHADOW_LOOKUP,) if extra and "HAS_SHADOW_MAP" in extra else ()),
    )


def with_ambient(variant: Variant, material: Material, features: Features, has_uvs: bool) -> Variant:
    """A lighting variant that also adds the prepass's ambient + emissive term (one forward
    pass, no prepass)."""
    defines = dict(variant.defines)
    defines["WITH_AMBIENT"] = 1
    maps = used_maps(material, features, has_uvs)
    if "emission" in maps:
        defines.update(HAS_EMISSION_MAP=1, HAS_UV=1)
    defines.update((k, 1) for k in surface_defines(material, maps, "ambient"))
    return Variant(variant.vertex, variant.fragment, tuple(sorted(defines.items())), variant.includes)


def transparent_variant(material: Material, features: Features, has_uvs: bool, lights: list[Light]) -> Variant:
    """An alphaMode BLEND draw: ambient and every light in one pass, alpha out (transparency.py)."""
    lit = with_ambient(lighting_variant(material, features, has_uvs, lights), material, features, has_uvs)
    defines = tuple(sorted({**dict(lit.defines), "ALPHA_BLEND": 1}.items()))
    return Variant(lit.vertex, lit.fragment, defines, lit.includes)


def gbuffer_variant(
    material: Material,
    features: Features,
    has_uvs: bool,
    deferred: bool,
    face_normal: bool = False,
    layout_defines: tuple = (),
) -> Variant:
    """The G-buffer pass's draw (deferred.py): a deferred draw reads what its lighting
    variant reads of the surface; a forward-lit one (slot 0) only what its prepass reads.
    `layout_defines`: the layout's (GBufferLayout.defines items; none: the full layout)."""
    if not deferred:
        defines = dict(prepass_variant(material, features, has_uvs).defines)
    else:
        surface = dict(lighting_variant(material, features, has_uvs, []).defines)
        defines = {k: v for k, v in surface.items() if k not in ("LIGHT_COUNT", "DISTRIBUTION_BECKMANN")}
        maps = used_maps(material, features, has_uvs)
        if "emission" in maps:
            defines.update(HAS_EMISSION_MAP=1, HAS_UV=1)
        defines.update((k, 1) for k in surface_defines(material, maps, "ambient"))
        if face_normal:
            defines["GBUFFER_FACE_NORMAL"] = 1
    defines.update(layout_defines)
    return Variant("lighting.vert", "gbuffer.frag", tuple(sorted(defines.items())))


def deferred_light_variant(
    slot: tuple, lights: tuple, shadow_defines: dict, face_normal: bool, layout_defines: tuple = ()
) -> Variant:
    """A deferred light pass's full-screen draw for one BRDF slot ((model, distribution))."""
    model, distribution = slot
    defines = {
        "AT_FAR_PLANE": 1,
        **light_defines(list(lights)),
        **shadow_defines,
        "DISTRIBUTION_BECKMANN": distribution == "beckmann",
        "GBUFFER_FACE_NORMAL": face_normal,
        **dict(layout_defines),
    }
    includes = (BRDF_FILES[model],) + ((SHADOW_LOOKUP,) if "HAS_SHADOW_MAP" in shadow_defines else ())
    return Variant(
        "fullscreen.vert",
        "deferred_light.frag",
        tuple(sorted((k, 1 if v is True else v) for k, v in defines.items() if v)),
        includes,
    )


def resolve_variant(tonemap: str) -> Variant:
    defines = () if tonemap == "clamp" else ((f"TONEMAP_{tonemap.upper()}", 1),)
    return Variant("fullscreen.vert", "resolve.frag", defines)


class VariantCache:
    """prepass_variant / lighting_variant, memoised for one plan: the
    result depends only on the material, whether the mesh has UVs, the
    features, what light_defines() reads of the lights, and the extra defines."""

    def __init__(self, scene: Scene, specialize: bool = False):
        self.scene, self.features = scene, scene.settings.features
        self.specialize = specialize  # RenderOptions.specialize: fold what a draw knows (specialize.py)
        self._cache: dict = {}

    def _specialized(self, variant: Variant, index: int, lights) -> Variant:
        if not self.specialize:
            return variant
        defines = dict(variant.defines)
        defines.update(specialize_defines(self.scene, index, lights, defines))
        return Variant(variant.vertex, variant.fragment, tuple(sorted(defines.items())), variant.includes)

    def _base(self, index):
        inst = self.scene.instances[index]
        return inst.material, self.scene.meshes[inst.mesh].uvs is not None

    def prepass(self, index):
        material, uvs = self._base(index)
        key = ("prepass", material, uvs)
        v = self._cache.get(key)
        if v is None:
            v = self._cache[key] = prepass_variant(self.scene.materials[material], self.features, uvs)
        return v

    def transparent(self, index, lights):
        material, uvs = self._base(index)
        variant = transparent_variant(self.scene.materials[material], self.features, uvs, list(lights))
        return self._specialized(variant, index, lights)

    def lighting(self, index, lights, extra=None):
        material, uvs = self._base(index)
        try:
            extra_key = tuple(sorted(extra.items())) if extra else ()
            key = ("lighting", material, uvs, tuple(id(l) for l in lights), extra_key)
            if self.specialize:
                key += (self.scene.instances[index].mesh, self.scene.instances[index].world.tobytes())
            hash(key)
        except TypeError:
            key = None
        v = self._cache.get(key) if key is not None else None
        if v is None:
            v = lighting_variant(self.scene.materials[material], self.features, uvs, list(lights), extra)
            v = self._specialized(v, index, lights)
            if key is not None:
                self._cache[key] = v
        return v
