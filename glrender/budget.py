"""What a scene will cost before anything is allocated: driver limits, static bounds, memory.

`check_resources(scene, limits, max_memory, size)` returns the located
problems (empty when the scene fits): the image beyond the driver's render
target size, more samples than the driver has, textures and shadow atlases
larger than its texture size, more triangles, lights or procedural texels
than the static bounds (`limits.py`), and an estimated peak memory above
`max_memory`. `estimate(scene, size)` is that estimate, item by item.

The estimate counts what glrender allocates for a frame, on the GPU (which is
host memory on llvmpipe) and on the CPU: the render targets (HDR RGBA32F,
depth-stencil, sRGB8, MSAA copies, a deferred G-buffer of five RGBA32F
layers), the read-back arrays, every material texture with its mip chain
(RGBA16F, R16F for parallax heights) plus the float64 arrays that decode or
generate it, one depth atlas per shadow-mapped light, and each mesh's vertex
and index data (CPU and GPU copies, tangents, shadow-volume edges). It is an
upper estimate (1.7x the measured peak of the TreeScene, 2.1x that of a 2048x1536 frame with a
cube shadow map and a 1024^2 texture: tests/test_limits_budget.py), so a
budget refuses early rather than late.

No GL here: the renderer passes its context's `DriverLimits`, ``glrender
validate`` the defaults (`limits.DEFAULT_DRIVER_LIMITS`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from .limits import (
    DEFAULT_MAX_MEMORY,
    MAX_IMAGE_FILE_TEXELS,
    MAX_IMAGE_PIXELS,
    MAX_LIGHTS,
    MAX_PIXEL_LIGHTS,
    MAX_PROCEDURAL_TEXELS,
    MAX_SCENE_TRIANGLES,
    DriverLimits,
    format_bytes,
)
from .safe_files import check_regular
from .shadow_map_views import atlas_grid, tile_size

# Bytes per pixel of the targets: HDR RGBA32F + depth-stencil + sRGB8, the read-backs
# (HDR RGB float32 twice: read and flipped, depth float32 twice, sRGB8), a deferred G-buffer.
_TARGET_BYTES = 16 + 4 + 4
_READBACK_BYTES = 2 * 12 + 2 * 4 + 3
_GBUFFER_BYTES = 5 * 16
_MSAA_BYTES = 16 + 4  # per sample
# Texels: GL RGBA16F with mips (x 4/3), and the CPU float64 arrays that make it (about six
# (H, W, 4) arrays alive at once while generating, decoding and converting).
_TEXEL_GPU = {"color": 8, "normal": 8, "height": 2}
_TEXEL_CPU = 6 * 4 * 8
_DEPTH_TEXEL = 4
# Per vertex: positions, normals, UVs, tangents on the CPU and GPU; per triangle: indices
# twice and the shadow-volume edge data.
_VERTEX_BYTES = 2 * (12 + 12 + 8 + 16)
_TRIANGLE_BYTES = 2 * 12 + 96


@dataclass
class Estimate:
    items: list[tuple[str, int]] = field(default_factory=list)

    def add(self, what: str, n: float) -> None:
        if n > 0:
            self.items.append((what, int(n)))

    @property
    def total(self) -> int:
        return sum(n for _, n in self.items)

    def largest(self, count: int = 3) -> str:
        """The largest kinds of item ("shadow atlases: 16, 6.0 GiB"), or items when one of a kind."""
        kinds: dict[str, list[tuple[str, int]]] = {}
        for what, n in self.items:
            kinds.setdefault(what.split(" '")[0], []).append((what, n))
        groups = [
            (items[0][0] if len(items) == 1 else f"{kind} x{len(items)}", sum(n for _, n in items))
            for kind, items in kinds.items()
        ]
        top = sorted(groups, key=lambda item: -item[1])[:count]
        return ", ".join(f"{what} {format_bytes(n)}" for what, n in top)


def _texture_roles(scene) -> dict[str, set[str]]:
    """Texture name -> the GL roles the materials make of it."""
    roles: dict[str, set[str]] = {}
    if scene.settings.features.texturing == "none":
        return roles
    for material in scene.materials.values():
        for attribute, role in (
            ("diffuse_map", "color"),
            ("specular_map", "color"),
            ("emission_map", "color"),
            ("normal_map", "normal"),
            ("height_map", "normal"),
        ):
            name = getattr(material, attribute, None)
            if name:
                roles.setdefault(name, set()).add(role)
        if getattr(material, "height_map", None) and getattr(material, "parallax_scale", 0.0):
            roles[material.height_map].add("height")
    return roles


def image_size(path: Path) -> tuple[int, int] | None:
    """(width, height) from an image file's header (nothing decoded); None when unreadable."""
    from PIL import Image

    if check_regular(path) is not None:
        return None
    try:
        with Image.open(path) as image:
            return image.size
    except Exception:  # noqa: BLE001 -- the loader reports unreadable images
        return None


def texture_texels(spec, base_dir: Path) -> tuple[int, int]:
    """(width, height) of a texture: its size, or its image file's header."""
    if spec.procedural is not None:
        return spec.size, spec.size
    header_size = getattr(spec, "header_size", None)  # a model's image, sized from its header (validate)
    if header_size is not None:
        return header_size
    if spec.data is not None:  # decoded already (model files, the Python API)
        return spec.data.shape[1], spec.data.shape[0]
    path = Path(spec.file)
    return image_size(path if path.is_absolute() else base_dir / path) or (0, 0)


def _shadow_atlas(light) -> tuple[int, int]:
    tiles = {"point": 6, "spot": 1}.get(light.type, light.shadow_map.cascades)
    size = tile_size(light.shadow_map.size, tiles)
    cols, rows = atlas_grid(tiles, size)
    return cols * size, rows * size


def _mapped_lights(scene) -> list:
    if not scene.settings.features.shadows:
        return []
    return [light for light in scene.lights if light.shadows == "map"]


def estimate(scene, size: tuple[int, int] | None = None) -> Estimate:
    """The scene's estimated peak memory, item by item (see the module doc)."""
    width, height = size or (scene.settings.width, scene.settings.height)
    samples = scene.settings.samples
    out = Estimate()
    pixels = width * height
    per_pixel = _TARGET_BYTES + _READBACK_BYTES + (samples * _MSAA_BYTES if samples > 1 else _GBUFFER_BYTES)
    out.add(f"render targets {width}x{height}x{samples}", pixels * per_pixel)
    for name, roles in _texture_roles(scene).items():
        spec = scene.textures.get(name)
        if spec is None:
            continue
        w, h = texture_texels(spec, scene.base_dir)
        out.add(f"texture {name!r}", w * h * (sum(_TEXEL_GPU[r] for r in roles) * 4 / 3 + _TEXEL_CPU))
    for light in _mapped_lights(scene):
        w, h = _shadow_atlas(light)
        out.add(f"shadow atlas {light.name!r}", w * h * _DEPTH_TEXEL)
    for name, mesh in scene.meshes.items():
        vertices = getattr(mesh, "vertex_count", None)  # a MeshHeader (validate) has counts only
        vertices = len(mesh.positions) if vertices is None else vertices
        out.add(f"mesh {name!r}", vertices * _VERTEX_BYTES + mesh.triangle_count * _TRIANGLE_BYTES)
    return out


def _driver_problems(scene, limits: DriverLimits, size) -> list[tuple[str, str]]:
    problems = []
    width, height = size or (scene.settings.width, scene.settings.height)
    max_w, max_h = limits.max_target_side
    for key, value, most in (("width", width, max_w), ("height", height, max_h)):
        if value > most:
            problems.append(
                (f"settings.{key}", f"{value} exceeds the largest render target of {most} in {limits.source}")
            )
    if scene.settings.samples > limits.max_samples:
        problems.append(
            (
                "settings.samples",
                f"{scene.settings.samples} samples exceed the maximum of {limits.max_samples} in {limits.source}",
            )
        )
    base = scene.base_dir
    for name in _texture_roles(scene):
        spec = scene.textures.get(name)
        if spec is None:
            continue
        w, h = texture_texels(spec, base)
        if max(w, h) > limits.max_texture_size:
            problems.append(
                (f"textures.{name}", f"{w}x{h} exceeds the texture size {limits.max_texture_size} of {limits.source}")
            )
        elif spec.file is not None and w * h > MAX_IMAGE_FILE_TEXELS:
            problems.append((f"textures.{name}.file", f"{w}x{h} texels exceed the limit of {MAX_IMAGE_FILE_TEXELS}"))
    for light in _mapped_lights(scene):
        w, h = _shadow_atlas(light)
        if max(w, h) > limits.max_texture_size:
            problems.append(
                (
                    f"{light.path}.shadow_map.size",
                    f"a {w}x{h} shadow atlas exceeds the texture size {limits.max_texture_size} of {limits.source}",
                )
            )
    return problems


def _bound_problems(scene, size) -> list[tuple[str, str]]:
    problems = []
    width, height = size or (scene.settings.width, scene.settings.height)
    if width * height > MAX_IMAGE_PIXELS:
        problems.append(("settings", f"{width}x{height} pixels exceed the limit of {MAX_IMAGE_PIXELS}"))
    if len(scene.lights) > MAX_LIGHTS:
        problems.append(("nodes", f"{len(scene.lights)} lights exceed the limit of {MAX_LIGHTS}"))
    elif width * height * len(scene.lights) > MAX_PIXEL_LIGHTS:
        problems.append(
            (
                "nodes",
                f"{width}x{height} pixels times {len(scene.lights)} lights exceed the limit of {MAX_PIXEL_LIGHTS} "
                "(the lighting passes' time grows with it)",
            )
        )
    triangles = sum(scene.meshes[i.mesh].triangle_count for i in scene.instances if i.mesh in scene.meshes)
    if triangles > MAX_SCENE_TRIANGLES:
        problems.append(("nodes", f"{triangles} triangles in all instances exceed the limit of {MAX_SCENE_TRIANGLES}"))
    texels = sum(
        scene.textures[n].size ** 2
        for n in _texture_roles(scene)
        if n in scene.textures and scene.textures[n].procedural is not None
    )
    if texels > MAX_PROCEDURAL_TEXELS:
        problems.append(
            ("textures", f"{texels} procedural texels in all textures exceed the limit of {MAX_PROCEDURAL_TEXELS}")
        )
    return problems


def check_resources(
    scene, limits: DriverLimits, max_memory: int | None = DEFAULT_MAX_MEMORY, size: tuple[int, int] | None = None
) -> list[str]:
    """Located problems of a scene against the driver limits, the static bounds and the budget."""
    source = str(scene.path) if scene.path is not None else "<scene>"
    problems = [f"{source}: {loc}: {message}" for loc, message in _driver_problems(scene, limits, size)]
    problems += [f"{source}: {loc}: {message}" for loc, message in _bound_problems(scene, size)]
    if max_memory is not None and not problems:
        cost = estimate(scene, size)
        if cost.total > max_memory:
            problems.append(
                f"{source}: needs an estimated {format_bytes(cost.total)} of memory, over the budget of "
                f"{format_bytes(max_memory)} (--max-memory); largest: {cost.largest()}"
            )
    return problems
