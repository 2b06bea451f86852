// The shading normal of a fragment, in camera-relative world space.
#ifndef NORMALS_GLSL
#define NORMALS_GLSL
#include "include/common.glsl"

#ifdef HAS_NORMAL
in vec3 v_normal;
#endif

// One normal per face from the screen-space derivatives of the position:
// no normal attribute is needed, and it is the true geometric normal.
vec3 face_normal(vec3 position) {
    return safe_normalize(cross(dFdx(position), dFdy(position)), vec3(0.0, 0.0, 1.0));
}

vec3 shading_normal(vec3 position, vec2 uv) {
#if defined(SHADING_FLAT) || !defined(HAS_NORMAL)
    return face_normal(position);
#else
    // A zero-length interpolated normal (opposite vertex normals) falls back
    // to the face normal instead of producing NaN.
    return safe_normalize(v_normal, face_normal(position));
#endif
}

#endif
