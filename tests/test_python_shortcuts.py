"""Python-side shortcuts (issue 11) give what the long way gives: RenderState.with_ memoised
(one record per state and changes), light uniforms as float32 bytes from Python floats (the
numpy float64 maths, bit for bit), and the tracker's binds, viewports and clears timed by the
renderer's GLWorkMeter as GL work."""

import math
from dataclasses import replace

import numpy as np
from test_shadow_maps import POINT, shadow_scene

from glrender.instrument import GLWorkMeter
from glrender.lighting import NO_CONE, light_uniforms
from glrender.options import RenderOptions
from glrender.render_state import LIGHTING, PREPASS, SHADOW_DEPTH, StencilState
from glrender.renderer import Renderer
from glrender.scene import Light
from glrender.transforms import spot_cone_edge


def test_with_gives_the_replaced_state_one_record_per_state_and_changes():
    cases = [
        (LIGHTING, {"scissor": (1, 2, 30, 40)}),
        (LIGHTING, {"scissor": (1, 2, 30, 41)}),
        (LIGHTING, {"scissor": None}),
        (PREPASS, {"scissor": (1, 2, 30, 40)}),
        (SHADOW_DEPTH, {"polygon_offset": (1.5, 0.0)}),
        (SHADOW_DEPTH, {"polygon_offset": (4.0, 0.0)}),
        (SHADOW_DEPTH, {"polygon_offset": (1.5, 0.0), "cull": "back"}),
        (PREPASS, {"stencil": StencilState(ref=1)}),
    ]
    made = [state.with_(**changes) for state, changes in cases]
    for (state, changes), got in zip(cases, made):
        assert got == replace(state, **changes)
        assert state.with_(**changes) is got  # the same record again: the tracker's `is` test holds
    assert len({id(s) for s in made}) == len(cases)
    assert LIGHTING.with_(scissor=[1, 2, 3, 4]) == replace(LIGHTING, scissor=[1, 2, 3, 4])  # unhashable: no memo


class NamingMeter(GLWorkMeter):
    def __init__(self):
        super().__init__()
        self.names: set = set()

    def measure(self, fn, *args, **kwargs):
        self.names.add(getattr(fn, "__name__", type(fn).__name__))
        return super().measure(fn, *args, **kwargs)


def test_binds_viewports_and_clears_are_timed_as_gl_work(gl_default, make_scene):
    scene = make_scene(shadow_scene(POINT, width=64, height=48))  # a cube map: six tile viewports
    meter = NamingMeter()
    options = RenderOptions(shadow_map_cache=False, shading="forward")
    with Renderer(scene, context=gl_default, options=options, gl_meter=meter) as renderer:
        renderer.render(read=())
    assert {"use", "_set_viewport", "clear", "render", "finish"} <= meter.names


UNIFORMS = {"color": "u_light_color", "position": "u_light_position_render", "falloff": "u_light_falloff"}
UNIFORMS.update(axis="u_light_axis", cone="u_light_cone")


def numpy_light_rows(lights, eye) -> dict:
    """The light uniforms' rows computed with numpy float64 arrays."""
    rows: dict = {k: [] for k in ("color", "position", "falloff", "axis", "cone")}
    for light in lights:
        rows["color"].append(np.asarray(light.color, dtype=np.float64) * light.intensity)
        if light.type == "directional":
            rows["position"].append([*(-np.asarray(light.direction)), 0.0])
            rows["falloff"].append([1.0, 0.0, 0.0, 0.0])
        else:
            rows["position"].append([*(np.asarray(light.position) - eye), 1.0])
            rows["falloff"].append([*light.attenuation, 0.0 if math.isinf(light.radius) else 1.0 / light.radius])
        spot = light.type == "spot"
        rows["cone"].append(spot_cone_edge(light.inner_angle, light.outer_angle) if spot else NO_CONE)
        rows["axis"].append(light.direction if spot else (0.0, 0.0, -1.0))
    return {name: np.asarray(values, dtype=np.float32) for name, values in rows.items()}


def test_light_uniforms_are_the_numpy_float64_values_bit_for_bit():
    rng = np.random.default_rng(7)
    for trial in range(40):
        lights = []
        for k in range(1 + trial % 4):
            kind = ("point", "spot", "directional")[(trial + k) % 3]
            direction = rng.normal(size=3)
            light = Light(
                name=f"l{k}",
                type=kind,
                color=tuple(rng.random(3)) if k % 2 else rng.random(3),
                intensity=float(rng.random() * 5),
                position=None if kind == "directional" else rng.normal(size=3) * 10,
                direction=direction / np.linalg.norm(direction),
            )
            light.attenuation = tuple(rng.random(3))
            light.radius = float(rng.random() * 20) if trial % 5 else math.inf
            light.inner_angle, light.outer_angle = float(rng.random() * 40), float(rng.random() * 60)
            lights.append(light)
        eye = rng.normal(size=3) * 50
        got, expected = light_uniforms(lights, eye), numpy_light_rows(lights, eye)
        assert got == {UNIFORMS[name]: rows.tobytes() for name, rows in expected.items()}
