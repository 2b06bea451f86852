"""Scenes from Python objects, no scene file: a trimesh scene (or mesh) with its materials.

    import glrender, trimesh
    scene = glrender.scene_from_trimesh(trimesh.creation.icosphere(), width=320, height=240)
    with glrender.Renderer(scene) as renderer:
        frame = renderer.render()
        scene.move(scene.instances[0].name, new_world)   # then render again: same renderer

The trimesh scene goes through glTF (trimesh's exporter, then glrender's
importer: model_scene.py), so its PBR materials, textures and vertex colours
come out as from a .glb file; the camera and lights are the file defaults
(the framing camera and the key-light rig) unless given. Textures from numpy
arrays: ``scene.textures[name] = TextureSpec(name, data=array)`` and a
material's ``diffuse_map = name`` (``srgb=False`` for linear data).
"""

from __future__ import annotations

import tempfile
from collections.abc import Iterable
from pathlib import Path

from .model_scene import read_model
from .scene import Camera, Light, Scene
from .scene_loader import load_model_scene


def scene_from_trimesh(
    source,
    camera: Camera | None = None,
    lights: Iterable[Light] | None = None,
    *,
    width: int = 640,
    height: int = 480,
    overrides: Iterable[str] = (),
) -> Scene:
    """A Scene of a trimesh.Scene or trimesh.Trimesh; `camera` and `lights` replace the defaults,
    `overrides` are ``--set`` strings ("settings.ambient=[0.1, 0.1, 0.1]")."""
    import trimesh

    if not isinstance(source, trimesh.Scene):
        source = trimesh.Scene(source)
    with tempfile.TemporaryDirectory(prefix="glrender-") as folder:
        path = Path(folder) / "scene.glb"
        path.write_bytes(source.export(file_type="glb"))
        parts = read_model(path)  # the textures are decoded into memory: the file may go
        sizes = [f"settings.width={int(width)}", f"settings.height={int(height)}"]
        scene = load_model_scene(path, overrides=[*sizes, *overrides], parts=parts)
    scene.path = None
    if camera is not None:
        scene.camera = camera
    if lights is not None:
        scene.lights = list(lights)
    return scene
