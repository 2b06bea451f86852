"""RenderState.with_ memoised (one record per state and changes), and the tracker's binds,
viewports and clears timed by the renderer's GLWorkMeter as GL work."""

from dataclasses import replace

from test_shadow_maps import POINT, shadow_scene

from glrender.instrument import GLWorkMeter
from glrender.options import RenderOptions
from glrender.render_state import LIGHTING, PREPASS, SHADOW_DEPTH, StencilState
from glrender.renderer import Renderer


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
