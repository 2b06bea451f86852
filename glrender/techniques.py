"""The registry of techniques: who plans a light's shadows, who runs each kind of pass.

Explicit tables, no lookup by string import: a new technique is a module with
the small protocol below and one line here.

- A shadow technique plans a light: `plan_light(ShadowRequest) -> ShadowPlan`
  (its passes, and what the light's lighting pass needs of them), no GL.
- A pass runner draws a pass as the plan hands it: `Runner(renderer)` once per
  renderer (it may own GPU resources), `run(frame, render_pass)` per frame,
  `release()` at the end.
"""

from __future__ import annotations

from typing import Callable, Protocol

from . import (
    deferred,
    lighting,
    prepass,
    resolve,
    shadow_maps,
    shadow_masks,
    shadow_volumes,
    terminator_band,
    transparency,
)
from .plan import (
    DeferredLightingPass,
    GBufferPass,
    LightingPass,
    LightMaskPass,
    MaskedLightingPass,
    Pass,
    PrepassPass,
    ResolvePass,
    ShadowMapPass,
    ShadowPlan,
    ShadowRequest,
    StencilVolumesPass,
    TerminatorBandPass,
    TransparentPass,
)


class ShadowTechnique(Protocol):
    def plan_light(self, request: ShadowRequest) -> ShadowPlan: ...


class PassRunner(Protocol):
    def run(self, frame, render_pass: Pass) -> None: ...

    def release(self) -> None: ...


class _Planner:
    def __init__(self, plan_light: Callable[[ShadowRequest], ShadowPlan]):
        self.plan_light = plan_light


# scene `shadows` value -> the technique that plans it
SHADOW_TECHNIQUES: dict = {
    "volume": _Planner(shadow_volumes.plan_light),
    "map": _Planner(shadow_maps.plan_light),
}

# pass record type -> the runner class that draws it
PASS_RUNNERS: dict = {
    PrepassPass: prepass.Prepass,
    StencilVolumesPass: shadow_volumes.StencilVolumes,
    TerminatorBandPass: terminator_band.TerminatorBand,
    ShadowMapPass: shadow_maps.ShadowMaps,
    LightingPass: lighting.Lighting,
    GBufferPass: deferred.GBufferRunner,
    DeferredLightingPass: deferred.DeferredLighting,
    LightMaskPass: shadow_masks.LightMasks,
    MaskedLightingPass: shadow_masks.MaskedLighting,
    ResolvePass: resolve.Resolve,
    TransparentPass: transparency.Transparency,
}
