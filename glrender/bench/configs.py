"""What the benchmark measures: the harness options, the TreeScene variants and every configuration.

A configuration (`Config`) is a name and a parameter dict. The parameters say
how to change the TreeScene JSON (`scene_data`: texturing, lights, shadows,
vertex data, materials, camera, settings) and, under ``"options"``, which
`glrender.options.RenderOptions` fields differ from the defaults (e.g.
``{"volume_path": "gpu"}``); `render_options` turns that into the frozen value
the harness hands to the `Renderer`.
"""

from __future__ import annotations

import copy
import math
import os
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .. import treescene
from ..geometry import MeshData
from ..options import DEFAULT_OPTIONS, RenderOptions
from ..scene_loader import load_scene

# --------------------------------------------------------------------------- harness options


@dataclass
class BenchOptions:
    """How long and at what size the harness measures (not how the renderer renders: `RenderOptions`)."""

    quick: bool = False
    size: tuple = (640, 480)
    out: Path = Path("bench/out")
    backend: str | None = None
    studies: list = field(default_factory=list)
    scene_path: Path | None = None
    pyrender_python: str | None = None
    progress: bool = True
    # timing (seconds)
    warmup_s: float = 0.3
    measure_s: float = 1.5
    min_frames: int = 4
    profile_frames: int = 2
    rounds: int = 2  # features: round-robin passes over the matrix
    pair_rounds: int = 4  # optimisations: alternating on/off blocks
    accuracy_size: tuple = (320, 240)

    @classmethod
    def make(cls, quick=False, size=None, **kw):
        o = cls(quick=quick, **kw)
        o.size = tuple(size) if size else (640, 480)
        if quick:
            o.warmup_s, o.measure_s, o.min_frames = 0.0, 0.25, 2
            o.profile_frames, o.rounds, o.pair_rounds = 1, 1, 2
            o.accuracy_size = _fit_size(o.size, (160, 120))
        else:
            o.accuracy_size = _fit_size(o.size, (640, 480))
        return o


def _fit_size(size, cap):
    """`size` scaled down (aspect kept) so that it fits in `cap`."""
    w, h = size
    s = min(1.0, cap[0] / w, cap[1] / h)
    return max(8, round(w * s)), max(6, round(h * s))


STUDIES = (
    "floors",
    "features",
    "optimisations",
    "shadow_map_size",
    "shadow_filter",
    "cascades",
    "shadow_volumes",
    "shading_rate",
    "brdf",
    "penumbra",
    "pyrender",
)
STUDY_TITLES = {
    "floors": "Machine floors",
    "features": "The paper's feature matrix (Table 2)",
    "optimisations": "Culling, scissor, batching and z-pass savings",
    "shadow_map_size": "Shadow map size",
    "shadow_filter": "Shadow map filter",
    "cascades": "Cascaded shadow maps (directional light)",
    "shadow_volumes": "Shadow volumes vs the ray-cast reference",
    "shading_rate": "Per-vertex vs per-pixel shading",
    "brdf": "Lighting models: Blinn-Phong vs Cook-Torrance vs Oren-Nayar",
    "penumbra": "Soft shadows: penumbra width against a physical area light",  # study_penumbra.py
    "pyrender": "Side by side with pyrender",
}


# --------------------------------------------------------------------------- scenes


def find_treescene(explicit=None) -> Path:
    """The TreeScene: given, $GLRENDER_TREESCENE, the checkout's scenes/, or else
    generated once (deterministically, the committed files' twin) into a cache folder."""
    candidates = []
    if explicit:
        candidates.append(Path(explicit))
    if os.environ.get("GLRENDER_TREESCENE"):
        candidates.append(Path(os.environ["GLRENDER_TREESCENE"]))
    candidates += [
        Path.cwd() / "scenes" / "treescene.json",
        Path(__file__).resolve().parents[2] / "scenes" / "treescene.json",
    ]
    for path in candidates:
        if path.is_file():
            return path
    if explicit or os.environ.get("GLRENDER_TREESCENE"):
        raise FileNotFoundError(f"TreeScene not found: {candidates[0]}")
    cache = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "glrender"
    path = cache / "treescene.json"
    if not path.is_file():
        print(f"glrender bench: generating the TreeScene into {cache}", file=sys.stderr)
        treescene.generate(cache)
    return path


# Lights 6 to 8 (the TreeScene has 5): high above every caster, same radius and falloff.
EXTRA_LIGHTS = [
    ("extra6", [4.5, 7.2, -2.5], [0.9, 0.85, 1.0], 0.9),
    ("extra7", [-2.5, 7.6, 7.0], [1.0, 0.95, 0.8], 0.9),
    ("extra8", [7.5, 6.8, -0.5], [0.8, 1.0, 0.95], 0.9),
    ("extra9", [-7.0, 7.0, -1.0], [1.0, 0.85, 0.85], 0.9),
    ("extra10", [2.0, 7.8, 6.5], [0.85, 0.9, 1.0], 0.9),
]
SUN = {"type": "directional", "direction": [-0.45, -1.0, -0.35], "color": [1.0, 0.96, 0.9], "intensity": 2.2}
CLOSEUP_CAMERA = {
    "position": [-1.2, 3.2, 7.4],
    "target": [-4.2, 2.6, 3.0],
    "up": [0, 1, 0],
    "fov_y": 50,
    "near": 0.1,
    "far": 80,
}


def shininess_to_roughness(s: float) -> float:
    """The microfacet roughness whose GGX lobe roughly matches Blinn-Phong exponent s."""
    return float(min(1.0, max(0.05, math.sqrt(2.0 / (s + 2.0)))))


def scene_data(base: dict, p: dict, size) -> dict:
    """The TreeScene JSON with the configuration `p` applied (see `Config`)."""
    data = copy.deepcopy(base)
    settings = data.setdefault("settings", {})
    settings["width"], settings["height"] = int(size[0]), int(size[1])
    feats = settings.setdefault("features", {})
    feats["texturing"] = p.get("texturing", "bump")
    feats["vertex_data"] = p.get("vertex_data", "static")
    feats["culling"] = bool(p.get("culling", False))
    shadows = p.get("shadows", "none")
    feats["shadows"] = shadows != "none"
    if "light_batch" in p:
        settings["light_batch"] = int(p["light_batch"])
    if "samples" in p:
        settings["samples"] = int(p["samples"])
    if "ambient" in p:
        settings["ambient"] = list(p["ambient"])
    if p.get("camera") == "closeup":
        data["camera"] = dict(CLOSEUP_CAMERA)
    # materials
    for mat in data.get("materials", {}).values():
        if p.get("model"):
            roughness = shininess_to_roughness(float(mat.get("shininess", 32)))
            mat["model"] = p["model"]
            if p["model"] in ("cook-torrance", "oren-nayar"):
                mat["roughness"] = round(roughness, 4)
        if p.get("shading"):
            mat["shading"] = p["shading"]
    # lights
    nodes = [n for n in data.get("nodes", []) if "light" not in n]
    light_nodes = [n for n in data.get("nodes", []) if "light" in n]
    template = (
        copy.deepcopy(light_nodes[0]["light"])
        if light_nodes
        else {"type": "point", "radius": 18.0, "attenuation": [1.0, 0.0, 0.02]}
    )
    for name, pos, color, intensity in EXTRA_LIGHTS:
        extra = copy.deepcopy(template)
        extra.update(color=color, intensity=intensity)
        light_nodes.append({"name": f"light_{name}", "translation": pos, "light": extra})
    chosen: list[dict]
    if p.get("light_kind") == "sun":
        chosen = [{"name": "light_sun", "light": copy.deepcopy(SUN)}]
    else:
        count = int(p.get("lights", 5))
        if count > len(light_nodes):
            raise ValueError(f"at most {len(light_nodes)} point lights, asked for {count}")
        chosen = light_nodes[:count]
    only = p.get("only_light")
    if only is not None:
        chosen = [chosen[only]]
    for node in chosen:
        light = node["light"]
        light["shadows"] = shadows
        if shadows == "map":
            light["shadow_map"] = dict(p.get("shadow_map", {}))
        else:
            light.pop("shadow_map", None)
    data["nodes"] = nodes + chosen
    return data


def build_scene(base: dict, scene_path: Path, p: dict, size, assets=None):
    """The scene of configuration `p` (`assets`: an AssetCache shared by the run, or None)."""
    data = scene_data(base, p, size)
    scene = load_scene(scene_path, data=data, overrides=list(p.get("overrides", ())), assets=assets)
    if p.get("tessellation"):
        levels = int(p["tessellation"])
        scene.meshes = {name: subdivide(mesh, levels) for name, mesh in scene.meshes.items()}
    return scene


def subdivide(mesh, levels: int):
    """Midpoint subdivision (1 triangle -> 4 per level): the same flat surface, finer
    vertex sampling (normals renormalised, UVs averaged)."""
    pos = mesh.positions.astype(np.float64)
    nrm = mesh.normals.astype(np.float64)
    uv = None if mesh.uvs is None else mesh.uvs.astype(np.float64)
    idx = mesh.indices.astype(np.int64)
    for _ in range(levels):
        f = len(idx)
        edges = np.concatenate([idx[:, [0, 1]], idx[:, [1, 2]], idx[:, [2, 0]]])
        edges.sort(axis=1)
        uniq, inverse = np.unique(edges, axis=0, return_inverse=True)
        inverse = inverse.reshape(-1)
        n0 = len(pos)
        pos = np.concatenate([pos, (pos[uniq[:, 0]] + pos[uniq[:, 1]]) / 2.0])
        mid_n = nrm[uniq[:, 0]] + nrm[uniq[:, 1]]
        mid_n /= np.maximum(np.linalg.norm(mid_n, axis=1, keepdims=True), 1e-12)
        nrm = np.concatenate([nrm, mid_n])
        if uv is not None:
            uv = np.concatenate([uv, (uv[uniq[:, 0]] + uv[uniq[:, 1]]) / 2.0])
        m01, m12, m20 = (n0 + inverse[k * f : (k + 1) * f] for k in range(3))
        a, b, c = idx[:, 0], idx[:, 1], idx[:, 2]
        idx = np.concatenate(
            [
                np.stack([a, m01, m20], 1),
                np.stack([m01, b, m12], 1),
                np.stack([m20, m12, c], 1),
                np.stack([m01, m12, m20], 1),
            ]
        )
    return MeshData(mesh.name, pos, nrm, idx, uv)


# --------------------------------------------------------------------------- configurations


@dataclass
class Config:
    study: str
    name: str
    params: dict
    label: str = ""  # short label for plots and tables

    def key(self):
        p = self.params
        return (
            p.get("vertex_data", "static"),
            int(p.get("lights", 0)),
            p.get("shadows", "none"),
            p.get("texturing", "bump"),
        )


def feature_configs(quick: bool) -> list:
    """The paper's Table 2 variables: texturing x lights x shadows (x vertex data).

    Culling off and one pass per light (light_batch 1), as in the paper.
    """
    lights = (1, 5) if quick else (1, 2, 3, 4, 5, 6, 8)
    shadows = ("none", "volume") if quick else ("none", "volume", "map")
    configs = []
    for sh in shadows:
        for tex in ("bump", "texture", "none"):
            for n in lights:
                configs.append(_feature(tex, n, sh, "static"))
    stream_lights = (1, 5) if quick else lights
    for sh in ("none", "volume") if quick else ("none", "volume", "map"):
        for n in stream_lights:
            if quick and n == 1 and sh == "volume":
                continue
            configs.append(_feature("bump", n, sh, "stream"))
    return configs


def _feature(tex, n, sh, vd):
    params = {"texturing": tex, "lights": n, "shadows": sh, "vertex_data": vd, "culling": False, "light_batch": 1}
    if sh == "map":
        params["shadow_map"] = {"size": 1024, "filter": "pcf3"}
        params["options"] = dict(EVERY_FRAME)
    return Config("features", f"{tex}-L{n}-{sh}-{vd}", params, f"{tex} L{n} {sh} {vd}")


HEADLINE = {"texturing": "bump", "lights": 5, "shadows": "volume", "vertex_data": "static"}
# The paper's comparison draws every shadow map every frame: Table 2 and the accuracy studies
# time maps so; the optimisations study times what keeping them saves (shadow_map_cache).
EVERY_FRAME = {"shadow_map_cache": False}
MAP_CACHE_SWITCH = "shadow maps: kept while nothing they show moves (on) vs drawn every frame (off)"


# Optimisation switches: (label, how to turn it on, how to turn it off, where it lives). A switch
# is a scene setting (culling, light_batch) or a `RenderOptions` field (under "options").
def optimisation_switches():
    return [
        ("culling", {"culling": True}, {"culling": False}, "settings.features.culling"),
        ("light batching (8 lights per pass)", {"light_batch": 8}, {"light_batch": 1}, "settings.light_batch"),
        _option_switch("light scissor", "light_scissor", True, False),
        _option_switch("AABB after sphere test", "aabb_culling", True, False),
        _option_switch(
            "shadow volumes: CPU silhouettes (on) vs GPU extrusion of every edge quad (off)",
            "volume_path",
            "cpu",
            "gpu",
        ),
        _option_switch(
            "shadow volumes: z-pass where provably valid (on) vs always z-fail (off)",
            "volume_method",
            "per_caster",
            "zfail",
        ),
        _option_switch(
            "shadow volumes: a scissor per caster (on) vs the light's rectangle (off)", "caster_scissors", True, False
        ),
        _option_switch("texture filtering: trilinear only (on) vs 16x anisotropic (off)", "max_anisotropy", 1.0, 16.0),
        _option_switch(
            "shading: the plan's choice, deferred with light masks here (on) vs the paper's forward multipass (off)",
            "shading",
            "auto",
            "forward",
        ),
        _option_switch(
            "deferred shading: stencil lights as light masks and one pass (on) vs a pass per light (off)",
            "shading",
            "masked",
            "deferred",
        ),
        _option_switch(MAP_CACHE_SWITCH, "shadow_map_cache", True, False),
    ]


def _option_switch(label, name, on, off):
    return label, {"options": {name: on}}, {"options": {name: off}}, f"RenderOptions.{name}"


def render_options(p: dict) -> RenderOptions:
    """The RenderOptions of configuration `p`: the defaults with `p["options"]` applied
    (an unknown field or a bad value raises, and the configuration is recorded as skipped)."""
    changes = p.get("options")
    return DEFAULT_OPTIONS.with_(**changes) if changes else DEFAULT_OPTIONS


QUICK_SWITCHES = (
    "culling",
    "light batching (8 lights per pass)",
    "shadow volumes: z-pass where provably valid (on) vs always z-fail (off)",
    "shading: the plan's choice, deferred with light masks here (on) vs the paper's forward multipass (off)",
    MAP_CACHE_SWITCH,
)


def optimisation_configs(quick: bool) -> list:
    base = dict(HEADLINE, culling=True, light_batch=1)
    configs = []
    views = ("default",) if quick else ("default", "closeup")
    for label, on, off, where in optimisation_switches():
        if quick and label not in QUICK_SWITCHES:
            continue
        for view in views:
            for state, change in (("on", on), ("off", off)):
                p = dict(base, camera=view, switch=label, state=state, where=where)
                # batching only acts on unshadowed lights; light scissor only with culling on
                if label.startswith("light batching"):
                    p["shadows"] = "none"
                if label == "culling":
                    p["light_batch"] = 1
                if label == MAP_CACHE_SWITCH:  # the five point lights' cube maps
                    p["shadows"], p["shadow_map"] = "map", {"size": 1024, "filter": "pcf3"}
                p.update(change)
                configs.append(Config("optimisations", f"{label}-{view}-{state}", p, f"{label} {state} ({view})"))
    return configs


def accuracy_configs(study: str, quick: bool) -> list:
    base = {"texturing": "bump", "lights": 5, "vertex_data": "static", "culling": True}
    out = []
    if study == "shadow_map_size":
        sizes = (256, 512) if quick else (256, 512, 1024, 2048, 4096)
        for s in sizes:
            out.append(
                Config(
                    study,
                    f"map-{s}",
                    dict(base, shadows="map", shadow_map={"size": s, "filter": "pcf3"}, options=dict(EVERY_FRAME)),
                    f"{s}",
                )
            )
        out.append(Config(study, "volume", dict(base, shadows="volume"), "volumes"))
    elif study == "shadow_filter":
        filters = ("none", "pcf3") if quick else ("none", "hw", "pcf2", "pcf3", "pcf5", "poisson", "pcss")
        for f in filters:
            out.append(
                Config(
                    study,
                    f"filter-{f}",
                    dict(
                        base,
                        shadows="map",
                        shadow_map={"size": 512 if quick else 1024, "filter": f},
                        options=dict(EVERY_FRAME),
                    ),
                    f,
                )
            )
    elif study == "cascades":
        for c in (1, 2) if quick else (1, 2, 3, 4):
            out.append(
                Config(
                    study,
                    f"cascades-{c}",
                    dict(
                        base,
                        light_kind="sun",
                        shadows="map",
                        shadow_map={"size": 512 if quick else 1024, "filter": "pcf3", "cascades": c},
                        options=dict(EVERY_FRAME),
                    ),
                    f"{c}",
                )
            )
    elif study == "shadow_volumes":
        out.append(Config(study, "volume", dict(base, shadows="volume"), "volumes (default)"))
        out.append(
            Config(
                study,
                "volume-part-hulls",
                dict(base, shadows="volume", options={"volume_casters": "part_hulls"}),
                "volumes of the convex hulls of the casters' parts",
            )
        )
        out.append(
            Config(
                study,
                "volume-hull",
                dict(base, shadows="volume", options={"volume_casters": "convex_hull"}),
                "volumes of the casters' convex hulls",
            )
        )
        out.append(
            Config(
                study,
                "volume-receivers",
                dict(base, shadows="volume", options={"volume_extent": "receivers"}),
                "volumes stopped behind the receivers",
            )
        )
        if not quick:
            out.append(
                Config(
                    study,
                    "volume-per-caster",
                    dict(base, shadows="volume", options={"volume_method": "per_caster"}),
                    "z-pass/z-fail per caster",
                )
            )
            out.append(
                Config(
                    study,
                    "volume-zfail",
                    dict(base, shadows="volume", options={"volume_method": "zfail"}),
                    "always z-fail",
                )
            )
            other = "gpu" if DEFAULT_OPTIONS.volume_path == "cpu" else "cpu"
            out.append(
                Config(
                    study,
                    f"volume-path-{other}",
                    dict(base, shadows="volume", options={"volume_path": other}),
                    f"{other} extrusion path",
                )
            )
        out.append(Config(study, "none", dict(base, shadows="none"), "no shadows"))
    elif study == "shading_rate":
        b = dict(base, texturing="none", shadows="none")
        out.append(Config(study, "vertex-coarse", dict(b, shading="vertex"), "per-vertex"))
        out.append(Config(study, "pixel-coarse", dict(b, shading="pixel"), "per-pixel"))
        if not quick:
            out.append(Config(study, "vertex-fine1", dict(b, shading="vertex", tessellation=1), "per-vertex x4 tris"))
            out.append(Config(study, "vertex-fine2", dict(b, shading="vertex", tessellation=2), "per-vertex x16 tris"))
            out.append(Config(study, "pixel-fine2", dict(b, shading="pixel", tessellation=2), "per-pixel x16 tris"))
    elif study == "brdf":
        b = dict(base, texturing="none", shadows="none")
        for model in ("blinn-phong", "cook-torrance", "oren-nayar"):
            out.append(Config(study, model, dict(b, model=model), model))
    return out
