// Per-light additive pass (paper section 5): the same geometry as the prepass.
#include "include/transform.glsl"

in vec3 in_position;
#ifdef HAS_NORMAL
in vec3 in_normal;
uniform mat3 u_normal_from_object;
out vec3 v_normal;
#endif
#ifdef HAS_TANGENT
in vec4 in_tangent;         // glrender/tangents.py: xyz dP/du, w handedness
out vec4 v_tangent;
#endif
#ifdef HAS_VERTEX_COLOR
in vec4 in_color;
out vec4 v_color;
#endif
#ifdef HAS_UV
in vec2 in_uv;
out vec2 v_uv;
uniform vec2 u_uv_scale;
#endif
out vec3 v_position_render;

#ifdef SHADING_VERTEX
// Gouraud: the lighting is evaluated here and interpolated.
#include "include/material.glsl"
#include "include/lights.glsl"
// @variant-includes
out vec3 v_light;
#endif

void main() {
    v_position_render = place(in_position).xyz;
#ifdef HAS_NORMAL
    v_normal = u_normal_from_object * in_normal;
#endif
#ifdef HAS_TANGENT
    // Tangents are surface directions: they transform with the model matrix;
    // a mirroring transform flips the handedness.
    mat3 model3 = mat3(u_render_from_object);
    v_tangent = vec4(model3 * in_tangent.xyz, determinant(model3) < 0.0 ? -in_tangent.w : in_tangent.w);
#endif
#ifdef HAS_UV
    v_uv = in_uv * u_uv_scale;
#endif
#ifdef HAS_VERTEX_COLOR
    v_color = in_color;
#endif
#ifdef SHADING_VERTEX
    vec3 N = safe_normalize(v_normal, vec3(0.0, 0.0, 1.0));
    vec3 V = safe_normalize(-v_position_render, N);
    Surface s = material_constants();
    v_light = vec3(0.0);
    for (int i = 0; i < LIGHT_COUNT; ++i) {
        vec3 L;
        vec3 radiance = light_incident(i, v_position_render, N, L);
        v_light += radiance * brdf(s, N, L, V);
    }
#endif
}
