"""GL state is data: `StateTracker.apply(RenderState)` sets exactly the state the record
describes, whatever was set before, and only what changed.

- a table test: from every preset (and from unknown state) to every preset, GL read
  back (glGet*) equals what the record says, incremental and forced alike;
- the tracker sets nothing for an unchanged record and one field for a one-field change;
- in a real frame of every shadow technique, after every pass GL holds what the tracker
  believes, and background pixels keep the background colour;
- forcing every field on every apply (RenderOptions.force_state) renders the same image.
"""

import itertools

import numpy as np
import pytest

from glrender import rawgl
from glrender.options import RenderOptions
from glrender.rawgl import RawGL
from glrender.render_state import CULL_FACES, DEPTH_FUNCS, FRONT_FACES, PRESETS, RenderState, StateTracker
from glrender.renderer import Renderer
from scenes import add_mesh, add_object, sphere_scene

SIZE = (32, 24)
SCISSOR = (3, 4, 10, 7)
STATES = {
    **PRESETS,
    "lighting_scissored": PRESETS["lighting"].with_(scissor=SCISSOR),
    "shadow_depth_offset": PRESETS["shadow_depth"].with_(polygon_offset=(1.5, 0.0)),
    "front_culled_cw": RenderState(cull="front", front_face="cw", depth_func="<="),
}


def expected_gl(state: RenderState) -> dict:
    """What glGet* must return once `state` is applied (fields GL ignores left out)."""
    out = {
        "color_mask": (state.color_write,) * 4,
        "depth_mask": state.depth_write,
        "depth_test": state.depth_test,
        "depth_func": DEPTH_FUNCS[state.depth_func],
        "blend": state.blend_add or state.blend_over or state.blend_subtract,
        "cull_face": state.cull is not None,
        "front_face": FRONT_FACES[state.front_face],
        "stencil_test": state.stencil is not None,
        "depth_clamp": state.depth_clamp,
        "scissor_test": state.scissor is not None,
        "framebuffer_srgb": state.srgb_write,
        "polygon_offset_fill": state.polygon_offset != (0.0, 0.0),
        "polygon_offset": state.polygon_offset,
    }
    if state.cull is not None:
        out["cull_face_mode"] = CULL_FACES[state.cull]
    if state.blend_over:
        over = (rawgl.GL_SRC_ALPHA, rawgl.GL_ONE_MINUS_SRC_ALPHA)
        out["blend_func"], out["blend_equation"] = over, rawgl.GL_FUNC_ADD
    elif state.blend_add:
        out["blend_func"], out["blend_equation"] = (rawgl.GL_ONE, rawgl.GL_ONE), rawgl.GL_FUNC_ADD
    elif state.blend_subtract:
        out["blend_func"], out["blend_equation"] = (rawgl.GL_ONE, rawgl.GL_ONE), rawgl.GL_FUNC_REVERSE_SUBTRACT
    if state.scissor is not None:
        out["scissor_box"] = tuple(state.scissor)
    s = state.stencil
    if s is not None:
        out["stencil_front"] = (s.func, s.ref, s.read_mask, *s.front_ops, s.write_mask)
        out["stencil_back"] = (s.func, s.ref, s.read_mask, *s.back_ops, s.write_mask)
    else:
        out["stencil_front_mask"] = 0xFF
    return out


def gl_differences(raw, state: RenderState) -> dict:
    got = raw.state()
    got["stencil_front_mask"] = got["stencil_front"][-1]
    return {k: (got[k], v) for k, v in expected_gl(state).items() if got[k] != v}


@pytest.fixture
def target(gl_default):
    gl_default.make_current()
    ctx = gl_default.ctx
    raw = RawGL(gl_default.get_proc_address)
    color = ctx.texture(SIZE, 4, dtype="f1")
    fbo = ctx.framebuffer(color_attachments=[color])
    renderbuffer = raw.create_depth_stencil(fbo.glo, SIZE)
    fbo.use()
    yield raw, fbo
    raw.delete_renderbuffer(renderbuffer)
    fbo.release()
    color.release()


@pytest.mark.parametrize("force", [False, True])
def test_apply_sets_the_state_the_record_describes_from_any_state(target, force):
    raw, fbo = target
    names = [None, *sorted(STATES)]
    for before, after in itertools.product(names, sorted(STATES)):
        tracker = StateTracker(raw, force=force)
        if before is not None:
            tracker.apply(STATES[before])
        tracker.apply(STATES[after])
        wrong = gl_differences(raw, STATES[after])
        assert not wrong, f"{before} -> {after}: {wrong}"


def test_apply_sets_only_what_changed(target):
    raw, fbo = target
    tracker = StateTracker(raw)
    tracker.apply(PRESETS["lighting"])
    changes = tracker.changes
    tracker.apply(PRESETS["lighting"].with_(scissor=None))  # equal record, another object
    assert tracker.changes == changes
    tracker.apply(PRESETS["lighting"].with_(scissor=SCISSOR))
    assert tracker.changes == changes + 1
    forced = StateTracker(raw, force=True)
    forced.apply(PRESETS["lighting"])
    first = forced.changes
    forced.apply(PRESETS["lighting"])
    assert forced.changes == 2 * first  # every field, every time


def test_use_and_clear_keep_the_tracked_state(target):
    """moderngl's Framebuffer.use() writes its own masks and scissor; the tracker puts its back."""
    raw, fbo = target
    tracker = StateTracker(raw)
    state = PRESETS["volumes_zfail_clamped"].with_(scissor=SCISSOR)
    tracker.apply(state)
    tracker.use(fbo)
    assert not gl_differences(raw, state)
    tracker.clear(color=(0, 0, 0, 1), depth=1.0, stencil=0)
    assert not gl_differences(raw, state)


LIGHTS = {
    "volume": {"type": "point", "translation": [1, 3, 1], "intensity": 3, "radius": 8, "shadows": "volume"},
    "map-spot": {
        "type": "spot",
        "translation": [1, 3, 1],
        "direction": [-0.3, -1, -0.3],
        "intensity": 5,
        "radius": 8,
        "shadows": "map",
    },
    "map-point": {"type": "point", "translation": [1, 3, 1], "intensity": 3, "radius": 8, "shadows": "map"},
    "map-sun": {"type": "directional", "direction": [-0.3, -1, -0.2], "shadows": "map", "shadow_map": {"cascades": 3}},
    "none": {"type": "point", "translation": [1, 3, 1], "intensity": 3},
}


def scene_with(make_scene, kind, samples=1):
    data = sphere_scene(
        {"model": "blinn-phong"},
        [LIGHTS[kind]],
        subdivisions=3,
        background=[0.2, 0.3, 0.4],
        ambient=[0.1, 0.1, 0.1],
        samples=samples,
        camera={"position": [0, 1.5, 5], "target": [0, -0.5, 0], "fov_y": 50},
    )
    add_mesh(data, "floor", primitive="plane", size=[5, 5])
    add_object(data, "floor", "floor", "m", translation=[0, -1.2, 0])
    return make_scene(data)


class _CheckingRunner:
    """Wraps a pass runner: after its pass, GL must hold what the tracker believes."""

    def __init__(self, runner, renderer, seen):
        self.runner, self.renderer, self.seen = runner, renderer, seen

    def run(self, frame, render_pass):
        self.runner.run(frame, render_pass)
        self.seen.append(render_pass.kind)
        wrong = gl_differences(self.renderer.raw, self.renderer.state.current)
        assert not wrong, f"after pass {render_pass.name!r}: {wrong}"

    def release(self):
        self.runner.release()


@pytest.mark.parametrize("kind", sorted(LIGHTS))
def test_after_every_pass_gl_holds_the_tracked_state(gl_default, make_scene, kind):
    scene = scene_with(make_scene, kind)
    seen = []
    with Renderer(scene, context=gl_default) as renderer:
        for pass_type in {type(p) for p in renderer.plan().passes}:
            renderer.runners[pass_type] = _CheckingRunner(renderer.runner(pass_type), renderer, seen)
        frame = renderer.render()
    assert "lighting" in seen or "deferred_lighting" in seen
    if kind != "none":
        assert {"stencil_volumes", "shadow_map"} & set(seen)
    # No pass writes colour where there is no geometry.
    background = frame.depth == 1.0
    assert background.sum() > 100
    np.testing.assert_allclose(
        frame.hdr[background], np.broadcast_to([0.2, 0.3, 0.4], (background.sum(), 3)), atol=1e-6
    )


@pytest.mark.parametrize("kind", ["volume", "map-sun"])
def test_forcing_every_state_field_renders_the_same_image(gl_default, make_scene, kind):
    scene = scene_with(make_scene, kind, samples=4)
    with (
        Renderer(scene, context=gl_default) as a,
        Renderer(scene, context=gl_default, options=RenderOptions(force_state=True)) as b,
    ):
        fa, fb = a.render(), b.render()
    np.testing.assert_array_equal(fa.hdr, fb.hdr)
    np.testing.assert_array_equal(fa.depth, fb.depth)


@pytest.mark.parametrize("kind", ["volume", "map-spot"])
def test_shadow_passes_keep_ambient_and_depth(gl_default, make_scene, kind):
    """A shadow technique writes neither colour nor scene depth: with the light's
    intensity 0 the image equals the ambient-only prepass, and depth is unchanged."""
    shadowed = scene_with(make_scene, kind)
    shadowed.lights[0].intensity = 0.0
    plain = scene_with(make_scene, kind)
    plain.lights[0].intensity = 0.0
    plain.lights[0].shadows = "none"
    with Renderer(shadowed, context=gl_default) as a, Renderer(plain, context=gl_default) as b:
        fa, fb = a.render(), b.render()
    np.testing.assert_array_equal(fa.depth, fb.depth)
    np.testing.assert_array_equal(fa.hdr, fb.hdr)
