// Pass 1: depth + ambient (paper section 5).
#include "include/transform.glsl"

in vec3 in_position;
#ifdef HAS_PARALLAX
// Parallax mapping offsets the diffuse/emission lookups: it needs the tangent frame.
in vec3 in_normal;
in vec4 in_tangent;
uniform mat3 u_normal_from_object;
out vec3 v_normal;
out vec4 v_tangent;
out vec3 v_position_render;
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

void main() {
    vec4 world = place(in_position);
#ifdef HAS_PARALLAX
    // As lighting.vert.
    v_position_render = world.xyz;
    v_normal = u_normal_from_object * in_normal;
    mat3 model3 = mat3(u_render_from_object);
    v_tangent = vec4(model3 * in_tangent.xyz, determinant(model3) < 0.0 ? -in_tangent.w : in_tangent.w);
#endif
#ifdef HAS_UV
    v_uv = in_uv * u_uv_scale;
#endif
#ifdef HAS_VERTEX_COLOR
    v_color = in_color;
#endif
}
