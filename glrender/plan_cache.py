"""The last frame's plan, reused while nothing it was built from has changed.

A plan is a function of the scene, the camera, the render options and whether the
HDR image is read (frame_plan.build_plan); building it costs 0.7-4 ms a frame
(culling, scissors, shadow-volume method tests, shadow-map views), the same every
frame of a static scene re-rendered from a still camera. `plan_key` is the value of
every input the builder reads: the settings, the camera, each instance's placement,
mesh, material and shadow flags, every light and material field (arrays by their
bytes), the meshes by identity (their data is uploaded once and never changes), the
options. Any change, `scene.move` or a field set by hand, gives another key and a
new plan; computing the key costs tens of microseconds.
"""

from __future__ import annotations

import numpy as np

_PLAIN = (str, float, int, bool, tuple, type(None))


def _value(obj) -> tuple:
    """An object's (a dataclass's) fields as one comparable value."""
    values = tuple(obj.__dict__.values())
    if all(type(x) in _PLAIN for x in values):  # the common case: compared as they are
        return values
    return tuple(_field(x) for x in values)


def _field(x):
    """A comparable value of one field: arrays by bytes, objects field by field."""
    kind = type(x)
    if kind in _PLAIN:
        return x
    if kind is np.ndarray:
        return x.tobytes()
    if hasattr(x, "__dict__"):
        return _value(x)
    if kind is list:
        return tuple(_field(y) for y in x)
    if kind is dict:
        return tuple((k, _field(y)) for k, y in x.items())
    return x


def _instance(inst) -> tuple:
    return (
        inst.name,
        inst.mesh,
        inst.material,
        inst.world.tobytes(),
        inst.cast_shadows,
        inst.receive_shadows,
        inst.sphere_center.tobytes(),
        inst.sphere_radius,
    )


def plan_key(scene, camera, options, hdr_output: bool) -> tuple:
    """Everything build_plan reads, as one comparable value."""
    return (
        _value(scene.settings),
        _value(camera),
        options,
        hdr_output,
        tuple(_instance(inst) for inst in scene.instances),
        tuple(_value(light) for light in scene.lights),
        tuple((name, _value(m)) for name, m in scene.materials.items()),
        tuple((name, id(mesh)) for name, mesh in scene.meshes.items()),
    )


def _same(a, b) -> bool:
    try:
        return a == b
    except ValueError:  # an array inside a tuple field: no verdict, so no reuse
        return False


class PlanCache:
    """One plan: the last one built, with its key."""

    def __init__(self):
        self._key: tuple | None = None
        self._plan = None

    def get(self, key: tuple, build):
        """(the plan for `key`, whether it was reused); `build()` makes it on a miss."""
        if self._plan is not None and _same(self._key, key):
            return self._plan, True
        self._key, self._plan = key, build()
        return self._plan, False

    def clear(self):
        self._key = self._plan = None
