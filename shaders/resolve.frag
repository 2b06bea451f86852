// Final pass: exposure and tone mapping of linear HDR. The target is sRGB8 with
// GL_FRAMEBUFFER_SRGB enabled: GL encodes the linear output (IEC 61966-2-1).
uniform sampler2D u_hdr;
uniform float u_exposure;
out vec4 frag_color;

void main() {
    vec3 c = texelFetch(u_hdr, ivec2(gl_FragCoord.xy), 0).rgb * u_exposure;
    c = max(c, vec3(0.0));
#if defined(TONEMAP_REINHARD)
    c = c / (1.0 + c);
#elif defined(TONEMAP_ACES)
    // Narkowicz's fit of the ACES filmic curve.
    c = clamp((c * (2.51 * c + 0.03)) / (c * (2.43 * c + 0.59) + 0.14), 0.0, 1.0);
#endif
    frag_color = vec4(clamp(c, 0.0, 1.0), 1.0);
}
