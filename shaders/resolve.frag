// Final pass: linear HDR -> display sRGB (IEC 61966-2-1), with optional tone mapping.
uniform sampler2D u_hdr;
uniform float u_exposure;
out vec4 frag_color;

vec3 srgb_encode(vec3 c) {
    c = clamp(c, 0.0, 1.0);
    return mix(c * 12.92, 1.055 * pow(c, vec3(1.0 / 2.4)) - 0.055, step(vec3(0.0031308), c));
}

void main() {
    vec3 c = texelFetch(u_hdr, ivec2(gl_FragCoord.xy), 0).rgb * u_exposure;
    c = max(c, vec3(0.0));
#if defined(TONEMAP_REINHARD)
    c = c / (1.0 + c);
#elif defined(TONEMAP_ACES)
    // Narkowicz's fit of the ACES filmic curve.
    c = clamp((c * (2.51 * c + 0.03)) / (c * (2.43 * c + 0.59) + 0.14), 0.0, 1.0);
#endif
    frag_color = vec4(srgb_encode(c), 1.0);
}
