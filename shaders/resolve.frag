// Final pass: exposure and tone mapping of linear HDR. The target is sRGB8 with
// GL_FRAMEBUFFER_SRGB enabled: GL encodes the linear output (IEC 61966-2-1).
// Rows are written top first (row y of the output is row height - 1 - y of the HDR
// image), so that the 8-bit image is read back in PNG order with no copy.
uniform sampler2D u_hdr;
uniform float u_exposure;
uniform int u_last_row;             // height - 1
out vec4 frag_color;

void main() {
    ivec2 px = ivec2(gl_FragCoord.xy);
    vec3 c = texelFetch(u_hdr, ivec2(px.x, u_last_row - px.y), 0).rgb * u_exposure;
    c = max(c, vec3(0.0));
#if defined(TONEMAP_REINHARD)
    c = c / (1.0 + c);
#elif defined(TONEMAP_ACES)
    // Narkowicz's fit of the ACES filmic curve.
    c = clamp((c * (2.51 * c + 0.03)) / (c * (2.43 * c + 0.59) + 0.14), 0.0, 1.0);
#endif
    frag_color = vec4(clamp(c, 0.0, 1.0), 1.0);
}
