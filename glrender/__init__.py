"""glrender: a headless OpenGL multipass renderer that measures what each feature costs.

import glrender
scene = glrender.load_scene("scenes/showcase.json")
with glrender.Renderer(scene) as renderer:
    frame = renderer.render()      # frame.hdr, frame.srgb, frame.depth, frame.stats
"""

from .errors import ContextError, GlrenderError, SceneError
from .options import RenderOptions

__version__ = "0.1.0"
__all__ = [
    "load_scene",
    "scene_from_trimesh",
    "Renderer",
    "RenderOptions",
    "render",
    "SceneError",
    "ContextError",
    "GlrenderError",
]


def load_scene(path, **options):
    """Load and validate a scene file (see docs/scene-format.md); raises SceneError."""
    from .scene_loader import load_scene as _load

    return _load(path, **options)


def scene_from_trimesh(source, camera=None, lights=None, **options):
    """A Scene of a trimesh scene or mesh with its materials (glrender/model_api.py)."""
    from .model_api import scene_from_trimesh as _from_trimesh

    return _from_trimesh(source, camera, lights, **options)


def __getattr__(name):
    if name == "Renderer":
        from .renderer import Renderer

        return Renderer
    if name in ("Camera", "Light", "Material", "TextureSpec", "Scene"):
        from . import scene

        return getattr(scene, name)
    raise AttributeError(name)


def render(path, backend=None, **options):
    """Load a scene and render one frame of it."""
    from .renderer import Renderer

    with Renderer(load_scene(path, **options), backend=backend) as renderer:
        return renderer.render()
