// Depth-only pass of a shadow map (Williams 1978): camera-relative world -> light clip.
in vec3 in_position;
uniform mat4 u_model;            // object -> camera-relative world
uniform mat4 u_light_view_proj;  // camera-relative world -> light clip (built in float64 on the CPU)

void main() {
    gl_Position = u_light_view_proj * (u_model * vec4(in_position, 1.0));
}
