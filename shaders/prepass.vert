// Pass 1: depth + ambient (paper section 5).
#include "include/transform.glsl"

in vec3 in_position;
#ifdef HAS_UV
in vec2 in_uv;
out vec2 v_uv;
uniform vec2 u_uv_scale;
#endif

void main() {
    place(in_position);
#ifdef HAS_UV
    v_uv = in_uv * u_uv_scale;
#endif
}
