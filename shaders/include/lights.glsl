// Light sources (docs/lighting.md, "What one light adds"). LIGHT_COUNT lights
// are evaluated per draw: 1 for a per-light pass, more for a batched pass.
#ifndef LIGHTS_GLSL
#define LIGHTS_GLSL
#include "include/common.glsl"

#ifndef LIGHT_COUNT
#define LIGHT_COUNT 1
#endif

// What a forward variant knows of each light (glrender/specialize.py): bit i of a mask is
// light i's; 0 (the default) knows nothing. lighting.frag unrolls its loop over the lights,
// so each test folds, and the factors it makes exactly 1 (a directional light's distance
// falloff, the window of an unbounded light, the cone of a light that is no spot) are not
// computed.
#ifndef LIGHT_DIRECTIONAL_MASK
#define LIGHT_DIRECTIONAL_MASK 0
#endif
#ifndef LIGHT_POSITIONAL_MASK
#define LIGHT_POSITIONAL_MASK 0
#endif
#ifndef LIGHT_UNBOUNDED_MASK
#define LIGHT_UNBOUNDED_MASK 0
#endif
#ifndef LIGHT_CONELESS_MASK
#define LIGHT_CONELESS_MASK 0
#endif
#define LIGHT_IS(mask, i) ((((mask) >> (i)) & 1) != 0)

uniform vec3 u_light_color[LIGHT_COUNT];     // colour * intensity
uniform vec4 u_light_position_render[LIGHT_COUNT];  // render-space xyz, w = 1; directional: w = 0, xyz = unit vector to the light
uniform vec4 u_light_falloff[LIGHT_COUNT];   // kc, kl, kq, 1 / radius (0: unbounded)
#ifdef HAS_SPOT
uniform vec3 u_light_axis[LIGHT_COUNT];      // unit direction the spot points along
uniform vec2 u_light_cone[LIGHT_COUNT];      // cos(outer), cos(inner); (-2, -1) for non-spots
#endif

// Radiance reaching `p` from light i; L is set to the unit vector towards it.
vec3 light_incident(int i, vec3 p, vec3 n, out vec3 L) {
    vec4 lp = u_light_position_render[i];
    float attenuation = 1.0;
#ifdef HAS_POSITIONAL
    float w = LIGHT_IS(LIGHT_DIRECTIONAL_MASK, i) ? 0.0 : LIGHT_IS(LIGHT_POSITIONAL_MASK, i) ? 1.0 : lp.w;
    vec3 to_light = lp.xyz - p * w;
    float d = length(to_light);
    L = d > 1e-7 ? to_light / d : n;   // a light on the surface lights along N
    if (!LIGHT_IS(LIGHT_DIRECTIONAL_MASK, i)) {  // directional: falloff (1, 0, 0, 0), attenuation 1
        d *= w;                                   // directional lights: no distance falloff
        vec4 f = u_light_falloff[i];
        float ratio = d * (LIGHT_IS(LIGHT_UNBOUNDED_MASK, i) ? 0.0 : f.w);
        float window = clamp(1.0 - ratio * ratio * ratio * ratio, 0.0, 1.0);
        attenuation = window * window / max(f.x + f.y * d + f.z * d * d, 1e-4);
    }
#else
    L = lp.xyz;
#endif
#ifdef HAS_SPOT
    if (!LIGHT_IS(LIGHT_CONELESS_MASK, i))  // no spot: cone (-2, -1), a factor of exactly 1
        attenuation *= smoothstep(u_light_cone[i].x, u_light_cone[i].y, dot(-L, u_light_axis[i]));
#endif
    return u_light_color[i] * attenuation;
}

#endif
