// Deferred shading, pass 1: the prepass's ambient + emissive into the HDR target and,
// once, everything the light passes need of the visible surface (deferred_light.frag).
// Written only where the depth test passes (LESS, as the prepass), so each pixel
// ends with its visible surface. Values are stored in 32-bit floats: a light pass
// computes what the forward pass computes from the same numbers.
#include "include/material.glsl"
#include "include/surface_maps.glsl"
#include "include/normals.glsl"

in vec3 v_position_render;
uniform vec3 u_ambient;
uniform float u_gbuffer_slot;       // this draw's BRDF slot in the plan; 0: lit by forward passes
uniform float u_brdf_param;         // the BRDF's scalar: shininess, roughness or Minnaert's k
uniform float u_receive_shadows;    // 1 or 0

layout(location = 0) out vec4 frag_color;    // ambient + emissive (the prepass)
layout(location = 1) out vec4 g_position;    // render space, w: slot
layout(location = 2) out vec4 g_normal;      // shading normal, w: the BRDF's scalar
layout(location = 3) out vec4 g_albedo;      // w: metallic
layout(location = 4) out vec4 g_specular;    // w: receives shadows
#ifdef GBUFFER_FACE_NORMAL
layout(location = 5) out vec4 g_face;        // geometric normal (the shadow-map lookup's offset),
uniform float u_terminator_height;             // w: glrender/terminator.py
#endif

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
    g_position = vec4(v_position_render, u_gbuffer_slot);
#ifdef HAS_METAL_ROUGH_MAP
    Surface s = material_constants();   // cook-torrance: the BRDF's scalar is the roughness
    apply_metal_rough(s, uv);
    g_normal = vec4(shading_normal(v_position_render, uv), s.roughness);
    g_albedo = vec4(albedo, s.metallic);
#else
    g_normal = vec4(shading_normal(v_position_render, uv), u_brdf_param);
    g_albedo = vec4(albedo, u_metallic);
#endif
    g_specular = vec4(surface_specular(uv), u_receive_shadows);
#ifdef GBUFFER_FACE_NORMAL
    g_face = vec4(face_normal(v_position_render), u_terminator_height);
#endif
}
