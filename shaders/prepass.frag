// Pass 1: ambient * diffuse + emissive, into the HDR target.
#include "include/material.glsl"
#include "include/surface_maps.glsl"
#ifdef HAS_PARALLAX
in vec3 v_position_render;
#include "include/normals.glsl"
#endif

uniform vec3 u_ambient;
out vec4 frag_color;

void main() {
#ifdef HAS_UV
    vec2 uv = v_uv;
#else
    vec2 uv = vec2(0.0);
#endif
#ifdef HAS_PARALLAX
    uv = parallax_uv(uv, v_position_render);   // the same offset as the lighting passes
#endif
#ifdef ALPHA_MASK
    alpha_test(uv);
#endif
#ifdef HAS_OCCLUSION_MAP
    frag_color = vec4(u_ambient * surface_occlusion(uv) * surface_albedo(uv) + surface_emission(uv), 1.0);
#else
    frag_color = vec4(u_ambient * surface_albedo(uv) + surface_emission(uv), 1.0);
#endif
}
