"""The benchmark harness: what each rendering feature costs, and what accuracy costs in time.

``glrender bench [--quick] [--study NAME ...] [--out DIR] [--size WxH] [--backend B]``
(or ``python bench/run.py``) reproduces the experiment of the paper "Real-time
rendering of small, expensive environments" (Table 2 variables, Appendix A
format, Table 3 relative costs) on the TreeScene (``scenes/treescene.json``),
fits a linear cost model, measures the machine's floors, the savings of the
optimisations, and the error-versus-time trade-off of every accuracy knob
against independent CPU references. See ``bench/README.md``.

Outputs in DIR: ``results.json`` (every raw frame time), ``results.csv`` (one
row per configuration), ``report.md`` (tables, plots, machine) and PNG plots.

Every configuration is attempted; one that cannot be built or rendered (a
feature that has not landed, an unknown switch) is recorded as skipped with
the reason, and the report says so. Nothing here asserts a speed.
"""
from __future__ import annotations

import contextlib
import copy
import csv
import datetime as _dt
import importlib
import importlib.metadata
import inspect
import json
import math
import os
import platform
import subprocess
import sys
import tempfile
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

# --------------------------------------------------------------------------- the paper

PAPER_HEADLINE_FPS = 37.86          # Appendix A, NVIDIA: TreeScene, 5 lights, shadows, bump mapping
TARGET_FPS = 38.0                   # ours: the same at 640x480 on 2 CPU cores with llvmpipe
PAPER_GPU = {"nvidia": "GeForce FX 5900", "ati": "Radeon 9800"}

# Appendix A: (vertex data, lights, shadows, texturing) -> (avg, min, max) FPS.
# VBO = Yes -> "static", VBO = No -> "stream" (vertex arrays re-sent every frame);
# Shadows = Yes -> shadow volumes. The last VBO = No table of each card reads
# "Shadows = Yes" a second time; its figures (above the Shadows = Yes table with
# 1 light) can only be Shadows = No, so it is filed as such (noted in the report).
APPENDIX_A = {
    "nvidia": {
        ("static", 5, "volume", "bump"): (37.86, 33, 42),
        ("static", 5, "volume", "texture"): (47.93, 43, 43),
        ("static", 5, "volume", "none"): (56.75, 52, 61),
        ("static", 1, "volume", "bump"): (135.61, 123, 157),
        ("static", 1, "volume", "texture"): (160.3, 147, 184),
        ("static", 1, "volume", "none"): (213.2, 192, 237),
        ("static", 5, "none", "bump"): (62.7, 55, 69),
        ("static", 5, "none", "texture"): (96.64, 88, 105),
        ("static", 5, "none", "none"): (141.89, 140, 144),
        ("static", 1, "none", "bump"): (201.55, 175, 226),
        ("static", 1, "none", "texture"): (260.95, 230, 294),
        ("static", 1, "none", "none"): (441.27, 427, 457),
        ("stream", 5, "volume", "bump"): (29.64, 28, 32),
        ("stream", 1, "volume", "bump"): (102.25, 97, 111),
        ("stream", 5, "none", "bump"): (44.55, 41, 47),
        ("stream", 1, "none", "bump"): (134.59, 124, 144),
    },
    "ati": {
        ("static", 5, "volume", "bump"): (35.13, 30, 41),
        ("static", 5, "volume", "texture"): (45.95, 42, 47),
        ("static", 5, "volume", "none"): (57.5, 53, 61),
        ("static", 1, "volume", "bump"): (138.51, 128, 164),
        ("static", 1, "volume", "texture"): (166.2, 157, 194),
        ("static", 1, "volume", "none"): (216.5, 201, 254),
        ("static", 5, "none", "bump"): (85.4, 77, 89),
        ("static", 5, "none", "texture"): (110.36, 102, 120),
        ("static", 5, "none", "none"): (185.23, 160, 195),
        ("static", 1, "none", "bump"): (240.5, 221, 259),
        ("static", 1, "none", "texture"): (330.67, 312, 340),
        ("static", 1, "none", "none"): (550.0, 460, 563),
        ("stream", 5, "volume", "bump"): (27.59, 25, 31),
        ("stream", 1, "volume", "bump"): (103.5, 97, 105),
        ("stream", 5, "none", "bump"): (42.2, 39, 45),
        ("stream", 1, "none", "bump"): (140.25, 132, 147),
    },
}

# Table 3 as published.
PAPER_TABLE3 = {
    "shadows": ("13%", "* number of lights"),
    "lights": ("10%", "per light"),
    "bump": ("55%", ""),
    "texturing": ("40%", ""),
    "vbo": ("140%", "* lights"),
}

# The floors the issue quotes for this machine (llvmpipe, 2 threads, 640x480).
ISSUE_FLOORS = {"blinn_phong_ms": 2.2, "ggx_ms": 3.3, "depth_only_ms": 0.2, "geometry_tris_per_s": 7.5e6,
                "pyrender_ms": 80.0}

# --------------------------------------------------------------------------- options


@dataclass
class Options:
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
    rounds: int = 2            # features: round-robin passes over the matrix
    pair_rounds: int = 4       # optimisations: alternating on/off blocks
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
    return max(8, int(round(w * s))), max(6, int(round(h * s)))


STUDIES = ("floors", "features", "optimisations", "shadow_map_size", "shadow_filter", "cascades",
           "shadow_volumes", "shading_rate", "brdf", "pyrender")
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
    "pyrender": "Side by side with pyrender",
}

# --------------------------------------------------------------------------- progress


class Progress:
    """A text progress bar on stderr (one line per step when stderr is not a terminal)."""

    def __init__(self, total: int, enabled: bool = True, stream=None):
        self.total, self.done, self.enabled = max(total, 1), 0, enabled
        self.stream = stream or sys.stderr
        self.start = time.perf_counter()
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()

    def add(self, n: int):
        self.total += n

    def step(self, label: str):
        self.done = min(self.done + 1, self.total)
        if not self.enabled:
            return
        elapsed = time.perf_counter() - self.start
        frac = self.done / self.total
        width = 28
        bar = "#" * int(round(frac * width)) + "-" * (width - int(round(frac * width)))
        eta = elapsed / frac - elapsed if frac > 0 else 0
        line = f"[{bar}] {self.done:3d}/{self.total} {elapsed:5.0f}s eta {eta:4.0f}s  {label}"
        if self.tty:
            self.stream.write("\r\033[K" + line[:160])
        else:
            self.stream.write(line + "\n")
        self.stream.flush()

    def note(self, text: str):
        if self.enabled:
            self.stream.write(("\r\033[K" if self.tty else "") + text + "\n")
            self.stream.flush()

    def finish(self):
        if self.enabled and self.tty:
            self.stream.write("\n")
            self.stream.flush()


# --------------------------------------------------------------------------- machine


def _version(dist):
    try:
        return importlib.metadata.version(dist)
    except importlib.metadata.PackageNotFoundError:
        return None


def _git(*args):
    root = Path(__file__).resolve().parent.parent
    if not (root / ".git").exists():
        return None
    try:
        out = subprocess.run(["git", *args], cwd=root, capture_output=True, text=True, timeout=10)
        return out.stdout.strip() if out.returncode == 0 else None
    except (OSError, subprocess.SubprocessError):
        return None


def machine_info(gl) -> dict:
    cpu = None
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    try:
        affinity = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        affinity = None
    ctx = gl.ctx
    info = {
        "gl_renderer": gl.renderer, "gl_version": gl.version, "gl_vendor": ctx.info.get("GL_VENDOR"),
        "backend": gl.backend,
        "cpu_model": cpu or platform.processor() or "unknown",
        "cpu_count": os.cpu_count(), "cpu_affinity": affinity,
        "LP_NUM_THREADS": os.environ.get("LP_NUM_THREADS", "(unset: llvmpipe uses one thread per core)"),
        "GALLIUM_DRIVER": os.environ.get("GALLIUM_DRIVER"),
        "platform": platform.platform(), "python": platform.python_version(),
        "packages": {name: _version(name) for name in
                     ("glrender", "moderngl", "glcontext", "numpy", "scipy", "trimesh", "rtree", "Pillow",
                      "matplotlib", "flip-evaluator")},
        "git_commit": _git("rev-parse", "--short", "HEAD"),
        "git_dirty": bool(_git("status", "--porcelain", "--untracked-files=no")),
    }
    try:
        load = os.getloadavg()
        info["load_average_at_start"] = [round(v, 2) for v in load]
    except OSError:
        pass
    return info


# --------------------------------------------------------------------------- scenes


def find_treescene(explicit=None) -> Path:
    """The TreeScene: given, $GLRENDER_TREESCENE, the checkout's scenes/, or else
    generated once (deterministically, the committed files' twin) into a cache folder."""
    candidates = []
    if explicit:
        candidates.append(Path(explicit))
    if os.environ.get("GLRENDER_TREESCENE"):
        candidates.append(Path(os.environ["GLRENDER_TREESCENE"]))
    candidates += [Path.cwd() / "scenes" / "treescene.json",
                   Path(__file__).resolve().parent.parent / "scenes" / "treescene.json"]
    for path in candidates:
        if path.is_file():
            return path
    if explicit or os.environ.get("GLRENDER_TREESCENE"):
        raise FileNotFoundError(f"TreeScene not found: {candidates[0]}")
    from . import treescene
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
CLOSEUP_CAMERA = {"position": [-1.2, 3.2, 7.4], "target": [-4.2, 2.6, 3.0], "up": [0, 1, 0],
                  "fov_y": 50, "near": 0.1, "far": 80}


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
    template = copy.deepcopy(light_nodes[0]["light"]) if light_nodes else {
        "type": "point", "radius": 18.0, "attenuation": [1.0, 0.0, 0.02]}
    for name, pos, color, intensity in EXTRA_LIGHTS:
        extra = copy.deepcopy(template)
        extra.update(color=color, intensity=intensity)
        light_nodes.append({"name": f"light_{name}", "translation": pos, "light": extra})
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


def build_scene(base: dict, scene_path: Path, p: dict, size):
    from .scene_loader import load_scene
    data = scene_data(base, p, size)
    scene = load_scene(scene_path, data=data, overrides=list(p.get("overrides", ())))
    if p.get("tessellation"):
        levels = int(p["tessellation"])
        scene.meshes = {name: subdivide(mesh, levels) for name, mesh in scene.meshes.items()}
    return scene


def subdivide(mesh, levels: int):
    """Midpoint subdivision (1 triangle -> 4 per level): the same flat surface, finer
    vertex sampling (normals renormalised, UVs averaged)."""
    from .geometry import MeshData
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
        m01, m12, m20 = (n0 + inverse[k * f:(k + 1) * f] for k in range(3))
        a, b, c = idx[:, 0], idx[:, 1], idx[:, 2]
        idx = np.concatenate([np.stack([a, m01, m20], 1), np.stack([m01, b, m12], 1),
                              np.stack([m20, m12, c], 1), np.stack([m01, m12, m20], 1)])
    return MeshData(mesh.name, pos, nrm, idx, uv)


# --------------------------------------------------------------------------- configurations


@dataclass
class Config:
    study: str
    name: str
    params: dict
    label: str = ""          # short label for plots and tables

    def key(self):
        p = self.params
        return (p.get("vertex_data", "static"), int(p.get("lights", 0)), p.get("shadows", "none"),
                p.get("texturing", "bump"))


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
    for sh in (("none", "volume") if quick else ("none", "volume", "map")):
        for n in stream_lights:
            if quick and n == 1 and sh == "volume":
                continue
            configs.append(_feature("bump", n, sh, "stream"))
    return configs


def _feature(tex, n, sh, vd):
    params = {"texturing": tex, "lights": n, "shadows": sh, "vertex_data": vd, "culling": False,
              "light_batch": 1}
    if sh == "map":
        params["shadow_map"] = {"size": 1024, "filter": "pcf3"}
    return Config("features", f"{tex}-L{n}-{sh}-{vd}", params, f"{tex} L{n} {sh} {vd}")


HEADLINE = {"texturing": "bump", "lights": 5, "shadows": "volume", "vertex_data": "static"}


# Optimisation switches: (label, how to turn it on, how to turn it off). A switch is
# a scene override, a settings key, or a module attribute; each is probed and
# skipped with its reason when this build does not have it.
def optimisation_switches():
    return [
        ("culling", {"culling": True}, {"culling": False}, "settings.features.culling"),
        ("light batching (8 lights per pass)", {"light_batch": 8}, {"light_batch": 1}, "settings.light_batch"),
        ("light scissor", {"module_attr": ("glrender.frame_plan", "USE_LIGHT_SCISSOR", True)},
         {"module_attr": ("glrender.frame_plan", "USE_LIGHT_SCISSOR", False)}, "frame_plan.USE_LIGHT_SCISSOR"),
        ("AABB after sphere test", {"module_attr": ("glrender.frame_plan", "USE_AABB", True)},
         {"module_attr": ("glrender.frame_plan", "USE_AABB", False)}, "frame_plan.USE_AABB"),
    ] + _shadow_volume_switches()


# Known module switches: (module, attribute, value "on", value "off", label).
MODULE_SWITCHES = [
    ("glrender.shadow_volumes", "DEFAULT_PATH", "cpu", "gpu",
     "shadow volumes: CPU silhouettes (on) vs GPU extrusion of every edge quad (off)"),
    ("glrender.shadow_volumes", "FORCE_METHOD", None, "zfail",
     "shadow volumes: z-pass where provably valid (on) vs always z-fail (off)"),
    ("glrender.textures", "MAX_ANISOTROPY", 1.0, 16.0,
     "texture filtering: trilinear only (on) vs 16x anisotropic (off)"),
]


def _shadow_volume_switches():
    """The module switches this build has (MODULE_SWITCHES, and any USE_*/ALLOW_* boolean
    of the shadow-volume module); one it lacks is listed as skipped with the reason."""
    found = []
    for mod, attr, on, off, label in MODULE_SWITCHES:
        short = mod.rsplit(".", 1)[-1]
        try:
            module = importlib.import_module(mod)
        except Exception as exc:   # noqa: BLE001 - any failure means: not available
            found.append((label, None, None, f"{mod} not importable: {_short_error(exc)}"))
            continue
        if hasattr(module, attr):
            found.append((label, {"module_attr": (mod, attr, on)}, {"module_attr": (mod, attr, off)},
                          f"{short}.{attr}"))
        else:
            found.append((label, None, None, f"{short}.{attr} does not exist in this build"))
    try:
        module = importlib.import_module("glrender.shadow_volumes")
        for attr in sorted(n for n in dir(module) if n.startswith(("USE_", "ALLOW_", "ENABLE_"))):
            if isinstance(getattr(module, attr), bool):
                found.append((f"shadow volumes {attr}", {"module_attr": ("glrender.shadow_volumes", attr, True)},
                              {"module_attr": ("glrender.shadow_volumes", attr, False)}, f"shadow_volumes.{attr}"))
    except Exception:   # noqa: BLE001
        pass
    return found


QUICK_SWITCHES = ("culling", "light batching (8 lights per pass)",
                  "shadow volumes: z-pass where provably valid (on) vs always z-fail (off)")


def optimisation_configs(quick: bool) -> list:
    base = dict(HEADLINE, culling=True, light_batch=1)
    configs = []
    views = ("default",) if quick else ("default", "closeup")
    for label, on, off, where in optimisation_switches():
        if quick and label not in QUICK_SWITCHES:
            continue
        for view in views:
            if on is None:
                configs.append(Config("optimisations", f"{where}-{view}", {"skip": where, "switch": label,
                                                                            "view": view}, label))
                continue
            for state, change in (("on", on), ("off", off)):
                p = dict(base, camera=view, switch=label, state=state, where=where)
                # batching only acts on unshadowed lights; light scissor only with culling on
                if label.startswith("light batching"):
                    p["shadows"] = "none"
                if label == "culling":
                    p["light_batch"] = 1
                p.update(change)
                configs.append(Config("optimisations", f"{label}-{view}-{state}", p, f"{label} {state} ({view})"))
    return configs


def accuracy_configs(study: str, quick: bool) -> list:
    base = {"texturing": "bump", "lights": 5, "vertex_data": "static", "culling": True}
    out = []
    if study == "shadow_map_size":
        sizes = (256, 512) if quick else (256, 512, 1024, 2048, 4096)
        for s in sizes:
            out.append(Config(study, f"map-{s}", dict(base, shadows="map", shadow_map={"size": s, "filter": "pcf3"}),
                              f"{s}"))
        out.append(Config(study, "volume", dict(base, shadows="volume"), "volumes"))
    elif study == "shadow_filter":
        filters = ("none", "pcf3") if quick else ("none", "hw", "pcf3", "pcf5", "poisson", "pcss")
        for f in filters:
            out.append(Config(study, f"filter-{f}", dict(base, shadows="map", shadow_map={
                "size": 512 if quick else 1024, "filter": f}), f))
    elif study == "cascades":
        for c in ((1, 2) if quick else (1, 2, 3, 4)):
            out.append(Config(study, f"cascades-{c}", dict(base, light_kind="sun", shadows="map",
                                                             shadow_map={"size": 512 if quick else 1024,
                                                                         "filter": "pcf3",
                                                                         "cascades": c}), f"{c}"))
    elif study == "shadow_volumes":
        out.append(Config(study, "volume", dict(base, shadows="volume"), "volumes (default)"))
        try:
            if quick:
                raise ImportError("quick: the default path only")
            module = importlib.import_module("glrender.shadow_volumes")
            if hasattr(module, "FORCE_METHOD"):
                out.append(Config(study, "volume-zfail", dict(base, shadows="volume", module_attr=(
                    "glrender.shadow_volumes", "FORCE_METHOD", "zfail")), "always z-fail"))
            if hasattr(module, "DEFAULT_PATH"):
                other = "gpu" if module.DEFAULT_PATH == "cpu" else "cpu"
                out.append(Config(study, f"volume-path-{other}", dict(base, shadows="volume", module_attr=(
                    "glrender.shadow_volumes", "DEFAULT_PATH", other)), f"{other} extrusion path"))
        except Exception:   # noqa: BLE001
            pass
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


# --------------------------------------------------------------------------- measuring


def summarize(samples_ms) -> dict:
    a = np.asarray(samples_ms, dtype=np.float64)
    if len(a) == 0:
        return {}
    total = float(a.sum())
    return {
        "frames": int(len(a)), "measured_s": round(total / 1e3, 4),
        "fps_avg": len(a) / (total / 1e3), "fps_min": 1e3 / float(a.max()), "fps_max": 1e3 / float(a.min()),
        "fps_median": 1e3 / float(np.median(a)),
        "ms_median": float(np.median(a)), "ms_mean": float(a.mean()), "ms_min": float(a.min()),
        "ms_max": float(a.max()), "ms_p90": float(np.percentile(a, 90)),
        "ms_iqr": float(np.percentile(a, 75) - np.percentile(a, 25)),
    }


@contextlib.contextmanager
def module_attr(spec):
    """Temporarily set module.attr = value; spec = (module, attr, value) or None."""
    if not spec:
        yield
        return
    name, attr, value = spec
    module = importlib.import_module(name)
    if not hasattr(module, attr):
        raise AttributeError(f"{name}.{attr} does not exist in this build")
    old = getattr(module, attr)
    setattr(module, attr, value)
    try:
        yield
    finally:
        setattr(module, attr, old)


def _short_error(exc: BaseException) -> str:
    text = f"{type(exc).__name__}: {exc}".strip()
    text = text.splitlines()[0] if text else type(exc).__name__
    return text[:300]


def _jsonable(value):
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, (set, frozenset)):
        return sorted(_jsonable(v) for v in value)
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, (np.floating,)):
        v = float(value)
        return v if math.isfinite(v) else None
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, (str, int, bool)) or value is None:
        return value
    return str(value)


def _supports_timing(renderer) -> bool:
    try:
        return "timing" in inspect.signature(renderer.render).parameters
    except (TypeError, ValueError):
        return False


PASS_CATEGORY = {"prepass": "prepass", "stencil_volumes": "stencil", "shadow_map": "shadow_map",
                 "lighting": "lighting", "resolve": "resolve"}


def profile_passes(renderer, frames: int) -> dict:
    """Per-pass cost: the renderer's own timing mode (GL finish after every pass,
    wall and timer-query times) when it has one, else a fenced wrapper here."""
    ctx = renderer.ctx
    runs = []
    source = None
    if _supports_timing(renderer):
        source = "renderer timing mode (glFinish after each pass: wall = submit + drain; gpu = GL_TIME_ELAPSED)"
        for _ in range(frames):
            ctx.finish()
            t0 = time.perf_counter()
            frame = renderer.render(read=(), timing=True)
            total = (time.perf_counter() - t0) * 1e3
            passes = []
            for rec in frame.stats.get("pass_stats", ()):
                passes.append({"name": rec.get("name"), "kind": rec.get("kind"),
                               "wall_ms": rec.get("wall_ms"), "cpu_ms": rec.get("cpu_ms"),
                               "gpu_ms": rec.get("gpu_ms"), "triangles": rec.get("triangles"),
                               "draw_calls": rec.get("draw_calls")})
            runs.append((total, passes))
    else:
        source = "harness fence (glFinish after each pass; no timer queries in this renderer)"
        orig = renderer.run_pass
        current = []

        def fenced(frame, render_pass):
            tri0, dc0 = frame.stats.get("triangles", 0), frame.stats.get("draw_calls", 0)
            t0 = time.perf_counter()
            orig(frame, render_pass)
            t1 = time.perf_counter()
            ctx.finish()
            t2 = time.perf_counter()
            current.append({"name": render_pass.name, "kind": render_pass.kind, "wall_ms": (t2 - t0) * 1e3,
                            "cpu_ms": (t1 - t0) * 1e3, "gpu_ms": None,
                            "triangles": frame.stats.get("triangles", 0) - tri0,
                            "draw_calls": frame.stats.get("draw_calls", 0) - dc0})

        renderer.run_pass = fenced
        try:
            for _ in range(frames):
                current = []
                ctx.finish()
                t0 = time.perf_counter()
                renderer.render(read=())
                runs.append(((time.perf_counter() - t0) * 1e3, current))
        finally:
            renderer.__dict__.pop("run_pass", None)
    # median over frames, pass by pass (the plan is the same every frame)
    totals = [t for t, _ in runs]
    passes = []
    n = min(len(p) for _, p in runs) if runs else 0
    for k in range(n):
        recs = [p[k] for _, p in runs]
        entry = dict(recs[0])
        for key in ("wall_ms", "cpu_ms", "gpu_ms"):
            vals = [r[key] for r in recs if r.get(key) is not None]
            entry[key] = float(np.median(vals)) if vals else None
        passes.append(entry)
    by_cat = {}
    for p in passes:
        cat = PASS_CATEGORY.get(p["kind"], p["kind"] or "other")
        by_cat[cat] = by_cat.get(cat, 0.0) + (p["wall_ms"] or 0.0)
    fenced_total = float(np.median(totals)) if totals else None
    if fenced_total is not None:
        by_cat["outside passes (plan, clear, Python)"] = max(0.0, fenced_total - sum(
            p["wall_ms"] or 0.0 for p in passes))
    gpu_vals = [p["gpu_ms"] for p in passes if p.get("gpu_ms") is not None]
    return {"source": source, "fenced_frame_ms": fenced_total, "passes": passes, "by_category_ms": by_cat,
            "gpu_query_total_ms": float(sum(gpu_vals)) if gpu_vals else None}


# The GL entry points that do the work of a frame: draws, waiting for the rasteriser,
# uploads and reads. Everything else a frame spends (plan, uniforms, state, Python) is
# "Python side".
_GL_WORK = [("VertexArray", "render"), ("VertexArray", "render_indirect"), ("Context", "finish"),
            ("Buffer", "write"), ("Buffer", "orphan"), ("Framebuffer", "read"), ("Texture", "read"),
            ("Context", "copy_framebuffer")]


@contextlib.contextmanager
def _timed_gl_calls(acc: list):
    import moderngl
    saved = []
    for cls_name, meth in _GL_WORK:
        cls = getattr(moderngl, cls_name, None)
        original = getattr(cls, meth, None) if cls is not None else None
        if original is None:
            continue

        def wrapper(self, *a, __original=original, **k):
            t0 = time.perf_counter()
            try:
                return __original(self, *a, **k)
            finally:
                acc[0] += time.perf_counter() - t0
                acc[1] += 1
        saved.append((cls, meth, original))
        setattr(cls, meth, wrapper)
    try:
        yield
    finally:
        for cls, meth, original in saved:
            setattr(cls, meth, original)


class _SharedShaders:
    """A view of the run's shader library that a renderer's close() does not release."""

    def __init__(self, library):
        self._library = library

    def __getattr__(self, name):
        return getattr(self._library, name)

    def release(self):
        pass


@contextlib.contextmanager
def setup_caches():
    """Memoise the setup work every configuration repeats: parsing the TreeScene's OBJ
    files and generating its procedural textures (copies are handed out, so nothing is
    shared). Only setup gets faster; frames are timed after the warm-up either way."""
    patches = []
    try:
        from . import scene_loader, textures
    except ImportError:
        yield
        return
    if hasattr(scene_loader, "load_mesh_file"):
        original_mesh = scene_loader.load_mesh_file
        meshes = {}

        def load_mesh_file(name, path, *args, **kw):
            try:
                key = (name, str(path), os.path.getmtime(path), args, tuple(sorted(kw.items())))
            except (OSError, TypeError):
                return original_mesh(name, path, *args, **kw)
            if key not in meshes:
                meshes[key] = original_mesh(name, path, *args, **kw)
            m = copy.copy(meshes[key])
            for attr in ("positions", "normals", "indices", "uvs"):
                if getattr(m, attr, None) is not None:
                    setattr(m, attr, getattr(m, attr).copy())
            return m

        patches.append((scene_loader, "load_mesh_file", original_mesh))
        scene_loader.load_mesh_file = load_mesh_file
    if hasattr(textures, "texture_values"):
        original_tex = textures.texture_values
        values = {}

        def texture_values(spec, base_dir=None, *args, **kw):
            try:
                key = (spec.name, str(spec.file), spec.procedural, spec.size, spec.srgb,
                       json.dumps(spec.params, sort_keys=True, default=str), str(base_dir), args)
            except (AttributeError, TypeError):
                return original_tex(spec, base_dir, *args, **kw)
            if key not in values:
                values[key] = original_tex(spec, base_dir, *args, **kw)
            return values[key].copy()

        patches.append((textures, "texture_values", original_tex))
        textures.texture_values = texture_values
    try:
        yield
    finally:
        for module, attr, original in patches:
            setattr(module, attr, original)


class Bench:
    """One run of the harness: the GL context, the base scene, the records."""

    def __init__(self, opts: Options):
        self.opts = opts
        self.records: list = []
        self.skipped: list = []
        self.studies: dict = {}
        self.notes: list = []
        self.gl = None
        self.progress = None
        self._coverage = {}
        self._shaders = None
        self._caches = contextlib.ExitStack()

    # -- setup
    def open(self):
        from .context import create_context
        self._caches.enter_context(setup_caches())
        self.gl = create_context(self.opts.backend)
        self.scene_path = find_treescene(self.opts.scene_path)
        self.base = json.loads(self.scene_path.read_text(encoding="utf-8"))

    def close(self):
        if self.gl is not None:
            if self._shaders is not None:
                self._shaders.release()
                self._shaders = None
            self.gl.release()
            self.gl = None
        self._caches.close()

    def renderer(self, scene, size):
        from .renderer import Renderer
        from .shader_library import ShaderLibrary
        r = Renderer(scene, context=self.gl, size=tuple(size))
        # One shader library for the whole run: programs compile once, not once per
        # configuration (setup only; the measured frames come after the warm-up anyway).
        if getattr(r, "shaders", None) is not None and getattr(r.shaders, "compiled_count", 1) == 0:
            if self._shaders is None:
                self._shaders = ShaderLibrary(self.gl.ctx)
            r.shaders.release()
            r.shaders = _SharedShaders(self._shaders)
        return r

    # -- timed configurations
    def _open(self, cfg: Config, size):
        """(renderer, record) after setup and the first frame (timed, not counted)."""
        rec = {"study": cfg.study, "name": cfg.name, "label": cfg.label or cfg.name,
               "params": _jsonable(cfg.params), "size": list(size), "status": "ok"}
        p = cfg.params
        if p.get("skip"):
            rec.update(status="skipped", reason=p["skip"])
            return None, rec
        renderer = None
        try:
            with module_attr(p.get("module_attr")):
                t0 = time.perf_counter()
                scene = build_scene(self.base, self.scene_path, p, size)
                renderer = self.renderer(scene, size)
                rec["setup_ms"] = (time.perf_counter() - t0) * 1e3
                t0 = time.perf_counter()
                renderer.render(read=())
                rec["first_frame_ms"] = (time.perf_counter() - t0) * 1e3
        except Exception as exc:   # noqa: BLE001 - every failure is a recorded skip
            self._fail(rec, exc, renderer)
            return None, rec
        return renderer, rec

    def _fail(self, rec, exc, renderer=None):
        rec.update(status="skipped", reason=_short_error(exc))
        rec["traceback"] = traceback.format_exc(limit=6)
        if renderer is not None:
            try:
                renderer.close()
            except Exception:   # noqa: BLE001
                pass

    def _block(self, renderer, cfg: Config, rec: dict, seconds: float, min_frames: int, warm_s: float):
        """Warm-up, then frames for `seconds` (at least `min_frames`); appends to rec's samples.

        The GL calls that do the work are timed by thin wrappers (about 1 us per call),
        so the Python side is measured on these very frames."""
        with module_attr(cfg.params.get("module_attr")):
            t_end = time.perf_counter() + warm_s
            warm = 0
            while time.perf_counter() < t_end or warm < 1:
                renderer.render(read=())
                warm += 1
            rec["warmup_frames"] = rec.get("warmup_frames", 0) + warm
            samples, gl_ms, cpu_ms = [], [], []
            acc = [0.0, 0]
            with _timed_gl_calls(acc):
                t_start = time.perf_counter()
                while True:
                    before = acc[0]
                    c0, t0 = time.thread_time(), time.perf_counter()
                    frame = renderer.render(read=())
                    samples.append((time.perf_counter() - t0) * 1e3)
                    cpu_ms.append((time.thread_time() - c0) * 1e3)
                    gl_ms.append((acc[0] - before) * 1e3)
                    if time.perf_counter() - t_start >= seconds and len(samples) >= min_frames:
                        break
        rec.setdefault("samples_ms", []).extend(samples)
        rec.setdefault("gl_work_samples_ms", []).extend(gl_ms)
        rec.setdefault("main_thread_cpu_samples_ms", []).extend(cpu_ms)
        rec.setdefault("block_medians_ms", []).append(float(np.median(samples)))
        rec["_frame"] = frame

    def _finish(self, renderer, cfg: Config, rec: dict, profile: bool):
        """Summary, statistics of the last frame, per-pass profile; closes the renderer."""
        try:
            samples = rec["samples_ms"]
            rec.update(summarize(samples))
            python_ms = [max(0.0, a - b) for a, b in zip(samples, rec["gl_work_samples_ms"])]
            rec["python_samples_ms"] = python_ms
            rec["python_ms"] = float(np.median(python_ms))
            rec["gl_work_ms"] = float(np.median(rec["gl_work_samples_ms"]))
            rec["main_thread_cpu_ms"] = float(np.median(rec["main_thread_cpu_samples_ms"]))
            rec["python_share"] = float(np.median([p_ / a for p_, a in zip(python_ms, samples) if a > 0]))
            stats = rec.pop("_frame").stats
            rec["stats"] = _jsonable({k: v for k, v in stats.items() if k != "pass_stats"})
            rec["triangles"] = int(stats.get("triangles", 0))
            rec["draw_calls"] = int(stats.get("draw_calls", 0))
            rec["passes_run"] = len(stats.get("passes", ()))
            rec["plan_ms"] = stats.get("plan_ms")
            if profile:
                with module_attr(cfg.params.get("module_attr")):
                    rec["profile"] = profile_passes(renderer, self.opts.profile_frames)
            rec["textures_bound"] = getattr(renderer, "textures", None) is not None
            if cfg.params.get("texturing", "bump") != "none" and not rec["textures_bound"]:
                rec.setdefault("caveats", []).append("no texture was bound (texturing not implemented?)")
            renderer.close()
        except Exception as exc:   # noqa: BLE001
            rec.pop("_frame", None)
            self._fail(rec, exc, renderer)
            for key in ("samples_ms", "gl_work_samples_ms", "main_thread_cpu_samples_ms"):
                rec.pop(key, None)
        return rec

    def time_config(self, cfg: Config, size=None, profile=True) -> dict:
        """Setup, warm-up, a fixed measuring period, per-pass profile, Python share."""
        opts = self.opts
        renderer, rec = self._open(cfg, tuple(size or opts.size))
        if renderer is None:
            return rec
        try:
            self._block(renderer, cfg, rec, opts.measure_s, opts.min_frames, opts.warmup_s)
        except Exception as exc:   # noqa: BLE001
            self._fail(rec, exc, renderer)
            rec.pop("_frame", None)
            rec.pop("samples_ms", None)
            return rec
        return self._finish(renderer, cfg, rec, profile)

    def time_rounds(self, configs: list, rounds: int, step=None) -> list:
        """The configurations measured round-robin: `rounds` passes over the whole list,
        each with 1/rounds of the measuring period (a burst of load on a shared machine
        then spreads over many configurations instead of biasing one). Per-pass profiles
        in the first round."""
        opts = self.opts
        recs = {}
        for r in range(rounds):
            for cfg in configs:
                renderer, rec = self._open(cfg, opts.size)
                prev = recs.get(cfg.name)
                if prev is not None and prev.get("status") != "ok":
                    if renderer is not None:
                        renderer.close()
                    continue
                if renderer is None:
                    recs[cfg.name] = rec
                    if step:
                        step(cfg, rec, r)
                    continue
                if prev is not None:
                    for key in ("samples_ms", "gl_work_samples_ms", "main_thread_cpu_samples_ms", "block_medians_ms",
                                "profile", "warmup_frames"):
                        if key in prev:
                            rec[key] = prev[key]
                try:
                    self._block(renderer, cfg, rec, opts.measure_s / rounds,
                                max(2, math.ceil(opts.min_frames / rounds)), opts.warmup_s)
                except Exception as exc:   # noqa: BLE001
                    self._fail(rec, exc, renderer)
                    rec.pop("_frame", None)
                    recs[cfg.name] = rec
                    continue
                if r < rounds - 1:
                    rec.pop("_frame")
                    if r == 0:
                        with module_attr(cfg.params.get("module_attr")):
                            rec["profile"] = profile_passes(renderer, opts.profile_frames)
                    renderer.close()
                else:
                    self._finish(renderer, cfg, rec, profile=(rounds == 1))
                recs[cfg.name] = rec
                if step:
                    step(cfg, rec, r)
        return [recs[c.name] for c in configs]

    def time_pair(self, on: Config, off: Config, rounds: int) -> tuple:
        """Two configurations measured in alternating blocks (on, off, off, on, ...), both
        renderers alive: a paired comparison that load drift cannot bias."""
        opts = self.opts
        r_on, rec_on = self._open(on, opts.size)
        r_off, rec_off = self._open(off, opts.size)
        if r_on is None or r_off is None:
            for r in (r_on, r_off):
                if r is not None:
                    r.close()
            if rec_on.get("status") == "ok":
                rec_on.update(status="skipped", reason=f"its pair failed: {rec_off.get('reason')}")
            if rec_off.get("status") == "ok":
                rec_off.update(status="skipped", reason=f"its pair failed: {rec_on.get('reason')}")
            return rec_on, rec_off
        order = [(on, r_on, rec_on), (off, r_off, rec_off)]
        try:
            for k in range(rounds):
                for cfg, renderer, rec in (order if k % 2 == 0 else order[::-1]):
                    self._block(renderer, cfg, rec, opts.measure_s / rounds,
                                max(2, math.ceil(opts.min_frames / rounds)), min(opts.warmup_s, 0.1))
        except Exception as exc:   # noqa: BLE001
            for _cfg, renderer, rec in order:
                rec.pop("_frame", None)
                rec.pop("samples_ms", None)
                self._fail(rec, exc, renderer)
            return rec_on, rec_off
        for cfg, renderer, rec in order:
            rec["paired_rounds"] = rounds
            self._finish(renderer, cfg, rec, profile=False)
        if rec_on.get("status") == "ok" and rec_off.get("status") == "ok":
            ratios = [a / b for a, b in zip(rec_on["block_medians_ms"], rec_off["block_medians_ms"])]
            rec_on["paired_ratio_median"] = float(np.median(ratios))
            rec_on["paired_block_ratios"] = ratios
        return rec_on, rec_off

    def render_images(self, p: dict, size, read=("hdr", "srgb", "depth")):
        """One frame of configuration p at `size`, read back (for error metrics)."""
        with module_attr(p.get("module_attr")):
            scene = build_scene(self.base, self.scene_path, p, size)
            renderer = self.renderer(scene, size)
            try:
                frame = renderer.render(read=read)
            finally:
                renderer.close()
        return scene, frame

    def coverage(self, size, camera="default") -> float:
        """Fraction of the screen covered by geometry (from the depth buffer)."""
        key = (tuple(size), camera)
        if key not in self._coverage:
            try:
                _scene, frame = self.render_images({"texturing": "none", "lights": 1, "shadows": "none",
                                                    "camera": camera}, size, read=("depth",))
                self._coverage[key] = float(np.mean(frame.depth < 1.0))
            except Exception:   # noqa: BLE001
                self._coverage[key] = 1.0
        return self._coverage[key]

    def add(self, rec):
        rec.pop("_renderer", None)
        self.records.append(rec)
        if rec.get("status") != "ok":
            self.skipped.append({"study": rec["study"], "name": rec["name"], "reason": rec.get("reason")})
        return rec


# --------------------------------------------------------------------------- machine floors


_DEPTH_VS = """#version 330
uniform float u_z;
void main() {
    vec2 p = vec2(float((gl_VertexID & 1) * 4 - 1), float((gl_VertexID >> 1) * 4 - 1));
    gl_Position = vec4(p, u_z, 1.0);
}"""
_GEOM_VS = """#version 330
uniform mat4 u_mvp;
in vec3 in_position;
void main() { gl_Position = u_mvp * vec4(in_position, 1.0); }"""
_EMPTY_FS = """#version 330
void main() {}"""


def _floor_plane_data(size, model: str, lights: int) -> dict:
    """A plane filling the whole screen, seen from above, with `lights` point lights."""
    nodes = [{"name": "floor", "mesh": "plane", "material": "m"}]
    for k in range(lights):
        a = 2 * math.pi * k / max(lights, 1)
        nodes.append({"name": f"l{k}", "translation": [2.0 * math.cos(a), 3.0, 2.0 * math.sin(a)],
                      "light": {"type": "point", "intensity": 0.5}})
    mat = {"model": model, "diffuse": [0.6, 0.6, 0.6], "specular": [0.3, 0.3, 0.3], "shininess": 32}
    if model == "cook-torrance":
        mat["roughness"] = 0.35
    return {
        "format": "glrender-scene/1",
        "settings": {"width": int(size[0]), "height": int(size[1]), "light_batch": 1,
                     "features": {"texturing": "none", "shadows": False, "culling": False}},
        "camera": {"position": [0, 5, 0], "target": [0, 0, 0], "up": [0, 0, -1], "fov_y": 60, "near": 0.1,
                   "far": 50},
        "materials": {"m": mat},
        "meshes": {"plane": {"primitive": "plane", "size": [200, 200]}},
        "nodes": nodes,
    }


def measure_floors(bench: Bench) -> dict:
    """The machine's floors at the benchmark size, measured here:

    - depth-only full-screen pass (raw moderngl, depth test on, no colour);
    - geometry throughput: the TreeScene's triangles drawn depth-only (triangles/s);
    - full-screen Blinn-Phong and Cook-Torrance (GGX) lighting passes: the renderer's
      own lighting pass on a screen-filling plane, the slope of frame time over 0..4 lights;
    - the fixed frame: clear + full-screen prepass + resolve (the same scene, no light).
    """
    import moderngl
    opts = bench.opts
    size = tuple(opts.size)
    ctx = bench.gl.ctx
    bench.gl.make_current()
    out = {"size": list(size)}
    reps = 20 if opts.quick else 60
    # depth-only full screen
    depth = ctx.depth_texture(size)
    fbo = ctx.framebuffer(depth_attachment=depth)
    prog = ctx.program(vertex_shader=_DEPTH_VS, fragment_shader=_EMPTY_FS)
    vao = ctx.vertex_array(prog, [])
    try:
        fbo.use()
        ctx.enable(moderngl.DEPTH_TEST)
        ctx.depth_func = "<"
        fbo.depth_mask = True

        def depth_run(n):
            fbo.clear(depth=1.0)
            ctx.finish()
            t0 = time.perf_counter()
            for i in range(n):
                prog["u_z"].value = 0.9 - 0.8 * i / n     # each draw passes and writes
                vao.render(moderngl.TRIANGLES, vertices=3)
            ctx.finish()
            return (time.perf_counter() - t0) * 1e3

        depth_run(3)
        runs = [depth_run(reps) for _ in range(3)]
        base = [depth_run(1) for _ in range(3)]
        out["depth_only_ms"] = max(1e-4, (float(np.median(runs)) - float(np.median(base))) / (reps - 1))
        # geometry throughput
        from .scene_loader import load_scene
        scene = load_scene(bench.scene_path, data=scene_data(bench.base, {"lights": 1}, size))
        pos, idx, base = [], [], 0
        for inst in scene.instances:           # indexed, as the renderer draws (vertex reuse)
            m = scene.meshes[inst.mesh]
            w = inst.world
            pos.append(m.positions.astype(np.float64) @ w[:3, :3].T + w[:3, 3])
            idx.append(m.indices.astype(np.uint32) + base)
            base += len(m.positions)
        pos = np.concatenate(pos).astype(np.float32)
        idx = np.concatenate(idx).astype(np.uint32)
        tris = len(idx)
        vbo = ctx.buffer(pos.tobytes())
        ibo = ctx.buffer(idx.tobytes())
        gprog = ctx.program(vertex_shader=_GEOM_VS, fragment_shader=_EMPTY_FS)
        gvao = ctx.vertex_array(gprog, [(vbo, "3f", "in_position")], ibo, index_element_size=4)
        mvp = scene.camera.projection_matrix(size[0] / size[1]) @ scene.camera.view_matrix()
        gprog["u_mvp"].write(np.ascontiguousarray(mvp.T, dtype=np.float32).tobytes())
        greps = 6 if opts.quick else 20

        def geom_run(n):
            fbo.clear(depth=1.0)
            ctx.finish()
            t0 = time.perf_counter()
            for _ in range(n):
                gvao.render(moderngl.TRIANGLES)
            ctx.finish()
            return (time.perf_counter() - t0) * 1e3

        geom_run(2)
        g = float(np.median([geom_run(greps) for _ in range(3)]))
        out["geometry_ms_per_treescene"] = g / greps
        out["geometry_tris_per_s"] = tris * greps / (g / 1e3)
        out["geometry_triangles"] = tris
        gvao.release(), gprog.release(), vbo.release(), ibo.release()
    finally:
        vao.release(), prog.release(), fbo.release(), depth.release()
        ctx.disable(moderngl.DEPTH_TEST)
    # the renderer's full-screen lighting passes
    from .scene_loader import load_scene
    counts = (0, 1, 2) if opts.quick else (0, 1, 2, 4)
    for model, key in (("blinn-phong", "blinn_phong_ms"), ("cook-torrance", "ggx_ms")):
        xs, ys = [], []
        for n in counts:
            scene = load_scene(None, data=_floor_plane_data(size, model, n))
            renderer = bench.renderer(scene, size)
            try:
                for _ in range(3):
                    renderer.render(read=())
                samples = []
                t_end = time.perf_counter() + (0.15 if opts.quick else 0.6)
                while time.perf_counter() < t_end or len(samples) < 3:
                    t0 = time.perf_counter()
                    renderer.render(read=())
                    samples.append((time.perf_counter() - t0) * 1e3)
            finally:
                renderer.close()
            xs.append(n)
            ys.append(float(np.median(samples)))
        slope, intercept = np.polyfit(xs, ys, 1)
        out[key] = float(max(slope, 1e-4))
        out[key.replace("_ms", "_frames_ms")] = dict(zip(map(str, xs), ys))
        if model == "blinn-phong":
            out["fixed_frame_ms"] = float(ys[0])    # clear + full-screen prepass + resolve, 0 lights
    out["issue_figures"] = ISSUE_FLOORS
    return out


def floor_for(rec: dict, floors: dict, coverage: float) -> float | None:
    """The sum of machine floors for a configuration's passes (a lower bound of its frame):
    fixed frame + triangles / geometry rate + per lighting pass coverage x full-screen
    shading + per shadow-map face its texels at the depth-only rate."""
    if not floors or rec.get("status") != "ok":
        return None
    p = rec["params"]
    w, h = rec["size"]
    scale = (w * h) / float(floors["size"][0] * floors["size"][1])
    shade = floors["ggx_ms"] if p.get("model") == "cook-torrance" else floors["blinn_phong_ms"]
    total = floors.get("fixed_frame_ms", 0.0) * scale
    total += rec.get("triangles", 0) / floors["geometry_tris_per_s"] * 1e3
    passes = (rec.get("profile") or {}).get("passes") or []
    lighting = sum(1 for q in passes if q.get("kind") == "lighting")
    if not passes:
        lighting = len([n for n in rec.get("stats", {}).get("passes", []) if str(n).startswith("lighting")])
    total += lighting * shade * scale * coverage
    sm = p.get("shadow_map") or {}
    if p.get("shadows") == "map":
        texels = float(sm.get("size", 1024)) ** 2
        faces = sum(1 for q in passes if q.get("kind") == "shadow_map") or int(p.get("lights", 1))
        total += faces * floors["depth_only_ms"] * texels / float(floors["size"][0] * floors["size"][1])
    return total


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
    from . import reference as R
    world = R._World(scene)
    cam = scene.camera
    vp = cam.projection_matrix(width / height) @ cam.view_matrix()
    tri = world.tri_pos                                                   # (F, 3, 3)
    F = len(tri)
    clip = np.concatenate([tri, np.ones((F, 3, 1))], -1) @ vp.T          # (F, 3, 4)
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
        dy, dx = np.meshgrid(np.arange(s), np.arange(s), indexing="ij")
        dx, dy = dx.ravel(), dy.ravel()
        chunk = max(1, (1 << 22) // (s * s))
        for k in range(0, len(sel), chunk):
            f = sel[k:k + chunk]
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
    pos, normal, geo, bary = (np.full((n, 3), np.nan) for _ in range(4))
    if hit.any():
        fh = face[hit]
        v0 = tri[fh, 0]
        fn = np.cross(tri[fh, 1] - v0, tri[fh, 2] - v0)
        with np.errstate(divide="ignore", invalid="ignore"):
            th = np.einsum("ij,ij->i", v0 - o[hit], fn) / np.einsum("ij,ij->i", d[hit], fn)
        t[hit] = th
        pos[hit] = o[hit] + th[:, None] * d[hit]
        bary[hit], normal[hit], geo[hit] = world.surface(pos[hit], fh)
    instance = np.where(hit, world.face_instance[np.maximum(face, 0)] if len(world.face_instance) else -1, -1)
    depth = np.where(hit, R.project_to_window(cam, width, height, np.where(hit[:, None], pos, 0.0))[2], 1.0)
    shape = (height, width)
    return {"t": t.reshape(shape), "position": pos.reshape(shape + (3,)), "normal": normal.reshape(shape + (3,)),
            "geometric_normal": geo.reshape(shape + (3,)), "barycentric": bary.reshape(shape + (3,)),
            "depth": depth.reshape(shape), "face": face.reshape(shape), "instance": instance.reshape(shape),
            "near_clipped": near_clipped}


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
    from . import reference as R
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
        tu, tv = tri @ e1, tri @ e2                                       # (T, 3)
        pu, pv = O @ e1, O @ e2
        lo_u, hi_u = tu.min(), tu.max()
        lo_v, hi_v = tv.min(), tv.max()
        su = (hi_u - lo_u) / grid or 1.0
        sv = (hi_v - lo_v) / grid or 1.0
        tb = (np.floor((tu.min(1) - lo_u) / su).clip(0, grid - 1), np.floor((tu.max(1) - lo_u) / su).clip(0, grid - 1),
              np.floor((tv.min(1) - lo_v) / sv).clip(0, grid - 1), np.floor((tv.max(1) - lo_v) / sv).clip(0, grid - 1))
        tri_bins = _expand_bins(np.arange(len(tri)), *tb, grid, 0)
        inside = (pu >= lo_u) & (pu <= hi_u) & (pv >= lo_v) & (pv <= hi_v)
        pb = np.where(inside, np.floor((pu - lo_u) / su).clip(0, grid - 1) * grid +
                      np.floor((pv - lo_v) / sv).clip(0, grid - 1), -1).astype(np.int64)
    else:
        lp = np.asarray(light.position, float)
        side = np.where(np.einsum("ij,ij->i", Ng, lp - P) >= 0.0, 1.0, -1.0)[:, None]
        O = P + eps * side * Ng
        D = lp - O                                                        # t in (0, 1): closer than the light
        tmax = np.ones(len(O))
        rel_t = tri - lp                                                  # (T, 3, 3)
        rel_p = O - lp
        parts, pb = [], np.full(len(O), -1, dtype=np.int64)
        axis_p = np.abs(rel_p).argmax(1)
        delta = 1e-9 * R._World(scene).extent
        sign_p = np.sign(rel_p[np.arange(len(O)), axis_p])
        for face in range(6):
            a, s = face // 2, (1.0 if face % 2 == 0 else -1.0)
            b, c = [k for k in range(3) if k != a]
            depth = s * rel_t[..., a]                                     # (T, 3)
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


def color_errors(test_srgb8, ref_srgb8, valid) -> dict:
    """Mean and 99th-percentile colour error (8-bit sRGB levels, max over channels per
    pixel) over `valid`, and mean FLIP (LDR) over the whole image when available."""
    t = np.asarray(test_srgb8, dtype=np.float64)
    r = np.asarray(ref_srgb8, dtype=np.float64)
    diff = np.abs(t - r).max(axis=-1)
    v = diff[valid] if valid is not None else diff.ravel()
    out = {"color_mean_err": float(v.mean()) if v.size else None,
           "color_p99_err": float(np.percentile(v, 99)) if v.size else None,
           "color_pixels": int(v.size)}
    out["flip"] = flip_error(t / 255.0, r / 255.0)
    return out


def flip_error(test01, ref01):
    try:
        import flip_evaluator
    except ImportError:
        return None
    try:
        _map, mean, _params = flip_evaluator.evaluate(np.ascontiguousarray(ref01, dtype=np.float32),
                                                      np.ascontiguousarray(test01, dtype=np.float32), "LDR",
                                                      applyMagma=False)
        return float(mean)
    except Exception:   # noqa: BLE001
        return None


class References:
    """CPU references at the accuracy size, computed once per run."""

    def __init__(self, bench: Bench, size):
        self.bench, self.size = bench, tuple(size)
        self._hits, self._masks, self._unshadowed = {}, {}, {}

    def scene(self, p):
        return build_scene(self.bench.base, self.bench.scene_path, p, self.size)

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
            p = {"light_kind": light_kind, "lights": 5, "texturing": "none", "shadows": "none",
                 "only_light": index, "ambient": [0, 0, 0], "culling": True}
            _scene, frame = self.bench.render_images(p, self.size, read=("hdr",))
            self._unshadowed[key] = frame.hdr.astype(np.float64).sum(-1)
        return self._unshadowed[key]

    def timings(self) -> dict:
        return {"eye_visibility_s": {k: round(v[2], 3) for k, v in self._hits.items()},
                "shadow_rays_s": {f"{k[0]}-{k[1]}": round(v[1], 3) for k, v in self._masks.items()}}


def shadow_errors(bench: Bench, refs: References, p: dict) -> dict:
    """Wrong shadow-mask pixels of configuration p, light by light, vs the ray cast."""
    from . import reference as R
    kind = p.get("light_kind", "point")
    count = 1 if kind == "sun" else int(p.get("lights", 5))
    scene, hit, _ = refs.hit(f"lights-{kind}", {"light_kind": kind, "lights": 5, "texturing": "none",
                                               "shadows": "none"})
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
        per_light.append({"light": scene.lights[i].name, "valid_px": int(valid.sum()),
                          "wrong_px": int(wrong.sum()),
                          "wrong_pct": 100.0 * wrong.sum() / max(valid.sum(), 1),
                          "wrong_pct_beyond_1px_of_edge": 100.0 * (wrong & inner).sum() / max(inner.sum(), 1),
                          "false_shadow_px": int((valid & ~gl_lit & ref_lit).sum()),
                          "false_light_px": int((valid & gl_lit & ~ref_lit).sum())})
        wrong_total += int(wrong.sum())
        valid_total += int(valid.sum())
        wrong_inner += int((wrong & inner).sum())
        valid_inner += int(inner.sum())
    return {"wrong_shadow_pct": 100.0 * wrong_total / max(valid_total, 1),
            "wrong_shadow_pct_beyond_edge": 100.0 * wrong_inner / max(valid_inner, 1),
            "shadow_valid_px": valid_total, "per_light": per_light}


def shading_errors(bench: Bench, refs: References, p: dict, reference: str) -> dict:
    """Colour error of configuration p (GL, texturing none, no shadows) vs a CPU shade."""
    from . import reference as R
    if reference == "fine":
        ref_p = dict(p, shading="pixel", tessellation=2)
        key = "fine2"
    else:
        ref_p = dict(p)
        key = "coarse"
    ref_p = {k: v for k, v in ref_p.items() if k in ("lights", "texturing", "shadows", "shading", "model",
                                                     "tessellation", "light_kind")}
    ref_p.update(texturing="none", shadows="none")
    scene, hit, _ = refs.hit(f"shade-{key}-{ref_p.get('model')}-{ref_p.get('shading')}", ref_p)
    ref = R.to_srgb8(R.shade(scene, hit))
    q = dict(p, texturing="none", shadows="none")
    _s, frame = bench.render_images(q, refs.size, read=("srgb",))
    valid = (hit["instance"] >= 0) & ~R.edge_band(hit["instance"], 1)
    return color_errors(frame.srgb, ref, valid)


# --------------------------------------------------------------------------- cost model


def model_rows(records: list):
    rows = [r for r in records if r["study"] == "features" and r.get("status") == "ok" and r.get("ms_median")]
    return rows


MODEL_TERMS = {
    "paper": ["constant", "per light", "per light with shadow volumes", "per light with shadow maps",
              "texturing (fixed)", "bump mapping (fixed)", "stream vertex data (fixed)",
              "stream vertex data per light"],
    "extended": ["constant", "per light", "per light with shadow volumes", "per light with shadow maps",
                 "texturing (fixed)", "bump mapping (fixed)", "stream vertex data (fixed)",
                 "stream vertex data per light", "texturing per light", "bump mapping per light"],
}


def _design(params: dict, kind: str):
    L = float(params["lights"])
    vol = 1.0 if params["shadows"] == "volume" else 0.0
    smap = 1.0 if params["shadows"] == "map" else 0.0
    tex = 1.0 if params["texturing"] in ("texture", "bump") else 0.0
    bump = 1.0 if params["texturing"] == "bump" else 0.0
    stream = 1.0 if params["vertex_data"] == "stream" else 0.0
    row = [1.0, L, L * vol, L * smap, tex, bump, stream, stream * L]
    if kind == "extended":
        row += [tex * L, bump * L]
    return row


def fit_cost_model(records: list, kind: str = "paper") -> dict:
    """Least squares fit of median ms/frame on the Table 2 variables, with R^2."""
    rows = model_rows(records)
    names = MODEL_TERMS[kind]
    if len(rows) < 3:
        return {"kind": kind, "status": "skipped", "reason": f"only {len(rows)} feature configurations measured"}
    X = np.array([_design(r["params"], kind) for r in rows])
    y = np.array([r["ms_median"] for r in rows])
    used = [j for j in range(X.shape[1]) if j == 0 or np.ptp(X[:, j]) > 0]
    dropped = [names[j] for j in range(X.shape[1]) if j not in used]
    Xu = X[:, used]
    coef, _res, rank, _sv = np.linalg.lstsq(Xu, y, rcond=None)
    pred = Xu @ coef
    ss_res = float(np.sum((y - pred) ** 2))
    ss_tot = float(np.sum((y - y.mean()) ** 2))
    r2 = 1.0 - ss_res / ss_tot if ss_tot > 0 else 1.0
    dof = max(len(y) - len(used), 1)
    sigma2 = ss_res / dof
    try:
        cov = sigma2 * np.linalg.inv(Xu.T @ Xu)
        se = np.sqrt(np.maximum(np.diag(cov), 0.0))
    except np.linalg.LinAlgError:
        se = np.full(len(used), np.nan)
    coefficients = {names[j]: {"ms": float(c), "stderr_ms": float(s)} for j, c, s in zip(used, coef, se)}
    residuals = [{"name": r["name"], "measured_ms": float(a), "model_ms": float(b),
                  "residual_pct": 100.0 * (a - b) / a} for r, a, b in zip(rows, y, pred)]
    return {"kind": kind, "status": "ok", "coefficients": coefficients, "r2": r2, "n": len(y), "rank": int(rank),
            "dropped_terms": dropped, "rms_residual_ms": math.sqrt(ss_res / len(y)),
            "max_abs_residual_pct": max(abs(x["residual_pct"]) for x in residuals), "residuals": residuals}


def _t(times: dict, vd, n, sh, tex):
    return times.get((vd, n, sh, tex))


def relative_costs(times: dict) -> dict:
    """Table 3 definitions applied to a {(vertex data, lights, shadows, texturing): ms} table.

    shadows: (t[shadowed] / t[unshadowed] - 1) / lights, bump, 5 lights, static
    lights:  (t[5 lights] / t[1 light] - 1) / 4, bump, no shadows, static
    bump:    t[bump] / t[texture] - 1, 5 lights, no shadows, static
    texturing: t[texture] / t[none] - 1, 5 lights, no shadows, static
    vbo:     t[stream] / t[static] - 1, bump, shadows, 5 lights (and 1 light)
    """
    out = {}

    def ratio(a, b):
        return (a / b - 1.0) if (a and b) else None

    for method in ("volume", "map"):
        r = ratio(_t(times, "static", 5, method, "bump"), _t(times, "static", 5, "none", "bump"))
        out[f"shadows_{method}"] = r / 5.0 if r is not None else None
        r1 = ratio(_t(times, "static", 1, method, "bump"), _t(times, "static", 1, "none", "bump"))
        out[f"shadows_{method}_1light"] = r1
    r = ratio(_t(times, "static", 5, "none", "bump"), _t(times, "static", 1, "none", "bump"))
    out["lights"] = r / 4.0 if r is not None else None
    r = ratio(_t(times, "static", 5, "volume", "bump"), _t(times, "static", 1, "volume", "bump"))
    out["lights_shadowed"] = r / 4.0 if r is not None else None
    out["bump"] = ratio(_t(times, "static", 5, "none", "bump"), _t(times, "static", 5, "none", "texture"))
    out["bump_shadowed"] = ratio(_t(times, "static", 5, "volume", "bump"), _t(times, "static", 5, "volume", "texture"))
    out["texturing"] = ratio(_t(times, "static", 5, "none", "texture"), _t(times, "static", 5, "none", "none"))
    out["texturing_shadowed"] = ratio(_t(times, "static", 5, "volume", "texture"),
                                      _t(times, "static", 5, "volume", "none"))
    out["vbo"] = ratio(_t(times, "stream", 5, "volume", "bump"), _t(times, "static", 5, "volume", "bump"))
    out["vbo_1light"] = ratio(_t(times, "stream", 1, "volume", "bump"), _t(times, "static", 1, "volume", "bump"))
    out["vbo_unshadowed"] = ratio(_t(times, "stream", 5, "none", "bump"), _t(times, "static", 5, "none", "bump"))
    out["vbo_unshadowed_1light"] = ratio(_t(times, "stream", 1, "none", "bump"), _t(times, "static", 1, "none", "bump"))
    return out


def paper_times(card="nvidia") -> dict:
    return {k: 1e3 / v[0] for k, v in APPENDIX_A[card].items()}


# --------------------------------------------------------------------------- pyrender


PEER_SCRIPT = Path(__file__).with_name("_pyrender_peer.py")


def export_for_peer(bench: Bench, path: Path) -> dict:
    """The TreeScene's geometry (world space), materials' colours, camera and the sun, for pyrender."""
    from .scene_loader import load_scene
    size = bench.opts.size
    scene = load_scene(bench.scene_path, data=scene_data(bench.base, {"light_kind": "sun"}, size))
    arrays, meta_meshes = {}, []
    for k, inst in enumerate(scene.instances):
        m = scene.meshes[inst.mesh]
        w = inst.world
        arrays[f"pos{k}"] = (m.positions.astype(np.float64) @ w[:3, :3].T + w[:3, 3]).astype(np.float32)
        arrays[f"nrm{k}"] = (m.normals.astype(np.float64) @ inst.normal_matrix.T).astype(np.float32)
        arrays[f"idx{k}"] = m.indices.astype(np.uint32)
        mat = scene.materials[inst.material]
        meta_meshes.append({"name": inst.name, "diffuse": list(map(float, mat.diffuse)),
                            "roughness": shininess_to_roughness(float(mat.shininess))})
    np.savez(path.with_suffix(".npz"), **arrays)
    cam = scene.camera
    light = scene.lights[0]
    meta = {"meshes": meta_meshes, "size": list(size),
            "camera": {"position": list(cam.position), "target": list(cam.target), "up": list(cam.up),
                       "fov_y": cam.fov_y, "near": cam.near, "far": cam.far},
            "light": {"direction": list(map(float, light.direction)), "color": list(map(float, light.color)),
                      "intensity": float(light.intensity)},
            "ambient": list(scene.settings.ambient), "background": list(scene.settings.background),
            "warmup_s": bench.opts.warmup_s, "measure_s": bench.opts.measure_s, "min_frames": bench.opts.min_frames,
            "triangles": int(sum(scene.meshes[i.mesh].triangle_count for i in scene.instances))}
    path.with_suffix(".json").write_text(json.dumps(meta))
    return meta


def run_pyrender(bench: Bench) -> dict:
    """pyrender (its own venv) and glrender on the same geometry, camera, size and one
    shadow-mapped directional light; FPS side by side and the ratio."""
    opts = bench.opts
    python = opts.pyrender_python if opts.pyrender_python is not None else \
        os.environ.get("GLRENDER_PYRENDER_PYTHON")
    out = {"status": "skipped"}
    if not python:
        out["reason"] = ("not configured: set GLRENDER_PYRENDER_PYTHON to the python of a venv with "
                         "pyrender 0.1.45 (see bench/README.md)")
        return out
    if not Path(python).exists():
        out["reason"] = f"GLRENDER_PYRENDER_PYTHON={python} does not exist"
        return out
    with tempfile.TemporaryDirectory() as tmp:
        base = Path(tmp) / "treescene_peer"
        meta = export_for_peer(bench, base)
        env = dict(os.environ)
        env.setdefault("PYOPENGL_PLATFORM", "egl")
        env.pop("PYTHONPATH", None)
        try:
            proc = subprocess.run([python, str(PEER_SCRIPT), str(base)], capture_output=True, text=True,
                                  timeout=300, env=env)
        except (OSError, subprocess.SubprocessError) as exc:
            out["reason"] = f"pyrender subprocess failed: {_short_error(exc)}"
            return out
        if proc.returncode != 0:
            tail = (proc.stderr or proc.stdout).strip().splitlines()[-3:]
            out["reason"] = "pyrender subprocess failed: " + " | ".join(tail)
            return out
        try:
            peer = json.loads(proc.stdout.strip().splitlines()[-1])
        except (ValueError, IndexError):
            out["reason"] = "pyrender subprocess printed no result"
            return out
    out = {"status": "ok", "peer": peer, "triangles": meta["triangles"], "size": meta["size"]}
    variants = [
        ("glrender, no readback", {}, ()),
        ("glrender, with readback (as pyrender)", {}, ("srgb", "depth")),
        ("glrender, 4x MSAA with readback (pyrender renders 4x MSAA)", {"samples": 4}, ("srgb", "depth")),
    ]
    if opts.quick:
        variants = variants[1:2]
    # glrender on the same: the sun, a 2048 shadow map (pyrender's size), no textures,
    # a microfacet model (pyrender's is metallic-roughness GGX).
    sm = {"size": 2048, "filter": "pcf3"}
    mine = {}
    for label, extra, read in variants:
        p = dict({"light_kind": "sun", "shadows": "map", "shadow_map": sm, "texturing": "none",
                  "model": "cook-torrance", "culling": True}, **extra)
        cfg = Config("pyrender", label, p, label)
        rec = _time_with_read(bench, cfg, read)
        mine[label] = rec
    out["glrender"] = mine
    ref = mine["glrender, with readback (as pyrender)"]
    if ref.get("status") == "ok" and peer.get("fps_avg"):
        out["ratio_fps"] = ref["fps_median"] / peer["fps_median"]
    return out


def _time_with_read(bench: Bench, cfg: Config, read) -> dict:
    opts = bench.opts
    rec = {"study": "pyrender", "name": cfg.name, "label": cfg.label, "params": _jsonable(cfg.params),
           "size": list(opts.size), "status": "ok"}
    renderer = None
    try:
        scene = build_scene(bench.base, bench.scene_path, cfg.params, opts.size)
        renderer = bench.renderer(scene, opts.size)
        renderer.render(read=read)
        t_end = time.perf_counter() + opts.warmup_s
        while time.perf_counter() < t_end:
            renderer.render(read=read)
        samples = []
        t_start = time.perf_counter()
        while True:
            t0 = time.perf_counter()
            frame = renderer.render(read=read)
            samples.append((time.perf_counter() - t0) * 1e3)
            if time.perf_counter() - t_start >= opts.measure_s and len(samples) >= opts.min_frames:
                break
        rec["samples_ms"] = samples
        rec.update(summarize(samples))
        rec["triangles"] = int(frame.stats.get("triangles", 0))
    except Exception as exc:   # noqa: BLE001
        rec.update(status="skipped", reason=_short_error(exc))
    finally:
        if renderer is not None:
            renderer.close()
    return rec


# --------------------------------------------------------------------------- running the studies


def _planned_steps(opts: Options, studies) -> int:
    n = 0
    for s in studies:
        if s == "floors":
            n += 1
        elif s == "features":
            n += len(feature_configs(opts.quick)) * opts.rounds
        elif s == "optimisations":
            n += len(optimisation_configs(opts.quick))
        elif s == "pyrender":
            n += 1
        else:
            n += len(accuracy_configs(s, opts.quick)) + 1
    return n


def run(opts: Options) -> dict:
    studies = list(opts.studies) or list(STUDIES)
    unknown = [s for s in studies if s not in STUDIES]
    if unknown:
        raise ValueError(f"unknown studies {unknown} (known: {', '.join(STUDIES)})")
    if any(s in studies for s in ("features", "optimisations")) and "floors" not in studies:
        studies = ["floors"] + studies     # floors are needed for the floor ratios
    studies = [s for s in STUDIES if s in studies]
    bench = Bench(opts)
    started = time.perf_counter()
    bench.open()
    results = {"format": "glrender-bench/1", "command": " ".join(["glrender", "bench"] + (["--quick"] if opts.quick else [])
                                                                  + [f"--size {opts.size[0]}x{opts.size[1]}"]
                                                                  + [f"--study {s}" for s in opts.studies]),
               "date": _dt.datetime.now().astimezone().isoformat(timespec="seconds"),
               "quick": opts.quick, "size": list(opts.size), "accuracy_size": list(opts.accuracy_size),
               "timing": {"warmup_s": opts.warmup_s, "measure_s": opts.measure_s, "min_frames": opts.min_frames,
                          "profile_frames": opts.profile_frames, "rounds": opts.rounds,
                          "pair_rounds": opts.pair_rounds},
               "studies_run": studies, "scene": str(bench.scene_path)}
    try:
        results["machine"] = machine_info(bench.gl)
        progress = bench.progress = Progress(_planned_steps(opts, studies), opts.progress)
        floors = None
        if "floors" in studies:
            try:
                floors = measure_floors(bench)
                floors["status"] = "ok"
            except Exception as exc:   # noqa: BLE001
                floors = {"status": "skipped", "reason": _short_error(exc), "traceback": traceback.format_exc(limit=6)}
            progress.step("floors")
        results["floors"] = floors
        coverage = bench.coverage(opts.size) if floors and floors.get("status") == "ok" else 1.0
        results["coverage"] = coverage
        if "features" in studies:
            def step(cfg, rec, r):
                ms = rec.get("block_medians_ms")
                progress.step(f"features {cfg.label} (round {r + 1}/{opts.rounds}): " + (
                    f"{ms[-1]:.1f} ms" if rec.get("status") == "ok" and ms
                    else f"skipped ({(rec.get('reason') or '')[:60]})"))
            for rec in bench.time_rounds(feature_configs(opts.quick), opts.rounds, step):
                bench.add(rec)
        if "optimisations" in studies:
            configs = optimisation_configs(opts.quick)
            k = 0
            while k < len(configs):
                cfg = configs[k]
                pair = configs[k + 1] if k + 1 < len(configs) else None
                if pair is not None and cfg.params.get("state") == "on" and pair.params.get("state") == "off":
                    for rec in bench.time_pair(cfg, pair, opts.pair_rounds):
                        bench.add(rec)
                    progress.step(f"optimisations {cfg.params.get('switch')} ({cfg.params.get('camera')})")
                    progress.step(f"optimisations {cfg.params.get('switch')} ({cfg.params.get('camera')})")
                    k += 2
                else:
                    bench.add(bench.time_config(cfg, profile=False))
                    progress.step(f"optimisations {cfg.label}")
                    k += 1
        accuracy = [s for s in studies if s not in ("floors", "features", "optimisations", "pyrender")]
        if accuracy:
            refs = References(bench, opts.accuracy_size)
            for study in accuracy:
                bench.studies[study] = run_accuracy_study(bench, refs, study)
                progress.step(f"{study}: references and errors")
            results["reference_timings"] = refs.timings()
        if "pyrender" in studies:
            try:
                results["pyrender"] = run_pyrender(bench)
            except Exception as exc:   # noqa: BLE001
                results["pyrender"] = {"status": "skipped", "reason": _short_error(exc)}
            progress.step("pyrender")
        progress.finish()
        # derived
        for rec in bench.records:
            cov = bench.coverage(rec["size"], rec["params"].get("camera", "default")) if floors and \
                floors.get("status") == "ok" else 1.0
            rec["floor_ms"] = floor_for(rec, floors, cov) if floors and floors.get("status") == "ok" else None
            if rec.get("floor_ms") and rec.get("ms_median"):
                rec["frame_over_floor"] = rec["ms_median"] / rec["floor_ms"]
            if rec["study"] == "features" and rec.get("status") == "ok":
                key = Config("", "", rec["params"]).key()
                for card in ("nvidia", "ati"):
                    paper = APPENDIX_A[card].get(key)
                    if paper:
                        rec[f"paper_{card}_fps"] = paper[0]
                        rec[f"ratio_to_{card}"] = rec["fps_avg"] / paper[0]
        results["records"] = bench.records
        results["studies"] = bench.studies
        results["skipped"] = bench.skipped
        if "features" in studies:
            results["model"] = {"paper": fit_cost_model(bench.records, "paper"),
                                "extended": fit_cost_model(bench.records, "extended")}
            ours = {Config("", "", r["params"]).key(): r["ms_median"] for r in model_rows(bench.records)}
            results["table3"] = {"ours": relative_costs(ours), "paper_nvidia": relative_costs(paper_times("nvidia")),
                                 "paper_ati": relative_costs(paper_times("ati")), "published": PAPER_TABLE3}
            head = [r for r in bench.records if r["study"] == "features" and r.get("status") == "ok"
                    and all(r["params"].get(k) == v for k, v in HEADLINE.items())]
            results["headline"] = {"config": HEADLINE, "paper_fps": PAPER_HEADLINE_FPS, "target_fps": TARGET_FPS,
                                   "size": list(opts.size)}
            if head:
                h = head[0]
                results["headline"].update(fps_avg=h["fps_avg"], fps_min=h["fps_min"], fps_max=h["fps_max"],
                                           ms_median=h["ms_median"], ratio_to_paper=h["fps_avg"] / PAPER_HEADLINE_FPS,
                                           meets_target=h["fps_avg"] >= TARGET_FPS)
        defaults = [r for r in bench.records if r["study"] == "optimisations" and r.get("status") == "ok"
                    and r["params"].get("switch") == "culling" and r["params"].get("state") == "on"
                    and r["params"].get("camera") == "default"]
        if defaults and results.get("headline") is not None:
            d = defaults[0]
            results["headline"]["with_culling"] = {"fps_avg": d["fps_avg"], "fps_min": d["fps_min"],
                                                   "fps_max": d["fps_max"], "ms_median": d["ms_median"],
                                                   "ratio_to_paper": d["fps_avg"] / PAPER_HEADLINE_FPS}
        try:
            results["load_average_at_end"] = [round(v, 2) for v in os.getloadavg()]
        except OSError:
            pass
        results["duration_s"] = time.perf_counter() - started
        results["notes"] = bench.notes
    finally:
        bench.close()
    return results


def run_accuracy_study(bench: Bench, refs: References, study: str) -> dict:
    out = {"title": STUDY_TITLES[study], "rows": [], "accuracy_size": list(refs.size)}
    configs = accuracy_configs(study, bench.opts.quick)
    for cfg in configs:
        rec = bench.add(bench.time_config(cfg, profile=False))
        row = {"name": cfg.name, "label": cfg.label, "status": rec.get("status"), "reason": rec.get("reason"),
               "ms_median": rec.get("ms_median"), "fps_avg": rec.get("fps_avg")}
        if rec.get("status") == "ok":
            try:
                if study in ("shadow_map_size", "shadow_filter", "cascades", "shadow_volumes"):
                    err = shadow_errors(bench, refs, cfg.params)
                elif study == "shading_rate":
                    err = shading_errors(bench, refs, cfg.params, "fine")
                else:
                    err = shading_errors(bench, refs, cfg.params, "same-model")
                row.update(err)
                rec["errors"] = {k: v for k, v in err.items() if k != "per_light"}
                if "per_light" in err:
                    rec["errors"]["per_light"] = err["per_light"]
            except Exception as exc:   # noqa: BLE001
                row["error_status"] = f"error metrics failed: {_short_error(exc)}"
                row["traceback"] = traceback.format_exc(limit=6)
        out["rows"].append(row)
        bench.progress.step(f"{study} {cfg.label}: " + (f"{rec['ms_median']:.1f} ms" if rec.get("status") == "ok"
                                                        else f"skipped ({(rec.get('reason') or '')[:60]})"))
    if study == "brdf":
        out["reference"] = "the CPU shade (reference.shade) of the same model, per pixel, on the same mesh"
    elif study == "shading_rate":
        out["reference"] = "CPU per-pixel shading (reference.shade) on the mesh subdivided twice (16x triangles)"
    else:
        out["reference"] = ("CPU ray casts (reference.shadow_mask) from the CPU eye-visibility hit "
                            "(raster_hit) towards each light")
    return out


# --------------------------------------------------------------------------- outputs


CSV_COLUMNS = [
    "study", "name", "status", "reason", "width", "height", "texturing", "lights", "light_kind", "shadows",
    "vertex_data", "culling", "light_batch", "camera", "shadow_map_size", "shadow_filter", "cascades", "shading",
    "model", "tessellation", "switch", "state", "frames", "fps_avg", "fps_min", "fps_max", "fps_median",
    "ms_median", "ms_mean", "ms_p90", "ms_iqr", "first_frame_ms", "setup_ms", "triangles", "draw_calls",
    "passes_run", "python_ms", "python_share", "main_thread_cpu_ms", "floor_ms", "frame_over_floor", "paper_nvidia_fps",
    "ratio_to_nvidia", "paper_ati_fps", "ratio_to_ati", "pass_prepass_ms", "pass_stencil_ms",
    "pass_shadow_map_ms", "pass_lighting_ms", "pass_resolve_ms", "pass_outside_ms", "gpu_query_ms",
    "wrong_shadow_pct", "wrong_shadow_pct_beyond_edge", "color_mean_err", "color_p99_err", "flip",
]


def csv_row(rec: dict) -> dict:
    p = rec.get("params", {})
    sm = p.get("shadow_map") or {}
    prof = rec.get("profile") or {}
    cat = prof.get("by_category_ms") or {}
    err = rec.get("errors") or {}
    row = {
        "study": rec["study"], "name": rec["name"], "status": rec.get("status"), "reason": rec.get("reason"),
        "width": rec["size"][0], "height": rec["size"][1], "texturing": p.get("texturing"),
        "lights": p.get("lights") if p.get("light_kind") != "sun" else 1, "light_kind": p.get("light_kind", "point"),
        "shadows": p.get("shadows"), "vertex_data": p.get("vertex_data"), "culling": p.get("culling"),
        "light_batch": p.get("light_batch"), "camera": p.get("camera", "default"),
        "shadow_map_size": sm.get("size"), "shadow_filter": sm.get("filter"), "cascades": sm.get("cascades"),
        "shading": p.get("shading"), "model": p.get("model"), "tessellation": p.get("tessellation"),
        "switch": p.get("switch"), "state": p.get("state"),
        "pass_prepass_ms": cat.get("prepass"), "pass_stencil_ms": cat.get("stencil"),
        "pass_shadow_map_ms": cat.get("shadow_map"), "pass_lighting_ms": cat.get("lighting"),
        "pass_resolve_ms": cat.get("resolve"), "pass_outside_ms": cat.get("outside passes (plan, clear, Python)"),
        "gpu_query_ms": prof.get("gpu_query_total_ms"),
        "wrong_shadow_pct": err.get("wrong_shadow_pct"), "wrong_shadow_pct_beyond_edge":
            err.get("wrong_shadow_pct_beyond_edge"), "color_mean_err": err.get("color_mean_err"),
        "color_p99_err": err.get("color_p99_err"), "flip": err.get("flip"),
    }
    for k in CSV_COLUMNS:
        if k not in row:
            row[k] = rec.get(k)
    out = {}
    for k in CSV_COLUMNS:
        v = row.get(k)
        if isinstance(v, float):
            v = f"{v:.6g}"
        out[k] = "" if v is None else v
    return out


def write_outputs(results: dict, out_dir: Path) -> dict:
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    plots = make_plots(results, out_dir)
    results["plots"] = plots
    (out_dir / "results.json").write_text(json.dumps(_jsonable(results), indent=1) + "\n", encoding="utf-8")
    with open(out_dir / "results.csv", "w", newline="", encoding="utf-8") as fh:
        writer = csv.DictWriter(fh, fieldnames=CSV_COLUMNS)
        writer.writeheader()
        for rec in results.get("records", []):
            writer.writerow(csv_row(rec))
    from . import benchmark_report
    (out_dir / "report.md").write_text(benchmark_report.render(results), encoding="utf-8")
    return {"json": out_dir / "results.json", "csv": out_dir / "results.csv", "report": out_dir / "report.md",
            "plots": plots}


def make_plots(results: dict, out_dir: Path) -> dict:
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        results.setdefault("notes", []).append("matplotlib is not installed: no plots (pip install matplotlib)")
        return {}
    plots = {}
    recs = [r for r in results.get("records", []) if r.get("status") == "ok"]
    # frame time vs lights, per texturing and shadows (the paper's linear scaling) + model
    feats = [r for r in recs if r["study"] == "features" and r["params"].get("vertex_data") == "static"]
    if feats:
        fig, axes = plt.subplots(1, 3, figsize=(13, 4), sharey=True)
        model = (results.get("model") or {}).get("paper") or {}
        for ax, sh in zip(axes, ("none", "volume", "map")):
            for tex, marker in (("bump", "o"), ("texture", "s"), ("none", "^")):
                pts = sorted((r["params"]["lights"], r["ms_median"]) for r in feats
                             if r["params"]["shadows"] == sh and r["params"]["texturing"] == tex)
                if not pts:
                    continue
                xs, ys = zip(*pts)
                line = ax.plot(xs, ys, marker=marker, linestyle="none", label=f"{tex} (measured)")[0]
                if model.get("status") == "ok":
                    coef = model["coefficients"]
                    xx = np.array(sorted(set(xs)), dtype=float)
                    pred = [sum(coef.get(n, {"ms": 0})["ms"] * v for n, v in
                                zip(MODEL_TERMS["paper"], _design({"lights": x, "shadows": sh, "texturing": tex,
                                                                    "vertex_data": "static"}, "paper"))) for x in xx]
                    ax.plot(xx, pred, color=line.get_color(), linewidth=1)
            ax.set_title(f"shadows: {sh}")
            ax.set_xlabel("lights")
            ax.grid(alpha=0.3)
        axes[0].set_ylabel("ms / frame (median)")
        axes[0].legend(fontsize=8)
        fig.suptitle("TreeScene frame time vs lights (points: measured, lines: fitted linear model)")
        fig.tight_layout()
        path = out_dir / "features_ms_vs_lights.png"
        fig.savefig(path, dpi=90)
        plt.close(fig)
        plots["features"] = path.name
    # Pareto plot per accuracy study
    for study, data in (results.get("studies") or {}).items():
        rows = [r for r in data.get("rows", []) if r.get("ms_median") is not None]
        metric = "wrong_shadow_pct" if any(r.get("wrong_shadow_pct") is not None for r in rows) else \
            ("flip" if any(r.get("flip") is not None for r in rows) else "color_mean_err")
        pts = [(r["ms_median"], r[metric], r["label"]) for r in rows if r.get(metric) is not None]
        if not pts:
            continue
        fig, ax = plt.subplots(figsize=(6.5, 4.5))
        xs, ys, labels = zip(*pts)
        ax.scatter(xs, ys)
        for x, y, lab in pts:
            ax.annotate(lab, (x, y), textcoords="offset points", xytext=(4, 4), fontsize=8)
        front = pareto_front(pts)
        if len(front) > 1:
            fx, fy = zip(*[(x, y) for x, y, _ in front])
            ax.plot(fx, fy, linestyle="--", linewidth=1, color="gray", label="Pareto front")
            ax.legend(fontsize=8)
        ax.set_xlabel("ms / frame (median, %dx%d)" % tuple(results["size"]))
        ax.set_ylabel({"wrong_shadow_pct": "wrong shadow-mask pixels (%)", "flip": "mean FLIP",
                       "color_mean_err": "mean colour error (8-bit levels)"}[metric])
        ax.set_title(data.get("title", study), fontsize=10)
        ax.grid(alpha=0.3)
        fig.tight_layout()
        path = out_dir / f"pareto_{study}.png"
        fig.savefig(path, dpi=90)
        plt.close(fig)
        plots[study] = path.name
    # per-pass breakdown of the 5-light configurations
    prof = [r for r in feats if r["params"]["lights"] == 5 and r.get("profile")]
    if prof:
        cats = ["prepass", "stencil", "shadow_map", "lighting", "resolve", "outside passes (plan, clear, Python)"]
        fig, ax = plt.subplots(figsize=(10, 4))
        bottom = np.zeros(len(prof))
        for c in cats:
            vals = np.array([(r["profile"].get("by_category_ms") or {}).get(c, 0.0) for r in prof])
            if vals.any():
                ax.bar(range(len(prof)), vals, bottom=bottom, label=c)
                bottom += vals
        ax.set_xticks(range(len(prof)))
        ax.set_xticklabels([r["label"].replace(" static", "") for r in prof], rotation=30, ha="right", fontsize=8)
        ax.set_ylabel("ms (fenced, per pass)")
        ax.set_title("Per-pass time, 5 lights")
        ax.legend(fontsize=7)
        fig.tight_layout()
        path = out_dir / "passes_5_lights.png"
        fig.savefig(path, dpi=90)
        plt.close(fig)
        plots["passes"] = path.name
    return plots


def pareto_front(points):
    """Points (x, y, label) not dominated in (lower x, lower y), sorted by x."""
    pts = sorted(points, key=lambda p: (p[0], p[1]))
    front, best = [], math.inf
    for p in pts:
        if p[1] < best:
            front.append(p)
            best = p[1]
    return front


# --------------------------------------------------------------------------- entry points


def print_summary(results: dict, paths: dict, stream=None):
    stream = stream or sys.stdout
    h = results.get("headline") or {}
    print(f"glrender bench: {len(results.get('records', []))} configurations in {results.get('duration_s', 0):.0f} s "
          f"on {results['machine']['gl_renderer']}", file=stream)
    if h.get("fps_avg"):
        print(f"  headline (TreeScene, 5 lights, shadow volumes, bump, {h['size'][0]}x{h['size'][1]}): "
              f"{h['fps_avg']:.2f} fps avg (min {h['fps_min']:.1f}, max {h['fps_max']:.1f}); paper "
              f"{PAPER_HEADLINE_FPS} fps -> ratio {h['ratio_to_paper']:.3f}; target {TARGET_FPS} fps "
              f"{'met' if h['meets_target'] else 'not met'}", file=stream)
    for rec in results.get("records", []):
        if rec.get("ratio_to_nvidia") is not None:
            print(f"  {rec['label']:<34} {rec['fps_avg']:8.2f} fps  paper {rec['paper_nvidia_fps']:7.2f}  "
                  f"ratio {rec['ratio_to_nvidia']:.3f}", file=stream)
    m = (results.get("model") or {}).get("paper") or {}
    if m.get("status") == "ok":
        terms = ", ".join(f"{k} {v['ms']:.2f}" for k, v in m["coefficients"].items())
        print(f"  cost model (ms): {terms}; R^2 {m['r2']:.4f}", file=stream)
    pr = results.get("pyrender") or {}
    if pr.get("status") == "ok" and pr.get("ratio_fps"):
        print(f"  pyrender: {pr['peer']['fps_median']:.2f} fps, glrender {pr['ratio_fps']:.2f}x", file=stream)
    elif pr:
        print(f"  pyrender: skipped ({pr.get('reason')})", file=stream)
    if results.get("skipped"):
        print(f"  skipped: {len(results['skipped'])} configurations (see report)", file=stream)
    print(f"  report: {paths['report']}", file=stream)


def main(quick=False, studies=(), out="bench/out", size=None, backend=None, progress=True,
         pyrender_python=None, scene_path=None) -> dict:
    opts = Options.make(quick=quick, size=size, out=Path(out), backend=backend, studies=list(studies),
                        progress=progress, pyrender_python=pyrender_python, scene_path=scene_path)
    results = run(opts)
    paths = write_outputs(results, opts.out)
    return {"results": results, "paths": paths}


def run_from_cli(args) -> int:
    try:
        done = main(quick=args.quick, studies=args.study, out=args.out, size=args.size, backend=args.backend)
    except (ValueError, FileNotFoundError) as exc:
        print(f"glrender bench: {exc}", file=sys.stderr)
        return 2
    print_summary(done["results"], done["paths"])
    return 0
