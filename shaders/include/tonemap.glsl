// Exposed linear HDR -> the linear [0, 1] value an sRGB8 target stores (GL encodes it):
// the resolve pass's maths, shared by the one-pass frame that writes sRGB8 directly.
vec3 tone_map(vec3 c) {
    c = max(c, vec3(0.0));
#if defined(TONEMAP_REINHARD)
    c = c / (1.0 + c);
#elif defined(TONEMAP_ACES)
    // Narkowicz's fit of the ACES filmic curve.
    c = clamp((c * (2.51 * c + 0.03)) / (c * (2.43 * c + 0.59) + 0.14), 0.0, 1.0);
#endif
    return clamp(c, 0.0, 1.0);
}
