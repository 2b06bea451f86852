// Per-light additive pass: blended ONE, ONE over the prepass, depth EQUAL.
#include "include/material.glsl"
#include "include/lights.glsl"
#include "include/surface_maps.glsl"
#include "include/normals.glsl"
// The BRDF of the material and, where used, the shadow lookup:
// @variant-includes

in vec3 v_position_render;
out vec4 frag_color;
#ifdef WITH_AMBIENT
uniform vec3 u_ambient;             // one pass, no prepass: the prepass's term is added here
#endif
#ifdef AMBIENT_TERM
uniform vec3 u_ambient_term;        // ... u_ambient * u_diffuse + u_emissive, made on the CPU (specialize.py)
#endif
#ifdef LDR_OUTPUT
// The frame's only pass writes the sRGB8 target itself (direct_ldr.py): no HDR target, no resolve.
#include "include/tonemap.glsl"
uniform float u_exposure;
#endif

#ifdef SHADING_VERTEX
in vec3 v_light;
#endif

#ifndef SHADING_VERTEX
// What light i adds at this pixel.
vec3 light_term(int i, Surface s, vec3 N, vec3 V) {
    vec3 L;
    vec3 radiance = light_incident(i, v_position_render, N, L);
  #ifdef HAS_SHADOW_MAP
    radiance *= shadow_visibility(i, v_position_render, N, L);
  #endif
    return radiance * brdf(s, N, L, V);
}
#endif

void main() {
#ifdef HAS_UV
    vec2 uv = v_uv;
#else
    vec2 uv = vec2(0.0);
#endif
#ifdef HAS_PARALLAX
    uv = parallax_uv(uv, v_position_render);   // every map of the draw is read at the offset uv
#endif
#ifdef ALPHA_MASK
    alpha_test(uv);
#endif
#ifdef SHADING_VERTEX
    // Gouraud shading modulated per pixel by the diffuse map's texel colour.
  #ifdef HAS_DIFFUSE_MAP
    vec3 color = v_light * texture(u_diffuse_map, uv).rgb;
  #else
    vec3 color = v_light;
  #endif
#else
    Surface s = material_constants();
    s.albedo = surface_albedo(uv);
    s.specular = surface_specular(uv);
  #ifdef HAS_METAL_ROUGH_MAP
    apply_metal_rough(s, uv);
  #endif
    vec3 N = shading_normal(v_position_render, uv);
    vec3 V = safe_normalize(-v_position_render, N);
  #ifdef TERMINATOR_BAND
    // Stencil light, smooth caster (glrender/terminator_volumes.py): the band, geometric
    // N.L < 0 < N.L, is lit by the band pass (2) and left out of the light's pass (1).
    vec3 L_band;
    light_incident(0, v_position_render, N, L_band);
    bool band = dot(face_normal(v_position_render), L_band) < 0.0 && dot(N, L_band) > 0.0;
    if (band != (TERMINATOR_BAND == 2))
        discard;
  #endif
    vec3 color = vec3(0.0);
  #if LIGHT_COUNT <= 16
    // Unrolled, in the loop's order (include/light_steps.glsl): NIR's unroller gives up on
    // long loop bodies, and lights.glsl's per-light masks fold only where i is a constant.
    #define LIGHT_STEP(i) color += light_term(i, s, N, V);
    #include "include/light_steps.glsl"
  #else
    for (int i = 0; i < LIGHT_COUNT; ++i)
        color += light_term(i, s, N, V);
  #endif
#endif
#ifdef AMBIENT_TERM
    color += u_ambient_term;
#elif defined(WITH_AMBIENT)
  #ifdef HAS_OCCLUSION_MAP
    color += u_ambient * surface_occlusion(uv) * surface_albedo(uv) + surface_emission(uv);
  #else
    color += u_ambient * surface_albedo(uv) + surface_emission(uv);
  #endif
#endif
#if defined(LDR_OUTPUT) && !defined(LDR_STORE_CLAMPS)
    color = tone_map(color * u_exposure);
#endif
#ifdef ALPHA_BLEND
    frag_color = vec4(color, surface_alpha(uv));   // over the opaque frame (transparency.py)
#else
    frag_color = vec4(color, 1.0);
#endif
}
