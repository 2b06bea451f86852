"""An optional cache of decoded assets shared between scenes and renderers.

Loading a scene parses its mesh files and a renderer decodes or generates its
textures; a benchmark or a batch that loads the same scene many times can hand
one `AssetCache` to `load_scene(..., assets=cache)` and
`Renderer(..., assets=cache)` so that work is done once. Callers get copies:
nothing returned from the cache is shared, so a scene may change its meshes.
Keys name the source (file path and modification time, or a procedural
texture's parameters); the cache never decides whether an asset is valid.
"""

from __future__ import annotations

import copy
from typing import Any, Callable, Hashable


class AssetCache:
    def __init__(self) -> None:
        self._meshes: dict = {}
        self._texture_values: dict = {}
        self.hits = 0
        self.misses = 0

    def _get(self, store: dict, key: Hashable, make: Callable[[], Any]):
        if key in store:
            self.hits += 1
        else:
            self.misses += 1
            store[key] = make()
        return store[key]

    def mesh(self, key: Hashable, load: Callable[[], Any]):
        """A MeshData loaded by `load()` once per key; each call returns a copy."""
        mesh = copy.copy(self._get(self._meshes, key, load))
        for name in ("positions", "normals", "indices", "uvs"):
            value = getattr(mesh, name, None)
            if value is not None:
                setattr(mesh, name, value.copy())
        return mesh

    def texture_values(self, key: Hashable, make: Callable[[], Any]):
        """A texture's decoded texel array (numpy), made once per key; each call returns a copy."""
        return self._get(self._texture_values, key, make).copy()

    def clear(self):
        self._meshes.clear()
        self._texture_values.clear()
