"""Pass 1: depth + ambient (paper section 5).

Every visible object writes depth (LESS) and `ambient * diffuse + emissive`
into the HDR target, so that every later pass shades each pixel at most once
per light, whatever the overdraw.
"""

from __future__ import annotations

from .plan import PrepassPass
from .render_state import PREPASS


class Prepass:
    def __init__(self, renderer):
        pass

    def run(self, frame, render_pass: PrepassPass):
        frame.state.apply(PREPASS)
        ambient = frame.scene.settings.ambient
        for draw in render_pass.draws:
            program = frame.program(draw.variant)
            frame.set_uniform(program, "u_ambient", ambient)
            frame.draw(draw, program)

    def release(self):
        pass
