// Deferred shading, a light pass: one full-screen triangle per light (or batch of
// lights) and BRDF slot, at the far plane with depth test GREATER, so only pixels
// with a surface run; the light's stencil test and scissor as in the forward pass.
// The maths is lighting.frag's, on the numbers gbuffer.frag stored.
#include "include/material.glsl"
#include "include/lights.glsl"
#include "include/normals.glsl"
#include "include/gbuffer.glsl"
// The BRDF of the slot and, where used, the shadow lookup:
// @variant-includes

#ifdef LDR_OUTPUT
// The frame's last pass writes the sRGB8 target itself (direct_ldr.py): the resolve's maths.
#include "include/tonemap.glsl"
uniform float u_exposure;
#endif

out vec4 frag_color;

// Light i's term at the G-buffer sample added to `color` (`ng`, `height`: the shadow-map
// lookup's inputs).
void add_light(int i, GSample g, vec3 V, vec3 ng, float height, inout vec3 color) {
    vec3 L;
    vec3 radiance = light_incident(i, g.P, g.N, L);
#ifdef HAS_SHADOW_MAP
    SHADOW_RESULT visible = shadow_visibility_given(i, g.P, ng, g.N, L, height);   // uniform control flow
    radiance *= g.receives ? visible : SHADOW_RESULT(1.0);
#endif
    color += radiance * brdf(g.s, g.N, L, V);
}

void main() {
    ivec2 px = ivec2(gl_FragCoord.xy);
    GSample g;
    if (!gbuffer_load(px, g))
        discard;
    Surface s = g.s;
    vec3 P = g.P;
    vec3 N = g.N;
    vec3 V = safe_normalize(-P, N);
#ifdef HAS_SHADOW_MAP
    vec3 ng;
    float height;
    gbuffer_face(px, N, ng, height);
#endif
#if defined(HAS_SHADOW_MAP) && LIGHT_COUNT == 1
    // One shadow-mapped light: where it adds nothing whatever the shadow (outside its cone
    // or range, N.L <= 0 for the BRDF), the pixel is left as it is (blending adds 0) and
    // the lookup is skipped: llvmpipe leaves a block whose pixels are all discarded.
    vec3 L;
    vec3 radiance = light_incident(0, P, N, L);
    vec3 reflected = brdf(s, N, L, V);
    if (radiance * reflected == vec3(0.0))
        discard;
    SHADOW_RESULT visible = shadow_visibility_given(0, P, ng, N, L, height);
    radiance *= g.receives ? visible : SHADOW_RESULT(1.0);
    frag_color = vec4(vec3(0.0) + radiance * reflected, 1.0);
#else
  #if defined(LIGHT_MASKS)
    // Every light of the masked pass, in its order (include/light_masks.glsl).
    MaskedSum sum = masked_begin(px);
    #ifdef NO_LIGHT_MASK
    #define LIGHT_STEP(i) masked_step(sum, i, s, P, N, V);
    #include "include/light_steps.glsl"
    #else
    masked_lit_lights(sum, s, P, N, V);
    #endif
    frag_color = vec4(sum.total, sum.alpha);
    #if defined(LDR_OUTPUT) && !defined(LDR_STORE_CLAMPS)
    frag_color = vec4(tone_map(frag_color.rgb * u_exposure), 1.0);
    #endif
  #elif LIGHT_COUNT == 1
    #ifndef HAS_SHADOW_MAP
    vec3 ng = N;
    float height = 0.0;
    #endif
    vec3 color = vec3(0.0);
    add_light(0, g, V, ng, height, color);   // by a constant index (include/light_steps.glsl)
    frag_color = vec4(color, 1.0);
  #else
    // Several lights: lighting.frag's loop, whose sums round as this one's (unrolled, Mesa
    // fuses the adds otherwise: 1-ulp differences from the forward image).
    vec3 color = vec3(0.0);
    for (int i = 0; i < LIGHT_COUNT; ++i) {
        vec3 L;
        vec3 radiance = light_incident(i, P, N, L);
    #ifdef HAS_SHADOW_MAP
        SHADOW_RESULT visible = shadow_visibility_given(i, P, ng, N, L, height);   // uniform control flow
        radiance *= g.receives ? visible : SHADOW_RESULT(1.0);
    #endif
        color += radiance * brdf(s, N, L, V);
    }
    frag_color = vec4(color, 1.0);
  #endif
#endif
}
