"""Small scene dicts for the tests, built in code so each test shows what it varies."""

from __future__ import annotations

import copy


def base(width=96, height=72, camera=None, ambient=(0.0, 0.0, 0.0), **settings):
    return {
        "format": "glrender-scene/1",
        "settings": {
            "width": width,
            "height": height,
            "ambient": list(ambient),
            "background": [0.0, 0.0, 0.0],
            **settings,
        },
        "camera": camera
        or {"position": [0, 0, 4], "target": [0, 0, 0], "up": [0, 1, 0], "fov_y": 45, "near": 0.1, "far": 100},
        "textures": {},
        "materials": {},
        "meshes": {},
        "nodes": [],
    }


def add_material(scene, name, **values):
    scene["materials"][name] = {"model": "lambert", "diffuse": [0.8, 0.8, 0.8], **values}
    return scene


def add_mesh(scene, name, **spec):
    scene["meshes"][name] = spec
    return scene


def add_object(scene, name, mesh, material, **node):
    scene["nodes"].append({"name": name, "mesh": mesh, "material": material, **node})
    return scene


def add_light(scene, name, translation=(0, 0, 0), **light):
    light.setdefault("type", "point")
    scene["nodes"].append({"name": name, "translation": list(translation), "light": light})
    return scene


def sphere_scene(material=None, lights=(), subdivisions=6, **kw):
    s = base(**kw)
    add_material(s, "m", **(material or {}))
    add_mesh(s, "ball", primitive="sphere", radius=1.0, subdivisions=subdivisions)
    add_object(s, "ball", "ball", "m")
    for i, light in enumerate(lights):
        light = copy.deepcopy(light)
        add_light(s, light.pop("name", f"light{i}"), light.pop("translation", (0, 0, 0)), **light)
    return s
