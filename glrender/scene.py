"""The scene model: plain Python and numpy, no GL.

A :class:`Scene` is what `scene_loader.load_scene` returns once a scene file
has been validated. Everything here is resolved: references are checked, node
transforms are composed to world matrices, lights carry world positions and
directions, and every mesh is loaded (so its bounds are known).

Matrix convention: 4x4 float64 numpy arrays acting on column vectors,
``p_world = world @ [x, y, z, 1]``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional

import numpy as np

from .geometry import MeshData
from .transforms import look_at, perspective

TEXTURING_MODES = ("bump", "texture", "none")
VERTEX_DATA_MODES = ("static", "stream")
LIGHTING_MODELS = (
    "lambert",
    "phong",
    "blinn-phong",
    "blinn-phong-normalized",
    "cook-torrance",
    "oren-nayar",
    "minnaert",
)
SHADING_MODES = ("pixel", "vertex", "flat")
LIGHT_TYPES = ("point", "spot", "directional")
SHADOW_METHODS = ("none", "volume", "map")
TONEMAPS = ("clamp", "reinhard", "aces")
SHADOW_FILTERS = ("none", "hw", "pcf2", "pcf3", "pcf5", "poisson", "pcss")
MICROFACET_DISTRIBUTIONS = ("ggx", "beckmann")
ALPHA_MODES = ("opaque", "mask", "blend")
LIGHT_UNITS = ("glrender", "physical")
TEXTURE_WRAPS = ("repeat", "clamp")
TEXTURE_FILTERS = ("trilinear", "linear", "nearest")


@dataclass
class Features:
    texturing: str = "bump"
    shadows: bool = True
    culling: bool = True
    vertex_data: str = "static"


@dataclass
class Settings:
    width: int = 640
    height: int = 480
    samples: int = 1
    background: tuple = (0.0, 0.0, 0.0)
    ambient: tuple = (0.05, 0.05, 0.05)
    features: Features = field(default_factory=Features)
    tonemap: str = "clamp"
    exposure: float = 1.0
    anisotropy: int = 1  # texture anisotropic filtering (1: trilinear only)
    light_batch: int = 8  # unshadowed lights per lighting pass (1: a pass per light)
    light_units: str = "glrender"  # "physical": candela / lux, BRDF with 1/pi, inverse square (docs/lighting.md)


@dataclass
class Camera:
    position: tuple = (0.0, 2.0, 8.0)
    target: tuple = (0.0, 0.0, 0.0)
    up: tuple = (0.0, 1.0, 0.0)
    fov_y: float = 60.0
    near: float = 0.1
    far: float = 100.0  # math.inf for "infinite"

    def view_matrix(self) -> np.ndarray:
        """Eye-from-world look-at matrix (gluLookAt)."""
        return look_at(self.position, self.target, self.up)

    def projection_matrix(self, aspect: float) -> np.ndarray:
        """Clip-from-eye OpenGL perspective; an infinite far plane uses the limit far -> inf."""
        return perspective(math.tan(math.radians(self.fov_y) / 2.0), aspect, self.near, self.far)


@dataclass
class TextureSpec:
    name: str
    file: Optional[Path] = None
    procedural: Optional[str] = None
    srgb: bool = True
    size: int = 256
    params: dict = field(default_factory=dict)
    # In-memory pixels (models, the Python API): float [0, 1] or uint8, top row first.
    data: Optional[np.ndarray] = None
    wrap: tuple = ("repeat", "repeat")  # (u, v): "repeat" or "clamp"
    filter: str = "trilinear"  # "trilinear", "linear" (no mips) or "nearest"


@dataclass
class Material:
    name: str
    model: str = "blinn-phong"
    shading: str = "pixel"
    diffuse: tuple = (0.8, 0.8, 0.8)
    specular: tuple = (0.5, 0.5, 0.5)
    shininess: float = 32.0
    roughness: float = 0.5
    metallic: float = 0.0
    emissive: tuple = (0.0, 0.0, 0.0)
    diffuse_map: Optional[str] = None
    normal_map: Optional[str] = None
    height_map: Optional[str] = None
    bump_scale: float = 1.0
    # Extensions beyond the v1 contract (documented in docs/scene-format.md).
    specular_map: Optional[str] = None
    emission_map: Optional[str] = None
    distribution: str = "ggx"  # cook-torrance: "ggx" or "beckmann"
    minnaert_k: float = 1.0  # minnaert darkening exponent (1 = Lambert)
    parallax_scale: float = 0.0  # offset mapping scale (0 = off)
    parallax_bias: float = 0.0
    uv_scale: tuple = (1.0, 1.0)
    # glTF's metallic-roughness model (docs/scene-format.md, "Model materials").
    metal_rough_map: Optional[str] = None  # linear: G scales roughness, B scales metallic
    occlusion_map: Optional[str] = None  # linear: R, on the ambient term only
    occlusion_strength: float = 1.0
    alpha_mode: str = "opaque"  # "opaque", "mask" or "blend"
    alpha_cutoff: float = 0.5
    opacity: float = 1.0  # the base colour's alpha (times the diffuse map's and the vertex colour's)
    double_sided: bool = False
    vertex_colors: bool = False  # multiply by the mesh's colours (set by the model importer)


@dataclass
class ShadowMapSettings:
    size: int = 1024
    filter: str = "pcf3"  # none, hw, pcf2, pcf3, pcf5, poisson, pcss
    bias: float = 0.0005  # constant depth bias, fraction of the map's depth range
    slope_bias: float = 1.5  # polygon offset factor in the depth pass
    normal_bias: float = 0.0  # lookup offset along N: texels x sin(N, light axis) (moves edges)
    cascades: int = 1  # directional lights only, 1..4
    split_lambda: float = 0.75
    blend: float = 0.1  # cascade blend band, fraction of a slice
    light_size: float = 0.05  # PCSS: sphere (point) / disc (spot) radius, world units; directional: tan(angular radius)
    debug_cascades: bool = False  # tint lit pixels by cascade (directional lights)


@dataclass
class Light:
    name: str
    type: str
    color: tuple = (1.0, 1.0, 1.0)
    intensity: float = 1.0
    position: Optional[np.ndarray] = None  # world, point/spot
    direction: Optional[np.ndarray] = None  # world, unit, spot/directional
    radius: float = math.inf  # point/spot influence radius
    attenuation: tuple = (1.0, 0.0, 0.0)
    inner_angle: float = 30.0
    outer_angle: float = 45.0
    shadows: str = "none"
    shadow_map: ShadowMapSettings = field(default_factory=ShadowMapSettings)
    path: str = ""  # e.g. "nodes[2].light"


@dataclass
class Instance:
    """One mesh placed in the world by a node."""

    name: str
    mesh: str
    material: str
    world: np.ndarray
    cast_shadows: bool = True
    receive_shadows: bool = True
    path: str = ""  # e.g. "nodes[1].children[0]"
    sphere_center: np.ndarray = field(default_factory=lambda: np.zeros(3))
    sphere_radius: float = 0.0

    @property
    def normal_matrix(self) -> np.ndarray:
        """Inverse transpose of the upper 3x3, for normals."""
        return np.linalg.inv(self.world[:3, :3]).T


@dataclass
class Scene:
    path: Optional[Path]
    settings: Settings
    camera: Camera
    textures: dict  # name -> TextureSpec
    materials: dict  # name -> Material
    meshes: dict  # name -> MeshData (loaded)
    instances: list  # [Instance]
    lights: list  # [Light]

    def move(self, instance: str, world: np.ndarray) -> None:
        """Place the instance named `instance` at `world` (4x4) for the next frames."""
        for inst in self.instances:
            if inst.name == instance:
                inst.world = np.asarray(world, dtype=np.float64)
                inst.sphere_center, inst.sphere_radius = world_bounding_sphere(self.meshes[inst.mesh], inst.world)
                return
        raise KeyError(f"no instance named {instance!r}")

    @property
    def base_dir(self) -> Path:
        return self.path.parent if self.path else Path.cwd()

    @property
    def aspect(self) -> float:
        return self.settings.width / self.settings.height


def world_bounding_sphere(mesh: MeshData, world: np.ndarray) -> tuple[np.ndarray, float]:
    """A sphere enclosing the mesh under `world` (centre, radius)."""
    center = world[:3, :3] @ mesh.sphere_center + world[:3, 3]
    scale = float(np.max(np.linalg.norm(world[:3, :3], axis=0)))
    return center, mesh.sphere_radius * scale
