// One deferred pass for several lights (glrender/shadow_masks.py), after the light
// masks: the frame so far is read at this pixel (the pass writes it back, unblended,
// after a texture barrier) and each group of lights (the lights of one replaced light
// pass) adds its sum, in the replaced passes' order: the 32-bit adds their blending did.
#ifndef LIGHT_MASKS_GLSL
#define LIGHT_MASKS_GLSL

uniform sampler2D u_frame_so_far;
#ifndef NO_LIGHT_MASK
uniform sampler2D u_light_mask;
#endif
uniform float u_light_mask_bit[LIGHT_COUNT];   // bit, -1: no mask, -2: not lit on this slot
uniform vec4 u_light_rect[LIGHT_COUNT];        // the light pass's scissor: x0, y0, x1, y1 in pixels
uniform float u_light_group_end[LIGHT_COUNT];  // 1: the last light of its group

bool light_applies(int i, vec2 xy, uvec4 bits) {
    float bit = u_light_mask_bit[i];
    vec4 rect = u_light_rect[i];
    if (bit < -1.5 || any(lessThan(xy, rect.xy)) || any(greaterThanEqual(xy, rect.zw)))
        return false;
    if (bit < 0.0)
        return true;
    int b = int(bit);
    return ((bits[b >> 3] >> uint(b & 7)) & 1u) != 0u;
}

// The sum so far at this pixel: the frame, the open group's lights, the mask bits.
struct MaskedSum {
    vec3 total;
    float alpha;
    vec3 group;
    uvec4 bits;
};

MaskedSum masked_begin(ivec2 px) {
    vec4 frame = texelFetch(u_frame_so_far, px, 0);
#ifdef NO_LIGHT_MASK
    uvec4 bits = uvec4(0u);   // no light of the pass is masked (shadow_masks.py)
#else
    uvec4 bits = uvec4(texelFetch(u_light_mask, px, 0) * 255.0 + 0.5);
#endif
    return MaskedSum(frame.rgb, frame.a, vec3(0.0), bits);
}

// Light i's term into its group; the last light of a group adds the group's sum to the total.
void masked_add(inout MaskedSum m, int i, Surface s, vec3 P, vec3 N, vec3 V) {
    vec3 L;
    vec3 radiance = light_incident(i, P, N, L);
    m.group += radiance * brdf(s, N, L, V);
    if (u_light_group_end[i] > 0.5) {
        m.total += m.group;
        m.group = vec3(0.0);
    }
}

// The lights lit at this pixel only, in order: with masks many pixels lack some lights (a
// step per light instead, include/light_steps.glsl, was 1.00-1.04x this loop's TreeScene
// frame with 5 stencil lights).
void masked_lit_lights(inout MaskedSum m, Surface s, vec3 P, vec3 N, vec3 V) {
    uint todo = 0u;   // a group's lights share their scissor and slots: all in or all out
    for (int i = 0; i < LIGHT_COUNT; ++i)
        todo |= light_applies(i, gl_FragCoord.xy, m.bits) ? 1u << uint(i) : 0u;
    while (todo != 0u) {
        int i = findLSB(todo);
        todo &= todo - 1u;
        masked_add(m, i, s, P, N, V);
    }
}

// Light i, where it applies (a group's lights share their scissor and slots: all in or
// all out). Without masks
// (every light applies nearly everywhere), a step per light by constant index.
void masked_step(inout MaskedSum m, int i, Surface s, vec3 P, vec3 N, vec3 V) {
    if (light_applies(i, gl_FragCoord.xy, m.bits))
        masked_add(m, i, s, P, N, V);
}

#endif
