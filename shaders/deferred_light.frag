// Deferred shading, a light pass: one full-screen triangle per light (or batch of
// lights) and BRDF slot, at the far plane with depth test GREATER, so only pixels
// with a surface run; the light's stencil test and scissor as in the forward pass.
// The maths is lighting.frag's, on the numbers gbuffer.frag stored.
#include "include/material.glsl"
#include "include/lights.glsl"
#include "include/normals.glsl"
// The BRDF of the slot and, where used, the shadow lookup:
// @variant-includes

uniform sampler2D u_gbuffer_position;
uniform sampler2D u_gbuffer_normal;
uniform sampler2D u_gbuffer_albedo;
uniform sampler2D u_gbuffer_specular;
#ifdef GBUFFER_FACE_NORMAL
uniform sampler2D u_gbuffer_face;
#endif
uniform float u_gbuffer_slot;
out vec4 frag_color;

void main() {
    ivec2 px = ivec2(gl_FragCoord.xy);
    vec4 position = texelFetch(u_gbuffer_position, px, 0);
    if (position.w != u_gbuffer_slot)
        discard;
    vec4 normal = texelFetch(u_gbuffer_normal, px, 0);
    vec4 albedo = texelFetch(u_gbuffer_albedo, px, 0);
    vec4 specular = texelFetch(u_gbuffer_specular, px, 0);
    // Each BRDF reads one scalar field: shininess, roughness or minnaert_k.
    Surface s = Surface(albedo.rgb, specular.rgb, normal.w, normal.w, albedo.w, normal.w);
    vec3 P = position.xyz;
    vec3 N = normal.xyz;
    vec3 V = safe_normalize(-P, N);
#ifdef HAS_SHADOW_MAP
  #ifdef GBUFFER_FACE_NORMAL
    vec4 face = texelFetch(u_gbuffer_face, px, 0);
    vec3 ng = face.xyz;
    float height = face.w;
  #else
    vec3 ng = N;
    float height = 0.0;
  #endif
#endif
#ifdef LIGHT_MASKS
    frag_color = masked_lights(px, s, P, N, V);   // include/light_masks.glsl
#else
    vec3 color = vec3(0.0);
    for (int i = 0; i < LIGHT_COUNT; ++i) {
        vec3 L;
        vec3 radiance = light_incident(i, P, N, L);
#ifdef HAS_SHADOW_MAP
        SHADOW_RESULT visible = shadow_visibility_given(i, P, ng, N, L, height);   // uniform control flow
        radiance *= specular.w > 0.5 ? visible : SHADOW_RESULT(1.0);
#endif
        color += radiance * brdf(s, N, L, V);
    }
    frag_color = vec4(color, 1.0);
#endif
}
