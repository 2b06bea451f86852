// The background of a frame drawn straight into sRGB8 (glrender/direct_ldr.py): the
// resolve pass's maths on the clear colour, encoded by GL as any fragment's output is.
#include "include/tonemap.glsl"
uniform vec3 u_background;
uniform float u_exposure;
out vec4 frag_color;

void main() {
    frag_color = vec4(tone_map(u_background * u_exposure), 1.0);
}
