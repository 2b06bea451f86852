// Depth-only pass of a shadow map (Williams 1978): render space -> light clip.
in vec3 in_position;
uniform mat4 u_render_from_object;            // object -> render space
uniform mat4 u_light_clip_from_render;  // render space -> light clip (built in float64 on the CPU)
#ifdef HAS_UV
in vec2 in_uv;                      // an alpha-masked caster reads its base colour's alpha
out vec2 v_uv;
uniform vec2 u_uv_scale;
#endif

void main() {
    gl_Position = u_light_clip_from_render * (u_render_from_object * vec4(in_position, 1.0));
#ifdef HAS_UV
    v_uv = in_uv * u_uv_scale;
#endif
}
