"""Measuring hooks a renderer can be handed, instead of patching GL classes.

`GLWorkMeter`: the wall time spent inside the GL calls that do a frame's work
(draws, buffer uploads, glFinish, read-backs). Hand one to
`Renderer(..., gl_meter=meter)`; every such call the renderer makes then runs
through `meter.measure`, and what a frame spends outside them (planning,
uniforms, state, Python) is its CPU-side cost. Without a meter the renderer
calls GL directly.
"""

from __future__ import annotations

import time


class GLWorkMeter:
    def __init__(self):
        self.seconds = 0.0
        self.calls = 0

    def measure(self, fn, *args, **kwargs):
        start = time.perf_counter()
        try:
            return fn(*args, **kwargs)
        finally:
            self.seconds += time.perf_counter() - start
            self.calls += 1

    def reset(self):
        self.seconds, self.calls = 0.0, 0
