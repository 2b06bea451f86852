// Numerically safe helpers shared by every pass.
#ifndef COMMON_GLSL
#define COMMON_GLSL

const float PI = 3.14159265358979;

vec3 safe_normalize(vec3 v, vec3 fallback) {
    float len2 = dot(v, v);
    return len2 > 1e-20 ? v * inversesqrt(len2) : fallback;
}

// pow() with a base clamped into [1e-8, 1]: pow(0, 0) is undefined in GLSL,
// and this keeps exponent 0 at 1 and exponent 10000 finite (it underflows to 0).
float safe_pow(float base, float exponent) {
    return pow(clamp(base, 1e-8, 1.0), exponent);
}

#endif
