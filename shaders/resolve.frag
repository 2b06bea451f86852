// Final pass: exposure and tone mapping of linear HDR. The target is sRGB8 with
// GL_FRAMEBUFFER_SRGB enabled: GL encodes the linear output (IEC 61966-2-1).
// Rows are written top first (row y of the output is row height - 1 - y of the HDR
// image), so that the 8-bit image is read back in PNG order with no copy.
#include "include/tonemap.glsl"
uniform sampler2D u_hdr;
uniform float u_exposure;
uniform int u_last_row;             // height - 1
out vec4 frag_color;

void main() {
    ivec2 px = ivec2(gl_FragCoord.xy);
    vec3 c = texelFetch(u_hdr, ivec2(px.x, u_last_row - px.y), 0).rgb * u_exposure;
    frag_color = vec4(tone_map(c), 1.0);
}
