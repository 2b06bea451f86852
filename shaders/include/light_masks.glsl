// One deferred pass for several lights (glrender/shadow_masks.py), after the light
// masks: the frame so far is read at this pixel (the pass writes it back, unblended,
// after a texture barrier) and each group of lights (the lights of one replaced light
// pass) adds its sum, in the replaced passes' order: the 32-bit adds their blending did.
#ifndef LIGHT_MASKS_GLSL
#define LIGHT_MASKS_GLSL

uniform sampler2D u_frame_so_far;
uniform sampler2D u_light_mask;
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

vec4 masked_lights(ivec2 px, Surface s, vec3 P, vec3 N, vec3 V) {
    vec4 frame = texelFetch(u_frame_so_far, px, 0);
    vec3 total = frame.rgb;
    uvec4 bits = uvec4(texelFetch(u_light_mask, px, 0) * 255.0 + 0.5);
    uint todo = 0u;   // the lights to add here; a group's lights share their scissor and slots: all in or all out
    for (int i = 0; i < LIGHT_COUNT; ++i)
        todo |= light_applies(i, gl_FragCoord.xy, bits) ? 1u << uint(i) : 0u;
    vec3 group = vec3(0.0);
    while (todo != 0u) {   // the lights lit here only, in order
        int i = findLSB(todo);
        todo &= todo - 1u;
        vec3 L;
        vec3 radiance = light_incident(i, P, N, L);
        group += radiance * brdf(s, N, L, V);
        if (u_light_group_end[i] > 0.5) {
            total += group;
            group = vec3(0.0);
        }
    }
    return vec4(total, frame.a);
}

#endif
