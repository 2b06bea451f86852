"""alphaMode BLEND: transparent surfaces drawn after the opaque frame (docs/scene-format.md).

The opaque frame (prepass, shadows, lighting) is finished first without them;
then each transparent draw, sorted by its bounding sphere's centre from far
to near, is shaded once with the ambient term and every light of the pass
(no shadows on it, none cast by it) and blended ``SRC_ALPHA,
ONE_MINUS_SRC_ALPHA`` over the HDR frame, depth tested against the opaque
surfaces but not written. Sorting is per object, so intersecting or nested
transparent objects can blend in the wrong order (the usual limit of sorted
transparency).
"""

from __future__ import annotations

import numpy as np

from .lighting import LightUniforms
from .plan import Draw, TransparentPass
from .render_state import TRANSPARENT
from .scene import Light, Scene

# A pass with no light still binds one (black) so that the shader's light arrays are sized.
_NO_LIGHT = Light("none", "directional", color=(0.0, 0.0, 0.0), direction=np.array([0.0, -1.0, 0.0]))


def is_transparent(scene: Scene, index: int) -> bool:
    return scene.materials[scene.instances[index].material].alpha_mode == "blend"


def far_to_near(scene: Scene, eye: np.ndarray, indices: list) -> list:
    distance = {i: float(np.linalg.norm(scene.instances[i].sphere_center - eye)) for i in indices}
    return sorted(indices, key=lambda i: -distance[i])


def transparent_pass(scene: Scene, eye: np.ndarray, indices: list, variants) -> TransparentPass:
    lights = tuple(range(len(scene.lights)))
    draws = [
        Draw(i, variants.transparent(i, [scene.lights[k] for k in lights])) for i in far_to_near(scene, eye, indices)
    ]
    return TransparentPass("transparent (far to near)", draws, light_indices=lights)


class Transparency:
    def __init__(self, renderer):
        pass

    def run(self, frame, render_pass: TransparentPass):
        frame.state.apply(TRANSPARENT)
        lights = [frame.scene.lights[i] for i in render_pass.light_indices] or [_NO_LIGHT]
        uniforms = LightUniforms(lights, frame.view.eye)
        for draw in render_pass.draws:
            program = frame.program(draw.variant)
            uniforms.set(frame, program)
            frame.set_uniform(program, "u_ambient", frame.scene.settings.ambient)
            frame.draw(draw, program)

    def release(self):
        pass
