// Deferred shading, pass 1: the prepass's ambient + emissive into the HDR target and,
// once, everything the light passes need of the visible surface (deferred_light.frag).
// Written only where the depth test passes (LESS, as the prepass), so each pixel
// ends with its visible surface, stored as include/gbuffer.glsl lays it out.
#define GBUFFER_PASS
#include "include/material.glsl"
#include "include/surface_maps.glsl"
#include "include/normals.glsl"
#include "include/gbuffer.glsl"

in vec3 v_position_render;
uniform vec3 u_ambient;
uniform float u_brdf_param;         // the BRDF's scalar: shininess, roughness or Minnaert's k
#ifdef GBUFFER_FACE_NORMAL
uniform float u_terminator_height;  // glrender/terminator.py
#endif

layout(location = 0) out vec4 frag_color;    // ambient + emissive (the prepass)

void main() {
#ifdef HAS_UV
    vec2 uv = v_uv;
#else
    vec2 uv = vec2(0.0);
#endif
#ifdef HAS_PARALLAX
    uv = parallax_uv(uv, v_position_render);
#endif
#ifdef ALPHA_MASK
    alpha_test(uv);
#endif
    vec3 albedo = surface_albedo(uv);
#ifdef HAS_OCCLUSION_MAP
    frag_color = vec4(u_ambient * surface_occlusion(uv) * albedo + surface_emission(uv), 1.0);
#else
    frag_color = vec4(u_ambient * albedo + surface_emission(uv), 1.0);
#endif
    vec3 N = shading_normal(v_position_render, uv);
#ifdef HAS_METAL_ROUGH_MAP
    Surface s = material_constants();   // cook-torrance: the BRDF's scalar is the roughness
    apply_metal_rough(s, uv);
    gbuffer_store(v_position_render, N, albedo, surface_specular(uv), s.roughness, s.metallic);
#else
    gbuffer_store(v_position_render, N, albedo, surface_specular(uv), u_brdf_param, u_metallic);
#endif
#ifdef GBUFFER_FACE_NORMAL
    gbuffer_store_face(face_normal(v_position_render), u_terminator_height);
#endif
}
