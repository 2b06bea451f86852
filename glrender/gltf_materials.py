"""glTF 2.0 materials, textures, cameras and KHR_lights_punctual -> glrender's scene model. No GL.

Materials become ``cook-torrance`` materials (docs/scene-format.md, "Model
materials", has the table): the base colour factor and texture (sRGB) are the
diffuse colour and map, the metallic and roughness factors scale the
metallicRoughnessTexture's B and G channels (linear), the normal texture is
baked with its ``scale`` (``n = normalize(n.xy * scale, n.z)``), the
occlusion texture (R, linear) with its ``strength`` darkens the ambient term
only, the emissive factor (times KHR_materials_emissive_strength) scales the
emissive texture (sRGB). ``specular`` is 0.5, glrender's F0 = 0.04 of glTF's
dielectrics. Texture colour space goes by role: one texture used as base
colour and as metallic-roughness gives two GL textures.

Lights (KHR_lights_punctual): glrender's BRDFs are pi times glTF's (its
Lambert has no 1/pi, docs/lighting.md), so a glTF intensity I (candela for
point and spot lights, lux for directional ones) becomes glrender intensity
``I / pi`` with inverse-square attenuation (0, 0, 1) and the glTF ``range`` as
``radius`` (glrender's window ``clamp(1 - (d/r)^4, 0, 1)^2`` is the one
KHR_lights_punctual recommends); the outgoing radiance is then the glTF
one's exactly. Cone angles convert from radians to degrees; glrender's cone
edge is a smoothstep between the two cosines.
"""

from __future__ import annotations

import io
import math
from typing import Any

import numpy as np

from .gltf_reader import GltfDocument, GltfError
from .limits import MAX_IMAGE_FILE_TEXELS
from .model_headers import TextureHeader, image_header_size
from .scene import Camera, Material, TextureSpec

_WRAPS = {10497: "repeat", 33071: "clamp", 33648: "repeat"}  # MIRRORED_REPEAT falls back to repeat
_MIN_FILTERS = {9728: "nearest", 9729: "linear"}  # the mipmapped filters: trilinear
DEFAULT_MATERIAL = Material("gltf default", model="cook-torrance", diffuse=(1.0, 1.0, 1.0), metallic=1.0, roughness=1.0)


_decoded = {"images": 0}  # images decoded in this process (``validate`` decodes none: tests count)


def decoded_images() -> int:
    """How many images `decode_image` has decoded in this process."""
    return _decoded["images"]


def decode_image(blob: bytes, where: str) -> np.ndarray:
    """An encoded image (PNG, JPEG) as uint8, top row first: (H, W) or (H, W, C)."""
    from PIL import Image

    _decoded["images"] += 1

    try:
        with Image.open(io.BytesIO(blob)) as opened:
            if opened.width * opened.height > MAX_IMAGE_FILE_TEXELS:  # from the header, before decoding
                raise GltfError(
                    f"{where}: a {opened.width}x{opened.height} image is too large "
                    f"(the limit is {MAX_IMAGE_FILE_TEXELS} texels)"
                )
            opened.load()
            image: Image.Image = opened
            if image.mode not in ("L", "LA", "RGB", "RGBA"):
                image = image.convert("RGBA" if "A" in image.mode or "transparency" in image.info else "RGB")
            pixels = np.asarray(image)
    except GltfError:
        raise
    except Exception as exc:  # noqa: BLE001 -- Pillow raises many types for bad data
        raise GltfError(f"{where}: cannot decode image: {exc}") from None
    return np.ascontiguousarray(pixels, dtype=np.uint8)


def scaled_normal_map(values: np.ndarray, scale: float) -> np.ndarray:
    """A biased normal map (n * 0.5 + 0.5, float32) with glTF's normalTexture.scale baked in
    (8-bit `values`)."""
    rgb = values[..., :3] if values.ndim == 3 else np.repeat(values[..., None], 3, axis=-1)
    n = rgb.astype(np.float32) * np.float32(2.0 / 255.0) - 1.0
    n[..., :2] *= scale
    n /= np.maximum(np.linalg.norm(n, axis=-1, keepdims=True), 1e-6)
    return n * 0.5 + 0.5


class MaterialImporter:
    """The materials and textures of one document, each made once, names prefixed by `prefix`."""

    def __init__(self, doc: GltfDocument, prefix: str = "", headers_only: bool = False):
        self.doc, self.prefix, self.headers_only = doc, prefix, headers_only  # headers: model_headers.py
        self.textures: dict[str, TextureSpec] = {}
        self.materials: dict[str, Material] = {}
        self._images: dict[int, np.ndarray] = {}

    def image(self, index: int) -> np.ndarray:
        if index not in self._images:
            self._images[index] = decode_image(self.doc.image_bytes(index), f"images[{index}]")
        return self._images[index]

    def texture(self, info: dict, kind: str, where: str) -> str:
        """The TextureSpec of a textureInfo for `kind` "srgb", "linear" or "normal"."""
        index = info.get("index")
        texture = self.doc.json.get("textures", [])
        if not isinstance(index, int) or not 0 <= index < len(texture):
            raise GltfError(f"{where}.index: no textures[{index}]")
        tex = texture[index]
        source = tex.get("source")
        for ext in ("EXT_texture_webp", "KHR_texture_basisu"):
            if source is None and ext in tex.get("extensions", {}):
                raise GltfError(f"textures[{index}]: {ext} images are not supported")
        scale = float(info.get("scale", 1.0)) if kind == "normal" else 1.0
        name = f"{self.prefix}texture{index}:{kind}" + (f"*{scale:g}" if scale != 1.0 else "")
        if name not in self.textures:
            sampler = self.doc.json.get("samplers", [])[tex["sampler"]] if "sampler" in tex else {}
            wrap = (
                _WRAPS.get(sampler.get("wrapS", 10497), "repeat"),
                _WRAPS.get(sampler.get("wrapT", 10497), "repeat"),
            )
            filtering = _MIN_FILTERS.get(int(sampler.get("minFilter", 0)), "trilinear")
            if self.headers_only:
                size = image_header_size(self.doc, source, f"images[{source}]")
                self.textures[name] = TextureHeader(
                    name, srgb=kind == "srgb", wrap=wrap, filter=filtering, header_size=size
                )
                return name
            values = self.image(source)
            if kind == "normal" and scale != 1.0:
                values = scaled_normal_map(values, scale)
            self.textures[name] = TextureSpec(name, srgb=kind == "srgb", data=values, wrap=wrap, filter=filtering)
        return name

    def material(self, index: int | None, vertex_colors: bool) -> str:
        """The glrender material of glTF material `index` (None: the spec's default material)."""
        name = f"{self.prefix}material{'' if index is None else index}" + (":vertex colours" if vertex_colors else "")
        if name in self.materials:
            return name
        if index is None:
            material = Material(**{**DEFAULT_MATERIAL.__dict__, "name": name, "vertex_colors": vertex_colors})
        else:
            material = self._convert(index, name)
            material.vertex_colors = vertex_colors
        self.materials[name] = material
        return name

    def _convert(self, index: int, name: str) -> Material:
        where = f"materials[{index}]"
        items = self.doc.json.get("materials", [])
        if not 0 <= index < len(items):
            raise GltfError(f"meshes: primitive refers to missing {where}")
        m = items[index]
        pbr = m.get("pbrMetallicRoughness", {})
        ext = m.get("extensions", {})
        base = [float(x) for x in pbr.get("baseColorFactor", (1.0, 1.0, 1.0, 1.0))]
        strength = float(ext.get("KHR_materials_emissive_strength", {}).get("emissiveStrength", 1.0))
        out = Material(
            name,
            model="cook-torrance",
            diffuse=tuple(base[:3]),
            opacity=base[3],
            specular=(0.5, 0.5, 0.5),
            metallic=float(pbr.get("metallicFactor", 1.0)),
            roughness=float(pbr.get("roughnessFactor", 1.0)),
            emissive=tuple(float(x) * strength for x in m.get("emissiveFactor", (0.0, 0.0, 0.0))),
            alpha_mode=str(m.get("alphaMode", "OPAQUE")).lower(),
            alpha_cutoff=float(m.get("alphaCutoff", 0.5)),
            double_sided=bool(m.get("doubleSided", False)),
        )
        if out.alpha_mode not in ("opaque", "mask", "blend"):
            raise GltfError(f"{where}.alphaMode: expected OPAQUE, MASK or BLEND, got {m['alphaMode']!r}")
        slots: list[tuple[str, Any, str]] = [
            ("diffuse_map", pbr.get("baseColorTexture"), "srgb"),
            ("metal_rough_map", pbr.get("metallicRoughnessTexture"), "linear"),
            ("normal_map", m.get("normalTexture"), "normal"),
            ("occlusion_map", m.get("occlusionTexture"), "linear"),
            ("emission_map", m.get("emissiveTexture"), "srgb"),
        ]
        for field_name, info, kind in slots:
            if isinstance(info, dict):
                setattr(out, field_name, self.texture(info, kind, f"{where}.{field_name}"))
        if isinstance(m.get("occlusionTexture"), dict):
            out.occlusion_strength = float(m["occlusionTexture"].get("strength", 1.0))
        if out.emission_map and not any(out.emissive):
            out.emission_map = None
        return out


def texture_infos(doc: GltfDocument, material: int | None) -> list[dict]:
    """The textureInfo objects of a material, base colour first."""
    if material is None:
        return []
    m = doc.json.get("materials", [])[material]
    pbr = m.get("pbrMetallicRoughness", {})
    infos = [pbr.get("baseColorTexture"), pbr.get("metallicRoughnessTexture")]
    infos += [m.get(k) for k in ("normalTexture", "occlusionTexture", "emissiveTexture")]
    return [i for i in infos if isinstance(i, dict)]


def uv_set_and_transform(doc: GltfDocument, material: int | None) -> tuple[int, np.ndarray]:
    """The UV set a primitive's textures read and KHR_texture_transform as a 3x3 on (u, v, 1),
    both taken from the material's first texture (base colour first)."""
    infos = texture_infos(doc, material)
    if not infos:
        return 0, np.identity(3)
    info = infos[0]
    xf = info.get("extensions", {}).get("KHR_texture_transform", {})
    uv_set = int(xf.get("texCoord", info.get("texCoord", 0)))
    ox, oy = xf.get("offset", (0.0, 0.0))
    sx, sy = xf.get("scale", (1.0, 1.0))
    r = float(xf.get("rotation", 0.0))
    t = np.array([[1, 0, ox], [0, 1, oy], [0, 0, 1]], dtype=np.float64)
    # The extension's GLSL mat3(cos, sin, 0, -sin, cos, 0, 0, 0, 1) is column-major.
    rot = np.array([[math.cos(r), -math.sin(r), 0], [math.sin(r), math.cos(r), 0], [0, 0, 1]])
    return uv_set, t @ rot @ np.diag([sx, sy, 1.0])


def gltf_uvs(uv: np.ndarray, transform: np.ndarray) -> np.ndarray:
    """glTF texture coordinates (v down the image) -> glrender's (v up: the image's top at v = 1)."""
    moved = uv @ transform[:2, :2].T + transform[:2, 2]
    return np.stack([moved[:, 0], 1.0 - moved[:, 1]], axis=1)


# --------------------------------------------------------------------------- cameras and lights


def camera_of(doc: GltfDocument, node: dict, world: np.ndarray) -> Camera | None:
    """A perspective camera node -> Camera (None for orthographic ones)."""
    cameras = doc.json.get("cameras", [])
    spec = cameras[node["camera"]] if 0 <= node["camera"] < len(cameras) else {}
    persp = spec.get("perspective")
    if spec.get("type") != "perspective" or not isinstance(persp, dict):
        return None
    position = world[:3, 3]
    forward = _unit(world[:3, :3] @ [0.0, 0.0, -1.0])
    up = _unit(world[:3, :3] @ [0.0, 1.0, 0.0])
    far = persp.get("zfar")
    return Camera(
        position=tuple(position),
        target=tuple(position + forward),
        up=tuple(up),
        fov_y=math.degrees(float(persp.get("yfov", math.radians(60.0)))),
        near=float(persp.get("znear", 0.1)),
        far=math.inf if far is None else float(far),
    )


def punctual_light(doc: GltfDocument, index: int, world: np.ndarray, name: str) -> dict:
    """A KHR_lights_punctual light placed by its node -> a scene-file light node (a dict)."""
    lights = doc.json.get("extensions", {}).get("KHR_lights_punctual", {}).get("lights", [])
    if not 0 <= index < len(lights):
        raise GltfError(f"node {name!r}: KHR_lights_punctual light {index} does not exist")
    spec = lights[index]
    kind = spec.get("type")
    if kind not in ("point", "spot", "directional"):
        raise GltfError(f"KHR_lights_punctual.lights[{index}].type: expected point, spot or directional")
    light: dict[str, Any] = {
        "type": kind,
        "color": [float(c) for c in spec.get("color", (1.0, 1.0, 1.0))],
        "intensity": float(spec.get("intensity", 1.0)),  # candela or lux: settings.light_units physical
        "shadows": "map",
    }
    node: dict[str, Any] = {"name": name, "light": light}
    if kind != "point":
        light["direction"] = [float(x) for x in _unit(world[:3, :3] @ [0.0, 0.0, -1.0])]
    if kind != "directional":
        node["translation"] = [float(x) for x in world[:3, 3]]
        if "range" in spec:
            light["radius"] = float(spec["range"])
    if kind == "spot":
        cone = spec.get("spot", {})
        light["inner_angle"] = math.degrees(float(cone.get("innerConeAngle", 0.0)))
        light["outer_angle"] = math.degrees(float(cone.get("outerConeAngle", math.pi / 4.0)))
    return node


def physical_to_glrender(intensity: float) -> float:
    """glTF candela (point, spot) or lux (directional) -> glrender intensity: I / pi (glrender's
    BRDFs are pi times glTF's)."""
    return intensity / math.pi


def _unit(v) -> np.ndarray:
    v = np.asarray(v, dtype=np.float64)
    n = float(np.linalg.norm(v))
    return v / n if n > 1e-12 else np.array([0.0, 0.0, -1.0])
