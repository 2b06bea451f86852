"""The raw GL module (driven through render_state's tracker, its one caller) on both
backends: stencil bits, scissored clears, two-sided wrap operations, the stencil test
masking a draw, depth clamp."""

import numpy as np
import pytest

from glrender import rawgl
from glrender.rawgl import RawGL
from glrender.render_state import RenderState, StateTracker, StencilState

SIZE = (16, 12)
VERTEX = """#version 330
in vec3 in_position;
void main() { gl_Position = vec4(in_position, 1.0); }
"""
FRAGMENT = """#version 330
out vec4 color;
void main() { color = vec4(1.0); }
"""


def test_declared_entry_points_are_the_bound_ones():
    """RawGL's class-level declarations (for type checkers) name exactly the functions it binds."""
    assert set(RawGL.__annotations__) == set(rawgl._SIGNATURES)


@pytest.fixture
def target(gl):
    """(ctx, raw, tracker, framebuffer) with a DEPTH24_STENCIL8 attachment, bound and cleared."""
    gl.make_current()
    ctx, raw = gl.ctx, RawGL(gl.get_proc_address)
    texture = ctx.texture(SIZE, 4, dtype="f1")
    fbo = ctx.framebuffer(color_attachments=[texture])
    renderbuffer = raw.create_depth_stencil(fbo.glo, SIZE)
    tracker = StateTracker(raw)
    tracker.apply(PLAIN)
    tracker.use(fbo)
    tracker.clear(color=(0.0, 0.0, 0.0, 1.0), depth=1.0, stencil=0)
    yield ctx, raw, tracker, fbo
    raw.delete_renderbuffer(renderbuffer)
    fbo.release()
    texture.release()


PLAIN = RenderState(depth_test=False, cull=None)
KEEP, INCR, DECR = rawgl.GL_KEEP, rawgl.GL_INCR_WRAP, rawgl.GL_DECR_WRAP


def quad(ctx, z=0.0, clockwise=False):
    """A full-screen quad (two triangles) at NDC depth z, counter-clockwise unless asked."""
    corners = [(-1, -1), (1, -1), (1, 1), (-1, -1), (1, 1), (-1, 1)]
    if clockwise:
        corners = corners[::-1]
    data = np.array([(x, y, z) for x, y in corners], dtype="f4")
    program = ctx.program(vertex_shader=VERTEX, fragment_shader=FRAGMENT)
    buffer = ctx.buffer(data.tobytes())
    vao = ctx.vertex_array(program, [(buffer, "3f", "in_position")])
    vao.render()
    for obj in (vao, buffer, program):
        obj.release()


def stencil(raw, tracker, fbo):
    values = raw.read_stencil(fbo.glo, SIZE)
    tracker.use(fbo)
    return values


def test_depth_stencil_attachment_has_eight_stencil_bits(target):
    _, raw, _, fbo = target
    assert raw.stencil_bits(fbo.glo) == 8


def test_stencil_clear_inside_a_rectangle_only(target):
    _, raw, tracker, fbo = target
    tracker.clear(stencil=7, rect=(2, 3, 5, 4))
    values = stencil(raw, tracker, fbo)  # bottom row first, as GL stores it
    expected = np.zeros(SIZE[::-1], dtype=np.uint8)
    expected[3:7, 2:7] = 7
    assert np.array_equal(values, expected)
    assert not raw.glIsEnabled(rawgl.GL_SCISSOR_TEST)


@pytest.mark.parametrize("clockwise, expected", [(False, 255), (True, 1)])
def test_two_sided_operations_wrap(target, clockwise, expected):
    ctx, raw, tracker, fbo = target
    ops = StencilState(front_ops=(KEEP, KEEP, DECR), back_ops=(KEEP, KEEP, INCR))  # front -1, back +1
    tracker.apply(PLAIN.with_(stencil=ops))  # both faces drawn
    quad(ctx, clockwise=clockwise)
    assert np.all(stencil(raw, tracker, fbo) == expected)  # 0 - 1 wraps to 255
    quad(ctx, clockwise=not clockwise)
    assert np.all(stencil(raw, tracker, fbo) == 0)  # and back


def test_depth_fail_operations(target):
    ctx, raw, tracker, fbo = target
    tracker.apply(PLAIN.with_(depth_test=True, depth_func="<"))
    quad(ctx, z=0.0)  # depth 0.5 everywhere
    count_fails = StencilState(front_ops=(KEEP, INCR, KEEP), back_ops=(KEEP, INCR, KEEP))
    tracker.apply(PLAIN.with_(depth_test=True, depth_func="<", depth_write=False, stencil=count_fails))
    quad(ctx, z=0.5)  # behind: fails
    quad(ctx, z=-0.5)  # in front: passes
    quad(ctx, z=0.0)  # equal: LESS fails
    assert np.all(stencil(raw, tracker, fbo) == 2)


def test_stencil_equal_test_masks_a_draw(target):
    ctx, raw, tracker, fbo = target
    tracker.clear(stencil=1)
    tracker.clear(stencil=0, rect=(4, 2, 6, 5))
    tracker.apply(PLAIN.with_(stencil=StencilState(rawgl.GL_EQUAL, 0, 0xFF, write_mask=0x00)))
    quad(ctx)
    drawn = np.frombuffer(fbo.read(components=1), dtype=np.uint8).reshape(SIZE[::-1]) > 0
    expected = np.zeros(SIZE[::-1], dtype=bool)
    expected[2:7, 4:10] = True
    assert np.array_equal(drawn, expected)
    assert np.all(stencil(raw, tracker, fbo)[expected] == 0)  # the test wrote nothing


def test_depth_clamp_keeps_geometry_beyond_the_far_plane(target):
    ctx, raw, tracker, fbo = target
    tracker.apply(PLAIN.with_(depth_test=True, depth_func="<=", depth_clamp=True))
    assert raw.glIsEnabled(rawgl.GL_DEPTH_CLAMP)
    quad(ctx, z=1.5)  # beyond far: clamped to 1
    tracker.apply(PLAIN.with_(depth_test=True, depth_func="<="))
    assert not raw.glIsEnabled(rawgl.GL_DEPTH_CLAMP)
    assert np.all(np.frombuffer(fbo.read(components=1), dtype=np.uint8) == 255)
    tracker.use(fbo)
    tracker.clear(color=(0.0, 0.0, 0.0, 1.0))
    quad(ctx, z=1.5)  # without clamp: clipped
    assert np.all(np.frombuffer(fbo.read(components=1), dtype=np.uint8) == 0)
