"""What the G-buffer stores, and in which layers (no GL).

On llvmpipe a G-buffer pass costs about its bytes per pixel: four R32F layers
cost what one RGBA32F layer costs, and half floats cost as much as 32-bit ones
(the conversion eats the saved stores; packHalf2x16 in the shader is slower
still). The layouts therefore drop whole numbers, never bits:

- "full": render-space position + BRDF slot, shading normal + the BRDF's
  scalar, albedo + metallic, specular + receive flag (64 bytes a pixel);
- "compact": position + surface code, normal + albedo.r, albedo.gb (40 bytes).
  The code is slot << 6 | surface id << 1 | receives shadows (an integer, exact
  in a float): a light pass tests the slot and the receive flag by arithmetic,
  and reads what the material holds constant (specular, the BRDF's scalar,
  metallic) from a small uniform table at the surface id. Every number a light
  pass reads is the same 32-bit number as in "full": the images are bit-identical.

  What varies per pixel in some deferred draw of the frame is stored per pixel
  instead, for every draw: with a metallic-roughness map the albedo layer
  becomes albedo.gb + BRDF scalar + metallic (48 bytes), with a specular map a
  specular layer follows (+16).

A frame gets "compact" unless it has more surfaces than the table holds. Either
layout adds the geometric-normal layer ("face") when a shadow map is looked up.
The GLSL side is shaders/include/gbuffer.glsl.
"""

from __future__ import annotations

from dataclasses import dataclass

GBUFFER_LAYOUTS = ("compact", "full")

# name -> float components, in gbuffer.frag's output order (locations 1, 2, ...)
FULL_LAYERS = (("position", 4), ("normal", 4), ("albedo", 4), ("specular", 4))
FACE_LAYER = ("face", 4)  # geometric normal + terminator height, after the layout's layers

# Surfaces in the compact table (id 0 is the forward-lit draws'): two vec4 each;
# the id takes 5 bits of the surface code (gbuffer.glsl).
MAX_SURFACES = 32
ID_BITS = 5


@dataclass(frozen=True)
class GBufferLayout:
    """A frame's layout; `surfaces[id]`: (material index, BRDF slot) of compact surface
    `id` (id 0, forward-lit draws, has none); `pixel_specular`, `pixel_scalars`: the
    compact layout stores the specular colour, the BRDF scalar and metallic per pixel."""

    name: str = "full"
    face_normal: bool = False
    surfaces: tuple = ()
    pixel_specular: bool = False
    pixel_scalars: bool = False

    @property
    def layers(self) -> tuple:
        face = (FACE_LAYER,) if self.face_normal else ()
        if self.name == "full":
            return FULL_LAYERS + face
        albedo = ("albedo", 4 if self.pixel_scalars else 2)
        specular = (("specular", 4),) if self.pixel_specular else ()
        return (("position", 4), ("normal", 4), albedo) + specular + face

    @property
    def defines(self) -> dict:
        """The G-buffer and light-pass variants' defines of this layout (besides the face layer)."""
        if self.name == "full":
            return {}
        return {
            "GBUFFER_COMPACT": self.table_size,
            **({"GBUFFER_PIXEL_SPECULAR": 1} if self.pixel_specular else {}),
            **({"GBUFFER_PIXEL_SCALARS": 1} if self.pixel_scalars else {}),
        }

    @property
    def table_size(self) -> int:
        return len(self.surfaces) + 1 if self.name == "compact" else 0

    def surface_code(self, material: int, slot: int, receives: bool) -> int:
        """A deferred draw's code in the compact layout (gbuffer.glsl's gbuffer_load)."""
        surface = 1 + self.surfaces.index((material, slot))
        return (slot << (ID_BITS + 1)) | (surface << 1) | int(receives)


def choose(requested: str, deferred: list, face_normal: bool) -> GBufferLayout:
    """The frame's layout: `deferred` lists (material index, slot, gbuffer variant
    defines) of the deferred draws; `requested` is RenderOptions.gbuffer."""
    surfaces = tuple(dict.fromkeys((material, slot) for material, slot, _ in deferred))
    if requested != "compact" or len(surfaces) >= MAX_SURFACES:
        return GBufferLayout("full", face_normal)
    per_pixel = {name for _, _, defines in deferred for name, _ in defines}
    return GBufferLayout(
        "compact",
        face_normal,
        surfaces,
        pixel_specular="HAS_SPECULAR_MAP" in per_pixel,
        pixel_scalars="HAS_METAL_ROUGH_MAP" in per_pixel,
    )


def brdf_param(material) -> float:
    """The one scalar each BRDF reads besides the colours (gbuffer.glsl's Surface)."""
    if material.model in ("cook-torrance", "oren-nayar"):
        return material.roughness
    if material.model == "minnaert":
        return material.minnaert_k
    return material.shininess


def surface_table(layout: GBufferLayout, materials) -> list:
    """The compact table, as uniform rows: (specular, BRDF scalar), (metallic, 0, 0, 0)
    per surface id; row pair 0 (forward-lit draws, slot 0: never lit here) is zero."""
    rows = [[0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0]]
    for material_index, _ in layout.surfaces:
        material = materials[material_index]
        rows.append([*(float(c) for c in material.specular), float(brdf_param(material))])
        rows.append([float(material.metallic), 0.0, 0.0, 0.0])
    return rows
