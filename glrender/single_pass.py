"""One forward pass, no prepass (plan side, no GL): the frame's prepass and its only
lighting pass merged, where nothing needs the prepass's depth before the light.

The paper's prepass exists so that the stencil passes and every later light pass
test against final depth (depth EQUAL). A frame whose forward plan has no stencil
volumes and a single lighting pass (unshadowed lights batched into it, or one
shadow-mapped light) needs none of that: each draw writes depth (LESS) and its
ambient + emissive + lights at once (lighting.frag's WITH_AMBIENT). The sum is the
forward pass's, ambient + lights, so the image is the same; the geometry is drawn
once instead of twice. Draws go front to back, so hidden layers are mostly
rejected by the depth test before they are shaded.
"""

from __future__ import annotations

import numpy as np

from .plan import Draw, LightingPass, PrepassPass, StencilVolumesPass
from .scene import Scene
from .variants import used_maps, with_ambient
from .view import View


def eligible(scene: Scene, passes: list) -> bool:
    """No stencil volumes, exactly one lighting pass, unscissored, each instance drawn once
    in it, and every visible instance in it (the prepass draws them all)."""
    lighting = [p for p in passes if isinstance(p, LightingPass)]
    prepass = [p for p in passes if isinstance(p, PrepassPass)]
    if any(isinstance(p, StencilVolumesPass) for p in passes) or len(lighting) != 1 or len(prepass) != 1:
        return False
    (light_pass,) = lighting
    instances = [d.instance for d in light_pass.draws]
    visible = {d.instance for d in prepass[0].draws}
    return (
        light_pass.scissor is None
        and len(set(instances)) == len(instances)
        and set(instances) == visible
        and not any(_flat_parallax(scene, i) for i in instances)
    )


def _flat_parallax(scene: Scene, index: int) -> bool:
    """Flat shading with parallax: its prepass offsets the lookups by the interpolated
    normal, its lighting pass by the face normal; one pass could not give both."""
    inst = scene.instances[index]
    material = scene.materials[inst.material]
    maps = used_maps(material, scene.settings.features, scene.meshes[inst.mesh].uvs is not None)
    return material.shading == "flat" and "height" in maps


def merge(scene: Scene, view: View, passes: list) -> list:
    """The passes with the prepass dropped and the lighting pass drawing ambient too."""
    out = []
    for p in passes:
        if isinstance(p, PrepassPass):
            continue
        if isinstance(p, LightingPass):
            p = LightingPass(
                p.name.replace("lighting:", "ambient + lighting:", 1),
                front_to_back(scene, view, [Draw(d.instance, ambient_variant(scene, d), d.lights) for d in p.draws]),
                light_indices=p.light_indices,
                shadow_map=p.shadow_map,
                with_ambient=True,
            )
        out.append(p)
    return out


def ambient_variant(scene: Scene, draw: Draw):
    inst = scene.instances[draw.instance]
    return with_ambient(
        draw.variant, scene.materials[inst.material], scene.settings.features, scene.meshes[inst.mesh].uvs is not None
    )


def front_to_back(scene: Scene, view: View, draws: list) -> list:
    """Draws ordered by the far side of their bounding sphere, nearest first: a large
    receiver the others stand on or in front of (a ground plane, a room) comes after them,
    so the depth test rejects its hidden pixels before they are shaded (peer scene, one
    pass: 3-4% less CPU per frame with 1 spot or 7 lights than ordered by the centre)."""
    distance = [
        float(np.linalg.norm(scene.instances[d.instance].sphere_center - view.eye))
        + scene.instances[d.instance].sphere_radius
        for d in draws
    ]
    return [draws[k] for k in sorted(range(len(draws)), key=lambda k: distance[k])]
